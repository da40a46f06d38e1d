// Terrain cues at a fixed ground resolution: vegetation with crown-scale contrast (tree canopy),
// deep shadow, dark and bright featureless surfaces (water, shadow, roofs, tarps) and vivid
// blue-violet colour, cleaned of specks and turned into a distance map that zones are checked against.
#include "terrain_cues.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>

#include <opencv2/imgproc.hpp>

namespace safeland::terrain {

const char* describe(Hazard hazard) {
  switch (hazard) {
    case Hazard::kNone: return "nothing";
    case Hazard::kCanopy: return "tree canopy";
    case Hazard::kDeepShadow: return "deep shadow";
    case Hazard::kDarkFeatureless: return "dark featureless surface (water or shadow)";
    case Hazard::kBrightFeatureless: return "bright featureless surface (roof, tarp, glare on water)";
    case Hazard::kVividColour: return "vivid blue-violet surface (painted, plastic or water)";
    case Hazard::kObjectOnPavement: return "object on pavement (vehicle, cover, furniture)";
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
  // sqrt(max(0, E[x^2] - E[x]^2)), in OpenCV's vectorised element-wise operations
  cv::multiply(mean, mean, stddev);
  cv::subtract(sq, stddev, stddev);
  cv::max(stddev, 0.0, stddev);
  cv::sqrt(stddev, stddev);
}

// Patches of non-paved ground without a hazard that pavement rings: a car, a manhole cover, a bench
// or a table on a road or a court, or a planter in a plaza. Open ground is large or reaches past the
// image; a patch that touches the border is left alone, since what lies beyond it is unseen.
void markObjectsOnPavement(double max_area_px, int ring_px, CueMaps& maps) {
  cv::Mat& patches = maps.patches;
  cv::compare(maps.paved, 0, maps.free_mask, cv::CMP_EQ);
  maps.free_mask.setTo(0, maps.hazard);
  const int n = cv::connectedComponentsWithStats(maps.free_mask, patches, maps.patch_stats, maps.patch_centroids, 8, CV_32S);
  constexpr double kRingPavedMin = 0.75;
  for (int i = 1; i < n; ++i) {
    const int* st = maps.patch_stats.ptr<int>(i);
    const cv::Rect box(st[cv::CC_STAT_LEFT], st[cv::CC_STAT_TOP], st[cv::CC_STAT_WIDTH], st[cv::CC_STAT_HEIGHT]);
    if (st[cv::CC_STAT_AREA] > max_area_px || box.x == 0 || box.y == 0 || box.br().x == patches.cols || box.br().y == patches.rows) continue;
    const cv::Rect ring = (box + cv::Size(2 * ring_px, 2 * ring_px) - cv::Point(ring_px, ring_px)) & cv::Rect(0, 0, patches.cols, patches.rows);
    long long around = 0, paved = 0;
    for (int y = ring.y; y < ring.br().y; ++y) {
      const int* lab = patches.ptr<int>(y);
      const std::uint8_t* pv = maps.paved.ptr<std::uint8_t>(y);
      for (int x = ring.x; x < ring.br().x; ++x)
        if (lab[x] != i) ++around, paved += pv[x];
    }
    if (around == 0 || paved < kRingPavedMin * around) continue;
    for (int y = box.y; y < box.br().y; ++y) {
      const int* lab = patches.ptr<int>(y);
      std::uint8_t* hz = maps.hazard.ptr<std::uint8_t>(y);
      for (int x = box.x; x < box.br().x; ++x)
        if (lab[x] == i) hz[x] = static_cast<std::uint8_t>(Hazard::kObjectOnPavement);
    }
  }
}

// The image direction shadows fall in, from the trees, the one raised thing the cues already know:
// for each of 24 directions, how many (crown pixel, distance 0.5-3 m) pairs have cast shadow that way;
// their mean direction when the counts agree well enough (below), else -1.
double shadowDirectionDeg(const CueParams& params, CueMaps& maps) {
  constexpr int kDirections = 24;  // 15-degree steps
  constexpr double kCrownToShadowM[] = {0.5, 1.0, 1.5, 2.0, 3.0};
  constexpr int kDistances = static_cast<int>(std::size(kCrownToShadowM));
  cv::Vec2d unit[kDirections];
  cv::Point offsets[kDirections][kDistances];
  for (int k = 0; k < kDirections; ++k) {
    const double a = k * 2.0 * CV_PI / kDirections;
    unit[k] = {std::cos(a), std::sin(a)};
    for (int j = 0; j < kDistances; ++j) {
      const cv::Vec2d d = unit[k] * (kCrownToShadowM[j] / maps.metres_per_px);
      offsets[k][j] = {static_cast<int>(std::lround(d[0])), static_cast<int>(std::lround(d[1]))};
    }
  }
  const double evidence_px = params.shadow_direction_evidence_m2 / (maps.metres_per_px * maps.metres_per_px);
  const cv::Mat& shadow = maps.cast_shadow;
  if (cv::countNonZero(shadow) < evidence_px) return -1.0;
  // Only crown pixels within 3 m of a shadow can count: the rest are skipped at one lookup each.
  const int reach = 2 * static_cast<int>(std::ceil(kCrownToShadowM[kDistances - 1] / maps.metres_per_px)) + 1;
  cv::dilate(shadow, maps.near_shadow, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(reach, reach)));
  const cv::Rect image(0, 0, shadow.cols, shadow.rows);
  long long counts[kDirections] = {};
  // Every other crown pixel of every other row: the counts are a statistic, and this is most of the rule's time.
  constexpr int kStride = 2;
  for (int y = 0; y < maps.hazard.rows; y += kStride) {
    const std::uint8_t* hz = maps.hazard.ptr<std::uint8_t>(y);
    const std::uint8_t* near = maps.near_shadow.ptr<std::uint8_t>(y);
    for (int x = 0; x < maps.hazard.cols; x += kStride) {
      if (!near[x] || hz[x] != static_cast<std::uint8_t>(Hazard::kCanopy)) continue;
      for (int k = 0; k < kDirections; ++k)
        for (const cv::Point& o : offsets[k]) {
          const cv::Point p(x + o.x, y + o.y);
          counts[k] += image.contains(p) && shadow.at<std::uint8_t>(p) != 0;
        }
    }
  }
  // The mean resultant of the counts as vectors (circular statistics): its angle is the direction,
  // its length over the total count how much the counts favour it (0 for shadows all round, 1 for
  // one direction only), and its length alone the evidence, in (pixel, distance) pairs.
  cv::Vec2d sum(0, 0);
  double total = 0.0;
  for (int k = 0; k < kDirections; ++k) {
    sum += unit[k] * static_cast<double>(counts[k]);
    total += counts[k];
  }
  const double resultant = cv::norm(sum);
  const bool clear = total > 0.0 && resultant / total >= params.shadow_direction_min &&
                     resultant * kStride * kStride >= evidence_px * kDistances;
  if (!clear) return -1.0;
  const double deg = std::atan2(sum[1], sum[0]) * 180.0 / CV_PI;
  return deg < 0.0 ? deg + 360.0 : deg;
}

// Cast shadow (not vegetation: a shaded lawn casts nothing; not canopy) and, when the scene shows
// which way shadows fall, the 1 m mean colour that walks from zones compare against.
void findCastShadows(const CueParams& params, int side1, CueMaps& maps) {
  const float dark = static_cast<float>(params.cast_shadow_ratio * maps.median_luminance);
  const float vegetation_min = static_cast<float>(params.vegetation_min);
  maps.cast_shadow.create(maps.hazard.size(), CV_8UC1);
  for (int y = 0; y < maps.hazard.rows; ++y) {
    const float* lum = maps.mean1.ptr<float>(y);
    const float* veg = maps.vegetation_mean.ptr<float>(y);
    const std::uint8_t* hz = maps.hazard.ptr<std::uint8_t>(y);
    std::uint8_t* out = maps.cast_shadow.ptr<std::uint8_t>(y);
    for (int x = 0; x < maps.hazard.cols; ++x)
      out[x] = lum[x] < dark && veg[x] <= vegetation_min && hz[x] != static_cast<std::uint8_t>(Hazard::kCanopy);
  }
  maps.shadow_direction_deg = shadowDirectionDeg(params, maps);
  if (maps.shadow_direction_deg >= 0.0) cv::blur(maps.small, maps.colour1, cv::Size(side1, side1), cv::Point(-1, -1), cv::BORDER_REFLECT);
}

int oddSide(double metres, double metres_per_px) { return std::max(3, static_cast<int>(std::lround(metres / metres_per_px)) | 1); }

}  // namespace

