// Fault injection through real pipelines: YAML, the plugin loader, the runner and the three
// decision plugins, with the safeland.testing.* stages (plugins/testing_faults) as source,
// detector, tracker and occupancy. For every fault: a clean run of the same pipeline finds the
// frame the descent starts; the faulted run breaks one stage from 3 frames later for 10 frames
// (all of them descent frames in the clean run, checked). On every faulty frame the decision must
// not be a landing state (descend or landed) and must say why, naming the fault; after the fault
// the mission goes on and lands.
#include <algorithm>
#include <atomic>
#include <filesystem>
#include <string>
#include <unistd.h>
#include <vector>

#include <gtest/gtest.h>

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

Flight fly(const std::string& decision, const std::vector<std::string>& overrides) {
  LoadOptions options;
  options.plugin_paths = {SAFELAND_TESTING_FAULTS_DIR};
  options.overrides = overrides;
  std::vector<ConfigError> errors;
  auto pipeline = Pipeline::loadFromString(pipelineYaml(decision), "faults.yaml", options, errors);
  Flight flight;
  if (!pipeline) {
    for (const auto& e : errors) ADD_FAILURE() << e.format();
    return flight;
  }
  static std::atomic<int> counter{0};
  RunOptions run;
  run.output_dir = (std::filesystem::temp_directory_path() /
                    ("safeland_faults_" + std::to_string(::getpid()) + "_" + std::to_string(counter++))).string();
  run.on_frame = [&](const FrameRecord& record) {
    FrameLog log;
    log.reason = "(no valid decision stream)";
    for (const auto& view : record.streams)
      if (view.name == "mission.decision" && view.valid) {
        log.state = view.as<Decision>().state;
        log.reason = view.as<Decision>().reason;
      }
    flight.frames.push_back(log);
  };
  flight.summary = runPipeline(*pipeline, run);
  std::error_code ec;
  std::filesystem::remove_all(run.output_dir, ec);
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

// A stage that stalls (a bounded sleep, then a normal answer) is timed but is no fault today: the
// stage watchdog (issue 16 item 5) is what will turn a late stage into a hold. The decisions are
// those of the clean run, and the stall is in the run's timings.
TEST(FaultInjectionStall, AStallIsTimedAndChangesNoDecisionWithoutAWatchdog) {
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

}  // namespace
