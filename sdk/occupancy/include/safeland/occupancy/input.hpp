#pragma once
/// Input checks shared by the occupancy stages (quadrant_grid and octomap): both read the same depth
/// frame over the same rows x cols grid, so they reject bad input with the same messages (the
/// depth checks themselves are safeland::depth's, shared with every depth consumer). Header-only,
/// in the SDK (target safeland::occupancy) so that no plugin reads another's folder.
#include <cmath>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include <safeland/depth.hpp>
#include <safeland/status.hpp>
#include <safeland/types.hpp>

namespace safeland::occupancy {

/// Checks what both stages need of the depth image: present, CV_32FC1, valid intrinsics, the one
/// size rule of safeland/depth.hpp (the image's size or a scaled copy of it; the stages then work
/// in the depth's own pinhole, depth::DepthCamera), and at least one pixel per grid cell.
/// Messages are "<stage>: <problem>" (`stage` empty, as for callers written before it existed:
/// "<problem>"). Vehicle checks differ per stage and stay there.
inline Status checkDepthFrame(const Frame& frame, int rows, int cols, const std::string& stage = "") {
  if (Status s = depth::checkFrame(frame, stage); !s.isOk()) return s;
  if (frame.depth_m.cols < cols || frame.depth_m.rows < rows)
    return Status::invalidInput((stage.empty() ? std::string() : stage + ": ") + "depth image is smaller than the grid");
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
