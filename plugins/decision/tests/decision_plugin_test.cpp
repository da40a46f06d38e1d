// The decision plugins through the real loader, and one short closed-loop mission with the
// simulator and the paper's perception stages (skipped while one of those plugins is missing).
#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include <safeland/framework/pipeline.hpp>
#include <safeland/testing/stage_harness.hpp>

namespace {

using safeland::testing::StageHarness;

const char* const kTypes[] = {"safeland.decision.eta_gap", "safeland.decision.occupancy_interval",
                              "safeland.decision.reactive"};

/// Distance from p to an obstacle footprint (0 inside): disc for trees and poles, else a rotated box.
double distanceToObstacle(const safeland::GroundTruthObstacle& o, double x, double y) {
  const double dx = x - o.center_m.x, dy = y - o.center_m.y;
  if ((o.kind == "tree" || o.kind == "pole") && o.size_m.x == o.size_m.y)
    return std::max(0.0, std::hypot(dx, dy) - 0.5 * o.size_m.x);
  const double c = std::cos(o.yaw_rad), s = std::sin(o.yaw_rad);
  const double ex = std::max(0.0, std::fabs(c * dx + s * dy) - 0.5 * o.size_m.x);
  const double ey = std::max(0.0, std::fabs(-s * dx + c * dy) - 0.5 * o.size_m.y);
  return std::hypot(ex, ey);
}

bool available(const std::string& type_id) {
  const auto types = StageHarness::availableTypes();
  return std::find(types.begin(), types.end(), type_id) != types.end();
}

TEST(DecisionPlugins, LoadAsDecisionStages) {
  for (const char* type : kTypes) {
    auto stage = StageHarness::create<safeland::DecisionStage>(type);
    ASSERT_TRUE(stage) << type;
    EXPECT_EQ(StageHarness::describe(type).kind, safeland::StageKind::kDecision);
  }
}

TEST(DecisionPlugins, ReadmeListsEveryParameter) {
  std::ifstream in(SAFELAND_DECISION_README);
  ASSERT_TRUE(in) << SAFELAND_DECISION_README;
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string readme = buffer.str();
  for (const char* type : kTypes) {
    const auto descriptor = StageHarness::describe(type);
    EXPECT_NE(readme.find(type), std::string::npos) << type;
    for (const auto& p : descriptor.params)
      EXPECT_NE(readme.find("| `" + p.name + "` |"), std::string::npos) << type << " parameter " << p.name;
  }
}

TEST(DecisionPlugins, FaultThroughTheLoaderHolds) {
  auto stage = StageHarness::create<safeland::DecisionStage>("safeland.decision.eta_gap", {{"clearance_s", 10.0}});
  safeland::Frame frame;
  frame.time_s = 1.0;
  frame.vehicle.valid = true;
  frame.vehicle.position_m = {0, 0, 20};
  frame.rangefinder_altitude_m = 20.0;
  safeland::ZoneList zones(1);
  zones[0].center_ground_m = {0, 0};
  zones[0].diameter_m = 8;
  zones[0].area_m2 = 50;
  safeland::TrackList tracks;
  safeland::DecisionInputs inputs{&frame, &zones, &tracks, nullptr, "tracks: stage failed"};
  safeland::Decision decision;
  ASSERT_TRUE(stage->decide(inputs, decision).isOk());
  EXPECT_EQ(decision.state, safeland::MissionState::kHold);
  EXPECT_NE(decision.reason.find("tracks: stage failed"), std::string::npos) << decision.reason;
  inputs.input_fault.clear();
  frame.time_s = 1.1;
  ASSERT_TRUE(stage->decide(inputs, decision).isOk());
  EXPECT_EQ(decision.state, safeland::MissionState::kSelect) << decision.reason;
}

TEST(DecisionPlugins, RejectsOutOfRangeParameters) {
  EXPECT_THROW(StageHarness::create<safeland::DecisionStage>("safeland.decision.eta_gap", {{"clearance_s", -1.0}}),
               std::runtime_error);
  EXPECT_THROW(StageHarness::create<safeland::DecisionStage>("safeland.decision.reactive", {{"on_timeout", std::string("land")}}),
               std::runtime_error);
}

// One short mission: the simulator's built-in scene at 320x180 and 10 Hz, starting 8 m up.
TEST(ClosedLoop, LandsInTheSimulator) {
  for (const char* type : {"safeland.source.sim_scene", "safeland.detector.canny_plz", "safeland.tracker.motion",
                           "safeland.occupancy.quadrant_grid"})
    if (!available(type)) GTEST_SKIP() << type << " not built";
  const std::string yaml = R"(
schema_version: 1
stages:
  camera:
    plugin: safeland.source.sim_scene
    params: {seed: 3, render_scale: 0.25, fps: 10, start_height_m: 8, max_duration_s: 90}
    inputs: {feedback: mission.decision}
  zones:
    plugin: safeland.detector.canny_plz
    inputs: {frame: camera.frame}
  tracks:
    plugin: safeland.tracker.motion
    inputs: {frame: camera.frame}
  below:
    plugin: safeland.occupancy.quadrant_grid
    inputs: {frame: camera.frame, zones: zones.zones}
  mission:
    plugin: safeland.decision.occupancy_interval
    inputs: {frame: camera.frame, zones: zones.zones, tracks: tracks.tracks, occupancy: below.occupancy}
)";
  std::vector<safeland::ConfigError> errors;
  auto pipeline = safeland::Pipeline::loadFromString(yaml, std::string(SAFELAND_DECISION_CONFIG_DIR) + "/closed_loop_test.yaml",
                                                     safeland::LoadOptions{}, errors);
  ASSERT_TRUE(pipeline) << (errors.empty() ? "" : errors.front().format());
  safeland::Decision last;
  safeland::Vec3 touchdown{};
  double min_height_m = 1e9;
  int frames = 0;
  std::vector<safeland::GroundTruthObstacle> obstacles;
  while (frames < 1000) {
    const safeland::Status status = pipeline->processFrame();
    if (status.isEndOfStream()) break;
    ASSERT_TRUE(status.isOk()) << status.message();
    ++frames;
    const auto* decision = pipeline->stream<safeland::Decision>("mission.decision");
    const auto* frame = pipeline->stream<safeland::Frame>("camera.frame");
    const auto* truth = pipeline->stream<safeland::GroundTruth>("camera.truth");
    ASSERT_TRUE(decision && frame && truth);
    last = *decision;
    if (truth->valid && truth->height_m < min_height_m) {
      min_height_m = truth->height_m;
      touchdown = frame->vehicle.position_m;
      obstacles = truth->obstacles;
    }
    if (last.state == safeland::MissionState::kLanded || last.state == safeland::MissionState::kAbort) break;
  }
  ASSERT_EQ(last.state, safeland::MissionState::kLanded) << last.reason;
  EXPECT_EQ(last.reason.rfind("LANDED at", 0), 0u) << last.reason;
  // Touched down (within the declared touchdown height) and not on an obstacle.
  EXPECT_LE(min_height_m, 0.2);
  for (const auto& o : obstacles) EXPECT_GE(distanceToObstacle(o, touchdown.x, touchdown.y), 0.5) << o.kind;  // drone radius
}

}  // namespace
