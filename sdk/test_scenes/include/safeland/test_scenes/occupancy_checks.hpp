#pragma once
/// Test helpers shared by the occupancy stage tests (quadrant_grid and octomap): the small camera,
/// the NaN contract of OccupancyResult and ground-frame direction helpers. Needs GoogleTest, so it
/// is separate from box_depth.hpp (which the benchmarks include too).
#include <cmath>

#include <gtest/gtest.h>

#include <safeland/camera_model.hpp>
#include <safeland/types.hpp>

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

}  // namespace safeland::testing
