#pragma once
/// Checks every depth detector must pass (depth_grid's and plane_fit's tests run them on the same
/// DepthScene): noisy depth with holes, bad input, and issue 16 item 7 (unobserved ground is never
/// landable). Needs GoogleTest.
#include <limits>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include <safeland/testing/stage_harness.hpp>
#include <safeland/test_scenes/depth_scene.hpp>

namespace safeland::synth {

/// Parameters of the detector under test; each check adds its own to them.
using DetectorParams = std::map<std::string, ParamValue>;

/// Sensor noise and 30 % missing depth around a 0.6 m box: zones remain, keep off the box, and
/// nothing non-finite leaks out.
inline void expectNoisyDepthWithHolesGivesZonesOffTheBox(const std::string& plugin) {
  DepthScene scene;
  scene.boxes.push_back({-1.0, -1.0, 1.0, 1.0, 0.6});
  scene.noise_m = 0.03;
  scene.nan_fraction = 0.3;
  ZoneList zones;
  ASSERT_TRUE(testing::StageHarness::create<DetectorStage>(plugin, {{"max_zones", 0LL}})->detect(scene.frame(), zones).isOk());
  ASSERT_FALSE(zones.empty()) << plugin;
  for (const auto& z : zones) {
    EXPECT_TRUE(isFinite(z));
    EXPECT_GE(boxDistance(z.center_ground_m.x, z.center_ground_m.y, scene.boxes[0]), 0.5 * z.diameter_m - 1e-6) << plugin;
  }
}

/// Bad input is an input fault, never zones: no depth (the message says so), depth with no valid
/// pixel (all NaN, all zero), depth of the wrong type, invalid intrinsics.
inline void expectBadInputIsRejected(const std::string& plugin) {
  auto det = testing::StageHarness::create<DetectorStage>(plugin, {});
  DepthScene scene;
  scene.width_px = 64;
  scene.height_px = 48;
  scene.fx_px = 40.0;
  const Frame good = scene.frame();
  ZoneList zones;
  ASSERT_TRUE(det->detect(good, zones).isOk()) << plugin;
  Frame bad = good;
  bad.depth_m = cv::Mat();
  const Status st = det->detect(bad, zones);
  EXPECT_EQ(st.code(), Status::Code::kInvalidInput) << plugin;
  EXPECT_NE(st.message().find("depth"), std::string::npos) << st.message();
  for (const float value : {std::numeric_limits<float>::quiet_NaN(), 0.0f}) {
    bad.depth_m = cv::Mat(48, 64, CV_32FC1, cv::Scalar(value));
    EXPECT_EQ(det->detect(bad, zones).code(), Status::Code::kInvalidInput) << plugin << " depth all " << value;
    EXPECT_TRUE(zones.empty()) << plugin;
  }
  good.depth_m.convertTo(bad.depth_m, CV_64F);
  EXPECT_EQ(det->detect(bad, zones).code(), Status::Code::kInvalidInput) << plugin << ": CV_64F depth";
  bad = good;
  bad.intrinsics.fx_px = -1.0;
  EXPECT_EQ(det->detect(bad, zones).code(), Status::Code::kInvalidInput) << plugin << ": fx < 0";
  bad = good;
  bad.intrinsics.width_px = 0;
  EXPECT_EQ(det->detect(bad, zones).code(), Status::Code::kInvalidInput) << plugin << ": width 0";
}

/// From PX4-Avoidance's safe landing planner tests: a 1.2 m square of no return at the footprint's
/// centre hides a 0.5 m box (its depth is missing too). With the gap check off (max_depth_gap_m
/// above the hole) a zone covers the box; with the default 0.5 m no zone reaches into the hole, and
/// the rest of the footprint is still landable.
inline void expectHoleHidingABoxIsAnObstacle(const std::string& plugin, DetectorParams params) {
  DepthScene scene;  // 320x240, fx 200, 10 m: 0.05 m/px
  const DepthBox hole{-0.6, -0.6, 0.6, 0.6, 0.0};
  const DepthBox box{-0.25, -0.25, 0.25, 0.25, 0.5};
  scene.boxes.push_back(box);
  scene.holes.push_back(hole);
  params["max_zones"] = 0LL;
  DetectorParams unchecked_params = params;
  unchecked_params["max_depth_gap_m"] = 2.0;
  ZoneList zones;
  ASSERT_TRUE(testing::StageHarness::create<DetectorStage>(plugin, unchecked_params)->detect(scene.frame(), zones).isOk());
  bool covers_box = false;
  for (const auto& z : zones) covers_box |= boxDistance(z.center_ground_m.x, z.center_ground_m.y, box) < 0.5 * z.diameter_m;
  EXPECT_TRUE(covers_box) << plugin << ": the scene no longer shows the old behaviour";
  ASSERT_TRUE(testing::StageHarness::create<DetectorStage>(plugin, params)->detect(scene.frame(), zones).isOk());
  ASSERT_FALSE(zones.empty()) << plugin;
  for (const auto& z : zones) {
    EXPECT_TRUE(isFinite(z));
    EXPECT_GE(boxDistance(z.center_ground_m.x, z.center_ground_m.y, hole), 0.5 * z.diameter_m)
        << plugin << ": zone at " << z.center_ground_m.x << "," << z.center_ground_m.y << " d " << z.diameter_m;
    EXPECT_GE(boxDistance(z.center_ground_m.x, z.center_ground_m.y, box), 0.5 * z.diameter_m) << plugin;
  }
}

/// Small gaps are sensor noise, not obstacles: a 0.3 m square of no return, and 30 % of the pixels
/// missing at random, give exactly the zones of complete depth with the gap check off.
inline void expectSmallGapsAreNoObstacle(const std::string& plugin) {
  for (int variant = 0; variant < 2; ++variant) {
    DepthScene scene;
    if (variant == 0) scene.holes.push_back({1.0, 1.0, 1.3, 1.3, 0.0});
    else scene.nan_fraction = 0.3;
    ZoneList with_check, without;
    ASSERT_TRUE(testing::StageHarness::create<DetectorStage>(plugin, {{"max_zones", 0LL}})->detect(scene.frame(), with_check).isOk());
    ASSERT_TRUE(testing::StageHarness::create<DetectorStage>(plugin, {{"max_zones", 0LL}, {"max_depth_gap_m", 1000.0}})
                    ->detect(scene.frame(), without)
                    .isOk());
    ASSERT_FALSE(with_check.empty()) << plugin;
    ASSERT_EQ(with_check.size(), without.size()) << plugin << " variant " << variant;
    for (size_t i = 0; i < with_check.size(); ++i) {
      EXPECT_EQ(with_check[i].center_ground_m.x, without[i].center_ground_m.x);
      EXPECT_EQ(with_check[i].center_ground_m.y, without[i].center_ground_m.y);
      EXPECT_EQ(with_check[i].diameter_m, without[i].diameter_m);
    }
  }
}

}  // namespace safeland::synth
