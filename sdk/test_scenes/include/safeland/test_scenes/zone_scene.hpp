#pragma once
/// Exact synthetic nadir scenes for the zone detectors' tests, benchmark and accuracy evaluation.
///
/// Flat ground seen by an ideal nadir pinhole camera (principal point at the image centre, vehicle
/// at the ground origin, yaw 0). Obstacles are analytic shapes on the ground (discs, rotated
/// rectangles, and "everything outside a disc" for a circular clearing). Obstacles carry a strong
/// random texture (Canny finds edges everywhere inside them), the free ground a weak one (no
/// Canny edge at 50/150). Shapes are anti-aliased by 4x4 supersampling, so their boundaries sit at
/// sub-pixel positions. The clearance of any ground point (distance to the nearest obstacle or to
/// the edge of the camera footprint) is known in closed form: that is the ground truth.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/types.hpp>

namespace safeland::synth {

struct Shape {
  enum class Kind { kDisc, kRect, kOutsideDisc };
  Kind kind = Kind::kDisc;
  double cx_m = 0.0, cy_m = 0.0;   ///< centre, camera-axes ground metres (x with u, y with v)
  double a_m = 0.0, b_m = 0.0;     ///< disc: a = radius; rect: half sizes along its own axes
  double yaw_rad = 0.0;            ///< rect only

  static Shape disc(double x, double y, double diameter) { return {Kind::kDisc, x, y, 0.5 * diameter, 0.0, 0.0}; }
  static Shape rect(double x, double y, double sx, double sy, double yaw) {
    return {Kind::kRect, x, y, 0.5 * sx, 0.5 * sy, yaw};
  }
  /// Obstacle everywhere except inside a disc of this diameter: a circular clearing.
  static Shape clearing(double x, double y, double diameter) {
    return {Kind::kOutsideDisc, x, y, 0.5 * diameter, 0.0, 0.0};
  }

  /// Distance from a ground point to this obstacle (0 inside it).
  double distance(double x, double y) const {
    switch (kind) {
      case Kind::kDisc:
        return std::max(0.0, std::hypot(x - cx_m, y - cy_m) - a_m);
      case Kind::kOutsideDisc:
        return std::max(0.0, a_m - std::hypot(x - cx_m, y - cy_m));
      case Kind::kRect: {
        const double c = std::cos(yaw_rad), s = std::sin(yaw_rad);
        const double lx = c * (x - cx_m) + s * (y - cy_m), ly = -s * (x - cx_m) + c * (y - cy_m);
        return std::hypot(std::max(0.0, std::abs(lx) - a_m), std::max(0.0, std::abs(ly) - b_m));
      }
    }
    return 0.0;
  }
  bool inside(double x, double y) const {
    switch (kind) {
      case Kind::kDisc:
        return std::hypot(x - cx_m, y - cy_m) < a_m;
      case Kind::kOutsideDisc:
        return std::hypot(x - cx_m, y - cy_m) >= a_m;
      case Kind::kRect: {
        const double c = std::cos(yaw_rad), s = std::sin(yaw_rad);
        const double lx = c * (x - cx_m) + s * (y - cy_m), ly = -s * (x - cx_m) + c * (y - cy_m);
        return std::abs(lx) < a_m && std::abs(ly) < b_m;
      }
    }
    return false;
  }
  /// Ground bounding box (xmin, ymin, xmax, ymax); the clearing's obstacle is unbounded.
  cv::Vec4d bounds() const {
    const double r = kind == Kind::kRect ? std::hypot(a_m, b_m) : a_m;
    return {cx_m - r, cy_m - r, cx_m + r, cy_m + r};
  }
};

struct Scene {
  int width_px = 1280;
  int height_px = 720;
  double fx_px = 1000.0;
  double height_m = 20.0;
  std::vector<Shape> obstacles;
  unsigned seed = 1;
  double ground_gray = 175.0;  ///< mean gray level of the free ground
  double ground_noise = 6.0;   ///< std-dev of the (smoothed) ground texture, gray levels

  CameraIntrinsics intrinsics() const { return makeIntrinsics(width_px, height_px, fx_px); }
  double metresPerPixel() const { return height_m / fx_px; }

