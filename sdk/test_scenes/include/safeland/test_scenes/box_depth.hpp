#pragma once
/// Exact synthetic depth for occupancy tests and benchmarks: a nadir pinhole camera at height H
/// over flat ground with vertical box obstacles. Boxes are given in camera axes on the ground
/// (metres from the point right below the camera, x along u, y along v), so the depth of each pixel
/// follows from the geometry alone: the ray of pixel (u, v) is at horizontal offset
/// (xn * z, yn * z) at optical-axis depth z, with xn = (u - cx) / fx, yn = (v - cy) / fy; it hits a
/// box of height h at the smallest z in [H - h, H] at which that offset lies inside the footprint.
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/types.hpp>

namespace safeland::testing {

struct SyntheticBox {
  double x0_m, y0_m, x1_m, y1_m;  ///< footprint in camera axes, x0 < x1, y0 < y1
  double height_m;
};

/// Smallest optical-axis depth in [lo, hi] at which t * (xn, yn) lies in the box footprint, or
/// +inf when the ray misses the box.
inline double rayBoxDepth(double xn, double yn, double height_m, const SyntheticBox& b) {
  double lo = height_m - b.height_m, hi = height_m;
  auto clip = [&](double n, double a, double c) {
    // a <= n * z <= c for z in [lo, hi]
    if (std::fabs(n) < 1e-15) {
      if (a > 0.0 || c < 0.0) lo = std::numeric_limits<double>::infinity();
      return;
    }
    double z0 = a / n, z1 = c / n;
    if (z0 > z1) std::swap(z0, z1);
    lo = std::max(lo, z0);
    hi = std::min(hi, z1);
  };
  clip(xn, b.x0_m, b.x1_m);
  clip(yn, b.y0_m, b.y1_m);
  return lo <= hi ? lo : std::numeric_limits<double>::infinity();
}

/// CV_32FC1 depth (optical-axis z, or ray length when `ray_length`) of flat ground at height_m with
/// the given boxes.
inline cv::Mat renderDepth(const CameraIntrinsics& k, double height_m, const std::vector<SyntheticBox>& boxes,
                           bool ray_length = false) {
  cv::Mat depth(k.height_px, k.width_px, CV_32FC1);
  for (int v = 0; v < k.height_px; ++v) {
    float* row = depth.ptr<float>(v);
    const double yn = (v - k.cy_px) / k.fy_px;
    for (int u = 0; u < k.width_px; ++u) {
      const double xn = (u - k.cx_px) / k.fx_px;
      double z = height_m;
      for (const SyntheticBox& b : boxes) z = std::min(z, rayBoxDepth(xn, yn, height_m, b));
      row[u] = static_cast<float>(ray_length ? z * std::sqrt(1.0 + xn * xn + yn * yn) : z);
    }
  }
  return depth;
}

/// A frame with depth, intrinsics, range finder and vehicle state (position x, y, height, yaw).
inline Frame makeFrame(const CameraIntrinsics& k, const cv::Mat& depth, double height_m,
                       std::optional<double> rangefinder_m, double yaw_rad = 0.0, double x_m = 0.0, double y_m = 0.0) {
  Frame f;
  f.intrinsics = k;
  f.depth_m = depth;
  f.rangefinder_altitude_m = rangefinder_m;
  f.vehicle.valid = true;
  f.vehicle.position_m = {x_m, y_m, height_m};
  f.vehicle.yaw_rad = yaw_rad;
  return f;
}

}  // namespace safeland::testing
