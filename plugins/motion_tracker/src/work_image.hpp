#pragma once
/// The frame at working resolution, this frame's and the previous one's: what every part of the
/// tracker reads.
#include <opencv2/core.hpp>

namespace safeland::motion {

/// Full-resolution pixel -> working pixel with the pixel-centre convention.
cv::Matx33d fullToWork(double sx, double sy);

struct WorkImages {
  cv::Mat bgr, gray;            ///< this frame (CV_8UC3, CV_8UC1)
  cv::Mat prev_bgr, prev_gray;  ///< the previous frame
  double scale_x = 1.0;  ///< working px per full-res px
  double scale_y = 1.0;

  /// Downscales image (CV_8UC3 or CV_8UC1) to at most work_width_px wide and blurs it.
  void prepare(const cv::Mat& image, int work_width_px, double blur_sigma_px);
  /// End of frame: this frame becomes the previous one (swapped, so the next frame writes into
  /// the old buffers without reallocation).
  void swapToPrevious();

 private:
  cv::Mat bgr_in_;  ///< a grey input as BGR
};

}  // namespace safeland::motion
