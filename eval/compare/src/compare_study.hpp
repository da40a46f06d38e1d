#pragma once
/// `safeland compare` as a study of units (docs/compare.md, "Studies in pieces"): the unit is a
/// scenario. Each finished scenario is one journal record (safeland::study) holding every frame's
/// per-detector inputs of DetectorAccumulator::add at full precision and its compare_frames.csv
/// lines; compare.csv, compare_frames.csv and the report are rendered from the records in the
/// study's order, so one run, a resumed run and merged shards write the same outputs.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "compare_metrics.hpp"
#include "compare_report.hpp"

namespace safeland::compare {

/// A detector stage of the study as the report names it.
struct StudyDetector {
  std::string name, plugin, params;
};

/// What decides a compare study's outputs (the settings file beside compare.csv).
struct CompareStudy {
  std::string pipeline_file;
  std::vector<std::string> scenarios;  ///< as given; empty: the pipeline's own source settings (one unit, "all")
  long long max_frames = -1;
  std::vector<std::string> sets;
  double min_region_m2 = 3.0;
  int threads = 1;
  std::string title;
  std::string source;  ///< "stage (plugin)"
  std::vector<StudyDetector> detectors;
  int shard_index = 1, shard_count = 1;

  nlohmann::json toJson() const;
  /// Throws std::exception on a settings file that is not a compare study's.
  static CompareStudy fromJson(const nlohmann::json& j);
  /// Unit names in the study's order: the scenario file stems (a repeated stem gets _2, _3, ...),
  /// or "all" without scenarios. They name the per-scenario rows and sink folders too.
  std::vector<std::string> units() const;
  /// Positions in units() of this shard's units.
  std::vector<std::size_t> shardPositions() const;
  std::vector<std::string> shardUnits() const;
};

/// One detector on one frame, as the journal keeps it.
nlohmann::json detectorFrameRecord(double latency_ms, bool failed, const FrameScore* score, const std::string& frames_csv_tail);

/// The sample picture of a scenario (a JPEG, base64) and where it comes from; `frame` counts
/// within the scenario.
nlohmann::json sampleRecord(long long frame, std::int64_t sequence, double time_s, const std::string& jpeg_base64);

/// Everything a study's records give: the report (command line and time left to the caller) and
/// the text of compare_frames.csv.
struct RenderedStudy {
  ReportData report;
  std::string frames_csv;
  long long frames = 0, frames_without_truth = 0;
};

/// A unit's name and its record ({"frames": [[detector records, one per detector]...],
/// "without_truth": frames without ground truth, "stop": why it ended, optional "sample"}).
using UnitRecord = std::pair<std::string, const nlohmann::json*>;

/// Replays the records, in the study's order, into one accumulator per detector (and per scenario
/// and detector with scenarios). The sample picture is that of the first record that has one.
/// Throws std::runtime_error naming the unit on a malformed record.
RenderedStudy renderStudy(const CompareStudy& study, const std::vector<UnitRecord>& records);

/// compare.csv -> compare_frames.csv, compare.html (the outputs beside a summary CSV).
std::string framesCsvPathFor(const std::string& csv_path);
std::string htmlPathFor(const std::string& csv_path);

}  // namespace safeland::compare
