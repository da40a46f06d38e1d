// `safeland-compare` end to end: a few simulated frames through several detectors; the CSVs and the
// report come out with one row per detector, and two identical detectors score identically (they
// see exactly the same frames); a study of scenarios in shards, merged, and killed then resumed,
// equals one run. Skips when the simulator or the Canny detector plugin is not built.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <safeland/study_testing.hpp>
#include <safeland/testing/stage_harness.hpp>

namespace fs = std::filesystem;
using safeland::study::testing::lineCount;
using safeland::study::testing::slurp;

namespace {

std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> fields(1);
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') fields.back() += '"', ++i;
      else if (c == '"') quoted = false;
      else fields.back() += c;
    } else if (c == '"') quoted = true;
    else if (c == ',') fields.emplace_back();
    else fields.back() += c;
  }
  return fields;
}

/// Rows of a CSV file as column name -> value.
std::vector<std::map<std::string, std::string>> readCsv(const fs::path& path) {
  std::ifstream in(path);
  std::string line;
  std::vector<std::map<std::string, std::string>> rows;
  if (!std::getline(in, line)) return rows;
  const auto header = splitCsv(line);
  while (std::getline(in, line)) {
    const auto fields = splitCsv(line);
    std::map<std::string, std::string> row;
    for (std::size_t i = 0; i < header.size() && i < fields.size(); ++i) row[header[i]] = fields[i];
    rows.push_back(row);
  }
  return rows;
}

int runTool(const std::string& args, const fs::path& log) {
  return safeland::study::testing::shellExitCode(std::string("'") + SAFELAND_COMPARE_TOOL + "' " + args + " > '" +
                                                 log.string() + "' 2>&1");
}

bool available(const std::string& type_id) {
  const auto types = safeland::testing::StageHarness::availableTypes();
  return std::find(types.begin(), types.end(), type_id) != types.end();
}

class CompareTool : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("safeland_compare_tool_" + std::to_string(getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }
  fs::path dir_;
};

}  // namespace

TEST_F(CompareTool, MissingPipelineIsAConfigurationError) {
  EXPECT_EQ(runTool("'" + (dir_ / "nope.yaml").string() + "' --out '" + (dir_ / "out").string() + "'", dir_ / "log.txt"), 2);
  EXPECT_NE(slurp(dir_ / "log.txt").find("cannot open pipeline file"), std::string::npos) << slurp(dir_ / "log.txt");
}

