// Tests of safeland.detector.plane_fit through the real plugin loader, on exact synthetic depth.
#include <cmath>

#include <gtest/gtest.h>

#include <safeland/testing/stage_harness.hpp>

#include <safeland/test_scenes/depth_detector_checks.hpp>
#include <safeland/test_scenes/depth_scene.hpp>

namespace {

using safeland::DetectorStage;
using safeland::ZoneList;
using safeland::synth::DepthBox;
using safeland::synth::DepthScene;
using safeland::synth::boxDistance;
using safeland::synth::isFinite;
using safeland::testing::StageHarness;

std::shared_ptr<DetectorStage> makeDetector(const std::map<std::string, safeland::ParamValue>& p = {}) {
  return StageHarness::create<DetectorStage>("safeland.detector.plane_fit", p);
}



// 16 x 12 m of flat ground: the largest window that fits (8 m) passes; zones are its inscribed
// circles and never overlap.
TEST(PlaneFit, FlatGroundPassesLargestWindow) {
  DepthScene scene;
  auto det = makeDetector({{"max_zones", 0LL}});
  ZoneList zones;
  ASSERT_TRUE(det->detect(scene.frame(), zones).isOk());
  ASSERT_FALSE(zones.empty());
  EXPECT_DOUBLE_EQ(zones.front().diameter_m, 8.0);
  EXPECT_NEAR(zones.front().area_m2, M_PI * 16.0, 1e-9);
  EXPECT_NEAR(zones.front().radius_px, 4.0 * 200.0 / 10.0, 1e-3);  // flat ground at 10 m
  for (size_t i = 0; i < zones.size(); ++i) {
    EXPECT_TRUE(isFinite(zones[i]));
    for (size_t j = 0; j < i; ++j)
      EXPECT_GE(std::hypot(zones[i].center_ground_m.x - zones[j].center_ground_m.x,
                           zones[i].center_ground_m.y - zones[j].center_ground_m.y),
                0.5 * (zones[i].diameter_m + zones[j].diameter_m) - 1e-9);
  }
}

// A 1 m box and a 30 deg slope beyond x = -4 m: no zone covers the box; none lies on the slope
// except the half window the plane fit cannot tell from flat ground next to the kink.
TEST(PlaneFit, ZonesAvoidBoxAndSteepSlope) {
  DepthScene scene;
  scene.boxes.push_back({2.0, -1.0, 4.0, 1.0, 1.0});
  scene.slope_start_x_m = -4.0;
  scene.slope_deg = 30.0;
  auto det = makeDetector({{"max_zones", 0LL}});
  ZoneList zones;
  ASSERT_TRUE(det->detect(scene.frame(), zones).isOk());
  ASSERT_FALSE(zones.empty());
  for (const auto& z : zones) {
    EXPECT_TRUE(isFinite(z));
    const double r = 0.5 * z.diameter_m;
    EXPECT_GE(boxDistance(z.center_ground_m.x, z.center_ground_m.y, scene.boxes[0]), r - 1e-6)
        << "zone at " << z.center_ground_m.x << "," << z.center_ground_m.y << " r " << r;
    EXPECT_GE(z.center_ground_m.x - r, -4.0 - 0.5) << "zone on the slope at x " << z.center_ground_m.x;
  }
}

// Slope limit: an 8 deg incline passes, a 15 deg one does not (10 deg limit).
TEST(PlaneFit, SlopeLimit) {
  DepthScene scene;
  scene.slope_start_x_m = 20.0;  // the whole footprint is inclined
  scene.slope_deg = 8.0;
  auto det = makeDetector();
  ZoneList zones;
  ASSERT_TRUE(det->detect(scene.frame(), zones).isOk());
  EXPECT_FALSE(zones.empty());
  scene.slope_deg = 15.0;
  ASSERT_TRUE(det->detect(scene.frame(), zones).isOk());
  EXPECT_TRUE(zones.empty());
}

TEST(PlaneFit, NoisyDepthWithHoles) { safeland::synth::expectNoisyDepthWithHolesGivesZonesOffTheBox("safeland.detector.plane_fit"); }

// Half-size depth accepted, another aspect ratio refused (the one size rule, safeland/depth.hpp).
TEST(PlaneFit, DepthSizeRule) { safeland::synth::expectDepthSizeRule("safeland.detector.plane_fit"); }

TEST(PlaneFit, RejectsInvalidInput) {
  safeland::synth::expectBadInputIsRejected("safeland.detector.plane_fit");
}


// Issue 16 item 7 (sdk/test_scenes depth_detector_checks.hpp): the hole leaves points in every cell it
// touches, so the per-cell checks alone see no empty cell.
TEST(PlaneFit, HoleOfMissingDepthHidingABoxIsAnObstacle) {
  safeland::synth::expectHoleHidingABoxIsAnObstacle("safeland.detector.plane_fit", {});
}

TEST(PlaneFit, SmallGapsFromSensorNoiseAreNoObstacle) { safeland::synth::expectSmallGapsAreNoObstacle("safeland.detector.plane_fit"); }

}  // namespace
