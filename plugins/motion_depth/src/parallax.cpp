// Plane + parallax (README.md): ground homography from the vehicle state refined by RANSAC on
// tracked corners, DIS residual flow after it, and depth from the residual along the baseline.
#include "parallax.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include <fmt/format.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

namespace safeland::motion_depth {

namespace {

constexpr float kUnknown = std::numeric_limits<float>::quiet_NaN();

// Pixel -> ground (z = 0) and back, for a nadir pinhole at (x, y, height) with yaw (types.hpp frames).
cv::Matx33d pixelToGround(const View& v) {
  const double c = std::cos(v.vehicle.yaw_rad), s = std::sin(v.vehicle.yaw_rad), h = v.height_m;
  // offset_cam = ((u - cx) h / fx, (v - cy) h / fy); ground = position + R(yaw) offset_cam
  const cv::Matx33d to_offset(h / v.fx_px, 0, -v.cx_px * h / v.fx_px, 0, h / v.fy_px, -v.cy_px * h / v.fy_px, 0, 0, 1);
  const cv::Matx33d rotate(c, -s, v.vehicle.position_m.x, s, c, v.vehicle.position_m.y, 0, 0, 1);
  return rotate * to_offset;
}

void trackFromPrediction(const View& key, const View& current, const cv::Matx33d& predicted, std::vector<cv::Point2f>& from,
                         std::vector<cv::Point2f>& to) {
  from.clear();
  to.clear();
  std::vector<cv::Point2f> corners, tracked;
  cv::goodFeaturesToTrack(key.gray, corners, 200, 0.01, 10);
  if (corners.empty()) return;
  cv::perspectiveTransform(corners, tracked, cv::Mat(predicted));
  std::vector<unsigned char> found;
  std::vector<float> error;
  // The prediction is close: a small window and two pyramid levels suffice.
  cv::calcOpticalFlowPyrLK(key.gray, current.gray, corners, tracked, found, error, cv::Size(15, 15), 2,
                           cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.03),
                           cv::OPTFLOW_USE_INITIAL_FLOW);
  const cv::Rect inside(0, 0, current.gray.cols, current.gray.rows);
  for (size_t i = 0; i < corners.size(); ++i)
    if (found[i] && inside.contains(tracked[i])) from.push_back(corners[i]), to.push_back(tracked[i]);
}

void matchOrb(const View& key, const View& current, std::vector<cv::Point2f>& from, std::vector<cv::Point2f>& to) {
  from.clear();
  to.clear();
  cv::Ptr<cv::ORB> orb = cv::ORB::create(2000);
  std::vector<cv::KeyPoint> kk, kc;
  cv::Mat dk, dc;
  orb->detectAndCompute(key.gray, cv::noArray(), kk, dk);
  orb->detectAndCompute(current.gray, cv::noArray(), kc, dc);
  if (dk.empty() || dc.empty()) return;
  std::vector<std::vector<cv::DMatch>> knn;
  cv::BFMatcher(cv::NORM_HAMMING).knnMatch(dk, dc, knn, 2);
  for (const auto& m : knn)
    if (m.size() == 2 && m[0].distance < 0.75f * m[1].distance)
      from.push_back(kk[m[0].queryIdx].pt), to.push_back(kc[m[0].trainIdx].pt);
}

// Unit image direction of the parallax: principal axis of the clearly non-zero residuals of the
// measurable pixels, signed so that their mean projection is positive (points above the ground plane
// move further than it).
cv::Vec2d parallaxAxis(const cv::Mat& residual, const cv::Mat& measurable, std::vector<cv::Vec2d>& samples) {
  double sxx = 0, sxy = 0, syy = 0;
  samples.clear();
  for (int y = 0; y < residual.rows; y += 2) {
    const cv::Point2f* r = residual.ptr<cv::Point2f>(y);
    const unsigned char* ok = measurable.ptr<unsigned char>(y);
    for (int x = 0; x < residual.cols; x += 2) {
      const double rx = r[x].x, ry = r[x].y;
      if (!ok[x] || rx * rx + ry * ry < 0.25) continue;  // unmeasurable, or below half a pixel: ground or noise
      sxx += rx * rx, sxy += rx * ry, syy += ry * ry;
      samples.push_back({rx, ry});
    }
  }
  if (samples.size() < 20) return {1.0, 0.0};  // flat scene: no parallax to measure, any axis gives 0
  const double angle = 0.5 * std::atan2(2 * sxy, sxx - syy);
  cv::Vec2d axis(std::cos(angle), std::sin(angle));
  double mean = 0;
  for (const auto& r : samples) mean += r[0] * axis[0] + r[1] * axis[1];
  return mean >= 0 ? axis : -axis;
}

// Monomials X^i Y^j (i + j <= degree; i outer, j inner) of a pixel in coordinates normalised by the
// half width: the order the coefficients are kept in.
int groundTerms(int degree, double x, double y, double* terms) {
  int n = 0;
  double x_i = 1.0;
  for (int i = 0; i <= degree; ++i, x_i *= x) {
    double term = x_i;
    for (int j = 0; j <= degree - i; ++j, term *= y) terms[n++] = term;
  }
  return n;
}

// The ground's residual after the homography that a plane cannot explain (lens distortion, gently
// sloping or curved terrain, an imprecise homography) is a smooth field over the image; parallax is
// local. A polynomial field of `degree` is fitted to the residuals of the measurable pixels by
// trimmed least squares, starting from the homography's own answer (zero residual) so that raised
// objects, the minority, stay out of the fit: each pass fits the samples within 2.5 robust sigmas
// (at least 0.5 px) of the last fit.
void fitGroundResidual(const cv::Mat& residual, const cv::Mat& measurable, int degree, GroundResidualModel& model) {
  CV_Assert(degree <= 3);  // kMaxGroundTerms, and the row evaluation below
  model.degree = degree;
  model.coeffs_x.clear(), model.coeffs_y.clear();
  if (degree <= 0) return;
  const double half = 0.5 * residual.cols, mid_y = 0.5 * residual.rows;
  auto& s = model.samples;  // (X, Y, residual x, residual y)
  s.clear();
  for (int y = 0; y < residual.rows; y += 4) {
    const cv::Point2f* r = residual.ptr<cv::Point2f>(y);
    const unsigned char* ok = measurable.ptr<unsigned char>(y);
    for (int x = 0; x < residual.cols; x += 4)
      if (ok[x]) s.push_back({(x - half) / half, (y - mid_y) / half, r[x].x, r[x].y});
  }
  double terms0[kMaxGroundTerms];
  const int t = groundTerms(degree, 0, 0, terms0);
  if (s.size() < static_cast<size_t>(10 * t)) return;  // too little to fit: the homography alone
  // The monomials of every sample, computed once for the five passes (row k at k * t).
  auto& all_terms = model.terms;
  all_terms.resize(s.size() * t);
  for (size_t k = 0; k < s.size(); ++k) groundTerms(degree, s[k][0], s[k][1], &all_terms[k * t]);
  std::vector<double> cx(t, 0.0), cy(t, 0.0);
  auto& error = model.errors;
  error.resize(s.size());
  for (int pass = 0; pass < 5; ++pass) {
    for (size_t k = 0; k < s.size(); ++k) {
      const double* terms = &all_terms[k * t];
      double mx = 0, my = 0;
      for (int i = 0; i < t; ++i) mx += cx[i] * terms[i], my += cy[i] * terms[i];
      error[k] = std::hypot(s[k][2] - mx, s[k][3] - my);
    }
    double threshold_px = 2.0;  // first pass: near the homography's ground
    if (pass > 0) {
      auto& sorted = model.sorted_errors;
      sorted = error;
      std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
      threshold_px = std::max(0.5, 2.5 * 1.4826 * sorted[sorted.size() / 2]);
    }
    cv::Matx<double, kMaxGroundTerms, kMaxGroundTerms> normal = cv::Matx<double, kMaxGroundTerms, kMaxGroundTerms>::zeros();
    cv::Vec<double, kMaxGroundTerms> rhs_x = cv::Vec<double, kMaxGroundTerms>::zeros(), rhs_y = rhs_x;
    int kept = 0;
    for (size_t k = 0; k < s.size(); ++k) {
      if (error[k] > threshold_px) continue;
      ++kept;
      const double* terms = &all_terms[k * t];
      for (int i = 0; i < t; ++i) {
        rhs_x[i] += terms[i] * s[k][2], rhs_y[i] += terms[i] * s[k][3];
        for (int j = i; j < t; ++j) normal(i, j) += terms[i] * terms[j];
      }
    }
    if (kept < 10 * t) break;
    for (int i = 0; i < t; ++i)  // symmetric: the same products, summed in the same order
      for (int j = 0; j < i; ++j) normal(i, j) = normal(j, i);
    cv::Mat n = cv::Mat(normal)(cv::Rect(0, 0, t, t)), bx = cv::Mat(rhs_x).rowRange(0, t), by = cv::Mat(rhs_y).rowRange(0, t), sx, sy;
    if (!cv::solve(n, bx, sx, cv::DECOMP_CHOLESKY) || !cv::solve(n, by, sy, cv::DECOMP_CHOLESKY)) break;
    for (int i = 0; i < t; ++i) cx[i] = sx.at<double>(i), cy[i] = sy.at<double>(i);
  }
  model.coeffs_x = cx, model.coeffs_y = cy;
}

// Ground-plane homography from `key` to `current` pixels, from the vehicle states (flat ground z = 0).
cv::Matx33d predictedGroundHomography(const View& key, const View& current) {
  return pixelToGround(current).inv() * pixelToGround(key);
}

// RANSAC homography of the matches and its inlier count (empty and 0 with too few matches).
cv::Mat groundPlane(const std::vector<cv::Point2f>& from, const std::vector<cv::Point2f>& to, double threshold_px, int iterations,
                    int min_inliers, int& inliers) {
  inliers = 0;
  if (from.size() < static_cast<size_t>(min_inliers)) return {};
  std::vector<unsigned char> inlier;
  cv::Mat h = cv::findHomography(from, to, cv::RANSAC, threshold_px, inlier, iterations, 0.995);
  for (unsigned char k : inlier) inliers += k;
  return h;
}

// A sorting network for the 25 values of a 5x5 window: Batcher's odd-even merge sort for 32
// inputs without the comparators that touch inputs 25-31 (padded with +inf, which no comparator
// moves). Unknown pixels enter as +inf and sort to the top, so with n measured values the upper
// median is element n / 2.
struct Comparator {
  unsigned char low, high;
};
struct SortingNetwork {
  std::array<Comparator, 191> comparators{};
  int size = 0;
};
constexpr SortingNetwork sortingNetwork25() {
  SortingNetwork network;
  constexpr int kPadded = 32;
  for (int p = 1; p < kPadded; p *= 2)
    for (int k = p; k >= 1; k /= 2)
      for (int j = k % p; j <= kPadded - 1 - k; j += 2 * k)
        for (int i = 0; i <= std::min(k - 1, kPadded - j - k - 1); ++i)
          if ((i + j) / (p * 2) == (i + j + k) / (p * 2) && i + j + k < 25)
            network.comparators[network.size++] = {static_cast<unsigned char>(i + j), static_cast<unsigned char>(i + j + k)};
  return network;
}
constexpr SortingNetwork kNetwork25 = sortingNetwork25();
static_assert(kNetwork25.size == 140, "Batcher's network for 32 inputs keeps 140 comparators below input 25");

}  // namespace

