#pragma once
/// Checks every depth detector must pass (depth_grid's and plane_fit's tests run them on the same
/// DepthScene): noisy depth with holes, bad input, and issue 16 item 7 (unobserved ground is never
/// landable). Needs GoogleTest.
#include <cmath>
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

/// The one depth size rule (safeland/depth.hpp). A half-size depth of the same field of view (the
/// scene rendered at 160x120 for a 320x240 image) is accepted and gives the full-size depth's
/// largest zone: diameter within one 0.5 m step, centre within 0.5 m on the ground and within
/// 10 image pixels (0.5 m at 20 px/m). A depth 4 rows short (320x236: within the 2 %
/// aspect tolerance the depth detectors had before, but no scale of 320x240) is refused, the
/// message naming both sizes.
inline void expectDepthSizeRule(const std::string& plugin) {
  DepthScene full;  // 320x240 px, fx 200 px, 10 m: 20 px per metre on the ground
  full.boxes.push_back({-8.0, -6.0, -3.0, -1.0, 1.5});
  DepthScene half = full;
  half.width_px /= 2, half.height_px /= 2, half.fx_px /= 2;
  const Frame frame_full = full.frame();
  Frame frame_half = frame_full;
  frame_half.depth_m = half.frame().depth_m;
  ZoneList zones_full, zones_half;
  auto det = testing::StageHarness::create<DetectorStage>(plugin, {});
  ASSERT_TRUE(det->detect(frame_full, zones_full).isOk()) << plugin;
  const Status st = det->detect(frame_half, zones_half);
  ASSERT_TRUE(st.isOk()) << plugin << ": " << st.message();
  ASSERT_FALSE(zones_full.empty()) << plugin;
  ASSERT_FALSE(zones_half.empty()) << plugin;
  const LandingZone& a = zones_full.front();
  const LandingZone& b = zones_half.front();
  EXPECT_NEAR(b.diameter_m, a.diameter_m, 0.5) << plugin;
  EXPECT_LE(std::hypot(b.center_ground_m.x - a.center_ground_m.x, b.center_ground_m.y - a.center_ground_m.y), 0.5) << plugin;
  EXPECT_LE(std::hypot(b.center_px.x - a.center_px.x, b.center_px.y - a.center_px.y), 10.0) << plugin;

  Frame short_rows = frame_full;
  short_rows.depth_m = frame_full.depth_m(cv::Rect(0, 0, 320, 236)).clone();
  ZoneList zones;
  const Status refused = det->detect(short_rows, zones);
  EXPECT_EQ(refused.code(), Status::Code::kInvalidInput) << plugin;
  EXPECT_NE(refused.message().find("320x236"), std::string::npos) << refused.message();
  EXPECT_NE(refused.message().find("320x240"), std::string::npos) << refused.message();
  EXPECT_TRUE(zones.empty()) << plugin;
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
