#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <thread>

#include <gmock/gmock.h>
#include <filesystem>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <safeland/input_checks.hpp>

#include "test_util.hpp"

using namespace safeland;
using ::testing::HasSubstr;

namespace {

// Stages listed out of order on purpose: the runner must sort them by dependency.
const char* kPipeline = R"(schema_version: 1
stages:
  decide:
    plugin: safeland.decision.test_eager
    inputs: {frame: camera.frame, zones: zones.zones, tracks: movers.tracks}
  zones:
    plugin: safeland.detector.test_constant
    inputs: {frame: camera.frame}
  movers:
    plugin: safeland.tracker.test_empty
    inputs: {frame: camera.frame}
  camera:
    plugin: safeland.source.test_counter
    params: {frames: 6}
    inputs: {feedback: decide.decision}
  log:
    plugin: safeland.sink.jsonl
)";

std::unique_ptr<Pipeline> load(std::vector<std::string> overrides = {}) {
  std::vector<ConfigError> errors;
  auto pipeline = Pipeline::loadFromString(kPipeline, "runner.yaml", test::testLoadOptions(std::move(overrides)), errors);
  EXPECT_TRUE(errors.empty()) << (errors.empty() ? "" : errors[0].format());
  return pipeline;
}

const Decision& decisionOf(const Pipeline& p) { return *p.stream<Decision>("decide.decision"); }

}  // namespace

TEST(Runner, ExecutesInDependencyOrderAndTimesEachStage) {
  auto pipeline = load();
  ASSERT_TRUE(pipeline);
  const auto names = pipeline->stageNames();
  ASSERT_EQ(names.size(), 5u);
  EXPECT_EQ(names.front(), "camera");
  EXPECT_EQ(names.back(), "log");
  auto position = [&](const std::string& n) { return std::find(names.begin(), names.end(), n) - names.begin(); };
  EXPECT_LT(position("zones"), position("decide"));
  EXPECT_LT(position("movers"), position("decide"));
  ASSERT_TRUE(pipeline->openSinks(testing::TempDir() + "/runner_order").isOk());
  ASSERT_TRUE(pipeline->processFrame().isOk());
  const FrameRecord& record = pipeline->lastRecord();
  ASSERT_EQ(record.timings.size(), 4u);  // sinks are not timed stages
  for (const auto& t : record.timings) {
    EXPECT_TRUE(t.status.isOk()) << t.stage;
    EXPECT_GE(t.duration_ms, 0.0);
  }
  EXPECT_EQ(decisionOf(*pipeline).state, MissionState::kDescend);
}

TEST(Runner, ThrowingStageBecomesAnErrorNamingTheInstanceAndTheDecisionHolds) {
  auto pipeline = load({"zones.throw_at=2"});
  ASSERT_TRUE(pipeline);
  for (int frame = 0; frame < 4; ++frame) {
    const Status status = pipeline->processFrame();
    ASSERT_TRUE(status.isOk()) << "a failing stage must not stop the frame: " << status.message();
    const StreamView* zones = pipeline->findStream("zones.zones");
    const Decision& decision = decisionOf(*pipeline);
    if (frame == 2) {
      EXPECT_FALSE(zones->valid);
      EXPECT_THAT(zones->error, HasSubstr("stage 'zones' (safeland.detector.test_constant) threw: detector exploded"));
      EXPECT_EQ(decision.state, MissionState::kHold) << "a decision without valid zones is never a landing";
      EXPECT_THAT(decision.reason, HasSubstr("input 'zones' (zones.zones) invalid"));
    } else {
      EXPECT_TRUE(zones->valid);
      EXPECT_EQ(decision.state, MissionState::kDescend);
    }
  }
}

