// safeland-eval: mission studies beyond one eval-mission run.
//
// `safeland eval merge`: combine the shards of a study into the CSV and the table a single run of the
// whole study gives (rows in a fixed order, identical in every column).
//   safeland eval-mission configs/paper.yaml -n 200 --shard 1/2 --csv a.csv
//   safeland eval-mission configs/paper.yaml -n 200 --shard 2/2 --csv b.csv
//   safeland eval merge a.csv b.csv --csv all.csv --markdown all.md
// Shards of eval-zones and eval-tracker are merged by their tool (their settings file names it).
//
// `safeland eval sweep`: a grid of --set values (sweep.hpp), each combination flown by eval-mission,
// and a report of each parameter against safety and time to land.
//   safeland eval sweep configs/studies/clearance.yaml --out sweep/ [--jobs 2] [--print-commands]
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <safeland/output_paths.hpp>

#include "mission_rows.hpp"
#include "sweep.hpp"

extern char** environ;

namespace {

using namespace safeland;

int mergeOtherTool(const nlohmann::json& settings, const std::vector<std::string>& inputs, const std::string& csv_path,
                   const std::string& markdown_path);

int merge(const std::vector<std::string>& inputs, const std::string& csv_path, const std::string& markdown_path) {
  // eval-mission's settings name no tool (they predate the others); the others' shards go to their tool.
  if (std::ifstream first(eval::settingsPathFor(inputs.front())); first) {
    const nlohmann::json settings = nlohmann::json::parse(first, nullptr, false);
    if (settings.is_object() && settings.contains("tool")) return mergeOtherTool(settings, inputs, csv_path, markdown_path);
  }
  std::optional<eval::StudySettings> study;
  std::set<int> shards_seen;
  std::vector<eval::MissionRow> rows;
  std::map<std::pair<std::string, int>, std::string> unit_file;
  for (const auto& input : inputs) {
    const std::string settings_path = eval::settingsPathFor(input);
    std::ifstream in(settings_path);
    if (!in) throw std::runtime_error(fmt::format("{}: cannot be read (eval-mission writes it beside {})", settings_path, input));
    eval::StudySettings settings;
    try {
      settings = eval::StudySettings::fromJson(nlohmann::json::parse(in));
    } catch (const std::exception& e) {
      throw std::runtime_error(fmt::format("{}: {}", settings_path, e.what()));
    }
    std::string why;
    if (study && !study->sameStudy(settings, why))
      throw std::runtime_error(fmt::format("{} is a shard of another study than {}: {}", input, inputs.front(), why));
    if (study && settings.shard_count != study->shard_count)
      throw std::runtime_error(fmt::format("{} is shard {}/{}, the others are of {}", input, settings.shard_index,
                                           settings.shard_count, study->shard_count));
    if (!shards_seen.insert(settings.shard_index).second)
      throw std::runtime_error(fmt::format("{}: shard {}/{} is given twice", input, settings.shard_index, settings.shard_count));
    if (!study) study = settings;
    const std::vector<int> shard_seeds = settings.shardSeeds();
    const std::set<int> expected(shard_seeds.begin(), shard_seeds.end());
    for (auto& row : eval::readMissionCsv(input)) {
      if (!expected.count(row.seed))
        throw std::runtime_error(fmt::format("{}: seed {} does not belong to shard {}/{}", input, row.seed, settings.shard_index,
                                             settings.shard_count));
      auto [it, fresh] = unit_file.emplace(std::make_pair(row.pipeline, row.seed), input);
      if (!fresh) throw std::runtime_error(fmt::format("{}: {} seed {} is also in {}", input, row.pipeline, row.seed, it->second));
      rows.push_back(std::move(row));
    }
  }
  for (int k = 1; k <= study->shard_count; ++k)
    if (!shards_seen.count(k))
      std::cerr << fmt::format("warning: shard {}/{} is missing: the table counts the missions given\n", k, study->shard_count);
  study->shard_index = study->shard_count = 1;
  std::size_t missing = 0;
  for (const auto& label : study->pipelines)
    for (int seed : study->seeds) missing += !unit_file.count({label, seed});
  if (missing > 0) std::cerr << fmt::format("warning: {} of the study's missions are in no shard (an interrupted shard?)\n", missing);

  eval::sortRows(rows, *study);
  const std::string table = eval::markdownTable(rows, *study, missing > 0);
  std::cout << table;
  auto write = [](const std::string& path, const std::string& text) {
    if (path.empty()) return;
    if (std::string problem = writeFileWhole(path, text); !problem.empty()) throw std::runtime_error(problem);
  };
  write(csv_path, eval::toCsvText(rows));
  if (!csv_path.empty()) write(eval::settingsPathFor(csv_path), study->toJson().dump(2) + "\n");
  write(markdown_path, table);
  return 0;
}

// Run the tool `name` (a safeland-* binary beside this one) with `args`, its stdout into
// `stdout_path` ("/dev/null" to drop it, empty to keep it); its exit code, or 128 + signal.
int runTool(const std::string& name, const std::vector<std::string>& args, const std::string& stdout_path) {
  const std::filesystem::path tool = std::filesystem::canonical("/proc/self/exe").parent_path() / name;
  std::vector<std::string> all{tool.string()};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (!stdout_path.empty()) posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, stdout_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = 0;
  const int err = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (err != 0) throw std::runtime_error(fmt::format("cannot run {}: {}", argv[0], std::strerror(err)));
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

// Shards of another tool's study (their settings name it: "tool", "merge_command"): that tool
// merges them, since only it knows its rows and tables; this command only dispatches.
int mergeOtherTool(const nlohmann::json& settings, const std::vector<std::string>& inputs, const std::string& csv_path,
                   const std::string& markdown_path) {
  const std::string tool = settings.value("tool", std::string("?"));
  const nlohmann::json command = settings.value("merge_command", nlohmann::json());
  if (!command.is_array() || command.empty() || !command[0].is_string() ||
      command[0].get<std::string>().find_first_not_of("abcdefghijklmnopqrstuvwxyz-") != std::string::npos ||
      command[0].get<std::string>().rfind("safeland-", 0) != 0)
    throw std::runtime_error(fmt::format("{}: no merge_command [\"safeland-<tool>\", ...] for the {} study", eval::settingsPathFor(inputs.front()), tool));
  std::vector<std::string> args;
  for (std::size_t i = 1; i < command.size(); ++i) args.push_back(command[i].get<std::string>());
  args.insert(args.end(), inputs.begin(), inputs.end());
  if (!csv_path.empty()) args.insert(args.end(), {"--csv", csv_path});
  const int code = runTool(command[0].get<std::string>(), args, markdown_path);
  if (!markdown_path.empty()) std::cout << std::ifstream(markdown_path).rdbuf();
  return code;
}

std::string shellQuoted(const std::string& s) {
  if (s.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-./=,:+") == std::string::npos) return s;
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::atomic<bool> g_interrupted{false};

int sweep(const std::string& study_path, const std::string& out_dir, int jobs, bool print_commands, bool report_only) {
  const eval::SweepStudy study = eval::readSweepStudy(study_path);
  const std::vector<eval::SweepPoint> points = eval::expandGrid(study);
  std::filesystem::create_directories(out_dir);
  for (std::size_t i = 0; i < points.size() && !report_only; ++i) {
    std::vector<std::string> args = eval::pointArguments(study, points[i], i, out_dir);
    args.insert(args.end(), {"--jobs", std::to_string(jobs), "-q"});
    // A point already flown (or half flown, by an interrupted sweep) is continued, never redone.
    if (std::filesystem::exists(eval::pointCsv(out_dir, i))) args.push_back("--resume");
    if (print_commands) {
      std::string line = "safeland eval-mission";
      for (const auto& a : args) line += " " + shellQuoted(a);
      std::cout << line << "\n";
      continue;
    }
    std::string values;
    for (const auto& [name, value] : points[i]) values += fmt::format(" {}={}", name, value);
    std::cerr << fmt::format("[point {}/{}]{}\n", i + 1, points.size(), values);
    const int code = runTool("safeland-eval-mission", args, "/dev/null");  // its table goes to the point's Markdown file
    if (code > 1 || g_interrupted) {  // 1: some mission ended in "error", still a result
      std::cerr << fmt::format("error: point {} ({}) stopped with exit {}; run the sweep again to continue it\n", i, values, code);
      return code > 1 ? code : 130;
    }
  }
  if (print_commands) return 0;
  std::cout << eval::writeSweepReport(study, points, out_dir);
  std::cerr << fmt::format("wrote {0}/sweep.csv, {0}/sweep.md, {0}/sweep.html\n", out_dir);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Evaluation studies: combine the shards of a study, sweep a grid of parameters"};
  app.require_subcommand(1);
  std::vector<std::string> inputs;
  std::string csv_path, markdown_path;
  CLI::App* merge_cmd = app.add_subcommand("merge", "combine the shard CSVs of a study (eval-mission, eval-zones, eval-tracker table2, compare) into the CSV and tables of one run");
  merge_cmd->add_option("shards", inputs, "CSV files written by `safeland eval-mission|eval-zones|eval-tracker table2 --shard K/N --csv` (compare: its --out DIR/compare.csv)")->required()->check(CLI::ExistingFile);
  merge_cmd->add_option("--csv", csv_path, "write the merged rows (and <csv>.settings.json)");
  merge_cmd->add_option("--markdown", markdown_path, "write the table as Markdown");
  std::string study_path, out_dir = "sweep_out";
  int jobs = 2;
  bool print_commands = false, report_only = false;
  CLI::App* sweep_cmd = app.add_subcommand("sweep", "fly every combination of a study file's grid of --set values and report each parameter against safety and time to land");
  sweep_cmd->add_option("study", study_path, "sweep study YAML (pipelines, seeds, args, grid; docs/mission-evaluation.md)")->required()->check(CLI::ExistingFile);
  sweep_cmd->add_option("--out", out_dir, "folder for point-<i>.csv and the report (sweep.csv, sweep.md, sweep.html)");
  sweep_cmd->add_option("-j,--jobs", jobs, "eval-mission worker threads per point")->check(CLI::Range(1, 64));
  sweep_cmd->add_flag("--print-commands", print_commands, "print each point's eval-mission command instead of running it (to run them elsewhere)");
  sweep_cmd->add_flag("--report-only", report_only, "only write the report from the point CSVs already in --out");
  CLI11_PARSE(app, argc, argv);
  std::signal(SIGINT, [](int) { g_interrupted = true; });
  std::signal(SIGTERM, [](int) { g_interrupted = true; });
  try {
    if (*sweep_cmd) return sweep(study_path, out_dir, jobs, print_commands, report_only);
    return merge(inputs, csv_path, markdown_path);
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  }
}