Bands guessBands(const cv::Mat& bgr) {
  long long green = 0, red = 0, coloured = 0, n = 0;
  constexpr int kMargin = 8;  // grey levels a channel must lead by
  // A monochrome or thermal camera gives equal bands (JPEG chroma rounding: a level or two); a
  // colour camera over grey concrete, asphalt or snow still differs by more somewhere.
  constexpr int kGrayMargin = 2;
  for (int r = 0; r < bgr.rows; r += 8) {  // an 8-pixel grid: 14,400 samples of a 1280x720 frame
    const cv::Vec3b* p = bgr.ptr<cv::Vec3b>(r);
    for (int c = 0; c < bgr.cols; c += 8, ++n) {
      const int b = p[c][0], g = p[c][1], rd = p[c][2];
      green += g > rd + kMargin && g > b + kMargin;
      red += rd > g + kMargin && rd > b + kMargin;
      coloured += std::max({b, g, rd}) - std::min({b, g, rd}) > kGrayMargin;
    }
  }
  if (n > 0 && coloured < 0.005 * n) return Bands::kGray;  // under 0.5 % of the samples have any colour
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

  // Luminance (the mean of the three bands: band order does not matter for brightness ratios), the
  // vegetation index and vivid colour in one pass. Vegetation: the larger of excess green
  // (2g - r - b) / (r + g + b) and the green-red index (g - r) / (g + r) for true colour, NDVI
  // (nir - red) / (nir + red) for near-infrared false colour. Vivid: blue is the
  // largest band (hue 180-300 degrees) with HSV saturation (max - min) / max above the threshold and
  // not too dark for the saturation to mean anything; soil, grass, rock, asphalt and concrete are
  // never that colour. False-colour hues mean something else, so the rule is off there.
  maps.gray.create(maps.small.size(), CV_32FC1);
  maps.vegetation.create(maps.small.size(), CV_32FC1);
  maps.vivid.create(maps.small.size(), CV_32FC1);
  maps.paved.create(maps.small.size(), CV_8UC1);
  const bool false_colour = bands == Bands::kNirRedGreen;
  const bool no_colour = bands == Bands::kGray;  // no vegetation, pavement or vivid colour can be told
  const float vivid_saturation = static_cast<float>(params.vivid_saturation_min);
  const float paved_saturation = static_cast<float>(params.paved_saturation_max);
  const float vegetation_min = static_cast<float>(params.vegetation_min);
  constexpr float kVividMinValue = 64.0f;  // darker than a quarter of full scale, saturation is noise
  for (int r = 0; r < maps.small.rows; ++r) {
    const cv::Vec3b* px = maps.small.ptr<cv::Vec3b>(r);
    float* lum = maps.gray.ptr<float>(r);
    float* veg = maps.vegetation.ptr<float>(r);
    float* viv = maps.vivid.ptr<float>(r);
    std::uint8_t* paved = maps.paved.ptr<std::uint8_t>(r);
    for (int c = 0; c < maps.small.cols; ++c) {
      const float b = px[c][0], g = px[c][1], rd = px[c][2];
      lum[c] = (b + g + rd) * (1.0f / 3.0f);
      if (no_colour) {
        veg[c] = -1.0f;
        viv[c] = 0.0f;
        paved[c] = 0;
        continue;
      }
      // True colour: the larger of excess green and the green-red index (g - r) / (g + r). Haze and
      // skylight tint shaded crowns blue, which pulls excess green below zero while green still
      // leads red; blue does not enter the green-red index.
      veg[c] = false_colour ? (rd - g) / (rd + g + 1.0f)
                            : std::max((2.0f * g - rd - b) / (b + g + rd + 1.0f), (g - rd) / (g + rd + 1.0f));
      viv[c] = !false_colour && b >= g && b >= rd && b >= kVividMinValue && b - std::min(g, rd) > vivid_saturation * b;
      const float hi = std::max({b, g, rd}), lo = std::min({b, g, rd});
      paved[c] = veg[c] <= vegetation_min && hi - lo < paved_saturation * std::max(hi, 1.0f);
    }
  }
  const int side1 = oddSide(1.0, mpp), side3 = oddSide(3.0, mpp);
  cv::blur(maps.vegetation, maps.vegetation_mean, cv::Size(side1, side1), cv::Point(-1, -1), cv::BORDER_REFLECT);
  cv::blur(maps.vivid, maps.vivid_mean, cv::Size(side1, side1), cv::Point(-1, -1), cv::BORDER_REFLECT);
  localStd(maps.gray, side1, maps.mean1, maps.sq1, maps.texture1);
  // Contrast of the 1 m mean over 3 m: crowns and the gaps between them.
  localStd(maps.mean1, side3, maps.mean3, maps.sq3, maps.crown);

  maps.median_luminance = std::max(1.0, median(maps.mean1, 256.0));
  maps.median_texture = std::max(0.5, median(maps.texture1, 128.0));
  const float canopy_contrast = static_cast<float>(params.canopy_contrast_min);
  const float deep_shadow = static_cast<float>(params.deep_shadow_ratio * maps.median_luminance);
  const float dark = static_cast<float>(params.dark_ratio * maps.median_luminance);
  const float featureless = static_cast<float>(params.featureless_ratio * maps.median_texture);
  const float bright = static_cast<float>(params.bright_ratio * maps.median_luminance);

  maps.hazard.create(maps.gray.size(), CV_8UC1);
  for (int r = 0; r < maps.gray.rows; ++r) {
    const float* veg = maps.vegetation_mean.ptr<float>(r);
    const float* lum = maps.mean1.ptr<float>(r);
    const float* tex = maps.texture1.ptr<float>(r);
    const float* crn = maps.crown.ptr<float>(r);
    const float* lum3 = maps.mean3.ptr<float>(r);
    const float* viv = maps.vivid_mean.ptr<float>(r);
    std::uint8_t* out = maps.hazard.ptr<std::uint8_t>(r);
    for (int c = 0; c < maps.gray.cols; ++c) {
      Hazard h = Hazard::kNone;
      // Crown-scale contrast relative to the local brightness: sunlit crowns beside their own shade.
      if (veg[c] > vegetation_min && crn[c] > canopy_contrast * std::max(lum3[c], 8.0f)) h = Hazard::kCanopy;
      else if (lum[c] < deep_shadow) h = Hazard::kDeepShadow;
      else if (lum[c] < dark && tex[c] < featureless) h = Hazard::kDarkFeatureless;
      // Ground (soil, grass, asphalt, concrete) reflects a fifth to a third of the light; a smooth
      // surface far brighter than the scene is mostly white roofing, tarp, a vehicle or glare.
      else if (lum[c] > bright && tex[c] < featureless) h = Hazard::kBrightFeatureless;
      else if (viv[c] > 0.5f) h = Hazard::kVividColour;  // most of the 1 m around the pixel is vivid
      out[c] = static_cast<std::uint8_t>(h);
    }
  }
  // Before the specks are dropped: a crown's shadow is often narrower than min_region_m.
  maps.shadow_direction_deg = -1.0;
  if (params.cast_shadow_ratio > 0.0) findCastShadows(params, side1, maps);

  // Pavement over 1 m (single grey pixels in grass are no path), then the objects lying on it.
  maps.paved.convertTo(maps.paved_mean, CV_32FC1);
  cv::blur(maps.paved_mean, maps.paved_mean, cv::Size(side1, side1), cv::Point(-1, -1), cv::BORDER_REFLECT);
  cv::compare(maps.paved_mean, 0.5, maps.paved, cv::CMP_GT);
  maps.paved &= 1;
  maps.paved.setTo(0, maps.hazard);
  if (params.object_on_pavement_max_m2 > 0.0 && cv::countNonZero(maps.paved) > 0)
    markObjectsOnPavement(params.object_on_pavement_max_m2 / (mpp * mpp), side1, maps);

  // Drop specks narrower than min_region_m: a single dark pixel is no pond.
  const int open_side = oddSide(params.min_region_m, mpp);
  cv::compare(maps.hazard, 0, maps.any_hazard, cv::CMP_GT);
  cv::morphologyEx(maps.any_hazard, maps.any_hazard, cv::MORPH_OPEN,
                   cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(open_side, open_side)));
  cv::bitwise_not(maps.any_hazard, maps.free_mask);
  maps.hazard.setTo(0, maps.free_mask);
  maps.paved.setTo(0, maps.any_hazard);
}

