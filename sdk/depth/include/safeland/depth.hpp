#pragma once
/// What every stage that reads Frame::depth_m needs, written once: which samples are valid, the
/// one size rule with its checks (messages "<stage>: <problem>"), the depth image's own pinhole
/// (the image's intrinsics scaled to the depth's size), back-projection of depth pixels, and the
/// median of the valid samples of an image or a disc. Header-only; the named SDK library
/// safeland::depth (plugins link it instead of reading another plugin's folder).
///
/// The size rule. A depth image is accepted when it is the camera image at one scale s for both
/// axes, to pixel rounding: cols = W s and rows = H s, each rounded (up, down or to nearest) to a
/// whole pixel, i.e. |cols H - rows W| < W + H. Equal size (s = 1) is the common case; a
/// lower-resolution depth of the same field of view (a stereo matcher at half size, a sensor's
/// decimation by 2, 3, 4, a 960x540 stream for 1280x720) is the other, and its pixel centres map
/// onto the image's exactly by u_img = (u_depth + 0.5) / s - 0.5. Integer factors alone would
/// refuse 0.75 for no gain (the mapping is the same); an aspect ratio that differs by more than
/// rounding (848x480 for 1280x720, 100x30 for 160x120) is another field of view, which no scaling
/// maps onto the image, and is refused naming both sizes.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include <safeland/params.hpp>
#include <safeland/status.hpp>
#include <safeland/types.hpp>

namespace safeland::depth {

/// A depth sample is valid when finite and > 0: NaN, 0, negatives and +-inf are "no return".
inline bool isValid(float z) { return z > 0.0f && z < std::numeric_limits<float>::infinity(); }

/// Empty when a depth image of cols x rows follows the size rule for `intrinsics` (see above),
/// else the reason, naming both sizes.
inline std::string sizeMismatch(const CameraIntrinsics& intrinsics, int cols, int rows) {
  const long long w = intrinsics.width_px, h = intrinsics.height_px;
  if (cols == w && rows == h) return {};
  const long long cross = static_cast<long long>(cols) * h - static_cast<long long>(rows) * w;
  if (cols > 0 && rows > 0 && std::llabs(cross) < w + h) return {};
  return "depth image is " + std::to_string(cols) + "x" + std::to_string(rows) + ", not the " + std::to_string(w) + "x" +
         std::to_string(h) + " image at one scale (another aspect ratio: a different field of view)";
}

/// Checks what every depth consumer needs: depth present, CV_32FC1 metres, valid intrinsics, the
/// size rule. Messages are "<stage>: <problem>" (`stage` empty: "<problem>" alone).
inline Status checkFrame(const Frame& frame, const std::string& stage) {
  const std::string who = stage.empty() ? std::string() : stage + ": ";
  if (!frame.hasDepth()) return Status::invalidInput(who + "frame has no depth image");
  if (frame.depth_m.type() != CV_32FC1) return Status::invalidInput(who + "depth image is not CV_32FC1 metres");
  if (!frame.intrinsics.isValid()) return Status::invalidInput(who + "invalid camera intrinsics");
  const std::string mismatch = sizeMismatch(frame.intrinsics, frame.depth_m.cols, frame.depth_m.rows);
  if (!mismatch.empty()) return Status::invalidInput(who + mismatch);
  return Status::ok();
}

/// The pinhole of the depth image: the image's intrinsics scaled to the depth's size (pixel
/// centres kept: c' = (c + 0.5) s - 0.5), and the scale. At s = 1 the intrinsics are the image's,
/// unchanged. Valid for a depth that passed checkFrame. Like the depth consumers before it, a
/// lens model (CameraIntrinsics::distortion) is carried along but back-projection is pinhole
/// (docs/cameras.md, "Stages that still assume a pinhole").
struct DepthCamera {
  double fx_px = 0.0, fy_px = 0.0, cx_px = 0.0, cy_px = 0.0;
  double sx = 1.0, sy = 1.0;  ///< depth pixels per image pixel along u and v
  int width_px = 0, height_px = 0;
  CameraIntrinsics intrinsics;  ///< the same, as CameraIntrinsics of the depth image

  static DepthCamera of(const CameraIntrinsics& image, int cols, int rows) {
    DepthCamera d;
    d.intrinsics = image;
    d.width_px = cols;
    d.height_px = rows;
    if (cols != image.width_px || rows != image.height_px) {
      d.sx = static_cast<double>(cols) / image.width_px;
      d.sy = static_cast<double>(rows) / image.height_px;
      d.intrinsics.fx_px = image.fx_px * d.sx;
      d.intrinsics.fy_px = image.fy_px * d.sy;
      d.intrinsics.cx_px = (image.cx_px + 0.5) * d.sx - 0.5;
      d.intrinsics.cy_px = (image.cy_px + 0.5) * d.sy - 0.5;
      d.intrinsics.width_px = cols;
      d.intrinsics.height_px = rows;
    }
    d.fx_px = d.intrinsics.fx_px, d.fy_px = d.intrinsics.fy_px;
    d.cx_px = d.intrinsics.cx_px, d.cy_px = d.intrinsics.cy_px;
    return d;
  }
  static DepthCamera of(const Frame& frame) { return of(frame.intrinsics, frame.depth_m.cols, frame.depth_m.rows); }