TEST(Runner, SourceFailureSkipsDownstreamAndHolds) {
  auto pipeline = load({"camera.fail_at=1"});
  ASSERT_TRUE(pipeline);
  ASSERT_TRUE(pipeline->processFrame().isOk());
  ASSERT_TRUE(pipeline->processFrame().isOk());
  EXPECT_EQ(pipeline->stream<Frame>("camera.frame"), nullptr);
  const StreamView* zones = pipeline->findStream("zones.zones");
  EXPECT_FALSE(zones->valid);
  EXPECT_THAT(zones->error, HasSubstr("skipped"));
  EXPECT_THAT(zones->error, HasSubstr("simulated camera failure"));
  EXPECT_EQ(decisionOf(*pipeline).state, MissionState::kHold);
}

TEST(Runner, RunWritesLogAndSummaryAndStopsAtEndOfStream) {
  auto pipeline = load({"zones.fail_at=3"});
  ASSERT_TRUE(pipeline);
  RunOptions options;
  options.output_dir = testing::TempDir() + "/runner_run";
  const RunSummary summary = runPipeline(*pipeline, options);
  EXPECT_EQ(summary.frames, 6);
  EXPECT_EQ(summary.stop_reason, "end of stream");
  ASSERT_EQ(summary.stage_names.size(), 4u);
  const auto zones_index = std::find(summary.stage_names.begin(), summary.stage_names.end(), "zones") - summary.stage_names.begin();
  EXPECT_EQ(summary.stage_failures[zones_index], 1);

  std::ifstream frames(options.output_dir + "/frames.jsonl");
  std::string line;
  int lines = 0;
  while (std::getline(frames, line)) {
    const auto j = nlohmann::json::parse(line);
    EXPECT_EQ(j["sequence"], lines);
    EXPECT_TRUE(j["stages"].contains("zones"));
    EXPECT_EQ(j["streams"]["zones.zones"]["valid"], lines != 3);
    EXPECT_EQ(j["streams"]["decide.decision"]["value"]["state"], lines == 3 ? "hold" : "descend");
    ++lines;
  }
  EXPECT_EQ(lines, 6);
  std::ifstream summary_file(options.output_dir + "/summary.json");
  const auto s = nlohmann::json::parse(summary_file);
  EXPECT_EQ(s["frames"], 6);
  EXPECT_EQ(s["stages"]["zones"]["failures"], 1);
}

TEST(Runner, StopRequestEndsTheRunCleanlyWithOutputsFlushed) {
  auto pipeline = load({"camera.frames=1000000"});
  ASSERT_TRUE(pipeline);
  std::atomic<bool> stop{false};
  RunOptions options;
  options.output_dir = testing::TempDir() + "/runner_stop";
  options.stop_requested = &stop;
  long long seen = 0;
  options.on_frame = [&](const FrameRecord&) {
    if (++seen == 7) stop = true;
  };
  const RunSummary summary = runPipeline(*pipeline, options);
  EXPECT_TRUE(summary.interrupted);
  EXPECT_EQ(summary.frames, 7);
  std::ifstream frames(options.output_dir + "/frames.jsonl");
  EXPECT_EQ(std::count(std::istreambuf_iterator<char>(frames), std::istreambuf_iterator<char>(), '\n'), 7);
  EXPECT_TRUE(std::ifstream(options.output_dir + "/summary.json").good());
}

