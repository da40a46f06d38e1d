#pragma once
/// Moving-object tracker: ego-motion compensated change detection plus constant-velocity Kalman
/// tracks with Hungarian assignment. Plain C++ (no plugin glue) so that tests, the benchmark and the
/// evaluation tool can drive it directly; the plugin wraps it as safeland.tracker.motion.
/// MotionTrackerCore runs one frame through its parts, each in its own file (README.md, "Code
/// layout"): ego_motion, change_detection, blob_measurement, association, lens, work_image.
#include <vector>

#include <opencv2/core.hpp>

#include <safeland/status.hpp>
#include <safeland/types.hpp>

#include "association.hpp"
#include "blob_measurement.hpp"
#include "change_detection.hpp"
#include "ego_motion.hpp"
#include "lens.hpp"
#include "tracker_types.hpp"
#include "work_image.hpp"

namespace safeland::motion {

/// Tracks live in image pixels for a pinhole camera. With a lens they live in *plane pixels*: the
/// pixels of the pinhole with the same fx, fy, cx, cy (p = c + f * ray(image pixel), through
/// CameraModel), in which flat ground is a similarity of the ground plane, so constant ground
/// velocity is constant velocity and H / f converts it to metres everywhere in the image, not only
/// at the centre. Change detection and ego-motion stay in image pixels.
class MotionTrackerCore {
 public:
  MotionTrackerCore() = default;
  /// Checks and stores the configuration; returns an error naming a bad combination.
  Status configure(const TrackerConfig& config);
  /// Process one frame; `tracks` receives the published tracks.
  Status process(const Frame& frame, TrackList& tracks);
  /// Forget everything (tracks, background, ids).
  void reset();

  const FrameDiagnostics& diagnostics() const { return diag_; }
  const std::vector<Blob>& blobs() const { return blobs_.blobs(); }
  /// Foreground mask of the last frame at working resolution (CV_8UC1).
  const cv::Mat& foregroundMask() const { return change_.foreground(); }

 private:
  void resetState();
  Status validate(const Frame& frame, double& altitude_m);
  /// use_depth is on and the frame has a CV_32FC1 depth image of the image's size.
  bool usableDepth(const Frame& frame) const;
  double groundDepthM(const cv::Mat& depth);

  TrackerConfig cfg_;
  bool configured_ = false;

  // Run state.
  bool has_prev_ = false;
  double prev_time_s_ = 0.0;
  int width_px_ = 0;
  int height_px_ = 0;
  FrameDiagnostics diag_;

  // The parts, each with its own state and reused buffers.
  WorkImages work_;
  Lens lens_;
  EgoMotion ego_;
  ChangeDetector change_;
  BlobMeasurement blobs_;
  TrackSet tracks_;
  std::vector<float> depth_samples_;  ///< groundDepthM
};

}  // namespace safeland::motion