  /// Ground metres (camera axes) of an image point.
  cv::Point2d toGround(double u, double v) const {
    const CameraIntrinsics k = intrinsics();
    return {(u - k.cx_px) * height_m / k.fx_px, (v - k.cy_px) * height_m / k.fy_px};
  }
  cv::Point2d toPixel(double x, double y) const {
    const CameraIntrinsics k = intrinsics();
    return {k.cx_px + x * k.fx_px / height_m, k.cy_px + y * k.fy_px / height_m};
  }

  /// Distance (m) from a ground point to the nearest obstacle or to the edge of the footprint
  /// (the image border bounds free space); 0 inside an obstacle or outside the footprint.
  double clearance(double x, double y) const {
    const cv::Point2d lo = toGround(-0.5, -0.5), hi = toGround(width_px - 0.5, height_px - 0.5);
    double d = std::min({x - lo.x, hi.x - x, y - lo.y, hi.y - y});
    if (d <= 0.0) return 0.0;
    for (const Shape& s : obstacles) d = std::min(d, s.distance(x, y));
    return d;
  }
  bool isObstacle(double x, double y) const {
    for (const Shape& s : obstacles)
      if (s.inside(x, y)) return true;
    return false;
  }

  /// The largest free circle near a ground point: hill climbing on the clearance from (x, y).
  /// Returns (centre x, centre y, radius).
  cv::Vec3d localInscribedCircle(double x, double y) const {
    double best = clearance(x, y), step = 0.25 * std::max(best, metresPerPixel());
    const double stop = 1e-4 * metresPerPixel();
    for (int it = 0; it < 4000 && step > stop; ++it) {
      double bx = x, by = y, bf = best;
      for (int k = 0; k < 16; ++k) {
        const double a = k * M_PI / 8.0;
        const double nx = x + step * std::cos(a), ny = y + step * std::sin(a);
        const double f = clearance(nx, ny);
        if (f > bf + 1e-12) bf = f, bx = nx, by = ny;
      }
      if (bf > best) {
        best = bf, x = bx, y = by;
      } else {
        step *= 0.5;
      }
    }
    return {x, y, best};
  }

  /// Obstacle coverage per pixel in [0, 1] (4x4 supersampled), CV_32FC1.
  cv::Mat coverage() const {
    constexpr int kSs = 4;
    cv::Mat mask(height_px * kSs, width_px * kSs, CV_8UC1, cv::Scalar(0));
    const CameraIntrinsics k = intrinsics();
    auto subGround = [&](int U, int V) {
      const double u = (U + 0.5) / kSs - 0.5, v = (V + 0.5) / kSs - 0.5;
      return cv::Point2d((u - k.cx_px) * height_m / k.fx_px, (v - k.cy_px) * height_m / k.fy_px);
    };
    auto pixelBox = [&](const Shape& s, int& u0, int& v0, int& u1, int& v1) {
      const cv::Vec4d b = s.bounds();
      const cv::Point2d p0 = toPixel(b[0], b[1]), p1 = toPixel(b[2], b[3]);
      u0 = std::max(0, int(std::floor((p0.x + 0.5) * kSs)) - 2);
      v0 = std::max(0, int(std::floor((p0.y + 0.5) * kSs)) - 2);
      u1 = std::min(mask.cols - 1, int(std::ceil((p1.x + 0.5) * kSs)) + 2);
      v1 = std::min(mask.rows - 1, int(std::ceil((p1.y + 0.5) * kSs)) + 2);
    };
    // Clearings first (obstacle everywhere but the disc), then the bounded shapes on top.
    for (int pass = 0; pass < 2; ++pass) {
      for (const Shape& s : obstacles) {
        const bool clearing = s.kind == Shape::Kind::kOutsideDisc;
        if (clearing != (pass == 0)) continue;
        int u0, v0, u1, v1;
        if (clearing) mask.setTo(255);
        pixelBox(s, u0, v0, u1, v1);
        for (int V = v0; V <= v1; ++V)
          for (int U = u0; U <= u1; ++U) {
            const cv::Point2d g = subGround(U, V);
            if (clearing) {
              if (!s.inside(g.x, g.y)) mask.at<std::uint8_t>(V, U) = 0;
            } else if (s.inside(g.x, g.y)) {
              mask.at<std::uint8_t>(V, U) = 255;
            }
          }
      }
    }
    cv::Mat cov;
    mask.convertTo(cov, CV_32F, 1.0 / 255.0);
    cv::resize(cov, cov, cv::Size(width_px, height_px), 0, 0, cv::INTER_AREA);
    return cov;
  }