TEST(Runner, NoFrameYetRunsNothingLogsNothingAndTheRunGoesOn) {
  auto pipeline = load({"camera.not_ready_each=3", "camera.capture_age_s=0.02"});
  ASSERT_TRUE(pipeline);
  // processFrame: the source's "no frame yet" comes back, no other stage ran.
  const Status first = pipeline->processFrame();
  EXPECT_TRUE(first.isNotReady()) << first.codeName();
  EXPECT_STREQ(first.codeName(), "not_ready");
  EXPECT_TRUE(pipeline->lastRecord().streams.empty());
  pipeline->reset();

  RunOptions options;
  options.output_dir = testing::TempDir() + "/runner_not_ready";
  options.not_ready_sleep_s = 0.0;
  const RunSummary summary = runPipeline(*pipeline, options);
  EXPECT_EQ(summary.frames, 6);  // far more than 10 empty reads in a row would have ended a failing source
  EXPECT_EQ(summary.stop_reason, "end of stream");
  EXPECT_EQ(summary.source_not_ready, 18);
  for (long long failures : summary.stage_failures) EXPECT_EQ(failures, 0);
  EXPECT_EQ(summary.latency_frames, 6);
  EXPECT_GE(summary.capture_to_send_p50_ms, 20.0);
  EXPECT_LT(summary.capture_to_send_max_ms, 5000.0);
  EXPECT_LE(summary.capture_to_send_p50_ms, summary.capture_to_send_p99_ms);
  EXPECT_TRUE(std::isfinite(summary.processing_p99_ms));

  std::ifstream frames(options.output_dir + "/frames.jsonl");
  std::string line;
  int lines = 0;
  while (std::getline(frames, line)) {
    EXPECT_EQ(nlohmann::json::parse(line)["sequence"], lines);
    ++lines;
  }
  EXPECT_EQ(lines, 6);  // no line for an empty read
  std::ifstream summary_file(options.output_dir + "/summary.json");
  const auto s = nlohmann::json::parse(summary_file);
  EXPECT_EQ(s["source_not_ready"]["reads"], 18);
  EXPECT_EQ(s["latency"]["frames"], 6);
}

TEST(Runner, RecordedSourceSummaryHasNoLatencyOrNotReadyEntries) {
  auto pipeline = load();
  ASSERT_TRUE(pipeline);
  RunOptions options;
  options.output_dir = testing::TempDir() + "/runner_recorded";
  const RunSummary summary = runPipeline(*pipeline, options);
  EXPECT_EQ(summary.source_not_ready, 0);
  EXPECT_EQ(summary.latency_frames, 0);
  EXPECT_TRUE(std::isnan(summary.capture_to_send_p99_ms));
  std::ifstream summary_file(options.output_dir + "/summary.json");
  const auto s = nlohmann::json::parse(summary_file);
  EXPECT_FALSE(s.contains("latency"));
  EXPECT_FALSE(s.contains("source_not_ready"));
}

TEST(Runner, SourceThatStaysNotReadyIsReportedAfterTheLimit) {
  auto pipeline = load({"camera.not_ready_from=2"});
  ASSERT_TRUE(pipeline);
  RunOptions options;
  options.output_dir = testing::TempDir() + "/runner_not_ready_limit";
  options.not_ready_limit_s = 0.2;
  const auto start = std::chrono::steady_clock::now();
  const RunSummary summary = runPipeline(*pipeline, options);
  const double took_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(summary.frames, 2);
  EXPECT_THAT(summary.stop_reason, HasSubstr("error: the source has given no frame for"));
  EXPECT_THAT(summary.stop_reason, HasSubstr("test camera stalled"));
  EXPECT_GE(summary.source_longest_wait_s, 0.2);
  EXPECT_LT(took_s, 3.0);
  EXPECT_TRUE(std::ifstream(options.output_dir + "/summary.json").good());
}

TEST(Runner, StopRequestEndsARunWaitingForAFrame) {
  auto pipeline = load({"camera.not_ready_from=1"});
  ASSERT_TRUE(pipeline);
  std::atomic<bool> stop{false};
  RunOptions options;
  options.output_dir = testing::TempDir() + "/runner_not_ready_stop";
  options.stop_requested = &stop;
  options.not_ready_limit_s = 0;  // wait for ever: only the stop request ends it
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(150));
    stop = true;
  });
  const RunSummary summary = runPipeline(*pipeline, options);
  stopper.join();
  EXPECT_TRUE(summary.interrupted);
  EXPECT_EQ(summary.frames, 1);
  EXPECT_GT(summary.source_not_ready, 0);
}