double hazardDistanceM(const CueMaps& maps, int u, int v, double max_m, Hazard* nearest) {
  // Square rings of growing Chebyshev radius k: every pixel on ring k is at least k away, so the
  // search stops once k * k exceeds the best squared distance found.
  const int max_px = static_cast<int>(std::ceil(max_m / maps.metres_per_px)) + 1;
  long long best_d2 = std::numeric_limits<long long>::max();
  std::uint8_t best_class = 0;
  for (long long k = 0; k <= max_px && k * k <= best_d2; ++k) {
    for (long long y = std::max<long long>(0, v - k); y <= std::min<long long>(maps.hazard.rows - 1, v + k); ++y) {
      const std::uint8_t* row = maps.hazard.ptr<std::uint8_t>(static_cast<int>(y));
      const bool full_row = y == v - k || y == v + k;
      const long long step = full_row || k == 0 ? 1 : 2 * k;  // inner rows: only the ring's two sides
      for (long long x = u - k; x <= u + k; x += step) {
        if (x < 0 || x >= maps.hazard.cols || !row[x]) continue;
        const long long d2 = (x - u) * (x - u) + (y - v) * (y - v);
        if (d2 < best_d2) best_d2 = d2, best_class = row[x];
      }
    }
  }
  if (nearest) *nearest = static_cast<Hazard>(best_class);
  if (best_d2 == std::numeric_limits<long long>::max()) return std::numeric_limits<double>::infinity();
  // Rounded as cv::distanceTransform (float pixels) and its float conversion to metres were.
  return std::sqrt(static_cast<float>(best_d2)) * static_cast<float>(maps.metres_per_px);
}

