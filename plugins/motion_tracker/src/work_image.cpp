#include "work_image.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include <opencv2/imgproc.hpp>

namespace safeland::motion {

cv::Matx33d fullToWork(double sx, double sy) {
  return cv::Matx33d(sx, 0, 0.5 * sx - 0.5, 0, sy, 0.5 * sy - 0.5, 0, 0, 1);
}

void WorkImages::prepare(const cv::Mat& img, int work_width_px, double blur_sigma_px) {
  const int work_w = std::min(img.cols, work_width_px);
  const int work_h = std::max(1, static_cast<int>(std::lround(static_cast<double>(img.rows) * work_w / img.cols)));
  scale_x = static_cast<double>(work_w) / img.cols;
  scale_y = static_cast<double>(work_h) / img.rows;
  const cv::Size work_size(work_w, work_h);
  // Change detection works on colour: a red shirt on green grass can have the grass's grey level.
  if (img.channels() == 1)
    cv::cvtColor(img, bgr_in_, cv::COLOR_GRAY2BGR);
  const cv::Mat& src = img.channels() == 1 ? bgr_in_ : img;
  if (work_size == src.size())
    src.copyTo(bgr);
  else
    cv::resize(src, bgr, work_size, 0, 0, cv::INTER_AREA);
  if (blur_sigma_px > 0.0) {
    const int k = blur_sigma_px <= 1.0 ? 3 : 2 * static_cast<int>(std::ceil(2.0 * blur_sigma_px)) + 1;
    cv::GaussianBlur(bgr, bgr, cv::Size(k, k), blur_sigma_px);
  }
  cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
}

void WorkImages::swapToPrevious() {
  std::swap(prev_gray, gray);
  std::swap(prev_bgr, bgr);
}

}  // namespace safeland::motion