  bool scaled() const { return sx != 1.0 || sy != 1.0; }

  /// Camera-axes offsets (metres) of depth pixel (u, v) at depth z along the optical axis.
  double x(double u, double z) const { return (u - cx_px) * z / fx_px; }
  double y(double v, double z) const { return (v - cy_px) * z / fy_px; }
  /// Depth pixel of a camera-axes point (x, y) at depth z.
  Vec2 project(double x_m, double y_m, double z_m) const { return {cx_px + x_m * fx_px / z_m, cy_px + y_m * fy_px / z_m}; }
  /// Image pixel of a depth pixel and back (pixel centres; the identity at s = 1).
  Vec2 toImage(Vec2 p) const { return scaled() ? Vec2{(p.x + 0.5) / sx - 0.5, (p.y + 0.5) / sy - 0.5} : p; }
  Vec2 toDepth(Vec2 p) const { return scaled() ? Vec2{(p.x + 0.5) * sx - 0.5, (p.y + 0.5) * sy - 0.5} : p; }
};

/// Calls f(x_m, y_m, z_m) (floats, camera axes) for every valid pixel of every `stride`-th row and
/// column, row by row: the point cloud of the depth image. Returns how many points it gave.
template <class F>
std::size_t forEachPoint(const cv::Mat& depth_m, const DepthCamera& camera, int stride, F&& f) {
  std::size_t n = 0;
  for (int v = 0; v < depth_m.rows; v += stride) {
    const float* row = depth_m.ptr<float>(v);
    for (int u = 0; u < depth_m.cols; u += stride) {
      const float z = row[u];
      if (!isValid(z)) continue;
      f(static_cast<float>(camera.x(u, z)), static_cast<float>(camera.y(v, z)), z);
      ++n;
    }
  }
  return n;
}

/// The median (the element of rank n/2) of `values`, reordering them; nullopt when empty.
inline std::optional<float> medianInPlace(std::vector<float>& values) {
  if (values.empty()) return std::nullopt;
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

/// Median of the valid depth samples inside the disc of radius r_px around (u_px, v_px) (depth
/// pixels), read on a grid of step max(1, r/10) px (about 300 samples, each at the nearest pixel);
/// nullopt when fewer than `min_samples` are valid. `scratch` holds the samples (kept by the caller
/// to save allocations).
inline std::optional<float> medianInDisc(const cv::Mat& depth_m, double u_px, double v_px, double r_px,
                                         std::vector<float>& scratch, std::size_t min_samples = 10) {
  const double step = std::max(1.0, r_px / 10.0);
  scratch.clear();
  for (double y = v_px - r_px; y <= v_px + r_px; y += step)
    for (double x = u_px - r_px; x <= u_px + r_px; x += step) {
      if ((x - u_px) * (x - u_px) + (y - v_px) * (y - v_px) > r_px * r_px) continue;
      const int ix = static_cast<int>(std::lround(x)), iy = static_cast<int>(std::lround(y));
      if (ix < 0 || iy < 0 || ix >= depth_m.cols || iy >= depth_m.rows) continue;
      const float z = depth_m.at<float>(iy, ix);
      if (isValid(z)) scratch.push_back(z);
    }
  if (scratch.size() < min_samples) return std::nullopt;
  return medianInPlace(scratch);
}

/// CV_8UC1 mask of the valid samples of `depth_m` (255 valid, 0 not), into `mask`; `scratch` is a
/// second buffer kept by the caller.
inline void validMask(const cv::Mat& depth_m, cv::Mat& mask, cv::Mat& scratch) {
  cv::compare(depth_m, 0.0, mask, cv::CMP_GT);  // NaN compares false
  cv::compare(depth_m, std::numeric_limits<float>::infinity(), scratch, cv::CMP_LT);
  mask &= scratch;
}

/// The parameters the depth detectors (depth_grid, plane_fit) end their tables with, in this
/// order; defaults are the members' initial values, `gap_doc` says what a wide gap does in that
/// detector.
template <class C>
void addDetectorTail(ParamTable<C>& t, double C::*max_depth_gap_m, int C::*pixel_stride, double C::*min_area_m2,
                     int C::*max_zones, std::string gap_doc) {
  t.add(max_depth_gap_m, "max_depth_gap_m", "m",
        "a gap of missing depth wider than this (the largest circle without a depth sample, on the ground) is an "
        "obstacle: " + std::move(gap_doc))
      .range(0.01, 1000);
  t.add(pixel_stride, "pixel_stride", "px", "use every n-th depth pixel in u and v").range(1, 64);
  t.add(min_area_m2, "min_area_m2", "m^2", "smallest zone area reported").range(0, 1e6);
  t.add(max_zones, "max_zones", "", "most zones reported, largest first (0 = all)").range(0, 100000);
}

}  // namespace safeland::depth
