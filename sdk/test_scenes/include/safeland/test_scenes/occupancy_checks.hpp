#pragma once
/// Test helpers shared by the occupancy stage tests (quadrant_grid and octomap): the small camera,
/// the NaN contract of OccupancyResult, ground-frame direction helpers and the depth size rule check.
/// Needs GoogleTest, so it
/// is separate from box_depth.hpp (which the benchmarks include too).
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include <safeland/camera_model.hpp>
#include <safeland/testing/stage_harness.hpp>
#include <safeland/types.hpp>

#include <safeland/test_scenes/box_depth.hpp>

namespace safeland::testing {

/// 320x180 at fx 250 keeps every test fast: a 12.8 m x 7.2 m footprint at 10 m.
inline CameraIntrinsics smallCamera() { return makeIntrinsics(320, 180, 250.0); }

/// No NaN anywhere except the documented NaN fields (mean_depth_m of a cell without valid pixels,
/// rangefinder_disagreement_m when the cross-check could not be made).
inline void expectFinite(const OccupancyResult& r) {
  EXPECT_TRUE(std::isfinite(r.steer_direction_ground.x));
  EXPECT_TRUE(std::isfinite(r.steer_direction_ground.y));
  EXPECT_TRUE(std::isfinite(r.steer_magnitude));
  EXPECT_TRUE(std::isfinite(r.highest_obstacle_m));
  EXPECT_FALSE(r.reason.empty());
  for (const auto& c : r.cells) {
    EXPECT_TRUE(std::isfinite(c.expected_depth_m));
    EXPECT_TRUE(std::isfinite(c.obstacle_fraction));
    if (c.valid_pixels > 0) {
      EXPECT_TRUE(std::isfinite(c.mean_depth_m));
    } else {
      EXPECT_TRUE(std::isnan(c.mean_depth_m));
    }
  }
}

/// Unit vector in the ground frame from the vehicle towards a camera-axes ground offset.
inline Vec2 groundDirection(Vec2 camera_offset, double yaw_rad) {
  const Vec2 g = CameraModel::cameraToGroundAxes(camera_offset, yaw_rad);
  const double n = std::hypot(g.x, g.y);
  return {g.x / n, g.y / n};
}

inline double dot(Vec2 a, Vec2 b) { return a.x * b.x + a.y * b.y; }

/// The one depth size rule (safeland/depth.hpp), which these stages now share with the depth
/// detectors: a half-size depth of the same field of view (the scene rendered at 160x90 for the
/// 320x180 image) is accepted and, for a 2 m box in each quadrant in turn, gives the full-size
/// depth's cell states and below state, its obstacle shares within 0.03 and its steer direction
/// within 8 degrees; a depth of another aspect ratio (160x100) is refused naming both sizes.
inline void expectHalfSizeDepthLikeFullSize(const std::string& type) {
  const CameraIntrinsics k = smallCamera();
  const CameraIntrinsics k_half = makeIntrinsics(160, 90, 125.0);  // the same rays at half the pixels
  const double h = 10.0;
  for (int q = 0; q < 4; ++q) {
    SCOPED_TRACE(type + ", box in quadrant " + std::to_string(q));
    const double sx = (q % 2 == 0) ? -1.0 : 1.0, sy = (q / 2 == 0) ? -1.0 : 1.0;
    const SyntheticBox box{std::min(sx * 1.5, sx * 5.0), std::min(sy * 0.8, sy * 3.0), std::max(sx * 1.5, sx * 5.0),
                           std::max(sy * 0.8, sy * 3.0), 2.0};
    auto full_stage = StageHarness::create<OccupancyStage>(type);
    auto half_stage = StageHarness::create<OccupancyStage>(type);
    OccupancyResult full, half;
    ASSERT_TRUE(full_stage->evaluate(makeFrame(k, renderDepth(k, h, {box}), h, h), nullptr, full).isOk()) << full.reason;
    const Status st = half_stage->evaluate(makeFrame(k, renderDepth(k_half, h, {box}), h, h), nullptr, half);
    ASSERT_TRUE(st.isOk()) << st.message();
    ASSERT_EQ(half.cells.size(), full.cells.size());
    for (size_t i = 0; i < full.cells.size(); ++i) {
      EXPECT_EQ(half.cells[i].state, full.cells[i].state) << i;
      EXPECT_NEAR(half.cells[i].obstacle_fraction, full.cells[i].obstacle_fraction, 0.03) << i;
    }
    EXPECT_EQ(half.below, full.below);
    EXPECT_GT(dot(half.steer_direction_ground, full.steer_direction_ground), std::cos(8.0 * M_PI / 180.0));
    expectFinite(half);
  }
  auto stage = StageHarness::create<OccupancyStage>(type);
  OccupancyResult r;
  const Status refused = stage->evaluate(makeFrame(k, cv::Mat(100, 160, CV_32FC1, cv::Scalar(h)), h, h), nullptr, r);
  EXPECT_EQ(refused.code(), Status::Code::kInvalidInput);
  EXPECT_NE(refused.message().find("160x100, not the 320x180 image at one scale"), std::string::npos) << refused.message();
  EXPECT_FALSE(r.valid);
}

}  // namespace safeland::testing