TEST(Runner, ValidateOnlyPipelineRefusesToRun) {
  std::vector<ConfigError> errors;
  LoadOptions options = test::testLoadOptions();
  options.construct_stages = false;
  auto pipeline = Pipeline::loadFromString(kPipeline, "runner.yaml", options, errors);
  ASSERT_TRUE(pipeline);
  const Status status = pipeline->processFrame();
  EXPECT_FALSE(status.isOk());
  EXPECT_THAT(status.message(), HasSubstr("was not constructed"));
  // The whole run refuses too, before a sink is touched (the sinks were not constructed either).
  RunOptions run;
  run.output_dir = (std::filesystem::temp_directory_path() / "safeland_runner_not_runnable").string();
  std::filesystem::remove_all(run.output_dir);
  const RunSummary summary = runPipeline(*pipeline, run);
  EXPECT_EQ(summary.frames, 0);
  EXPECT_THAT(summary.stop_reason, HasSubstr("was not constructed"));
  EXPECT_FALSE(std::filesystem::exists(run.output_dir));
}

TEST(Runner, FrameAndZoneFiltersRunBetweenSourceDetectorAndDecision) {
  const char* yaml = R"(schema_version: 1
stages:
  decide: {plugin: safeland.decision.test_eager, inputs: {frame: dim.frame, zones: veto.zones}}
  veto: {plugin: safeland.filter.test_min_radius, params: {min_radius_px: 3}, inputs: {frame: dim.frame, zones: zones.zones}}
  zones: {plugin: safeland.detector.test_constant, params: {radius_px: 4}, inputs: {frame: dim.frame}}
  dim: {plugin: safeland.filter.test_halve, inputs: {frame: camera.frame}}
  camera: {plugin: safeland.source.test_counter, params: {frames: 3}}
)";
  std::vector<ConfigError> errors;
  auto pipeline = Pipeline::loadFromString(yaml, "filters.yaml", test::testLoadOptions({"zones.radius_px=2"}), errors);
  ASSERT_TRUE(pipeline) << errors.front().format();
  EXPECT_EQ(pipeline->stageNames(), (std::vector<std::string>{"camera", "dim", "zones", "veto", "decide"}));
  EXPECT_EQ(pipeline->stageKind("dim"), StageKind::kFrameFilter);
  EXPECT_EQ(pipeline->stageKind("veto"), StageKind::kZoneFilter);
  ASSERT_TRUE(pipeline->processFrame().isOk());
  const Frame* dimmed = pipeline->stream<Frame>("dim.frame");
  ASSERT_TRUE(dimmed);
  const Frame* original = pipeline->stream<Frame>("camera.frame");
  ASSERT_TRUE(original);
  EXPECT_NE(dimmed->image_bgr.data, original->image_bgr.data) << "the filter must not write into the source's buffer";
  const ZoneList* kept = pipeline->stream<ZoneList>("veto.zones");
  const ZoneList* vetoed = pipeline->stream<ZoneList>("veto.vetoed");
  ASSERT_TRUE(kept && vetoed);
  EXPECT_TRUE(kept->empty());
  ASSERT_EQ(vetoed->size(), 1u);
  EXPECT_EQ((*vetoed)[0].reason, "narrower than min_radius_px");
  EXPECT_EQ(pipeline->stream<Decision>("decide.decision")->reason, "descending onto zone");
}