TEST_F(CompareTool, ScoresEveryDetectorOnTheSameSimulatedFrames) {
  if (!available("safeland.source.sim_scene") || !available("safeland.detector.canny_plz"))
    GTEST_SKIP() << "sim_scene or canny_plz plugin not built";
  // Three Canny instances: defaults twice, and a 0.5 m safety margin; plus the depth detectors when
  // they are built. 10 m up, where the simulated stereo depth is good enough for them (and the
  // plane fit does not search a noisy cloud in vain: that costs seconds per frame at 30 m).
  std::string yaml = "schema_version: 1\nstages:\n"
                     "  camera:\n    plugin: safeland.source.sim_scene\n"
                     "    params: {scenario: '" + std::string(SAFELAND_SOURCE_DIR) + "/configs/scenarios/rural.yaml', seed: 3, fps: 10,"
                     " render_scale: 0.25, ground_m_per_px: 0.1, control: script, start_height_m: 10}\n"
                     "  canny:\n    plugin: safeland.detector.canny_plz\n    inputs: {frame: camera.frame}\n"
                     "  canny_twin:\n    plugin: safeland.detector.canny_plz\n    inputs: {frame: camera.frame}\n"
                     "  canny_margin:\n    plugin: safeland.detector.canny_plz\n    params: {margin_m: 0.5}\n    inputs: {frame: camera.frame}\n";
  std::vector<std::string> names = {"canny", "canny_twin", "canny_margin"};
  for (const char* extra : {"depth_grid", "plane_fit"}) {
    if (!available(std::string("safeland.detector.") + extra)) continue;
    yaml += std::string("  ") + extra + ":\n    plugin: safeland.detector." + extra + "\n    inputs: {frame: camera.frame}\n";
    names.push_back(extra);
  }
  const fs::path pipeline = dir_ / "compare.yaml";
  std::ofstream(pipeline) << yaml;
  const fs::path out = dir_ / "out";
  const int frames = 4;
  ASSERT_EQ(runTool("'" + pipeline.string() + "' --out '" + out.string() + "' --max-frames " + std::to_string(frames) + " --quiet", dir_ / "log.txt"), 0)
      << slurp(dir_ / "log.txt");

  const auto rows = readCsv(out / "compare.csv");
  ASSERT_EQ(rows.size(), names.size());
  std::map<std::string, std::map<std::string, std::string>> by_name;
  for (const auto& r : rows) by_name[r.at("detector")] = r;
  for (const auto& name : names) {
    ASSERT_TRUE(by_name.count(name)) << name;
    const auto& r = by_name[name];
    EXPECT_EQ(r.at("frames"), std::to_string(frames)) << name;
    EXPECT_EQ(r.at("failures"), "0") << name;
    EXPECT_EQ(r.at("scored_frames"), std::to_string(frames)) << name;
    EXPECT_GT(std::stod(r.at("latency_median_ms")), 0.0) << name;
    EXPECT_GE(std::stod(r.at("latency_p99_ms")), std::stod(r.at("latency_median_ms"))) << name;
    EXPECT_GT(std::stoll(r.at("gt_regions")), 0) << name;
    // The same frames for every detector: the same ground-truth regions.
    EXPECT_EQ(r.at("gt_regions"), by_name["canny"].at("gt_regions")) << name;
  }
  // The Canny detector finds zones on the open rural fields, mostly on free ground.
  const auto& canny = by_name["canny"];
  ASSERT_GT(std::stoll(canny.at("zones")), 0);
  EXPECT_GT(std::stod(canny.at("precision")), 0.5);
  EXPECT_LE(std::stod(canny.at("precision")), 1.0);
  // Two instances with the same parameters see exactly the same frames: identical accuracy.
  const auto& twin = by_name["canny_twin"];
  for (const char* column : {"zones", "precision", "clean_zone_rate", "regions_recalled", "recall", "recall_area", "diameter_bias_m",
                             "diameter_error_mean_pct", "area_error_mean_pct", "zones_on_obstacle"})
    EXPECT_EQ(twin.at(column), canny.at(column)) << column;
  // A 0.5 m margin makes different zones: the row says so and its numbers are its own.
  const auto& margin = by_name["canny_margin"];
  EXPECT_EQ(margin.at("params"), "margin_m: 0.5");
  EXPECT_NE(margin.at("zones"), canny.at("zones"));

  const auto per_frame = readCsv(out / "compare_frames.csv");
  EXPECT_EQ(per_frame.size(), frames * names.size());
  const std::string html = slurp(out / "compare.html");
  for (const auto& name : names) EXPECT_NE(html.find("<tr data-detector=\"" + name + "\">"), std::string::npos) << name;
  EXPECT_NE(html.find("data:image/jpeg;base64,"), std::string::npos);  // the sample frame
}

TEST_F(CompareTool, RejectsAPipelineWithoutDetectors) {
  if (!available("safeland.source.sim_scene")) GTEST_SKIP() << "sim_scene plugin not built";
  const fs::path pipeline = dir_ / "nodetector.yaml";
  std::ofstream(pipeline) << "schema_version: 1\nstages:\n  camera:\n    plugin: safeland.source.sim_scene\n"
                             "    params: {render_scale: 0.1, ground_m_per_px: 0.2}\n";
  EXPECT_EQ(runTool("'" + pipeline.string() + "' --out '" + (dir_ / "out").string() + "'", dir_ / "log.txt"), 2);
  EXPECT_NE(slurp(dir_ / "log.txt").find("no detector stage"), std::string::npos) << slurp(dir_ / "log.txt");
}

TEST_F(CompareTool, RunsOncePerScenarioAndReportsEach) {
  if (!available("safeland.source.sim_scene") || !available("safeland.detector.canny_plz"))
    GTEST_SKIP() << "sim_scene or canny_plz plugin not built";
  const fs::path pipeline = dir_ / "scenarios.yaml";
  std::ofstream(pipeline) << "schema_version: 1\nstages:\n  camera:\n    plugin: safeland.source.sim_scene\n"
                             "    params: {render_scale: 0.2, ground_m_per_px: 0.2, fps: 10}\n"
                             "  canny:\n    plugin: safeland.detector.canny_plz\n    inputs: {frame: camera.frame}\n";
  const std::string scenarios = std::string(SAFELAND_SOURCE_DIR) + "/configs/scenarios/";
  const fs::path out = dir_ / "out";
  ASSERT_EQ(runTool("'" + pipeline.string() + "' --out '" + out.string() + "' --max-frames 2 --quiet --scenario '" + scenarios +
                        "rural.yaml' --scenario '" + scenarios + "urban.yaml'",
                    dir_ / "log.txt"),
            0)
      << slurp(dir_ / "log.txt");
  const auto rows = readCsv(out / "compare.csv");
  ASSERT_EQ(rows.size(), 3u);  // all, rural, urban
  EXPECT_EQ(rows[0].at("scenario"), "all");
  EXPECT_EQ(rows[0].at("frames"), "4");
  EXPECT_EQ(rows[1].at("scenario"), "rural");
  EXPECT_EQ(rows[1].at("frames"), "2");
  EXPECT_EQ(rows[2].at("scenario"), "urban");
  // The total sums the scenarios.
  EXPECT_EQ(std::stoll(rows[0].at("gt_regions")), std::stoll(rows[1].at("gt_regions")) + std::stoll(rows[2].at("gt_regions")));
  EXPECT_EQ(std::stoll(rows[0].at("zones")), std::stoll(rows[1].at("zones")) + std::stoll(rows[2].at("zones")));
  EXPECT_TRUE(fs::is_directory(out / "rural"));  // sink folder per scenario
  EXPECT_NE(slurp(out / "compare.html").find("id=\"per_scenario\""), std::string::npos);
}

