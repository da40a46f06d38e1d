#pragma once
/// Change detection: the background (CV_32FC3, current-image coordinates) warped by the
/// ego-motion, the colour difference against it, the foreground mask (thresholds raised at image
/// gradients, opened, closed) and the background update.
#include <opencv2/core.hpp>

#include "tracker_types.hpp"
#include "work_image.hpp"

namespace safeland::motion {

class ChangeDetector {
 public:
  void configure(const TrackerConfig& config);
  /// Forget the background and the foreground.
  void reset();
  /// The background restarts from bgr (working resolution); the foreground is empty.
  void restart(const cv::Mat& bgr);
  /// Warps the background by h_work (previous -> current working px) and computes difference()
  /// and foreground() of work.bgr.
  void detect(const cv::Matx33d& h_work, const WorkImages& work);
  /// A ghost blob (pixels mask of roi): into the warped background at once, out of the foreground.
  void absorb(const cv::Mat& bgr, const cv::Rect& roi, const cv::Mat& mask);
  /// Learns bgr into the warped background (foreground pixels at fg_learning_rate); it becomes the
  /// background of the next frame.
  void updateBackground(const cv::Mat& bgr);

  /// CV_8UC1, working resolution: this frame's foreground (the last frame's before detect()).
  const cv::Mat& foreground() const { return fg_; }
  /// CV_32FC1, working resolution: colour difference to the warped background.
  const cv::Mat& difference() const { return diff_; }

 private:
  TrackerConfig cfg_;
  cv::Mat open_kernel_, close_kernel_;
  // Reused buffers (working resolution).
  cv::Mat bg_, bg_warped_, diff_, grad_, fg_, roi_f_;
};

}  // namespace safeland::motion
