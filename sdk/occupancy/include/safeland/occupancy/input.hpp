#pragma once
/// Input checks shared by the occupancy stages (quadrant_grid and octomap): both read the same depth
/// frame over the same rows x cols grid, so they reject bad input with the same messages. Header-only,
/// in the SDK (target safeland::occupancy) so that no plugin reads another's folder.
#include <cmath>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include <safeland/status.hpp>
#include <safeland/types.hpp>

namespace safeland::occupancy {

/// Checks what both stages need of the depth image: present, CV_32FC1, valid intrinsics of the same
/// size, and at least one pixel per grid cell. Vehicle checks differ per stage and stay there.
inline Status checkDepthFrame(const Frame& frame, int rows, int cols) {
  if (!frame.hasDepth()) return Status::invalidInput("frame has no depth image");
  if (frame.depth_m.type() != CV_32FC1) return Status::invalidInput("depth image is not CV_32FC1 metres");
  if (!frame.intrinsics.isValid()) return Status::invalidInput("invalid camera intrinsics");
  const std::string mismatch =
      intrinsicsSizeMismatch(frame.intrinsics, frame.depth_m.cols, frame.depth_m.rows, "depth image");
  if (!mismatch.empty()) return Status::invalidInput(mismatch);
  if (frame.depth_m.cols < cols || frame.depth_m.rows < rows)
    return Status::invalidInput("depth image is smaller than the grid");
  return Status::ok();
}

/// True when `a` and `b` describe the same pinhole geometry (the stages cache per-intrinsics tables).
inline bool sameIntrinsics(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  return a.width_px == b.width_px && a.height_px == b.height_px && a.fx_px == b.fx_px && a.fy_px == b.fy_px &&
         a.cx_px == b.cx_px && a.cy_px == b.cy_px;
}

/// The range-finder reading, or nothing for a drop-out, NaN or <= 0 reading.
inline std::optional<double> rangefinderReading(const Frame& frame) {
  if (frame.rangefinder_altitude_m && std::isfinite(*frame.rangefinder_altitude_m) &&
      *frame.rangefinder_altitude_m > 0.0)
    return *frame.rangefinder_altitude_m;
  return std::nullopt;
}

}  // namespace safeland::occupancy