TEST(Runner, ZoneFilterThatFailsMakesTheDecisionHold) {
  const char* yaml = R"(schema_version: 1
stages:
  decide: {plugin: safeland.decision.test_eager, inputs: {frame: camera.frame, zones: veto.zones}}
  veto: {plugin: safeland.filter.test_min_radius, inputs: {frame: dim.frame, zones: zones.zones}}
  zones: {plugin: safeland.detector.test_constant, params: {radius_px: 4}, inputs: {frame: camera.frame}}
  dim: {plugin: safeland.filter.test_halve, inputs: {frame: camera.frame}}
  camera: {plugin: safeland.source.test_counter, params: {frames: 3}}
)";
  std::vector<ConfigError> errors;
  auto pipeline = Pipeline::loadFromString(yaml, "filters.yaml", test::testLoadOptions({"zones.fail_at=1"}), errors);
  ASSERT_TRUE(pipeline) << errors.front().format();
  ASSERT_TRUE(pipeline->processFrame().isOk());
  EXPECT_EQ(pipeline->stream<Decision>("decide.decision")->state, MissionState::kDescend);
  ASSERT_TRUE(pipeline->processFrame().isOk());  // frame 1: the detector fails, the filter is skipped
  EXPECT_FALSE(pipeline->stream<ZoneList>("veto.zones"));
  const Decision* decision = pipeline->stream<Decision>("decide.decision");
  ASSERT_TRUE(decision);
  EXPECT_EQ(decision->state, MissionState::kHold);
  EXPECT_THAT(decision->reason, HasSubstr("veto.zones"));
}

TEST(Runner, BlackOrNanDepthFramesAreInputFaultsTheDecisionHoldsAndTheRunGoesOn) {
  for (const std::string& override : {std::string("camera.pattern=black"), std::string("camera.pattern=white"),
                                      std::string("camera.nan_depth=true")}) {
    auto pipeline = load({override, "camera.frames=12"});
    ASSERT_TRUE(pipeline);
    RunOptions options;
    options.output_dir = testing::TempDir() + "/runner_fault";
    std::vector<Decision> decisions;
    int frames_valid = 0;
    options.on_frame = [&](const FrameRecord&) {
      decisions.push_back(decisionOf(*pipeline));
      frames_valid += pipeline->stream<Frame>("camera.frame") != nullptr;
    };
    const RunSummary summary = runPipeline(*pipeline, options);
    EXPECT_EQ(summary.frames, 12) << override << ": a faulty frame is no reason to end the run: " << summary.stop_reason;
    EXPECT_EQ(frames_valid, 0) << override;
    ASSERT_EQ(decisions.size(), 12u);
    for (const Decision& d : decisions) { EXPECT_EQ(d.state, MissionState::kHold) << override << ": " << d.reason; }
    EXPECT_THAT(decisions.back().reason, HasSubstr("input fault in frame 11 from 'camera'")) << override;
  }
}

// One run per output folder: the second openSinks into a folder whose lock is held (by this process
// or another) is refused naming the folder and the holder's process id; closing the sinks or the
// holder's death (even by SIGKILL: the kernel drops flock locks with the process) frees it.
TEST(Runner, TwoRunsIntoOneOutputFolderAreRefusedAndACrashedRunLeavesNoStaleLock) {
  const std::string dir = testing::TempDir() + "/runner_lock";
  std::filesystem::remove_all(dir);
  auto first = load();
  auto second = load();
  ASSERT_TRUE(first && second);
  ASSERT_TRUE(first->openSinks(dir).isOk());
  const Status refused = second->openSinks(dir);
  EXPECT_FALSE(refused.isOk());
  EXPECT_THAT(refused.message(), HasSubstr("output directory " + dir + " is in use by safeland process " +
                                           std::to_string(::getpid())));
  // A refused run wrote nothing: the first run's log is intact and still being written.
  ASSERT_TRUE(first->processFrame().isOk());
  ASSERT_TRUE(first->closeSinks(RunSummary{}).isOk());
  std::ifstream frames(dir + "/frames.jsonl");
  int lines = 0;
  for (std::string line; std::getline(frames, line);) ++lines;
  EXPECT_EQ(lines, 1);
  // Closed: the folder is free again.
  ASSERT_TRUE(second->openSinks(dir).isOk());
  ASSERT_TRUE(second->closeSinks(RunSummary{}).isOk());

  // A run killed while it holds the lock leaves the file but no lock.
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    auto held = load();
    if (!held || !held->openSinks(dir).isOk()) _exit(3);
    ::raise(SIGKILL);
    _exit(4);
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "child status " << status;
  EXPECT_TRUE(std::filesystem::exists(dir + "/.safeland-run.lock"));
  auto after = load();
  ASSERT_TRUE(after);
  EXPECT_TRUE(after->openSinks(dir).isOk());

  // No sink may write over the lock.
  std::vector<ConfigError> errors;
  EXPECT_FALSE(Pipeline::loadFromString(kPipeline, "runner.yaml", test::testLoadOptions({"log.frames_file=.safeland-run.lock"}), errors));
  ASSERT_FALSE(errors.empty());
  EXPECT_THAT(errors[0].format(), HasSubstr("frames_file '.safeland-run.lock' is the output folder's run lock"));
}

