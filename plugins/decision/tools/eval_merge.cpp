// safeland-eval (`safeland eval merge`): combine the shards of a mission study into the CSV and the
// table a single run of the whole study gives (rows in a fixed order, identical in every column).
//
//   safeland eval-mission configs/paper.yaml -n 200 --shard 1/2 --csv a.csv
//   safeland eval-mission configs/paper.yaml -n 200 --shard 2/2 --csv b.csv
//   safeland eval merge a.csv b.csv --csv all.csv --markdown all.md
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <safeland/output_paths.hpp>

#include "mission_rows.hpp"

namespace {

using namespace safeland;

int merge(const std::vector<std::string>& inputs, const std::string& csv_path, const std::string& markdown_path) {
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
  std::string csv_text = std::string(eval::kMissionCsvHeader) + "\n";
  for (const auto& r : rows) csv_text += eval::toCsvLine(r) + "\n";
  write(csv_path, csv_text);
  if (!csv_path.empty()) write(eval::settingsPathFor(csv_path), study->toJson().dump(2) + "\n");
  write(markdown_path, table);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Evaluation studies: combine the shards of a study"};
  app.require_subcommand(1);
  std::vector<std::string> inputs;
  std::string csv_path, markdown_path;
  CLI::App* merge_cmd = app.add_subcommand("merge", "combine eval-mission shard CSVs into the study's CSV and table");
  merge_cmd->add_option("shards", inputs, "CSV files written by `safeland eval-mission --shard K/N --csv`")->required()->check(CLI::ExistingFile);
  merge_cmd->add_option("--csv", csv_path, "write the merged rows (and <csv>.settings.json)");
  merge_cmd->add_option("--markdown", markdown_path, "write the table as Markdown");
  CLI11_PARSE(app, argc, argv);
  try {
    return merge(inputs, csv_path, markdown_path);
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  }
}
