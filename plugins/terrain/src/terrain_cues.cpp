// Terrain cues at a fixed ground resolution: vegetation with crown-scale contrast (tree canopy),
// deep shadow, and dark featureless surfaces (water, shadow), cleaned of specks and turned into a
// distance map that zones are checked against.
#include "terrain_cues.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace safeland::terrain {

const char* describe(Hazard hazard) {
  switch (hazard) {
    case Hazard::kNone: return "nothing";
    case Hazard::kCanopy: return "tree canopy";
    case Hazard::kDeepShadow: return "deep shadow";
    case Hazard::kDarkFeatureless: return "dark featureless surface (water or shadow)";
  }
  return "nothing";
}

namespace {

// Median of a CV_32FC1 map, from a 1024-bin histogram over [0, max_value] of every other pixel of
// every other row (the maps are smooth at that scale).
double median(const cv::Mat& values, double max_value) {
  constexpr int kBins = 1024;
  int counts[kBins] = {};
  const float to_bin = static_cast<float>((kBins - 1) / max_value);
  long long n = 0;
  for (int r = 0; r < values.rows; r += 2) {
    const float* p = values.ptr<float>(r);
    for (int c = 0; c < values.cols; c += 2, ++n) ++counts[std::clamp(static_cast<int>(p[c] * to_bin), 0, kBins - 1)];
  }
  const long long half = n / 2;
  long long seen = 0;
  for (int b = 0; b < kBins; ++b)
    if ((seen += counts[b]) > half) return (b + 0.5) * max_value / (kBins - 1);
  return max_value;
}

// Mean and standard deviation over a square window of `side_px` (box filter of the values and their
// squares). All outputs are the caller's buffers, reused across frames.
void localStd(const cv::Mat& values, int side_px, cv::Mat& mean, cv::Mat& sq, cv::Mat& stddev) {
  const cv::Size window(side_px, side_px);
  cv::blur(values, mean, window, cv::Point(-1, -1), cv::BORDER_REFLECT);
  cv::multiply(values, values, sq);
  cv::blur(sq, sq, window, cv::Point(-1, -1), cv::BORDER_REFLECT);
  stddev.create(values.size(), CV_32FC1);
  for (int r = 0; r < values.rows; ++r) {
    const float* m = mean.ptr<float>(r);
    const float* q = sq.ptr<float>(r);
    float* out = stddev.ptr<float>(r);
    for (int c = 0; c < values.cols; ++c) out[c] = std::sqrt(std::max(0.0f, q[c] - m[c] * m[c]));
  }
}

int oddSide(double metres, double metres_per_px) { return std::max(3, static_cast<int>(std::lround(metres / metres_per_px)) | 1); }

}  // namespace

Bands guessBands(const cv::Mat& bgr) {
  long long green = 0, red = 0, n = 0;
  constexpr int kMargin = 8;  // grey levels a channel must lead by
  for (int r = 0; r < bgr.rows; r += 8) {  // an 8-pixel grid: 14,400 samples of a 1280x720 frame
    const cv::Vec3b* p = bgr.ptr<cv::Vec3b>(r);
    for (int c = 0; c < bgr.cols; c += 8, ++n) {
      const int b = p[c][0], g = p[c][1], rd = p[c][2];
      green += g > rd + kMargin && g > b + kMargin;
      red += rd > g + kMargin && rd > b + kMargin;
    }
  }
  return n > 0 && green < 0.005 * n && red > 0.2 * n ? Bands::kNirRedGreen : Bands::kBgr;
}