// A detector, tracker or occupancy stage whose output breaks its type's contract has failed the
// frame (input_checks.hpp): its stream is invalid with the reason, and the decision holds.
TEST(Runner, OutputContractChecks) {
  ZoneList zones(1);
  zones[0].center_px = {30, 20};
  zones[0].radius_px = 5;
  zones[0].diameter_m = 2;
  zones[0].area_m2 = 3.1;
  EXPECT_EQ(zonesFault(zones, 60, 40), "");
  zones[0].center_px = {59.4, 39.4};
  EXPECT_EQ(zonesFault(zones, 60, 40), "");  // the last pixel's centre +-0.5
  zones[0].center_px = {60.6, 20};
  EXPECT_THAT(zonesFault(zones, 60, 40), HasSubstr("zone 0 (id 0) centre (60.6, 20.0) px lies outside the 60x40 image"));
  EXPECT_EQ(zonesFault(zones, 0, 0), "");  // no image size: not judged
  zones[0].center_px = {30, 20};
  zones[0].area_m2 = std::nan("");
  EXPECT_THAT(zonesFault(zones, 60, 40), HasSubstr("is not finite"));
  zones[0].area_m2 = -1;
  EXPECT_THAT(zonesFault(zones, 60, 40), HasSubstr("negative size"));

  TrackList tracks(1);
  tracks[0].velocity_mps = {30, 40};  // 50 m/s: a fast car, plausible
  EXPECT_EQ(tracksFault(tracks), "");
  tracks[0].velocity_mps = {80, 61};  // 100.6 m/s
  EXPECT_THAT(tracksFault(tracks), HasSubstr("moves at 100.6 m/s, more than any object on the ground (100 m/s)"));
  tracks[0].velocity_mps = {std::nan(""), std::nan("")};
  EXPECT_THAT(tracksFault(tracks), HasSubstr("half known"));
  tracks[0].center_ground_m = {std::nan(""), std::nan("")};
  tracks[0].speed_mps = tracks[0].radius_m = std::nan("");
  EXPECT_EQ(tracksFault(tracks), "");  // pixel mode: no metric claim at all
  tracks[0].center_px.x = INFINITY;
  EXPECT_THAT(tracksFault(tracks), HasSubstr("infinite"));

  OccupancyResult o;
  EXPECT_EQ(occupancyFault(o), "");  // invalid results are not judged
  o.valid = true;
  o.rows = o.cols = 1;
  o.cells.resize(1);
  EXPECT_EQ(occupancyFault(o), "");
  o.freest_cell = 1;
  EXPECT_THAT(occupancyFault(o), HasSubstr("freest_cell 1 is not one of the 1 cells"));
  o.freest_cell = 0;
  o.steer_magnitude = 1.5;
  EXPECT_THAT(occupancyFault(o), HasSubstr("steering not usable"));

  Decision d;
  d.setpoint.mode = SetpointMode::kVelocity;
  d.setpoint.position_m.x = std::nan("");  // not used by a velocity setpoint
  EXPECT_EQ(decisionFault(d), "");
  d.setpoint.velocity_mps.z = std::nan("");
  EXPECT_THAT(decisionFault(d), HasSubstr("velocity setpoint not finite"));
}
