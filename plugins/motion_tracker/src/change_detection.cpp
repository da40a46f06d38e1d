#include "change_detection.hpp"

#include <cmath>
#include <utility>

#include <opencv2/imgproc.hpp>

#include "pixel_kernels.hpp"

namespace safeland::motion {

namespace {
// Warped background pixels touched by the image border become hugely negative, so that any
// bilinear contribution from outside the previous view is detected and refilled.
constexpr double kBorderValue = -1e7;
}  // namespace

void ChangeDetector::configure(const TrackerConfig& config) {
  cfg_ = config;
  const int open_size = 2 * cfg_.open_radius_px + 1;
  const int close_size = 2 * cfg_.close_radius_px + 1;
  open_kernel_ = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(open_size, open_size));
  close_kernel_ = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(close_size, close_size));
}

void ChangeDetector::reset() {
  bg_.release();
  fg_.release();
}

void ChangeDetector::detect(const cv::Matx33d& h_work, const WorkImages& work) {
  const cv::Mat& bgr = work.bgr;
  const cv::Size size = bgr.size();
  const bool affine = std::abs(h_work(2, 0)) < 1e-9 && std::abs(h_work(2, 1)) < 1e-9 && std::abs(h_work(2, 2) - 1.0) < 1e-9;
  if (affine) {
    const cv::Matx23d a(h_work(0, 0), h_work(0, 1), h_work(0, 2), h_work(1, 0), h_work(1, 1), h_work(1, 2));
    cv::warpAffine(bg_, bg_warped_, cv::Mat(a), size, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(kBorderValue));
  } else {
    cv::warpPerspective(bg_, bg_warped_, cv::Mat(h_work), size, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                        cv::Scalar::all(kBorderValue));
  }
  // Sub-pixel misregistration leaves residuals proportional to the local gradient: raise the
  // threshold there instead of everywhere.
  cv::morphologyEx(work.gray, grad_, cv::MORPH_GRADIENT, cv::Mat());
  fg_.create(size, CV_8UC1);
  const float thr = static_cast<float>(cfg_.diff_threshold);
  const float gw = static_cast<float>(cfg_.gradient_weight);
  for (int y = 0; y < size.height; ++y)
    changeRow(bgr.ptr<cv::Vec3b>(y), bg_warped_.ptr<cv::Vec3f>(y), grad_.ptr<unsigned char>(y),
              diff_.ptr<float>(y), fg_.ptr<unsigned char>(y), size.width, thr, gw);
  if (cfg_.open_radius_px > 0) cv::morphologyEx(fg_, fg_, cv::MORPH_OPEN, open_kernel_);
  if (cfg_.close_radius_px > 0) cv::morphologyEx(fg_, fg_, cv::MORPH_CLOSE, close_kernel_);
}

void ChangeDetector::absorb(const cv::Mat& bgr, const cv::Rect& roi, const cv::Mat& mask) {
  bgr(roi).convertTo(roi_f_, CV_32F);
  roi_f_.copyTo(bg_warped_(roi), mask);
  fg_(roi).setTo(0, mask);
}

void ChangeDetector::updateBackground(const cv::Mat& bgr) {
  const float a_bg = static_cast<float>(cfg_.bg_learning_rate);
  const float a_fg = static_cast<float>(cfg_.fg_learning_rate);
  for (int y = 0; y < bg_warped_.rows; ++y)
    updateRow(bgr.ptr<cv::Vec3b>(y), bg_warped_.ptr<cv::Vec3f>(y), fg_.ptr<unsigned char>(y), bg_warped_.cols,
              a_fg, a_bg);
  std::swap(bg_, bg_warped_);
}

void ChangeDetector::restart(const cv::Mat& bgr) {
  bgr.convertTo(bg_, CV_32F);
  diff_.create(bgr.size(), CV_32FC1);
  fg_ = cv::Mat::zeros(bgr.size(), CV_8UC1);
}

}  // namespace safeland::motion
