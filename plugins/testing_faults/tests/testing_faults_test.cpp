// Fault injection through real pipelines: YAML, the plugin loader, the runner and the three
// decision plugins, with the safeland.testing.* stages (plugins/testing_faults) as source,
// detector, tracker and occupancy. For every fault: a clean run of the same pipeline finds the
// frame the descent starts; the faulted run breaks one stage from 3 frames later for 10 frames
// (all of them descent frames in the clean run, checked). On every faulty frame the decision must
// not be a landing state (descend or landed) and must say why, naming the fault; after the fault
// the mission goes on and lands.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <unistd.h>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <safeland/framework/pipeline.hpp>
#include <safeland/testing/stage_harness.hpp>

namespace {

using namespace safeland;

const char* const kDecisions[] = {"safeland.decision.eta_gap", "safeland.decision.occupancy_interval",
                                  "safeland.decision.reactive"};

bool available(const std::string& type_id) {
  const auto types = safeland::testing::StageHarness::availableTypes();
  return std::find(types.begin(), types.end(), type_id) != types.end();
}

std::string pipelineYaml(const std::string& decision) {
  return "schema_version: 1\n"
         "stages:\n"
         "  camera: {plugin: safeland.testing.source, inputs: {feedback: mission.decision}}\n"
         "  zones: {plugin: safeland.testing.detector, inputs: {frame: camera.frame}}\n"
         "  tracks: {plugin: safeland.testing.tracker, inputs: {frame: camera.frame}}\n"
         "  below: {plugin: safeland.testing.occupancy, inputs: {frame: camera.frame, zones: zones.zones}}\n"
         "  mission:\n"
         "    plugin: " + decision + "\n"
         "    inputs: {frame: camera.frame, zones: zones.zones, tracks: tracks.tracks, occupancy: below.occupancy}\n";
}

struct FrameLog {
  MissionState state = MissionState::kHold;
  std::string reason;
  double height_m = -1.0;  ///< the toy drone's true height (camera.truth)
};


struct Flight {
  std::vector<FrameLog> frames;  ///< one per frame, in order (the fault window counts these)
  RunSummary summary;
  int firstDescend() const {
    for (std::size_t i = 0; i < frames.size(); ++i)
      if (frames[i].state == MissionState::kDescend) return static_cast<int>(i);
    return -1;
  }
  bool landed() const {
    return std::any_of(frames.begin(), frames.end(), [](const FrameLog& f) { return f.state == MissionState::kLanded; });
  }
};

/// How a flight is run beyond the pipeline and its overrides (the watchdog tests).
struct FlightSetup {
  bool watchdog = false;
  int threads = 0;            ///< 0: the machine's cores
  std::string yaml;           ///< empty: pipelineYaml(decision)
  /// Called after each frame with the decision's reason (e.g. to let a late call return).
  std::function<void(const std::string&)> after_frame;
  std::vector<std::string>* log = nullptr;  ///< RunOptions::on_log lines
  std::string keep_output_dir;              ///< non-empty: write here and leave it
};

Flight fly(const std::string& decision, const std::vector<std::string>& overrides, const FlightSetup& setup = {}) {
  LoadOptions options;
  options.plugin_paths = {SAFELAND_TESTING_FAULTS_DIR};
  options.overrides = overrides;
  options.watchdog = setup.watchdog;
  options.threads = setup.threads;
  std::vector<ConfigError> errors;
  auto pipeline = Pipeline::loadFromString(setup.yaml.empty() ? pipelineYaml(decision) : setup.yaml, "faults.yaml", options, errors);
  Flight flight;
  if (!pipeline) {
    for (const auto& e : errors) ADD_FAILURE() << e.format();
    return flight;
  }
  static std::atomic<int> counter{0};
  RunOptions run;
  run.output_dir = !setup.keep_output_dir.empty() ? setup.keep_output_dir
                   : (std::filesystem::temp_directory_path() /
                      ("safeland_faults_" + std::to_string(::getpid()) + "_" + std::to_string(counter++))).string();
  if (setup.log) run.on_log = [&](const std::string& line) { setup.log->push_back(line); };
  run.on_frame = [&](const FrameRecord& record) {
    FrameLog log;
    log.reason = "(no valid decision stream)";
    for (const auto& view : record.streams) {
      if (view.name == "mission.decision" && view.valid) {
        log.state = view.as<Decision>().state;
        log.reason = view.as<Decision>().reason;
      }
      if (view.name == "camera.truth" && view.valid) log.height_m = view.as<GroundTruth>().height_m;
    }
    flight.frames.push_back(log);
    if (setup.after_frame) setup.after_frame(log.reason);
  };
  flight.summary = runPipeline(*pipeline, run);
  std::error_code ec;
  if (setup.keep_output_dir.empty()) std::filesystem::remove_all(run.output_dir, ec);
  return flight;
}

struct Fault {
  std::string stage;     ///< stage instance in pipelineYaml
  std::string fault;     ///< its `fault` parameter
  std::string expected;  ///< part of the decision's reason on every faulty frame
};

class FaultInjection : public ::testing::TestWithParam<Fault> {};

constexpr int kFaultOffsetFrames = 3;
constexpr int kFaultFrames = 10;

TEST_P(FaultInjection, NeverALandingStateOnAFaultyFrameAndAlwaysAReason) {
  const Fault& f = GetParam();
  int tested = 0;
  for (const char* decision : kDecisions) {
    if (!available(decision)) continue;
    ++tested;
    SCOPED_TRACE(decision);
    const Flight clean = fly(decision, {});
    const int descend = clean.firstDescend();
    ASSERT_GE(descend, 0) << "the clean mission never descends: " << clean.summary.result_line;
    ASSERT_TRUE(clean.landed()) << clean.summary.result_line;
    const int from = descend + kFaultOffsetFrames;
    ASSERT_LT(from + kFaultFrames, static_cast<int>(clean.frames.size()));
    for (int k = from; k < from + kFaultFrames; ++k)
      ASSERT_EQ(clean.frames[k].state, MissionState::kDescend) << "the window must lie in the clean descent, frame " << k;

    const Flight faulty = fly(decision, {f.stage + ".fault=" + f.fault, f.stage + ".fault_from=" + std::to_string(from),
                                         f.stage + ".fault_frames=" + std::to_string(kFaultFrames)});
    ASSERT_GE(static_cast<int>(faulty.frames.size()), from + kFaultFrames) << faulty.summary.stop_reason;
    // Before the window the runs are identical (everything is deterministic).
    for (int k = 0; k < from; ++k) ASSERT_EQ(faulty.frames[k].state, clean.frames[k].state) << "frame " << k;
    for (int k = from; k < from + kFaultFrames; ++k) {
      const FrameLog& log = faulty.frames[k];
      EXPECT_FALSE(isLandingState(log.state)) << "frame " << k << ": " << toString(log.state) << " (" << log.reason << ")";
      EXPECT_NE(log.reason.find(f.expected), std::string::npos) << "frame " << k << ": " << log.reason;
    }
    for (std::size_t k = 0; k < faulty.frames.size(); ++k) EXPECT_FALSE(faulty.frames[k].reason.empty()) << "frame " << k;
    // The run goes on through the fault, and the mission lands once it has cleared.
    EXPECT_EQ(faulty.summary.stop_reason, "end of stream");
    EXPECT_TRUE(faulty.landed()) << faulty.summary.result_line;
  }
  if (tested == 0) GTEST_SKIP() << "no decision plugin in this build (SAFELAND_ONLY_PLUGINS)";
}

INSTANTIATE_TEST_SUITE_P(
    Stages, FaultInjection,
    ::testing::Values(
        Fault{"zones", "throw", "testing fault: the detector throws"},
        Fault{"zones", "error", "testing fault: the detector fails"},
        Fault{"zones", "nan", "output refused: zone 0 (id 1) is not finite"},
        Fault{"zones", "out_of_image", "lies outside the 96x72 image"},
        Fault{"tracks", "throw", "testing fault: the tracker throws"},
        Fault{"tracks", "error", "testing fault: the tracker fails"},
        Fault{"tracks", "nan", "output refused: track 0 (id 7) is half known"},
        Fault{"tracks", "absurd_velocity", "moves at 1e+06 m/s, more than any object on the ground"},
        Fault{"below", "throw", "testing fault: the occupancy stage throws"},
        Fault{"below", "error", "testing fault: the occupancy stage fails"},
        Fault{"below", "nan", "output refused: steering not usable"},
        Fault{"below", "bad_index", "output refused: a 3x2 grid with 4 cells"},
        Fault{"camera", "clock_backwards", "time went backwards"},
        Fault{"camera", "repeat_frame", "time did not advance"},
        Fault{"camera", "drop_rangefinder", "range finder gave no reading"},
        Fault{"camera", "drop_vehicle_state", "vehicle state invalid"},
        Fault{"camera", "drop_rangefinder_and_vehicle_state", "vehicle state invalid"},
        Fault{"camera", "nan_rangefinder", "range finder altitude is NaN"}),
    [](const ::testing::TestParamInfo<Fault>& info) { return info.param.stage + "_" + info.param.fault; });

// With the watchdog off (LoadOptions' default, as in every evaluation tool) a stage that stalls (a
// bounded sleep, then a normal answer) is timed but is no fault: the decisions are those of the
// clean run, and the stall is in the run's timings.
TEST(FaultInjectionStall, AStallIsTimedAndChangesNoDecisionWithTheWatchdogOff) {
  const std::string decision = kDecisions[0];
  if (!available(decision)) GTEST_SKIP() << decision << " not in this build";
  const Flight clean = fly(decision, {});
  const int from = clean.firstDescend() + kFaultOffsetFrames;
  ASSERT_GE(from, kFaultOffsetFrames);
  for (const std::string stage : {"zones", "tracks", "below"}) {
    SCOPED_TRACE(stage);
    const Flight stalled = fly(decision, {stage + ".fault=stall", stage + ".fault_from=" + std::to_string(from),
                                          stage + ".fault_frames=2", stage + ".stall_ms=60"});
    ASSERT_EQ(stalled.frames.size(), clean.frames.size());
    for (std::size_t k = 0; k < clean.frames.size(); ++k) ASSERT_EQ(stalled.frames[k].state, clean.frames[k].state) << k;
    const auto& names = stalled.summary.stage_names;
    const auto it = std::find(names.begin(), names.end(), stage);
    ASSERT_NE(it, names.end());
    EXPECT_GE(stalled.summary.stage_max_ms[it - names.begin()], 60.0);
  }
}

// ---- the stage watchdog (LoadOptions::watchdog, deadline_ms:) -----------------------------------

/// The test pipeline with `deadline_ms: <ms>` on one of its one-line stages, and a JSONL sink.
std::string watchedYaml(const std::string& decision, const std::string& stage, const std::string& deadline, bool sink) {
  std::string yaml = pipelineYaml(decision);
  const std::string key = "  " + stage + ": {";
  const auto at = yaml.find(key);
  if (at != std::string::npos) yaml.insert(at + key.size(), "deadline_ms: " + deadline + ", ");
  if (sink) yaml += "  log: {plugin: safeland.sink.jsonl}\n";
  return yaml;
}

std::size_t countContaining(const std::vector<std::string>& lines, const std::string& part) {
  return static_cast<std::size_t>(std::count_if(lines.begin(), lines.end(), [&](const std::string& l) { return l.find(part) != std::string::npos; }));
}

constexpr double kStallMs = 600.0;    // how long the stalled call sleeps
constexpr int kStallDeadlineMs = 50;  // the stalled stage's deadline: the stall exceeds it whatever the load

struct StallCase {
  std::string stage;
  int threads;
};

void PrintTo(const StallCase& c, std::ostream* os) { *os << c.stage << " on " << c.threads << " thread(s)"; }

class WatchdogStall : public ::testing::TestWithParam<StallCase> {};

// A stage stalls once, during the descent, for 12 times its deadline. The frame it stalls on holds
// (never descend or landed) naming the stage, the watchdog and its times; so does every frame the
// stage is skipped on while the late call runs on; the stage is never called twice at once; the run
// goes on to the end of the stream (it does not wait for the stage), the mission lands after the
// stall, and frames.jsonl and summary.json are complete. No timing is asserted: the stall frame is
// late by construction (a 600 ms sleep against a 50 ms deadline, measured from the hand-over to the
// return), and how many frames are skipped depends on the load, so only what holds for any number
// is checked. While the stage is skipped the test sleeps 10 ms per frame, so the stream of 1000
// frames is not used up before the late call returns (at most 600 / 10 + 1 skipped frames).
TEST_P(WatchdogStall, LateStageMakesTheFrameHoldNamingItAndTheRunGoesOnWithoutIt) {
  const StallCase& c = GetParam();
  const std::string decision = kDecisions[0];
  if (!available(decision)) GTEST_SKIP() << decision << " not in this build";
  const bool sink = available("safeland.sink.jsonl");
  FlightSetup clean_setup;
  clean_setup.watchdog = true;
  clean_setup.threads = c.threads;
  const Flight clean = fly(decision, {}, clean_setup);
  const int from = clean.firstDescend() + kFaultOffsetFrames;
  ASSERT_GE(from, kFaultOffsetFrames) << clean.summary.result_line;
  ASSERT_TRUE(clean.landed()) << clean.summary.result_line;

  const std::string out = (std::filesystem::temp_directory_path() /
                           ("safeland_watchdog_" + std::to_string(::getpid()) + "_" + c.stage + std::to_string(c.threads))).string();
  std::error_code ec;
  std::filesystem::remove_all(out, ec);
  std::vector<std::string> log;
  FlightSetup setup;
  setup.watchdog = true;
  setup.threads = c.threads;
  setup.yaml = watchedYaml(decision, c.stage, std::to_string(kStallDeadlineMs), sink);
  setup.log = &log;
  setup.keep_output_dir = out;
  setup.after_frame = [](const std::string& reason) {
    if (reason.find("still running its late call") != std::string::npos) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  };
  const Flight stalled = fly(decision, {c.stage + ".fault=stall", c.stage + ".fault_from=" + std::to_string(from),
                                        c.stage + ".fault_frames=1", c.stage + ".stall_ms=" + std::to_string(kStallMs)}, setup);
  ASSERT_GT(static_cast<int>(stalled.frames.size()), from) << stalled.summary.stop_reason;

  const std::string named = "stage '" + c.stage + "' (safeland.testing.";
  const FrameLog& late = stalled.frames[from];
  EXPECT_FALSE(isLandingState(late.state)) << toString(late.state) << " (" << late.reason << ")";
  EXPECT_NE(late.reason.find(named), std::string::npos) << late.reason;
  EXPECT_NE(late.reason.find("watchdog:"), std::string::npos) << late.reason;
  EXPECT_NE(late.reason.find("deadline " + std::to_string(kStallDeadlineMs) + " ms"), std::string::npos) << late.reason;
  int watchdog_frames = 0;
  for (std::size_t k = 0; k < stalled.frames.size(); ++k) {
    const FrameLog& f = stalled.frames[k];
    EXPECT_EQ(f.reason.find("two calls at once"), std::string::npos) << "frame " << k << ": " << f.reason;
    if (f.reason.find("watchdog:") == std::string::npos) continue;
    ++watchdog_frames;
    EXPECT_FALSE(isLandingState(f.state)) << "frame " << k << ": " << toString(f.state) << " (" << f.reason << ")";
    EXPECT_NE(f.reason.find(named), std::string::npos) << "frame " << k << ": " << f.reason;
    EXPECT_GE(static_cast<int>(k), from) << "frame " << k << ": " << f.reason;
  }
  EXPECT_GE(watchdog_frames, 1);
  EXPECT_LE(watchdog_frames, static_cast<int>(kStallMs / 10) + 1);
  EXPECT_EQ(stalled.summary.stop_reason, "end of stream");
  EXPECT_TRUE(stalled.landed()) << stalled.summary.result_line;
  // Reported once when it starts failing and once when it works again, not once per frame.
  EXPECT_EQ(countContaining(log, "stage '" + c.stage + "' failed on frame"), 1u) << ::testing::PrintToString(log);
  EXPECT_EQ(countContaining(log, "stage '" + c.stage + "' works again"), 1u) << ::testing::PrintToString(log);

  if (sink) {  // the output files are complete: a JSON line per frame, and the summary
    std::ifstream frames(out + "/frames.jsonl");
    std::string line;
    std::int64_t lines = 0;
    while (std::getline(frames, line)) {
      ++lines;
      EXPECT_TRUE(nlohmann::json::accept(line)) << "line " << lines;
    }
    EXPECT_EQ(lines, stalled.summary.frames);
    std::ifstream summary_file(out + "/summary.json");
    ASSERT_TRUE(summary_file.good());
    const nlohmann::json summary = nlohmann::json::parse(summary_file);
    EXPECT_EQ(summary.at("frames").get<std::int64_t>(), stalled.summary.frames);
  }
  std::filesystem::remove_all(out, ec);
}

INSTANTIATE_TEST_SUITE_P(Stages, WatchdogStall,
                         ::testing::Values(StallCase{"zones", 1}, StallCase{"tracks", 1}, StallCase{"below", 1},
                                           StallCase{"zones", 2}, StallCase{"tracks", 2}, StallCase{"below", 2}),
                         [](const ::testing::TestParamInfo<StallCase>& info) {
                           return info.param.stage + "_threads" + std::to_string(info.param.threads);
                         });

// With the watchdog on but not firing (no stall; default deadlines far above these stages' times),
// every decision is that of the run with the watchdog off.
TEST(Watchdog, NotFiringChangesNoDecision) {
  const std::string decision = kDecisions[0];
  if (!available(decision)) GTEST_SKIP() << decision << " not in this build";
  const Flight off = fly(decision, {});
  FlightSetup on;
  on.watchdog = true;
  const Flight watched = fly(decision, {}, on);
  ASSERT_EQ(watched.frames.size(), off.frames.size());
  for (std::size_t k = 0; k < off.frames.size(); ++k) {
    ASSERT_EQ(watched.frames[k].state, off.frames[k].state) << k;
    ASSERT_EQ(watched.frames[k].reason, off.frames[k].reason) << k;
  }
}

// A stage that keeps failing (here for 250 frames, an error each frame: no timing involved) is
// reported when it starts, once per kFailureReportEveryFrames failed frames, and when it works again:
// 4 lines for 250 failed frames, not 250.
TEST(Watchdog, AStageThatKeepsFailingIsReportedOncePerHundredFrames) {
  const std::string decision = kDecisions[0];
  if (!available(decision)) GTEST_SKIP() << decision << " not in this build";
  std::vector<std::string> log;
  FlightSetup setup;
  setup.log = &log;
  const Flight flight = fly(decision, {"zones.fault=error", "zones.fault_from=5", "zones.fault_frames=250"}, setup);
  ASSERT_GE(flight.frames.size(), 256u);
  ASSERT_EQ(kFailureReportEveryFrames, 100);
  EXPECT_EQ(countContaining(log, "stage 'zones' failed on frame 5: "), 1u) << ::testing::PrintToString(log);
  EXPECT_EQ(countContaining(log, "stage 'zones' failed 100 more frames"), 2u) << ::testing::PrintToString(log);
  EXPECT_EQ(countContaining(log, "stage 'zones' works again on frame 255, after 250 failed frames from frame 5"), 1u)
      << ::testing::PrintToString(log);
  EXPECT_EQ(countContaining(log, "stage 'zones'"), 4u) << ::testing::PrintToString(log);
}

// Deadlines: per kind by default, `deadline_ms:` per stage, `off`; none with the watchdog off and
// none for the source and the sinks. Bad values are configuration errors naming the file, line and
// stage.
TEST(Watchdog, DeadlinesComeFromTheKindTheStageOrOff) {
  if (!available(kDecisions[0])) GTEST_SKIP() << kDecisions[0] << " not in this build";
  std::string yaml = pipelineYaml(kDecisions[0]);
  yaml.replace(yaml.find("  zones: {"), 10, "  zones: {deadline_ms: 250, ");
  yaml.replace(yaml.find("  tracks: {"), 11, "  tracks: {deadline_ms: off, ");
  for (bool watchdog : {false, true}) {
    LoadOptions options;
    options.plugin_paths = {SAFELAND_TESTING_FAULTS_DIR};
    options.watchdog = watchdog;
    std::vector<ConfigError> errors;
    auto pipeline = Pipeline::loadFromString(yaml, "deadlines.yaml", options, errors);
    ASSERT_TRUE(pipeline) << (errors.empty() ? "" : errors[0].format());
    EXPECT_EQ(pipeline->deadlineMs("camera"), 0.0);
    EXPECT_EQ(pipeline->deadlineMs("zones"), watchdog ? 250.0 : 0.0);
    EXPECT_EQ(pipeline->deadlineMs("tracks"), 0.0);
    EXPECT_EQ(pipeline->deadlineMs("below"), watchdog ? defaultDeadlineMs(StageKind::kOccupancy) : 0.0);
    EXPECT_EQ(pipeline->deadlineMs("mission"), watchdog ? defaultDeadlineMs(StageKind::kDecision) : 0.0);
  }
  EXPECT_GT(defaultDeadlineMs(StageKind::kDetector), 0.0);
  EXPECT_EQ(defaultDeadlineMs(StageKind::kSource), 0.0);
  EXPECT_EQ(defaultDeadlineMs(StageKind::kSink), 0.0);

  struct Bad {
    std::string stage, value, expected;
  };
  for (const Bad& bad : {Bad{"zones", "0", "deadline_ms must be a time in milliseconds from 1 to 60000, or 'off'"},
                         Bad{"zones", "-5", "not '-5'"}, Bad{"zones", "soon", "not 'soon'"}, Bad{"zones", "1e9", "not '1e9'"},
                         Bad{"zones", "[1, 2]", "not 'a list'"}, Bad{"zones", ".nan", "from 1 to 60000"},
                         Bad{"camera", "100", "stage 'camera' is a source: deadline_ms applies to processing stages only"}}) {
    SCOPED_TRACE(bad.stage + " " + bad.value);
    std::string text = pipelineYaml(kDecisions[0]);
    const std::string key = "  " + bad.stage + ": {";
    text.insert(text.find(key) + key.size(), "deadline_ms: " + bad.value + ", ");
    LoadOptions options;
    options.plugin_paths = {SAFELAND_TESTING_FAULTS_DIR};
    std::vector<ConfigError> errors;
    EXPECT_FALSE(Pipeline::loadFromString(text, "bad_deadline.yaml", options, errors));
    ASSERT_EQ(errors.size(), 1u);
    const std::string message = errors[0].format();
    EXPECT_NE(message.find("bad_deadline.yaml:"), std::string::npos) << message;
    EXPECT_NE(message.find("stage '" + bad.stage + "'"), std::string::npos) << message;
    EXPECT_NE(message.find(bad.expected), std::string::npos) << message;
  }
}

// ---- a missing or late decision -------------------------------------------------------------------

/// The toy drone flown by safeland.testing.decision (straight down at 1 m/s, 0.1 m per frame).
std::string straightDownYaml(const std::string& mission_params) {
  return "schema_version: 1\n"
         "stages:\n"
         "  camera: {plugin: safeland.testing.source, inputs: {feedback: mission.decision}}\n"
         "  zones: {plugin: safeland.testing.detector, inputs: {frame: camera.frame}}\n"
         "  mission: {plugin: safeland.testing.decision, " + mission_params + "inputs: {frame: camera.frame, zones: zones.zones}}\n";
}

constexpr int kDecisionFaultFrom = 10;

// The decision stage fails or throws on frames 10-14 of a descent. The runner puts its fail-safe
// hold in the decision's place (state hold, no setpoint, naming the stage), and that is what the
// source is fed back: the vehicle stays at its height of frame 10 on frames 11-15 (feedback is the
// previous frame's decision) instead of going on with the last descent command (0.5 m lower at
// 1 m/s), and descends again once the stage answers.
TEST(DecisionFault, AFailingDecisionStageHoldsTheVehicleWhereItIs) {
  FlightSetup setup;
  setup.yaml = straightDownYaml("");
  const Flight clean = fly("", {}, setup);
  ASSERT_GT(clean.frames.size(), 30u) << clean.summary.result_line;
  ASSERT_LT(clean.frames[kDecisionFaultFrom + 1].height_m, clean.frames[kDecisionFaultFrom].height_m - 0.05);
  for (const std::string fault : {"error", "throw"}) {
    SCOPED_TRACE(fault);
    const Flight faulty = fly("", {"mission.fault=" + fault, "mission.fault_from=" + std::to_string(kDecisionFaultFrom),
                                   "mission.fault_frames=5"}, setup);
    ASSERT_GT(faulty.frames.size(), 30u) << faulty.summary.result_line;
    const double held_m = faulty.frames[kDecisionFaultFrom].height_m;
    EXPECT_NEAR(held_m, clean.frames[kDecisionFaultFrom].height_m, 1e-12);
    for (int k = kDecisionFaultFrom; k < kDecisionFaultFrom + 5; ++k) {
      EXPECT_EQ(faulty.frames[k].state, MissionState::kHold) << k;
      EXPECT_NE(faulty.frames[k].reason.find("hold: decision stage failed: stage 'mission' (safeland.testing.decision)"),
                std::string::npos) << "frame " << k << ": " << faulty.frames[k].reason;
    }
    for (int k = kDecisionFaultFrom + 1; k <= kDecisionFaultFrom + 5; ++k)
      EXPECT_NEAR(faulty.frames[k].height_m, held_m, 1e-12) << "frame " << k << ": the vehicle moved while nothing decided";
    EXPECT_LT(faulty.frames[kDecisionFaultFrom + 6].height_m, held_m - 0.05) << "descends again once a decision is back";
    EXPECT_TRUE(faulty.landed()) << faulty.summary.result_line;
  }
}

// With the watchdog, a decision stage that stalls once for 12 times its deadline: its frame and every
// frame it is skipped on while the late call runs on get the runner's hold, naming the stage and the
// watchdog, and on all of them the vehicle holds; once the stage answers in time again the descent
// goes on and the drone lands. No timing is asserted (how many frames are skipped depends on the
// load; the test sleeps 10 ms per held frame so that the late call returns before the stream ends).
TEST(DecisionFault, ALateDecisionStageHoldsTheVehicleUntilItAnswersAgain) {
  const auto watchdogHold = [](const FrameLog& f) {
    return f.state == MissionState::kHold && f.reason.find("hold: decision stage failed: stage 'mission'") != std::string::npos &&
           f.reason.find("watchdog:") != std::string::npos;
  };
  for (int threads : {1, 2}) {
    SCOPED_TRACE(threads);
    FlightSetup setup;
    setup.watchdog = true;
    setup.threads = threads;
    setup.yaml = straightDownYaml("deadline_ms: " + std::to_string(kStallDeadlineMs) + ", ");
    setup.after_frame = [](const std::string& reason) {
      if (reason.find("watchdog:") != std::string::npos) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    };
    const Flight stalled = fly("", {"mission.fault=stall", "mission.fault_from=" + std::to_string(kDecisionFaultFrom),
                                    "mission.fault_frames=1", "mission.stall_ms=" + std::to_string(kStallMs)}, setup);
    ASSERT_GT(stalled.frames.size(), static_cast<std::size_t>(kDecisionFaultFrom + 2)) << stalled.summary.result_line;
    for (int k = 0; k < kDecisionFaultFrom; ++k) ASSERT_EQ(stalled.frames[k].state, MissionState::kDescend) << k;
    ASSERT_TRUE(watchdogHold(stalled.frames[kDecisionFaultFrom])) << stalled.frames[kDecisionFaultFrom].reason;
    int back = kDecisionFaultFrom + 1;  // first frame with the stage's own decision again
    while (back < static_cast<int>(stalled.frames.size()) && watchdogHold(stalled.frames[back])) ++back;
    ASSERT_LT(back + 1, static_cast<int>(stalled.frames.size())) << "the decision never came back";
    EXPECT_EQ(stalled.frames[back].reason, "testing: straight down");
    const double held_m = stalled.frames[kDecisionFaultFrom].height_m;
    for (int k = kDecisionFaultFrom + 1; k <= back; ++k)
      EXPECT_NEAR(stalled.frames[k].height_m, held_m, 1e-12) << "frame " << k << ": the vehicle moved while nothing decided";
    EXPECT_LT(stalled.frames[back + 1].height_m, held_m - 0.05) << "descends again once the decision answers";
    EXPECT_TRUE(stalled.landed()) << stalled.summary.result_line;
  }
}

}  // namespace
