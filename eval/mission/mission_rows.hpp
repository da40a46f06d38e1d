#pragma once
// The rows and tables of `safeland eval-mission`, shared with `safeland eval merge`: one CSV row per
// (pipeline, seed), the run's settings beside the CSV, and the summary table computed from the rows
// as they read back from the CSV, so a merged study and a single run give the same table.
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace safeland::eval {

/// One mission: a pipeline flown on one seeded scenario, as one CSV row.
struct MissionRow {
  std::string pipeline;
  int seed = 0;
  std::string outcome;  ///< safe, unsafe, abort, not_landed, error
  double time_to_land_s = 0.0;
  double touchdown_x_m = 0.0, touchdown_y_m = 0.0;
  double closest_final_m = 0.0, closest_descent_m = 0.0;
  long long frames = 0;
  std::string unsafe_why, result, threat_kind;
  int threat_in_view_frames = 0, threat_tracked_frames = 0, descent_frames = 0;
  int threat_in_view_frames_mission = 0, threat_tracked_frames_mission = 0;
};

extern const char* const kMissionCsvHeader;  ///< the header line, without its newline

/// The row as a CSV line (no newline). Numbers as the table has always printed them (2 decimals).
std::string toCsvLine(const MissionRow& row);

/// The whole CSV file: the header and one line per row.
std::string toCsvText(const std::vector<MissionRow>& rows);

/// Parse one CSV line (as toCsvLine writes it); nullopt with `error` set when it does not parse.
std::optional<MissionRow> parseCsvLine(const std::string& line, std::string& error);

/// Rows of a CSV file; the header must be kMissionCsvHeader. Throws std::runtime_error naming the
/// file and line on any problem.
std::vector<MissionRow> readMissionCsv(const std::string& path);

/// What a study is: everything that decides its rows except how it was split into shards.
struct StudySettings {
  std::vector<std::string> pipelines;  ///< labels, in the order given
  std::vector<int> seeds;              ///< every seed of the study, ascending
  int shard_index = 1, shard_count = 1;  ///< this file holds shard K of N (1/1: all of it)
  double render_scale = 0.5, fps = 15.0, max_sim_s = 240.0;
  double safety_radius_m = 2.0, final_descent_m = 3.0, drone_radius_m = 0.5;
  std::string seed_param = "random_seed";
  std::vector<std::string> sets;

  /// The seeds of this shard: every shard_count-th seed of the study, starting at the shard_index-th.
  std::vector<int> shardSeeds() const;
  nlohmann::json toJson() const;
  static StudySettings fromJson(const nlohmann::json& j);  ///< throws on a missing or wrong field
  /// True when both describe the same study (shards apart); `why` names the first difference.
  bool sameStudy(const StudySettings& other, std::string& why) const;
};

/// The settings file written beside a CSV: `<csv>.settings.json`.
std::string settingsPathFor(const std::string& csv_path);

/// "1-50,77,80-82" -> {1..50, 77, 80, 81, 82}; ascending, no duplicates; throws std::invalid_argument.
std::vector<int> parseSeedList(const std::string& text);
/// The inverse: "1-50,77,80-82".
std::string seedListText(const std::vector<int>& seeds);
/// For a table: "1..200" for one range (as the tables always said), else seedListText().
std::string describeSeeds(const std::vector<int>& seeds);
/// "2/5" -> {2, 5}; throws std::invalid_argument unless 1 <= K <= N.
std::pair<int, int> parseShard(const std::string& text);

/// One pipeline's missions summed up: the columns of the study's table.
struct PipelineSummary {
  int scenarios = 0, safe = 0, unsafe = 0, aborts = 0, not_landed = 0, errors = 0;
  double mean_time_s = 0.0, median_time_s = 0.0;  ///< over the landings (safe or unsafe); 0 when none
  double closest_final_m = 0.0;                   ///< nearest moving object in a final descent; +inf when none
  double safePercent() const { return scenarios ? 100.0 * safe / scenarios : 0.0; }
};
PipelineSummary summarize(const std::vector<MissionRow>& rows, const std::string& pipeline);

/// The Markdown table of a study: one line per pipeline (in `settings.pipelines` order) over `rows`.
std::string markdownTable(const std::vector<MissionRow>& rows, const StudySettings& settings, bool interrupted);

/// Rows in the fixed order of a finished study: pipelines as in `settings`, then seeds ascending.
void sortRows(std::vector<MissionRow>& rows, const StudySettings& settings);

}  // namespace safeland::eval