namespace {

/// Rows of a CSV without its timing columns (latencies differ from run to run).
std::vector<std::map<std::string, std::string>> withoutTimings(std::vector<std::map<std::string, std::string>> rows) {
  for (auto& row : rows)
    for (const char* column : {"latency_ms", "latency_median_ms", "latency_p99_ms", "latency_mean_ms", "latency_max_ms"}) row.erase(column);
  return rows;
}

/// The sample picture of a report (its data URI), empty when there is none.
std::string samplePicture(const fs::path& html_path) {
  const std::string html = slurp(html_path);
  const auto start = html.find("data:image/jpeg;base64,");
  return start == std::string::npos ? std::string() : html.substr(start, html.find('"', start) - start);
}

/// Start the tool with `args`, kill it (SIGKILL) once `journal` holds `lines` whole lines; false
/// when it ended first.
bool runAndKill(const std::string& args, const fs::path& journal, std::size_t lines) {
  return safeland::study::testing::runAndKill(std::string("exec '") + SAFELAND_COMPARE_TOOL + "' " + args + " > /dev/null 2>&1", journal, lines);
}

}  // namespace

TEST_F(CompareTool, ShardsMergedAndAResumedRunEqualTheSingleRun) {
  if (!available("safeland.source.sim_scene") || !available("safeland.detector.canny_plz"))
    GTEST_SKIP() << "sim_scene or canny_plz plugin not built";
  // Three scenarios of 3 small frames, two detectors: a study of three units.
  const fs::path pipeline = dir_ / "study.yaml";
  std::ofstream(pipeline) << "schema_version: 1\nstages:\n  camera:\n    plugin: safeland.source.sim_scene\n"
                             "    params: {render_scale: 0.2, ground_m_per_px: 0.2, fps: 10, control: script, start_height_m: 10}\n"
                             "  canny:\n    plugin: safeland.detector.canny_plz\n    inputs: {frame: camera.frame}\n"
                             "  canny_margin:\n    plugin: safeland.detector.canny_plz\n    params: {margin_m: 0.5}\n    inputs: {frame: camera.frame}\n";
  const std::string scenarios = std::string(SAFELAND_SOURCE_DIR) + "/configs/scenarios/";
  const std::string loud = "'" + pipeline.string() + "' --max-frames 3 --scenario '" + scenarios + "rural.yaml' --scenario '" + scenarios +
                           "urban.yaml' --scenario '" + scenarios + "suburban.yaml'";
  const std::string study = loud + " --quiet";
  auto out = [&](const std::string& name) { return " --out '" + (dir_ / name).string() + "'"; };
  const fs::path log = dir_ / "log.txt";
  ASSERT_EQ(runTool(study + out("all"), log), 0) << slurp(log);
  ASSERT_EQ(lineCount(dir_ / "all/compare.csv.units.jsonl"), 3u);
  const auto all_rows = readCsv(dir_ / "all/compare.csv"), all_frames = readCsv(dir_ / "all/compare_frames.csv");
  ASSERT_EQ(all_rows.size(), 2u + 3u * 2u);     // all + per scenario, two detectors
  ASSERT_EQ(all_frames.size(), 3u * 3u * 2u);   // frames x detectors
  ASSERT_FALSE(samplePicture(dir_ / "all/compare.html").empty());

  // Replaying the single run's own journal rebuilds every column, latencies included.
  ASSERT_EQ(runTool("--merge-shards '" + (dir_ / "all/compare.csv").string() + "' --csv '" + (dir_ / "self/compare.csv").string() + "'", log), 0)
      << slurp(log);
  for (const char* file : {"compare.csv", "compare_frames.csv", "compare.csv.units.jsonl", "compare.csv.settings.json"})
    EXPECT_EQ(slurp(dir_ / "self" / file), slurp(dir_ / "all" / file)) << file;

  // Shards 1/2 (rural, suburban) and 2/2 (urban), merged through `safeland eval merge` (given in
  // any order), equal the single run but for the latencies they measured themselves.
  ASSERT_EQ(runTool(study + " --shard 1/2" + out("s1"), log), 0) << slurp(log);
  ASSERT_EQ(runTool(study + " --shard 2/2" + out("s2"), log), 0) << slurp(log);
  EXPECT_EQ(lineCount(dir_ / "s1/compare.csv.units.jsonl"), 2u);
  EXPECT_EQ(lineCount(dir_ / "s2/compare.csv.units.jsonl"), 1u);
  const std::string shards = " '" + (dir_ / "s2/compare.csv").string() + "' '" + (dir_ / "s1/compare.csv").string() + "'";
  const fs::path eval_tool = fs::path(SAFELAND_COMPARE_TOOL).parent_path() / "safeland-eval";  // dispatches by the settings' merge_command
  const std::string merge = fs::exists(eval_tool) ? "'" + eval_tool.string() + "' merge" + shards
                                                  : std::string("'") + SAFELAND_COMPARE_TOOL + "' --merge-shards" + shards;
  const auto status = std::system((merge + " --csv '" + (dir_ / "merged/compare.csv").string() + "' > '" + log.string() + "' 2>&1").c_str());
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << slurp(log);
  EXPECT_EQ(withoutTimings(readCsv(dir_ / "merged/compare.csv")), withoutTimings(all_rows));
  EXPECT_EQ(withoutTimings(readCsv(dir_ / "merged/compare_frames.csv")), withoutTimings(all_frames));
  EXPECT_EQ(slurp(dir_ / "merged/compare.csv.settings.json"), slurp(dir_ / "all/compare.csv.settings.json"));
  EXPECT_EQ(samplePicture(dir_ / "merged/compare.html"), samplePicture(dir_ / "all/compare.html"));  // the first scenario's

  // Killed (SIGKILL) after its first scenario: cut the journal to that one and half a line (a kill
  // while writing), so that the state is mid-way however fast the machine is; then resumed.
  EXPECT_TRUE(runAndKill(study + out("k"), dir_ / "k/compare.csv.units.jsonl", 1)) << "the run ended before it was killed";
  std::string first;
  std::istringstream killed_journal(slurp(dir_ / "k/compare.csv.units.jsonl"));
  std::getline(killed_journal, first);
  std::ofstream(dir_ / "k/compare.csv.units.jsonl", std::ios::trunc) << first << "\n" << first.substr(0, first.size() / 2);
  EXPECT_EQ(runTool(study + out("k"), log), 2);  // an existing output is never overwritten
  EXPECT_NE(slurp(log).find("pass --resume"), std::string::npos) << slurp(log);
  ASSERT_EQ(runTool(loud + out("k") + " --resume", log), 0) << slurp(log);
  EXPECT_NE(slurp(log).find("unfinished last line"), std::string::npos) << slurp(log);
  EXPECT_EQ(slurp(log).find("rural: 3 frames in"), std::string::npos) << slurp(log);  // the finished scenario is not run again
  EXPECT_NE(slurp(log).find("urban: 3 frames in"), std::string::npos) << slurp(log);
  EXPECT_EQ(withoutTimings(readCsv(dir_ / "k/compare.csv")), withoutTimings(all_rows));
  EXPECT_EQ(withoutTimings(readCsv(dir_ / "k/compare_frames.csv")), withoutTimings(all_frames));
  EXPECT_EQ(slurp(dir_ / "k/compare.csv.units.jsonl").substr(0, first.size() + 1), first + "\n");  // its record, latencies and all

  // Another study (a smaller minimum region): its resume of this output and a merge with this
  // study's shards are refused, naming the setting.
  const std::string other = study + " --min-region-m2 2";
  const std::string before = slurp(dir_ / "k/compare.csv");
  EXPECT_EQ(runTool(other + out("k") + " --resume", log), 2);
  EXPECT_NE(slurp(log).find("another study"), std::string::npos) << slurp(log);
  EXPECT_NE(slurp(log).find("'min_region_m2'"), std::string::npos) << slurp(log);
  EXPECT_EQ(slurp(dir_ / "k/compare.csv"), before);  // untouched
  ASSERT_EQ(runTool(other + " --shard 2/2" + out("o"), log), 0) << slurp(log);
  EXPECT_NE(runTool("--merge-shards '" + (dir_ / "s1/compare.csv").string() + "' '" + (dir_ / "o/compare.csv").string() + "' --csv '" +
                        (dir_ / "bad/compare.csv").string() + "'",
                    log),
            0);
  EXPECT_NE(slurp(log).find("'min_region_m2'"), std::string::npos) << slurp(log);
  EXPECT_FALSE(fs::exists(dir_ / "bad/compare.csv"));
}