  /// The BGR image: weak ground texture, strong obstacle texture, blended by coverage.
  cv::Mat render() const {
    cv::RNG rng(seed);
    cv::Mat ground(height_px, width_px, CV_32F), clutter(height_px, width_px, CV_32F);
    rng.fill(ground, cv::RNG::NORMAL, 0.0, 1.0);
    cv::GaussianBlur(ground, ground, cv::Size(0, 0), 2.0);
    cv::Scalar mean, sd;
    cv::meanStdDev(ground, mean, sd);
    ground = ground * (ground_noise / std::max(1e-6, sd[0])) + ground_gray;
    // Clutter at two scales (pixel grain and 8 px blocks) with a strong contrast, clamped to at
    // most 125 so that every obstacle boundary is a step of at least 50 gray levels against the
    // ground; it keeps strong edges after a 3x3 pre-blur or a moderate downscale.
    rng.fill(clutter, cv::RNG::UNIFORM, 0.0, 1.0);
    cv::GaussianBlur(clutter, clutter, cv::Size(0, 0), 0.7);
    cv::Mat coarse_clutter(height_px / 8 + 1, width_px / 8 + 1, CV_32F);
    rng.fill(coarse_clutter, cv::RNG::UNIFORM, 0.0, 1.0);
    cv::resize(coarse_clutter, coarse_clutter, clutter.size(), 0, 0, cv::INTER_NEAREST);
    clutter = (0.75 * clutter + 0.25 * coarse_clutter) * 200.0 - 40.0;
    cv::min(cv::max(clutter, 5.0), 125.0, clutter);
    const cv::Mat cov = coverage();
    cv::Mat gray = ground.mul(1.0 - cov) + clutter.mul(cov);
    cv::Mat g8;
    gray.convertTo(g8, CV_8U);
    cv::Mat bgr;
    cv::Mat channels[3] = {g8, g8, g8};
    cv::merge(channels, 3, bgr);
    return bgr;
  }

  /// Ground truth free mask (255 free) at pixel centres, for tests that need a raster.
  cv::Mat freeMask() const {
    cv::Mat m(height_px, width_px, CV_8UC1);
    for (int v = 0; v < height_px; ++v)
      for (int u = 0; u < width_px; ++u) {
        const cv::Point2d g = toGround(u, v);
        m.at<std::uint8_t>(v, u) = isObstacle(g.x, g.y) ? 0 : 255;
      }
    return m;
  }

  Frame frame() const {
    Frame f;
    f.image_bgr = render();
    f.intrinsics = intrinsics();
    f.rangefinder_altitude_m = height_m;
    f.vehicle.valid = true;
    f.vehicle.position_m = {0.0, 0.0, height_m};
    return f;
  }
};

/// A random scene: open ground with cars, buildings, trees and people, sizes relative to the
/// footprint so that every height gives a comparable image.
inline Scene randomScene(unsigned seed, double height_m, int width_px = 1280, int height_px = 720,
                         double fx_px = 1000.0) {
  Scene s;
  s.width_px = width_px;
  s.height_px = height_px;
  s.fx_px = fx_px;
  s.height_m = height_m;
  s.seed = seed;
  std::mt19937 rng(seed);
  const double fw = width_px * height_m / fx_px, fh = height_px * height_m / fx_px;
  std::uniform_real_distribution<double> ux(-0.55 * fw, 0.55 * fw), uy(-0.55 * fh, 0.55 * fh), yaw(0.0, M_PI);
  std::uniform_real_distribution<double> size(0.04, 0.16);
  std::uniform_int_distribution<int> count(4, 12);
  const int n = count(rng);
  for (int i = 0; i < n; ++i) {
    const double x = ux(rng), y = uy(rng);
    if (rng() % 2) {
      s.obstacles.push_back(Shape::rect(x, y, size(rng) * fw, size(rng) * fw, yaw(rng)));
    } else {
      s.obstacles.push_back(Shape::disc(x, y, size(rng) * fw));
    }
  }
  return s;
}

}  // namespace safeland::synth