void medianOfMeasured(const cv::Mat& values, int min_measured, cv::Mat& median, cv::Mat& padded) {
  CV_Assert(values.type() == CV_32FC1);
  median.create(values.size(), CV_32FC1);
  const int rows = values.rows, cols = values.cols, groups = (cols + 3) / 4;
  // Two unknown rows and columns around the image, and the width rounded up so that every group of
  // four pixels reads inside: the window needs no bounds checks.
  cv::copyMakeBorder(values, padded, 2, 2, 2, 2 + groups * 4 - cols, cv::BORDER_CONSTANT, cv::Scalar(kUnknown));
  const cv::v_float32x4 high = cv::v_setall_f32(std::numeric_limits<float>::infinity());
  alignas(16) float sorted[25][4];
  alignas(16) int measured[4];
  for (int y = 0; y < rows; ++y) {
    const float* centre = values.ptr<float>(y);
    float* out = median.ptr<float>(y);
    for (int x = 0; x < cols; x += 4) {  // four neighbouring pixels at once, one per SIMD lane
      cv::v_float32x4 window[25];
      cv::v_int32x4 count = cv::v_setzero_s32();
      for (int dy = 0, i = 0; dy < 5; ++dy) {
        const float* row = padded.ptr<float>(y + dy) + x;
        for (int dx = 0; dx < 5; ++dx, ++i) {
          const cv::v_float32x4 v = cv::v_load(row + dx);
          const cv::v_float32x4 finite = v == v;  // false at NaN
          window[i] = cv::v_select(finite, v, high);
          count -= cv::v_reinterpret_as_s32(finite);  // a true lane is all ones, -1
        }
      }
#pragma GCC unroll 140
      for (int c = 0; c < kNetwork25.size; ++c) {
        const Comparator& k = kNetwork25.comparators[c];
        const cv::v_float32x4 low = cv::v_min(window[k.low], window[k.high]);
        window[k.high] = cv::v_max(window[k.low], window[k.high]);
        window[k.low] = low;
      }
      for (int i = 0; i < 25; ++i) cv::v_store_aligned(sorted[i], window[i]);
      cv::v_store_aligned(measured, count);
      for (int lane = 0; lane < 4 && x + lane < cols; ++lane) {
        const int n = measured[lane];  // the upper median of an even count: towards "raised"
        out[x + lane] = std::isfinite(centre[x + lane]) && n >= min_measured ? sorted[n / 2][lane] : kUnknown;
      }
    }
  }
}

