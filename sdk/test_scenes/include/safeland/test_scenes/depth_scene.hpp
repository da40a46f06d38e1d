#pragma once
/// Synthetic nadir depth frames with exact geometry for the depth-based detectors' tests and
/// benchmarks: flat ground at `height_m` below the camera, box obstacles (flat tops, seen from
/// above), and an optional inclined strip (the ground rises towards -x beyond `slope_start_x_m`).
/// Depth is z along the optical axis, with optional Gaussian noise and NaN drop-outs.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <opencv2/core.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/types.hpp>

namespace safeland::synth {

struct DepthBox {
  double x0_m, y0_m, x1_m, y1_m;  ///< footprint, camera-axes ground metres
  double height_m;
};

struct DepthScene {
  int width_px = 320;
  int height_px = 240;
  double fx_px = 200.0;
  double height_m = 10.0;
  std::vector<DepthBox> boxes;
  double slope_start_x_m = -std::numeric_limits<double>::infinity();  ///< ground rises for x < this
  double slope_deg = 0.0;
  /// Footprints (camera-axes ground metres, on the ground plane) where the sensor returns no depth:
  /// every pixel whose ray meets the ground plane inside one is NaN, whatever stands there (a dark
  /// box in a patch of no return).
  std::vector<DepthBox> holes;
  double noise_m = 0.0;
  double nan_fraction = 0.0;
  unsigned seed = 1;

  /// Ground height above the reference plane at camera-axes x.
  double groundHeight(double x) const {
    return x < slope_start_x_m ? (slope_start_x_m - x) * std::tan(slope_deg * M_PI / 180.0) : 0.0;
  }

  Frame frame() const {
    Frame f;
    f.intrinsics = makeIntrinsics(width_px, height_px, fx_px);
    f.image_bgr = cv::Mat(height_px, width_px, CV_8UC3, cv::Scalar(128, 128, 128));
    f.depth_m.create(height_px, width_px, CV_32FC1);
    f.rangefinder_altitude_m = height_m;
    f.vehicle.valid = true;
    f.vehicle.position_m = {0.0, 0.0, height_m};
    cv::RNG rng(seed);
    const double t = std::tan(slope_deg * M_PI / 180.0);
    for (int v = 0; v < height_px; ++v)
      for (int u = 0; u < width_px; ++u) {
        const double a = (u - f.intrinsics.cx_px) / fx_px, b = (v - f.intrinsics.cy_px) / fx_px;
        double z = height_m;
        if (std::isfinite(slope_start_x_m) && a * height_m < slope_start_x_m) {
          z = (height_m - slope_start_x_m * t) / (1.0 - a * t);
          if (a * z >= slope_start_x_m) z = height_m;
        }
        for (const DepthBox& bx : boxes) {
          const double zt = height_m - bx.height_m;
          const double x = a * zt, y = b * zt;
          if (x >= bx.x0_m && x < bx.x1_m && y >= bx.y0_m && y < bx.y1_m) z = std::min(z, zt);
        }
        if (noise_m > 0.0) z += rng.gaussian(noise_m);
        for (const DepthBox& hole : holes) {
          const double x = a * height_m, y = b * height_m;
          if (x >= hole.x0_m && x < hole.x1_m && y >= hole.y0_m && y < hole.y1_m) z = std::numeric_limits<double>::quiet_NaN();
        }
        if (nan_fraction > 0.0 && rng.uniform(0.0, 1.0) < nan_fraction) z = std::numeric_limits<double>::quiet_NaN();
        f.depth_m.at<float>(v, u) = static_cast<float>(z);
      }
    return f;
  }
};

/// Distance from a ground point to an axis-aligned box footprint (0 inside).
inline double boxDistance(double x, double y, const DepthBox& b) {
  const double dx = std::max({b.x0_m - x, 0.0, x - b.x1_m}), dy = std::max({b.y0_m - y, 0.0, y - b.y1_m});
  return std::hypot(dx, dy);
}

/// Whether every number a zone reports is finite (no NaN leaks out of a detector).
inline bool isFinite(const LandingZone& z) {
  for (double v : {z.center_px.x, z.center_px.y, z.radius_px, z.center_ground_m.x, z.center_ground_m.y, z.diameter_m,
                   z.area_m2, z.score})
    if (!std::isfinite(v)) return false;
  return true;
}

}  // namespace safeland::synth
