// The parallel runner (threads > 1): the same outputs as the serial path in every field but the
// timings, failures isolated the same way, independent stages of one frame really run at once,
// and the thread setting read from the YAML, LoadOptions and checked.
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core/utility.hpp>
#include <yaml-cpp/yaml.h>

#include <safeland/json.hpp>

#include "test_util.hpp"

using namespace safeland;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

namespace {

// Two branches (zones, movers) that the pool can run at once, joined by the decision.
const char* kPipeline = R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_counter
    params: {frames: 8}
    inputs: {feedback: decide.decision}
  zones:
    plugin: safeland.detector.test_constant
    inputs: {frame: camera.frame}
  narrow:
    plugin: safeland.filter.test_min_radius
    inputs: {frame: camera.frame, zones: zones.zones}
  movers:
    plugin: safeland.tracker.test_empty
    inputs: {frame: camera.frame}
  decide:
    plugin: safeland.decision.test_eager
    inputs: {frame: camera.frame, zones: narrow.zones, tracks: movers.tracks}
)";

std::unique_ptr<Pipeline> load(const std::string& yaml, int threads, std::vector<std::string> overrides = {}) {
  LoadOptions options = test::testLoadOptions(std::move(overrides));
  options.threads = threads;
  std::vector<ConfigError> errors;
  auto pipeline = Pipeline::loadFromString(yaml, "parallel.yaml", options, errors);
  EXPECT_TRUE(errors.empty()) << (errors.empty() ? "" : errors[0].format());
  return pipeline;
}

// A frames.jsonl line or summary without what differs between runs by nature: times, threads.
nlohmann::json withoutTimings(nlohmann::json j) {
  if (j.contains("stages"))
    for (auto& [name, stage] : j["stages"].items()) {
      stage.erase("ms");
      stage.erase("cpu_ms");
      stage.erase("mean_ms");
      stage.erase("max_ms");
      stage.erase("mean_cpu_ms");
    }
  j.erase("wall_time_s");
  j.erase("threads");
  return j;
}

std::vector<nlohmann::json> frameRecords(Pipeline& pipeline, int frames) {
  std::vector<nlohmann::json> out;
  for (int i = 0; i < frames; ++i) {
    const Status status = pipeline.processFrame();
    if (status.isEndOfStream()) break;
    EXPECT_TRUE(status.isOk()) << status.message();
    out.push_back(withoutTimings(toJson(pipeline.lastRecord())));
  }
  return out;
}

std::vector<nlohmann::json> readLines(const std::string& path) {
  std::vector<nlohmann::json> lines;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) lines.push_back(withoutTimings(nlohmann::json::parse(line)));
  return lines;
}

std::string configPath(const std::string& name) { return std::string(SAFELAND_SOURCE_DIR) + "/configs/" + name; }

/// The pipeline file with its video sink left out (encoding video is not what is compared).
std::string withoutVideo(const std::string& path) {
  YAML::Node root = YAML::LoadFile(path);
  root["stages"].remove("video");
  YAML::Emitter out;
  out << root;
  return out.c_str();
}

}  // namespace

TEST(Parallel, ThreadsComeFromOptionsThenTheFileThenTheCores) {
  const std::string with_three = std::string(kPipeline) + "threads: 3\n";
  EXPECT_EQ(load(with_three, 0)->threads(), 3);
  EXPECT_EQ(load(with_three, 1)->threads(), 1);  // --threads wins over the file
  EXPECT_EQ(load(kPipeline, 0)->threads(), availableCores());
  EXPECT_EQ(load(std::string(kPipeline) + "threads: auto\n", 0)->threads(), availableCores());
  EXPECT_GE(availableCores(), 1);
}

// A chain (the detector, then the zone filter reading it, then the decision reading that) has never
// two stages ready at once: it runs serially and leaves OpenCV's pool alone.
TEST(Parallel, AChainOfStagesRunsSerially) {
  const char* chain = R"(schema_version: 1
stages:
  camera: {plugin: safeland.source.test_counter, params: {frames: 3}}
  zones: {plugin: safeland.detector.test_constant, inputs: {frame: camera.frame}}
  narrow: {plugin: safeland.filter.test_min_radius, inputs: {frame: camera.frame, zones: zones.zones}}
  decide: {plugin: safeland.decision.test_eager, inputs: {frame: camera.frame, zones: narrow.zones}}
)";
  auto pipeline = load(chain, 2);
  ASSERT_TRUE(pipeline);
  EXPECT_EQ(pipeline->threads(), 1);
  const int before = cv::getNumThreads();
  ASSERT_TRUE(pipeline->processFrame().isOk());
  EXPECT_EQ(cv::getNumThreads(), before);
  EXPECT_EQ(load(kPipeline, 2)->threads(), 2);  // zones and movers can run at once
}