void depthFromParallax(const View& key, const View& current, const ParallaxParams& params, ParallaxResult& result) {
  result.ok = false;
  result.inliers = 0;
  const cv::Size size = current.gray.size();
  result.depth_m.create(size, CV_32FC1);
  result.depth_m.setTo(std::numeric_limits<float>::quiet_NaN());
  const double dx = current.vehicle.position_m.x - key.vehicle.position_m.x;
  const double dy = current.vehicle.position_m.y - key.vehicle.position_m.y;
  result.baseline_m = std::hypot(dx, dy);
  if (result.baseline_m <= 1e-6) {
    result.reason = "no baseline (hover or pure rotation)";
    return;
  }

  // 1. Ground-plane homography: corners tracked from where the vehicle state predicts them; when the
  // state is too far off for that (a wrong yaw), ORB matches instead. RANSAC keeps the dominant plane.
  const cv::Matx33d predicted = predictedGroundHomography(key, current);
  std::vector<cv::Point2f> from, to;
  trackFromPrediction(key, current, predicted, from, to);
  cv::Mat refined = groundPlane(from, to, 1.0, 500, params.min_inliers, result.inliers);
  if (refined.empty() || result.inliers < params.min_inliers) {
    matchOrb(key, current, from, to);
    refined = groundPlane(from, to, 1.5, 2000, params.min_inliers, result.inliers);
  }
  if (refined.empty() || result.inliers < params.min_inliers) {
    result.reason = fmt::format("no ground plane: {} of {} matches agree", result.inliers, from.size());
    return;
  }
  const cv::Matx33d homography = refined;

  // 2. The keyframe warped onto the current view by the ground plane; residual flow both ways.
  auto& w = result.scratch;
  cv::Mat& aligned = w.aligned;
  cv::Mat& coverage = w.coverage;
  cv::Mat& forward = w.forward;
  cv::Mat& backward = w.backward;
  cv::warpPerspective(key.gray, aligned, cv::Mat(homography), size, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  if (w.full_coverage.size() != key.gray.size()) w.full_coverage = cv::Mat(key.gray.size(), CV_8UC1, cv::Scalar(255));
  cv::warpPerspective(w.full_coverage, coverage, cv::Mat(homography), size, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  if (!w.flow || w.flow_preset != params.flow_preset) {
    w.flow = cv::DISOpticalFlow::create(params.flow_preset);
    w.flow_preset = params.flow_preset;
  }
  // DIS takes a flow buffer of the right size as its initial guess: start each pair from none.
  forward.release();
  backward.release();
  w.flow->calc(aligned, current.gray, forward);
  w.flow->calc(current.gray, aligned, backward);
  cv::Sobel(current.gray, w.gx, CV_32F, 1, 0, 3, 1.0 / 8.0);
  cv::Sobel(current.gray, w.gy, CV_32F, 0, 1, 3, 1.0 / 8.0);

  // 3. Which pixels can be measured: image gradient (texture), inside both views, and forward and
  // backward flow agreeing (occlusions fail this). The residual motion from the aligned keyframe to
  // a current pixel is -backward.
  const float min_gradient_sq = static_cast<float>(params.min_gradient * params.min_gradient);
  const float max_round_trip_sq = static_cast<float>(params.max_round_trip_px * params.max_round_trip_px);
  w.measurable.create(size, CV_8UC1);
  int untextured = 0, outside = 0, round_trip = 0, across_baseline = 0;  // why pixels stay unknown
  w.residual.create(size, CV_32FC2);
  // std::lround of a float (half away from zero), inline: v + 0.5 is exact in double, and the cast
  // truncates towards zero. Flows are finite and far below 2^31.
  const auto round_px = [](float v) { return static_cast<int>(static_cast<double>(v) + std::copysign(0.5, static_cast<double>(v))); };
  const size_t coverage_step = coverage.step[0], forward_step = forward.step[0];
  const unsigned char* coverage0 = coverage.ptr<unsigned char>(0);
  const unsigned char* forward0 = forward.ptr<unsigned char>(0);
  for (int y = 0; y < size.height; ++y) {
    const cv::Point2f* bw = backward.ptr<cv::Point2f>(y);  // current -> aligned keyframe, at current pixels
    const float* gxr = w.gx.ptr<float>(y);
    const float* gyr = w.gy.ptr<float>(y);
    unsigned char* ok = w.measurable.ptr<unsigned char>(y);
    cv::Point2f* r = w.residual.ptr<cv::Point2f>(y);
    for (int x = 0; x < size.width; ++x) {
      r[x] = -bw[x];
      ok[x] = 0;
      if (gxr[x] * gxr[x] + gyr[x] * gyr[x] < min_gradient_sq) {
        ++untextured;
        continue;
      }
      const int ax = round_px(static_cast<float>(x) + bw[x].x), ay = round_px(static_cast<float>(y) + bw[x].y);
      if (ax < 0 || ay < 0 || ax >= size.width || ay >= size.height || !coverage0[ay * coverage_step + ax]) {
        ++outside;
        continue;
      }
      const cv::Point2f fw = reinterpret_cast<const cv::Point2f*>(forward0 + ay * forward_step)[ax];  // round trip: aligned -> current
      const float tx = fw.x + bw[x].x, ty = fw.y + bw[x].y;
      ok[x] = tx * tx + ty * ty <= max_round_trip_sq ? 255 : 0;
      if (!ok[x]) ++round_trip;
    }
  }
  // 4. The ground's smooth residual (what the plane cannot explain) is subtracted.
  fitGroundResidual(w.residual, w.measurable, params.ground_residual_degree, w.ground);
  if (!w.ground.coeffs_x.empty()) {
    const int degree = w.ground.degree;
    const double half = 0.5 * size.width, mid_y = 0.5 * size.height;
    for (int y = 0; y < size.height; ++y) {
      // Along a row the field is a polynomial in X, sum_i a_i X^i with a_i = sum_j c_ij Y^j.
      double a_x[4] = {0, 0, 0, 0}, a_y[4] = {0, 0, 0, 0};
      const double row_y = (y - mid_y) / half;
      for (int i = 0, n = 0; i <= degree; ++i) {
        double y_j = 1.0;
        for (int j = 0; j <= degree - i; ++j, ++n, y_j *= row_y)
          a_x[i] += w.ground.coeffs_x[n] * y_j, a_y[i] += w.ground.coeffs_y[n] * y_j;
      }
      cv::Point2f* r = w.residual.ptr<cv::Point2f>(y);
      for (int x = 0; x < size.width; ++x) {
        const double col_x = (x - half) / half;
        double mx = a_x[degree], my = a_y[degree];
        for (int i = degree - 1; i >= 0; --i) mx = mx * col_x + a_x[i], my = my * col_x + a_y[i];
        r[x].x -= static_cast<float>(mx), r[x].y -= static_cast<float>(my);
      }
    }
  }

  // 5. Depth from the residual along the baseline. After the ground homography a point at depth Z
  // is displaced by p = f rho (H/Z - 1) along the baseline's image direction (rho = baseline/height),
  // so Z = H / (1 + p / (f rho)). The direction is the principal axis of the residuals, signed so
  // that the scene lies on or above the ground (a vehicle yaw is not needed); rho comes from the
  // vehicle positions and the height. A residual across that direction is no parallax (a moving
  // object or a mismatch): unknown.
  const double rho = result.baseline_m / current.height_m;
  const cv::Vec2d axis = parallaxAxis(w.residual, w.measurable, w.residual_samples);
  const double ux = axis[0], uy = axis[1];
  const double f = 0.5 * (current.fx_px + current.fy_px);
  const double f_rho = f * rho;
  // A 5x5 median of the parallax over the measured pixels: single-pixel flow noise would otherwise
  // read as height (negative noise is clamped to the ground, positive noise is not).
  w.parallax.create(size, CV_32FC1);
  int known = 0;
  for (int y = 0; y < size.height; ++y) {
    const cv::Point2f* r = w.residual.ptr<cv::Point2f>(y);
    const unsigned char* ok = w.measurable.ptr<unsigned char>(y);
    float* out = result.depth_m.ptr<float>(y);
    float* p = w.parallax.ptr<float>(y);
    for (int x = 0; x < size.width; ++x) {
      p[x] = kUnknown;
      if (!ok[x]) continue;
      const double along = r[x].x * ux + r[x].y * uy, across = -r[x].x * uy + r[x].y * ux;
      if (std::abs(across) > params.max_orthogonal_px || along < params.min_parallax_px) {
        ++across_baseline;
        continue;
      }
      out[x] = static_cast<float>(along);  // marks the pixel known; its depth below
      p[x] = out[x];
      ++known;
    }
  }
  medianOfMeasured(w.parallax, params.median_min_measured, w.smoothed, w.padded);
  int sparse = 0;  // measured pixels with too few measured neighbours for a median: unknown
  for (int y = 0; y < size.height; ++y) {
    const float* p = w.smoothed.ptr<float>(y);
    float* out = result.depth_m.ptr<float>(y);
    for (int x = 0; x < size.width; ++x) {
      if (!std::isfinite(out[x])) continue;
      if (!std::isfinite(p[x])) {
        out[x] = kUnknown;
        ++sparse;
        continue;
      }
      out[x] = static_cast<float>(current.height_m / (1.0 + std::max(0.0f, p[x]) / f_rho));
    }
  }
  result.ok = true;
  const double percent = 100.0 / std::max(1, size.area());
  result.reason = fmt::format(
      "baseline {:.2f} m, {} ground matches, {:.0f} % of pixels measured; unknown: {:.0f} % no texture, {:.0f} % outside the "
      "keyframe, {:.0f} % flow round trip, {:.0f} % not along the baseline, {:.1f} % too few measured neighbours for the median",
      result.baseline_m, result.inliers, (known - sparse) * percent, untextured * percent, outside * percent, round_trip * percent,
      across_baseline * percent, sparse * percent);
}

}  // namespace safeland::motion_depth
