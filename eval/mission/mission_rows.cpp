#include "mission_rows.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <safeland/input_files.hpp>
#include <safeland/study.hpp>

namespace safeland::eval {

const char* const kMissionCsvHeader =
    "pipeline,seed,outcome,time_to_land_s,touchdown_x_m,touchdown_y_m,closest_final_m,closest_descent_m,frames,"
    "unsafe_why,result,threat_kind,threat_in_view_frames,threat_tracked_frames,descent_frames,"
    "threat_in_view_frames_mission,threat_tracked_frames_mission";

namespace {

constexpr int kColumns = 17;

// Split a CSV line; fields may be double-quoted (the writer never puts a quote inside one).
std::optional<std::vector<std::string>> splitCsv(const std::string& line, std::string& error) {
  std::vector<std::string> fields(1);
  bool quoted = false;
  for (char c : line) {
    if (c == '"') quoted = !quoted;
    else if (c == ',' && !quoted) fields.emplace_back();
    else fields.back() += c;
  }
  if (quoted) {
    error = "unterminated quoted field";
    return std::nullopt;
  }
  return fields;
}

template <typename T>
bool parseNumber(const std::string& text, T& out) {
  try {
    std::size_t used = 0;
    if constexpr (std::is_floating_point_v<T>) out = std::stod(text, &used);
    else out = static_cast<T>(std::stoll(text, &used));
    return used == text.size();
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace

std::string toCsvLine(const MissionRow& r) {
  return fmt::format("{},{},{},{:.2f},{:.2f},{:.2f},{:.2f},{:.2f},{},\"{}\",\"{}\",{},{},{},{},{},{}", r.pipeline, r.seed,
                     r.outcome, r.time_to_land_s, r.touchdown_x_m, r.touchdown_y_m, r.closest_final_m,
                     r.closest_descent_m, r.frames, r.unsafe_why, r.result, r.threat_kind, r.threat_in_view_frames,
                     r.threat_tracked_frames, r.descent_frames, r.threat_in_view_frames_mission,
                     r.threat_tracked_frames_mission);
}

std::string toCsvText(const std::vector<MissionRow>& rows) {
  std::string text = std::string(kMissionCsvHeader) + "\n";
  for (const auto& r : rows) text += toCsvLine(r) + "\n";
  return text;
}

std::optional<MissionRow> parseCsvLine(const std::string& line, std::string& error) {
  const auto fields = splitCsv(line, error);
  if (!fields) return std::nullopt;
  const auto& f = *fields;
  if (f.size() != kColumns) {
    error = fmt::format("{} fields, expected {}", f.size(), kColumns);
    return std::nullopt;
  }
  MissionRow r;
  r.pipeline = f[0];
  r.outcome = f[2];
  r.unsafe_why = f[9];
  r.result = f[10];
  r.threat_kind = f[11];
  const std::pair<const char*, bool> checks[] = {
      {"seed", parseNumber(f[1], r.seed)},
      {"time_to_land_s", parseNumber(f[3], r.time_to_land_s)},
      {"touchdown_x_m", parseNumber(f[4], r.touchdown_x_m)},
      {"touchdown_y_m", parseNumber(f[5], r.touchdown_y_m)},
      {"closest_final_m", parseNumber(f[6], r.closest_final_m)},
      {"closest_descent_m", parseNumber(f[7], r.closest_descent_m)},
      {"frames", parseNumber(f[8], r.frames)},
      {"threat_in_view_frames", parseNumber(f[12], r.threat_in_view_frames)},
      {"threat_tracked_frames", parseNumber(f[13], r.threat_tracked_frames)},
      {"descent_frames", parseNumber(f[14], r.descent_frames)},
      {"threat_in_view_frames_mission", parseNumber(f[15], r.threat_in_view_frames_mission)},
      {"threat_tracked_frames_mission", parseNumber(f[16], r.threat_tracked_frames_mission)},
  };
  for (const auto& [column, ok] : checks) {
    if (!ok) {
      error = fmt::format("column '{}' is not a number", column);
      return std::nullopt;
    }
  }
  static const char* const kOutcomes[] = {"safe", "unsafe", "abort", "not_landed", "error"};
  if (std::find(std::begin(kOutcomes), std::end(kOutcomes), r.outcome) == std::end(kOutcomes)) {
    error = fmt::format("unknown outcome '{}'", r.outcome);
    return std::nullopt;
  }
  return r;
}

std::vector<MissionRow> readMissionCsv(const std::string& path) {
  if (const std::string problem = regularFileProblem(path, kMaxTableFileBytes, "mission CSV"); !problem.empty())
    throw std::runtime_error(problem);
  std::ifstream in(path);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot be read", path));
  std::string line;
  if (!std::getline(in, line) || line != kMissionCsvHeader)
    throw std::runtime_error(fmt::format("{}:1: not a safeland eval-mission CSV (its header differs)", path));
  std::vector<MissionRow> rows;
  for (int number = 2; std::getline(in, line); ++number) {
    if (line.empty()) continue;
    std::string error;
    auto row = parseCsvLine(line, error);
    if (!row) throw std::runtime_error(fmt::format("{}:{}: {}", path, number, error));
    rows.push_back(std::move(*row));
  }
  return rows;
}

std::vector<int> StudySettings::shardSeeds() const { return study::shardOf(seeds, shard_index, shard_count); }

nlohmann::json StudySettings::toJson() const {
  return {{"pipelines", pipelines},           {"seeds", seedListText(seeds)},
          {"shard", fmt::format("{}/{}", shard_index, shard_count)},
          {"render_scale", render_scale},     {"fps", fps},
          {"max_sim_s", max_sim_s},           {"safety_radius_m", safety_radius_m},
          {"final_descent_m", final_descent_m}, {"drone_radius_m", drone_radius_m},
          {"seed_param", seed_param},         {"sets", sets}};
}

StudySettings StudySettings::fromJson(const nlohmann::json& j) {
  StudySettings s;
  j.at("pipelines").get_to(s.pipelines);
  s.seeds = parseSeedList(j.at("seeds").get<std::string>());
  std::tie(s.shard_index, s.shard_count) = parseShard(j.at("shard").get<std::string>());
  j.at("render_scale").get_to(s.render_scale);
  j.at("fps").get_to(s.fps);
  j.at("max_sim_s").get_to(s.max_sim_s);
  j.at("safety_radius_m").get_to(s.safety_radius_m);
  j.at("final_descent_m").get_to(s.final_descent_m);
  j.at("drone_radius_m").get_to(s.drone_radius_m);
  j.at("seed_param").get_to(s.seed_param);
  j.at("sets").get_to(s.sets);
  return s;
}

bool StudySettings::sameStudy(const StudySettings& o, std::string& why) const {
  why = study::differingSetting(toJson(), o.toJson());
  return why.empty();
}

std::string settingsPathFor(const std::string& csv_path) { return study::settingsPathFor(csv_path); }

std::vector<int> parseSeedList(const std::string& text) { return study::parseUnitList(text, "seed list"); }

std::string seedListText(const std::vector<int>& seeds) { return study::unitListText(seeds); }

std::string describeSeeds(const std::vector<int>& seeds) {
  const bool one_range = !seeds.empty() && seeds.back() - seeds.front() + 1 == static_cast<long long>(seeds.size());
  return one_range ? fmt::format("{}..{}", seeds.front(), seeds.back()) : seedListText(seeds);
}

std::pair<int, int> parseShard(const std::string& text) { return study::parseShard(text); }

void sortRows(std::vector<MissionRow>& rows, const StudySettings& settings) {
  std::map<std::string, std::size_t> order;
  for (std::size_t i = 0; i < settings.pipelines.size(); ++i) order.emplace(settings.pipelines[i], i);
  std::stable_sort(rows.begin(), rows.end(), [&](const MissionRow& a, const MissionRow& b) {
    const std::size_t pa = order.count(a.pipeline) ? order.at(a.pipeline) : order.size();
    const std::size_t pb = order.count(b.pipeline) ? order.at(b.pipeline) : order.size();
    return pa != pb ? pa < pb : a.seed < b.seed;
  });
}

PipelineSummary summarize(const std::vector<MissionRow>& rows, const std::string& pipeline) {
  PipelineSummary s;
  s.closest_final_m = std::numeric_limits<double>::infinity();
  std::vector<double> times;
  for (const auto& r : rows) {
    if (r.pipeline != pipeline) continue;
    ++s.scenarios;
    s.safe += r.outcome == "safe";
    s.unsafe += r.outcome == "unsafe";
    s.aborts += r.outcome == "abort";
    s.not_landed += r.outcome == "not_landed";
    s.errors += r.outcome == "error";
    if (r.outcome == "safe" || r.outcome == "unsafe") {
      times.push_back(r.time_to_land_s);
      s.closest_final_m = std::min(s.closest_final_m, r.closest_final_m);
    }
  }
  if (!times.empty()) {
    for (double t : times) s.mean_time_s += t;
    s.mean_time_s /= times.size();
    std::sort(times.begin(), times.end());
    s.median_time_s = times[times.size() / 2];
  }
  return s;
}

std::string markdownTable(const std::vector<MissionRow>& rows, const StudySettings& settings, bool interrupted) {
  std::ostringstream out;
  out << "| pipeline | scenarios | safe landings | unsafe touchdowns | aborts | not landed (timeout) | errors | mean time to land | median | closest object at final descent (truth) |\n";
  out << "|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& label : settings.pipelines) {
    const PipelineSummary s = summarize(rows, label);
    out << fmt::format("| {} | {} | {} ({:.1f} %) | {} | {} | {} | {} | {:.1f} s | {:.1f} s | {} |\n", label, s.scenarios, s.safe,
                       s.safePercent(), s.unsafe, s.aborts, s.not_landed, s.errors, s.mean_time_s, s.median_time_s,
                       std::isfinite(s.closest_final_m) ? fmt::format("{:.2f} m", s.closest_final_m) : "none");
  }
  if (interrupted) out << "\nInterrupted: the rows count the scenarios finished before the stop.\n";
  out << fmt::format("\nSeeds {}, render_scale {}, fps {}, safety radius {} m, final descent below {} m, drone radius {} m, max {} s per mission.\n",
                     describeSeeds(settings.shardSeeds()), settings.render_scale, settings.fps, settings.safety_radius_m,
                     settings.final_descent_m, settings.drone_radius_m, settings.max_sim_s);
  return out.str();
}

}  // namespace safeland::eval
