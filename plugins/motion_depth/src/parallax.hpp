#pragma once
// Height from motion parallax for a downward camera: the ground-plane homography between a keyframe
// and the current frame (predicted from the vehicle state, refined on feature matches with RANSAC),
// dense residual flow after that homography (DIS), and depth from the residual along the baseline.
// The maths and its failure modes are in README.md.
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/video/tracking.hpp>

#include <safeland/types.hpp>

namespace safeland::motion_depth {

struct ParallaxParams {
  double max_orthogonal_px = 1.0;  ///< residual across the baseline above this: moving object or mismatch
  double max_round_trip_px = 1.0;  ///< forward-backward flow disagreement above this: occlusion or mismatch
  double min_gradient = 6.0;       ///< image gradient (grey levels per px) below this: no texture to measure
  double min_parallax_px = -1.0;   ///< residual parallax below this (a point below the ground): mismatch
  int min_inliers = 30;            ///< ground-plane matches needed to trust the homography
  int flow_preset = 2;             ///< cv::DISOpticalFlow preset: 0 ultrafast, 1 fast, 2 medium
  int ground_residual_degree = 2;  ///< smooth ground residual subtracted after the homography (0: none, at most 3)
  int median_min_measured = 3;     ///< measured pixels of a 5x5 window needed for its median; fewer: unknown
};

/// 5x5 median of the finite values of `values` (CV_32FC1, NaN = unknown), at every finite pixel with
/// at least `min_measured` finite values in its window; NaN elsewhere. Unknown neighbours are left out:
/// they count neither as ground nor as high. `padded` is a work buffer, kept from call to call.
void medianOfMeasured(const cv::Mat& values, int min_measured, cv::Mat& median, cv::Mat& padded);

constexpr int kMaxGroundTerms = 10;  ///< monomials of a degree-3 polynomial in two variables

/// The ground's smooth residual after the homography: a polynomial field in the image (parallax.cpp).
struct GroundResidualModel {
  int degree = 0;
  std::vector<double> coeffs_x, coeffs_y;  ///< empty: not fitted (too few measurable pixels)
  std::vector<cv::Vec4d> samples;          ///< work buffers, kept from pair to pair
  std::vector<double> errors, sorted_errors, terms;
};

/// A view: grey image at the working resolution and the pinhole it was taken with.
struct View {
  cv::Mat gray;            ///< CV_8UC1, working resolution
  double fx_px = 0.0;      ///< working resolution
  double fy_px = 0.0;
  double cx_px = 0.0, cy_px = 0.0;
  double height_m = 0.0;   ///< camera height above ground
  VehicleState vehicle;    ///< ground frame position (x, y) and yaw
};

struct ParallaxResult {
  bool ok = false;
  std::string reason;       ///< why not ok, or what was found
  double baseline_m = 0.0;  ///< horizontal distance between the two views
  int inliers = 0;          ///< ground-plane matches
  cv::Mat depth_m;          ///< CV_32FC1 at the working resolution of `current`; NaN = unknown

  /// Work buffers and the flow engine, kept from pair to pair.
  struct Scratch {
    cv::Ptr<cv::DISOpticalFlow> flow;
    int flow_preset = -1;
    cv::Mat aligned, coverage, full_coverage, forward, backward, gx, gy, measurable, residual, parallax, smoothed, padded;
    GroundResidualModel ground;
    std::vector<cv::Vec2d> residual_samples;
  } scratch;
};

/// Depth of every pixel of `current` from the parallax against `key`. Buffers in `result` are reused.
void depthFromParallax(const View& key, const View& current, const ParallaxParams& params, ParallaxResult& result);

}  // namespace safeland::motion_depth
