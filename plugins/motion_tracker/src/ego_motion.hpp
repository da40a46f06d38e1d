#pragma once
/// Ego-motion: the image motion of the ground between two frames (previous -> current working
/// pixels), from tracked corners (LK, RANSAC) seeded by the vehicle-state motion, or from the
/// vehicle state alone.
#include <vector>

#include <opencv2/core.hpp>

#include <safeland/types.hpp>

#include "tracker_types.hpp"
#include "work_image.hpp"

namespace safeland::motion {

class EgoMotion {
 public:
  void configure(const TrackerConfig& config);
  /// Forget the previous frame (features, pyramid, last motion).
  void reset();
  /// First frame (or after a reset): only this frame's pyramid.
  void start(const WorkImages& work);
  /// previous -> current in h_work; false when unknown. prev_fg: last frame's foreground (corners
  /// on it are not seeded); lens: the prior is fitted near the centre only.
  bool estimate(const Frame& frame, double altitude_m, const WorkImages& work, bool lens, const cv::Mat& prev_fg,
                FrameDiagnostics& diag, cv::Matx33d& h_work);
  /// After change detection: the kept corners on this frame's foreground are dropped.
  void dropForegroundFeatures(const cv::Mat& fg);
  /// End of frame: this frame becomes the previous one.
  void endFrame(const Frame& frame, double altitude_m);

 private:
  bool priorHomography(const Frame& frame, double altitude_m, const WorkImages& work, bool lens, cv::Matx33d& h_work) const;
  bool registerImages(const Frame& frame, double altitude_m, const WorkImages& work, bool lens, const cv::Mat& prev_fg,
                      FrameDiagnostics& diag, cv::Matx33d& h_work);
  void detectFeatures(const cv::Mat& prev_gray, const cv::Mat& prev_fg);

  TrackerConfig cfg_;
  cv::Mat fg_kernel_;  ///< dilates the previous foreground (the change detection's closing kernel)
  cv::Matx33d last_h_work_ = cv::Matx33d::eye();  ///< previous ego-motion, the prior when no state
  VehicleState prev_vehicle_;
  double prev_altitude_m_ = 0.0;
  CameraIntrinsics prev_intrinsics_;

  // Reused buffers (working resolution).
  std::vector<cv::Mat> prev_pyr_, cur_pyr_;
  cv::Mat half_gray_, half_mask_, feature_mask_, fg_dilated_;
  std::vector<cv::Point2f> prev_pts_, cur_pts_, in_prev_, in_cur_;
  std::vector<unsigned char> lk_status_;
  std::vector<float> lk_err_;
  std::vector<unsigned char> inlier_mask_;
};

}  // namespace safeland::motion
