#pragma once
/// Gaps of missing depth wider than a limit: ground the depth sensor did not observe, wide enough
/// for an obstacle to hide in (a dark box in a hole of no return), so the depth detectors treat
/// them as obstacles, while the small gaps of sensor noise stay harmless (docs/reliability.md,
/// "Unobserved ground is never landable"). Header-only; the named SDK library safeland::depth_gaps.
///
/// A depth pixel is missing when it is not finite or not > 0. The width of a gap at a point is the
/// diameter of the largest circle around it that holds no valid depth sample (pixel centres), in
/// metres on a plane `distance_m` from the camera (one pixel = distance_m / f_px). The wide part of
/// the gaps is the union of all circles wider than `max_gap_m` that hold no valid sample (the
/// opening of the missing depth by that circle): where an object of that size could stand unseen.
/// The image border counts as observed (gaps are measured inward; what lies beyond the image is
/// outside every detector's footprint anyway).
#include <algorithm>
#include <cfloat>
#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace safeland {

class DepthGapFinder {
 public:
  /// Finds the wide part of the gaps of `depth_m` (CV_32FC1). Returns its pixel count (0: no gap is
  /// wider than max_gap_m; mask() is then all zero). `f_px`: focal length in depth pixels.
  int find(const cv::Mat& depth_m, double f_px, double distance_m, double max_gap_m) {
    CV_Assert(depth_m.type() == CV_32FC1);
    mask_.create(depth_m.size(), CV_8UC1);
    mask_.setTo(0);
    radius_px_ = 0.5 * max_gap_m * f_px / distance_m;
    if (!(radius_px_ > 0.0) || !std::isfinite(radius_px_) || depth_m.empty()) return 0;
    // Missing: NaN and +-inf fail the range test, as do 0 and negative depths.
    cv::inRange(depth_m, cv::Scalar(FLT_MIN), cv::Scalar(FLT_MAX), valid_);
    cv::bitwise_not(valid_, missing_);
    // Quick exit: a circle of radius r with no valid sample has a run of at least 2r - 1 missing
    // pixels through its centre row; sensor noise makes none that long.
    const int min_run = std::max(1, static_cast<int>(std::floor(2.0 * radius_px_)) - 1);
    if (!hasRun(missing_, min_run)) return 0;
    // Distance of every missing pixel to the nearest valid sample (the border counts as valid).
    cv::copyMakeBorder(missing_, padded_, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::distanceTransform(padded_, distance_, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
    // Centres of circles wider than the limit, then every pixel within r of one of them.
    cv::compare(distance_, radius_px_, core_, cv::CMP_GT);
    if (cv::countNonZero(core_) == 0) return 0;
    cv::bitwise_not(core_, not_core_);
    cv::distanceTransform(not_core_, core_distance_, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
    cv::compare(core_distance_, radius_px_, wide_padded_, cv::CMP_LE);
    cv::bitwise_and(wide_padded_, padded_, wide_padded_);
    wide_padded_(cv::Rect(1, 1, depth_m.cols, depth_m.rows)).copyTo(mask_);
    return cv::countNonZero(mask_);
  }

  /// CV_8UC1 of the last depth image's size: 255 on the wide part of the gaps, 0 elsewhere.
  const cv::Mat& mask() const { return mask_; }
  /// Radius in pixels of the limit circle of the last call (0.5 * max_gap_m * f_px / distance_m).
  double radiusPx() const { return radius_px_; }

 private:
  static bool hasRun(const cv::Mat& missing, int min_run) {
    for (int r = 0; r < missing.rows; ++r) {
      const std::uint8_t* row = missing.ptr<std::uint8_t>(r);
      int run = 0;
      for (int c = 0; c < missing.cols; ++c) {
        run = row[c] ? run + 1 : 0;
        if (run >= min_run) return true;
      }
    }
    return false;
  }

  double radius_px_ = 0.0;
  cv::Mat valid_, missing_, padded_, distance_, core_, not_core_, core_distance_, wide_padded_, mask_;
};

}  // namespace safeland