TEST(Parallel, BadThreadSettingsAreConfigurationErrorsNamingTheLine) {
  for (const std::string value : {"0", "65", "two", "[2]"}) {
    std::vector<ConfigError> errors;
    auto pipeline = Pipeline::loadFromString(std::string(kPipeline) + "threads: " + value + "\n", "parallel.yaml",
                                             test::testLoadOptions(), errors);
    EXPECT_FALSE(pipeline) << value;
    ASSERT_EQ(errors.size(), 1u) << value;
    EXPECT_EQ(errors[0].where.line, 19) << value;  // the line after the last stage
    EXPECT_THAT(errors[0].message, HasSubstr("threads must be 'auto'")) << value;
  }
  LoadOptions options = test::testLoadOptions();
  options.threads = 65;
  std::vector<ConfigError> errors;
  EXPECT_FALSE(Pipeline::loadFromString(kPipeline, "parallel.yaml", options, errors));
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_THAT(errors[0].message, HasSubstr("threads 65: must be from 1 (serial) to 64"));
}

// Deterministic proof of concurrency: each of the two stages waits for the other within the same
// frame; only if they run at once do both return ok. Serially the first one gives up.
TEST(Parallel, IndependentStagesOfOneFrameRunAtOnce) {
  const std::vector<std::string> meet = {"zones.meet_parties=2", "movers.meet_parties=2", "zones.meet_group=at_once",
                                         "movers.meet_group=at_once"};
  auto parallel = load(kPipeline, 2, meet);
  ASSERT_TRUE(parallel);
  for (int frame = 0; frame < 4; ++frame) {
    ASSERT_TRUE(parallel->processFrame().isOk());
    for (const auto& t : parallel->lastRecord().timings) EXPECT_TRUE(t.status.isOk()) << t.stage << ": " << t.status.message();
  }
  std::vector<std::string> serial_meet = meet;
  serial_meet.push_back("zones.meet_group=serial");  // a fresh meeting, and a short wait
  serial_meet.push_back("movers.meet_group=serial");
  serial_meet.push_back("zones.meet_timeout_ms=50");
  serial_meet.push_back("movers.meet_timeout_ms=50");
  auto serial = load(kPipeline, 1, serial_meet);
  ASSERT_TRUE(serial);
  ASSERT_TRUE(serial->processFrame().isOk());
  const StreamView* zones = serial->findStream("zones.zones");
  ASSERT_TRUE(zones);
  EXPECT_FALSE(zones->valid);
  EXPECT_THAT(zones->error, HasSubstr("did not arrive"));
}

// A stage that throws, one that fails, and a source failure: every stream, error message, status
// and decision of every frame is the same with one thread and with two.
TEST(Parallel, FailingStagesAreIsolatedExactlyAsInSerial) {
  const std::vector<std::string> faults = {"zones.throw_at=2", "zones.fail_at=4", "camera.fail_at=6", "narrow.min_radius_px=1"};
  auto serial = load(kPipeline, 1, faults);
  auto parallel = load(kPipeline, 2, faults);
  ASSERT_TRUE(serial && parallel);
  const auto a = frameRecords(*serial, 8);
  const auto b = frameRecords(*parallel, 8);
  ASSERT_EQ(a.size(), 8u);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i], b[i]) << "frame " << i;
  // And what is isolated is what the serial runner isolates (runner_test has the details).
  const auto& thrown = b[2];
  EXPECT_FALSE(thrown["streams"]["zones.zones"]["valid"]);
  EXPECT_THAT(thrown["streams"]["zones.zones"]["error"].get<std::string>(), HasSubstr("threw: detector exploded"));
  EXPECT_EQ(thrown["stages"]["narrow"]["status"], "invalid_input");
  EXPECT_EQ(thrown["stages"]["movers"]["status"], "ok");
  EXPECT_TRUE(thrown["streams"]["movers.tracks"]["valid"]);
  EXPECT_EQ(thrown["streams"]["decide.decision"]["value"]["state"], "hold");
  EXPECT_EQ(b[4]["stages"]["zones"]["status"], "error");
  EXPECT_EQ(b[6]["stages"]["camera"]["status"], "error");
  EXPECT_EQ(b[6]["stages"]["movers"]["status"], "invalid_input");
  EXPECT_EQ(b[7]["streams"]["decide.decision"]["value"]["state"], "descend");  // the run goes on
}

