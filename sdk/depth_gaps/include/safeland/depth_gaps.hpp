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
#include <cstdint>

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
    const double r = radius_px_;
    // Quick exit, and where to look. A circle of radius > r holding no valid sample (a gap wider
    // than the limit) has, in every row within s/2 of its centre, a run of missing pixels longer
    // than 2 sqrt(r^2 - s^2/4) - 1; one of the rows 0, s, 2s, ... is that close. Scanning only
    // those rows, the runs at least that long bound every such centre (sensor noise makes none).
    const int step = std::max(1, static_cast<int>(std::floor(r)));
    const double half_chord = std::sqrt(std::max(0.0, r * r - 0.25 * step * step));
    const int min_run = std::max(1, static_cast<int>(std::floor(2.0 * half_chord)));
    int x0 = depth_m.cols, y0 = depth_m.rows, x1 = -1, y1 = -1;
    for (int y = 0; y < depth_m.rows; y += step) {
      const float* row = depth_m.ptr<float>(y);
      int run = 0;
      for (int x = 0; x < depth_m.cols; ++x) {
        run = missing(row[x]) ? run + 1 : 0;
        if (run >= min_run) {
          x0 = std::min(x0, x - run + 1), x1 = std::max(x1, x);
          y0 = std::min(y0, y), y1 = std::max(y1, y);
        }
      }
    }
    if (x1 < 0) return 0;
    // Every centre lies within step/2 rows of that box, its circle within r more: distances
    // computed in the box grown by 2r + step + 2 are exact there (the region's own edge is farther
    // than r from every centre; the image border counts as observed).
    const int grow = static_cast<int>(std::ceil(2.0 * r)) + step + 2;
    const cv::Rect roi = cv::Rect(x0 - grow, y0 - grow, x1 - x0 + 1 + 2 * grow, y1 - y0 + 1 + 2 * grow) &
                         cv::Rect(0, 0, depth_m.cols, depth_m.rows);
    const cv::Mat depth = depth_m(roi);
    missing_.create(depth.size(), CV_8UC1);
    for (int y = 0; y < depth.rows; ++y) {
      const float* in = depth.ptr<float>(y);
      std::uint8_t* out = missing_.ptr<std::uint8_t>(y);
      for (int x = 0; x < depth.cols; ++x) out[x] = missing(in[x]) ? 255 : 0;
    }
    // Distance of every missing pixel to the nearest valid sample (the padding counts as valid).
    cv::copyMakeBorder(missing_, padded_, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::distanceTransform(padded_, distance_, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
    // Centres of circles wider than the limit, then every pixel within r of one of them.
    cv::compare(distance_, r, core_, cv::CMP_GT);
    if (cv::countNonZero(core_) == 0) return 0;
    cv::bitwise_not(core_, not_core_);
    cv::distanceTransform(not_core_, core_distance_, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
    cv::compare(core_distance_, r, wide_padded_, cv::CMP_LE);
    cv::bitwise_and(wide_padded_, padded_, wide_padded_);
    wide_padded_(cv::Rect(1, 1, roi.width, roi.height)).copyTo(mask_(roi));
    return cv::countNonZero(mask_(roi));
  }

  /// CV_8UC1 of the last depth image's size: 255 on the wide part of the gaps, 0 elsewhere.
  const cv::Mat& mask() const { return mask_; }
  /// Radius in pixels of the limit circle of the last call (0.5 * max_gap_m * f_px / distance_m).
  double radiusPx() const { return radius_px_; }

 private:
  // Missing depth: not finite, or not > 0 (NaN fails both comparisons).
  static bool missing(float z) { return !(z > 0.0f && z <= FLT_MAX); }

  double radius_px_ = 0.0;
  cv::Mat missing_, padded_, distance_, core_, not_core_, core_distance_, wide_padded_, mask_;
};

}  // namespace safeland