namespace {

// Calls f(x, y) for every pixel of a `size` image whose centre lies in the disc of `radius_px` around
// (u, v) (searched over the rounded centre +- floor(radius)).
template <class F>
void forEachInDisc(cv::Size size, double u, double v, double radius_px, F&& f) {
  const int r = static_cast<int>(std::floor(radius_px));
  const int u0 = static_cast<int>(std::lround(u)), v0 = static_cast<int>(std::lround(v));
  for (int y = std::max(0, v0 - r); y <= std::min(size.height - 1, v0 + r); ++y)
    for (int x = std::max(0, u0 - r); x <= std::min(size.width - 1, u0 + r); ++x)
      if ((x - u) * (x - u) + (y - v) * (y - v) <= radius_px * radius_px) f(x, y);
}

}  // namespace

double pavedShare(const CueMaps& maps, double u, double v, double radius_px) {
  long long inside = 0, paved = 0;
  forEachInDisc(maps.paved.size(), u, v, radius_px, [&](int x, int y) {
    ++inside;
    paved += maps.paved.at<std::uint8_t>(y, x);
  });
  return inside > 0 ? static_cast<double>(paved) / inside : 0.0;
}

ShadowContacts shadowContacts(const CueMaps& maps, const CueParams& params, double u, double v, double radius_px) {
  ShadowContacts contacts;
  if (maps.shadow_direction_deg < 0.0) return contacts;
  // The zone's surface: the mean 1 m colour over its disc.
  cv::Vec3d sum(0, 0, 0);
  double vegetation_sum = 0.0;
  int inside = 0;
  forEachInDisc(maps.colour1.size(), u, v, radius_px, [&](int x, int y) {
    sum += cv::Vec3d(maps.colour1.at<cv::Vec3b>(y, x));
    vegetation_sum += maps.vegetation_mean.at<float>(y, x);
    ++inside;
  });
  // A lawn or a field is ground (crowns are the canopy rule's), and its walks may cross a hedge or a
  // fence of its own colour into that hedge's shadow.
  if (inside == 0 || vegetation_sum / inside > params.caster_vegetation_max) return contacts;
  const cv::Vec3d surface = sum / inside;

  const double a = maps.shadow_direction_deg * CV_PI / 180.0;
  const double dx = std::cos(a), dy = std::sin(a);
  const double max_steps = params.caster_walk_max_m / maps.metres_per_px;
  // A roof's rim or gutter before its shadow, widened by the 1 m mean; narrower than a car (1.8 m).
  constexpr double kOffSurfaceMaxM = 1.0;
  const int off_surface_max = static_cast<int>(kOffSurfaceMaxM / maps.metres_per_px);
  const cv::Rect image(0, 0, maps.cast_shadow.cols, maps.cast_shadow.rows);
  // One-pixel steps from (x0, y0) along (sx, sy): true at a shadow, false at the border, past the
  // longest walk or after too many consecutive pixels off the zone's surface.
  const auto reachesShadow = [&](double x0, double y0, double sx, double sy) {
    int off_surface = 0;
    for (int t = 1; t <= max_steps; ++t) {
      const cv::Point p(static_cast<int>(std::lround(x0 + sx * t)), static_cast<int>(std::lround(y0 + sy * t)));
      if (!image.contains(p)) return false;
      if (maps.cast_shadow.at<std::uint8_t>(p)) return true;
      const cv::Vec3b c = maps.colour1.at<cv::Vec3b>(p);
      const double diff = std::max({std::abs(c[0] - surface[0]), std::abs(c[1] - surface[1]), std::abs(c[2] - surface[2])});
      off_surface = diff > params.same_surface_tolerance ? off_surface + 1 : 0;
      if (off_surface > off_surface_max) return false;
    }
    return false;
  };
  for (const double across : {-0.6, -0.3, 0.0, 0.3, 0.6}) {  // parallel walks across the disc
    const double x0 = u - dy * across * radius_px, y0 = v + dx * across * radius_px;
    ++contacts.walks;
    contacts.shadow_side += reachesShadow(x0, y0, dx, dy);
    contacts.sun_side += reachesShadow(x0, y0, -dx, -dy);
  }
  return contacts;
}

}  // namespace safeland::terrain