// A slow stage: its wall time holds its sleep, its thread's CPU time does not; the run's summary
// has both and the thread count.
TEST(Parallel, SlowStageKeepsMeaningfulWallAndCpuTimes) {
  auto pipeline = load(kPipeline, 2, {"movers.sleep_ms=30", "camera.frames=3"});
  ASSERT_TRUE(pipeline);
  RunOptions options;
  options.output_dir = ::testing::TempDir() + "/parallel_slow";
  const RunSummary summary = runPipeline(*pipeline, options);
  EXPECT_EQ(summary.frames, 3);
  EXPECT_EQ(summary.threads, 2);
  const auto movers = std::find(summary.stage_names.begin(), summary.stage_names.end(), "movers") - summary.stage_names.begin();
  ASSERT_LT(static_cast<std::size_t>(movers), summary.stage_mean_cpu_ms.size());
  EXPECT_GE(summary.stage_mean_ms[movers], 30.0);      // sleep_for waits at least that long
  EXPECT_LT(summary.stage_mean_cpu_ms[movers], 15.0);  // a sleep costs microseconds of CPU
  const auto j = toJson(summary);
  EXPECT_EQ(j["threads"], 2);
  EXPECT_TRUE(j["stages"]["movers"].contains("mean_cpu_ms"));
}

// OpenCV's own pool is set to one thread while a parallel pipeline's pool exists, and restored.
TEST(Parallel, OpenCvRunsOnOneThreadWhileThePoolExists) {
  const int before = cv::getNumThreads();
  {
    auto pipeline = load(kPipeline, 2);
    ASSERT_TRUE(pipeline);
    ASSERT_TRUE(pipeline->processFrame().isOk());
    EXPECT_EQ(cv::getNumThreads(), 1);
  }
  EXPECT_EQ(cv::getNumThreads(), before);
}

// The main job on the simulator: configs/paper.yaml and the paper's method alone, each run for 60
// frames of the default scenario in closed loop with 1 and with 2 threads; frames.jsonl and
// summary.json must agree in every field but the timings (doubles compared exactly: bit for bit).
TEST(Parallel, PaperPipelinesGiveIdenticalLogsWithOneAndTwoThreads) {
#ifndef SAFELAND_HAVE_PAPER_PLUGINS
  GTEST_SKIP() << "this build has not the paper's plugins (SAFELAND_ONLY_PLUGINS)";
#endif
  for (const std::string name : {"paper.yaml", "paper_as_published.yaml"}) {
    const std::string path = configPath(name);
    std::vector<std::vector<nlohmann::json>> logs;
    std::vector<nlohmann::json> summaries;
    for (const int threads : {1, 2}) {
      LoadOptions options = test::testLoadOptions();
      options.threads = threads;
      std::vector<ConfigError> errors;
      auto pipeline = Pipeline::loadFromString(withoutVideo(path), path, options, errors);
      ASSERT_TRUE(pipeline) << (errors.empty() ? "" : errors[0].format());
      ASSERT_EQ(pipeline->threads(), threads);
      RunOptions run;
      run.output_dir = ::testing::TempDir() + "/parallel_" + name + "_" + std::to_string(threads);
      run.max_frames = 60;
      const RunSummary summary = runPipeline(*pipeline, run);
      ASSERT_EQ(summary.frames, 60) << summary.stop_reason;
      logs.push_back(readLines(run.output_dir + "/frames.jsonl"));
      std::ifstream summary_file(run.output_dir + "/summary.json");
      summaries.push_back(withoutTimings(nlohmann::json::parse(summary_file)));
    }
    ASSERT_EQ(logs[0].size(), 60u) << name;
    ASSERT_EQ(logs[1].size(), 60u) << name;
    std::size_t zones_seen = 0, tracks_seen = 0;
    for (std::size_t i = 0; i < logs[0].size(); ++i) {
      EXPECT_EQ(logs[0][i], logs[1][i]) << name << ": frame " << i << " differs";
      zones_seen += logs[0][i]["streams"]["zones.zones"]["value"].size();
      const auto& tracks = logs[0][i]["streams"]["tracks.tracks"]["value"];
      if (tracks.is_array()) tracks_seen += tracks.size();
    }
    EXPECT_EQ(summaries[0], summaries[1]) << name;
    // The comparison means something only if the run found zones and tracked movers.
    EXPECT_GT(zones_seen, 0u) << name;
    EXPECT_GT(tracks_seen, 0u) << name;
  }
}