void computeCues(const cv::Mat& image, double metres_per_px, Bands bands, const CueParams& params, CueMaps& maps) {
  maps.scale = std::min(1.0, metres_per_px / params.working_resolution_m);
  if (maps.scale < 1.0) {
    const cv::Size size(std::max(1, static_cast<int>(std::lround(image.cols * maps.scale))),
                        std::max(1, static_cast<int>(std::lround(image.rows * maps.scale))));
    cv::resize(image, maps.small, size, 0, 0, cv::INTER_AREA);
    maps.scale = static_cast<double>(size.width) / image.cols;
  } else {
    maps.small = image;
  }
  maps.metres_per_px = metres_per_px / maps.scale;
  const double mpp = maps.metres_per_px;

  // Luminance (the mean of the three bands: band order does not matter for brightness ratios) and
  // the vegetation index in one pass: excess green (2g - r - b) / (r + g + b) for true colour, NDVI
  // (nir - red) / (nir + red) for near-infrared false colour.
  maps.gray.create(maps.small.size(), CV_32FC1);
  maps.vegetation.create(maps.small.size(), CV_32FC1);
  const bool false_colour = bands == Bands::kNirRedGreen;
  for (int r = 0; r < maps.small.rows; ++r) {
    const cv::Vec3b* px = maps.small.ptr<cv::Vec3b>(r);
    float* lum = maps.gray.ptr<float>(r);
    float* veg = maps.vegetation.ptr<float>(r);
    for (int c = 0; c < maps.small.cols; ++c) {
      const float b = px[c][0], g = px[c][1], rd = px[c][2];
      lum[c] = (b + g + rd) * (1.0f / 3.0f);
      veg[c] = false_colour ? (rd - g) / (rd + g + 1.0f) : (2.0f * g - rd - b) / (b + g + rd + 1.0f);
    }
  }
  const int side1 = oddSide(1.0, mpp), side3 = oddSide(3.0, mpp);
  cv::blur(maps.vegetation, maps.vegetation_mean, cv::Size(side1, side1), cv::Point(-1, -1), cv::BORDER_REFLECT);
  localStd(maps.gray, side1, maps.mean1, maps.sq1, maps.texture1);
  // Contrast of the 1 m mean over 3 m: crowns and the gaps between them.
  localStd(maps.mean1, side3, maps.mean3, maps.sq3, maps.crown);

  maps.median_luminance = std::max(1.0, median(maps.mean1, 256.0));
  maps.median_texture = std::max(0.5, median(maps.texture1, 128.0));
  const float canopy_contrast = static_cast<float>(params.canopy_contrast_min);
  const float deep_shadow = static_cast<float>(params.deep_shadow_ratio * maps.median_luminance);
  const float dark = static_cast<float>(params.dark_ratio * maps.median_luminance);
  const float featureless = static_cast<float>(params.featureless_ratio * maps.median_texture);
  const float vegetation_min = static_cast<float>(params.vegetation_min);

  maps.hazard.create(maps.gray.size(), CV_8UC1);
  for (int r = 0; r < maps.gray.rows; ++r) {
    const float* veg = maps.vegetation_mean.ptr<float>(r);
    const float* lum = maps.mean1.ptr<float>(r);
    const float* tex = maps.texture1.ptr<float>(r);
    const float* crn = maps.crown.ptr<float>(r);
    const float* lum3 = maps.mean3.ptr<float>(r);
    std::uint8_t* out = maps.hazard.ptr<std::uint8_t>(r);
    for (int c = 0; c < maps.gray.cols; ++c) {
      Hazard h = Hazard::kNone;
      // Crown-scale contrast relative to the local brightness: sunlit crowns beside their own shade.
      if (veg[c] > vegetation_min && crn[c] > canopy_contrast * std::max(lum3[c], 8.0f)) h = Hazard::kCanopy;
      else if (lum[c] < deep_shadow) h = Hazard::kDeepShadow;
      else if (lum[c] < dark && tex[c] < featureless) h = Hazard::kDarkFeatureless;
      out[c] = static_cast<std::uint8_t>(h);
    }
  }
  // Drop specks narrower than min_region_m: a single dark pixel is no pond.
  const int open_side = oddSide(params.min_region_m, mpp);
  cv::compare(maps.hazard, 0, maps.any_hazard, cv::CMP_GT);
  cv::morphologyEx(maps.any_hazard, maps.any_hazard, cv::MORPH_OPEN,
                   cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(open_side, open_side)));
  cv::bitwise_not(maps.any_hazard, maps.free_mask);
  maps.hazard.setTo(0, maps.free_mask);
  cv::distanceTransform(maps.free_mask, maps.hazard_distance_m, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  maps.hazard_distance_m.convertTo(maps.hazard_distance_m, CV_32FC1, mpp);
}

Hazard nearestHazard(const CueMaps& maps, double u, double v, double radius_px) {
  const int r = static_cast<int>(std::ceil(radius_px));
  const int u0 = static_cast<int>(std::lround(u)), v0 = static_cast<int>(std::lround(v));
  Hazard best = Hazard::kNone;
  double best_d2 = 1e300;
  for (int y = std::max(0, v0 - r); y <= std::min(maps.hazard.rows - 1, v0 + r); ++y) {
    const std::uint8_t* row = maps.hazard.ptr<std::uint8_t>(y);
    for (int x = std::max(0, u0 - r); x <= std::min(maps.hazard.cols - 1, u0 + r); ++x) {
      if (!row[x]) continue;
      const double d2 = (x - u) * (x - u) + (y - v) * (y - v);
      if (d2 < best_d2) best_d2 = d2, best = static_cast<Hazard>(row[x]);
    }
  }
  return best;
}

}  // namespace safeland::terrain
