#include "compare_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace safeland::compare {

namespace {
constexpr std::size_t kMaxRegions = 2000;

double circleAreaM2(double radius_px, double metres_per_px) {
  const double r_m = radius_px * metres_per_px;
  return M_PI * r_m * r_m;
}
}  // namespace

Status TruthAnalysis::analyse(const GroundTruth& truth, double min_region_m2) {
  regions_.clear();
  free_pixels_ = 0;
  if (truth.free_mask.empty()) return Status::invalidInput("ground truth has no free mask");
  if (truth.free_mask.type() != CV_8UC1) return Status::invalidInput("ground-truth free mask is not CV_8UC1");
  if (!(truth.metres_per_px > 0.0) || !std::isfinite(truth.metres_per_px))
    return Status::invalidInput("ground truth has no valid metres_per_px");
  free_ = truth.free_mask;
  metres_per_px_ = truth.metres_per_px;
  free_pixels_ = cv::countNonZero(free_);

  // One non-free pixel around the image: the border bounds free space.
  cv::copyMakeBorder(free_, padded_, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::distanceTransform(padded_, dist_, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);

  // avail = free radius (distance - 0.5 px); picking a circle (c, r) lowers avail(q) to |q - c| - r
  // so that later circles do not overlap it. Beyond 2r from c nothing changes, because later
  // circles are no larger than r (greedy, largest first).
  const cv::Mat inner = dist_(cv::Rect(1, 1, free_.cols, free_.rows));
  cv::subtract(inner, cv::Scalar(0.5), avail_);
  cv::max(avail_, 0.0, avail_);
  while (regions_.size() < kMaxRegions) {
    double r_max = 0.0;
    cv::Point c;
    cv::minMaxLoc(avail_, nullptr, &r_max, nullptr, &c);
    const double area = circleAreaM2(r_max, metres_per_px_);
    if (r_max <= 0.0 || area < min_region_m2) break;
    regions_.push_back({{static_cast<double>(c.x), static_cast<double>(c.y)}, r_max, area});
    const int reach = static_cast<int>(std::ceil(2.0 * r_max)) + 1;
    const int x0 = std::max(0, c.x - reach), x1 = std::min(avail_.cols - 1, c.x + reach);
    const int y0 = std::max(0, c.y - reach), y1 = std::min(avail_.rows - 1, c.y + reach);
    for (int y = y0; y <= y1; ++y) {
      float* row = avail_.ptr<float>(y);
      const double dy = y - c.y;
      for (int x = x0; x <= x1; ++x) {
        const double dx = x - c.x;
        const double left = std::sqrt(dx * dx + dy * dy) - r_max;
        if (left < row[x]) row[x] = static_cast<float>(std::max(0.0, left));
      }
    }
  }
  return Status::ok();
}

double TruthAnalysis::freeRadiusPx(Vec2 p) const {
  if (!std::isfinite(p.x) || !std::isfinite(p.y)) return 0.0;
  const int x = static_cast<int>(std::lround(p.x)), y = static_cast<int>(std::lround(p.y));
  if (dist_.empty() || x < 0 || y < 0 || x >= free_.cols || y >= free_.rows) return 0.0;
  return std::max(0.0, static_cast<double>(dist_.at<float>(y + 1, x + 1)) - 0.5);
}

void FrameScore::clear() {
  zones = 0;
  zone_px = zone_free_px = 0;
  regions = regions_recalled = 0;
  region_area_m2 = recalled_area_m2 = 0.0;
  outcomes.clear();
}

/// Calls fn(y, x_first, x_last) for each pixel row of the disc: the pixels whose centres lie
/// within `radius` of `c` (exact, unlike cv::circle, whose filled discs come out about half a
/// pixel larger in radius).
template <typename Fn>
void forEachDiscRow(Vec2 c, double radius, Fn fn) {
  const int y0 = static_cast<int>(std::ceil(c.y - radius)), y1 = static_cast<int>(std::floor(c.y + radius));
  for (int y = y0; y <= y1; ++y) {
    const double dy = y - c.y;
    const double half = std::sqrt(std::max(0.0, radius * radius - dy * dy));
    const int x0 = static_cast<int>(std::ceil(c.x - half)), x1 = static_cast<int>(std::floor(c.x + half));
    if (x1 >= x0) fn(y, x0, x1);
  }
}

void ZoneScorer::score(const TruthAnalysis& truth, const ZoneList& zones, FrameScore& out) {
  out.clear();
  const cv::Mat& free = truth.freeMask();
  const double mpp = truth.metresPerPx();
  out.zones = static_cast<int>(zones.size());
  auto usable = [](const LandingZone& z) {
    return z.radius_px > 0.0 && std::isfinite(z.radius_px) && std::isfinite(z.center_px.x) && std::isfinite(z.center_px.y);
  };

  // Precision: the union of the discs, so that overlapping zones do not count twice.
  union_.create(free.size(), CV_8UC1);
  union_.setTo(cv::Scalar(0));
  for (const auto& z : zones) {
    if (!usable(z)) continue;
    forEachDiscRow(z.center_px, z.radius_px, [&](int y, int x0, int x1) {
      if (y < 0 || y >= union_.rows) return;
      x0 = std::max(x0, 0), x1 = std::min(x1, union_.cols - 1);
      if (x1 >= x0) std::fill(union_.ptr<unsigned char>(y) + x0, union_.ptr<unsigned char>(y) + x1 + 1, 255);
    });
  }
  out.zone_px = cv::countNonZero(union_);
  cv::bitwise_and(union_, free, union_);
  out.zone_free_px = cv::countNonZero(union_);

  // Per zone: free share of its own disc (pixels beyond the image are not known free) and size.
  for (const auto& z : zones) {
    ZoneOutcome o;
    o.diameter_m = z.diameter_m;
    o.area_m2 = z.area_m2;
    if (usable(z)) {
      long long total = 0, free_px = 0;
      forEachDiscRow(z.center_px, z.radius_px, [&](int y, int x0, int x1) {
        total += x1 - x0 + 1;
        if (y < 0 || y >= free.rows) return;
        const unsigned char* f = free.ptr<unsigned char>(y);
        for (int x = std::max(x0, 0); x <= std::min(x1, free.cols - 1); ++x) free_px += f[x] ? 1 : 0;
      });
      o.free_fraction = total > 0 ? static_cast<double>(free_px) / total : 0.0;
    }
    const double r_gt = truth.freeRadiusPx(z.center_px);
    o.gt_diameter_m = 2.0 * r_gt * mpp;
    o.gt_area_m2 = circleAreaM2(r_gt, mpp);
    out.outcomes.push_back(o);
  }

  // Recall: a region counts when some zone centre lies inside it.
  for (const auto& region : truth.regions()) {
    ++out.regions;
    out.region_area_m2 += region.area_m2;
    const bool hit = std::any_of(zones.begin(), zones.end(), [&](const LandingZone& z) {
      return std::hypot(z.center_px.x - region.center_px.x, z.center_px.y - region.center_px.y) <= region.radius_px;
    });
    if (hit) {
      ++out.regions_recalled;
      out.recalled_area_m2 += region.area_m2;
    }
  }
}

double quantile(std::vector<double> values, double q) {
  values.erase(std::remove_if(values.begin(), values.end(), [](double v) { return !std::isfinite(v); }), values.end());
  if (values.empty()) return kNaN;
  std::sort(values.begin(), values.end());
  const double pos = std::clamp(q, 0.0, 1.0) * (values.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(values.size() - 1, lo + 1);
  return values[lo] + (pos - lo) * (values[hi] - values[lo]);
}

void DetectorAccumulator::add(double latency_ms, bool failed, const FrameScore* score) {
  ++frames_;
  latencies_ms_.push_back(latency_ms);
  if (failed) ++failures_;
  if (!score) return;
  ++scored_frames_;
  zones_ += score->zones;
  zone_px_ += score->zone_px;
  zone_free_px_ += score->zone_free_px;
  regions_ += score->regions;
  recalled_ += score->regions_recalled;
  region_area_m2_ += score->region_area_m2;
  recalled_area_m2_ += score->recalled_area_m2;
  for (const auto& o : score->outcomes) {
    if (o.free_fraction >= kCleanFreeFraction) ++clean_zones_;
    if (!(o.gt_diameter_m > 0.0) || !std::isfinite(o.diameter_m) || !std::isfinite(o.area_m2)) {
      ++on_obstacle_;
      continue;
    }
    diameter_err_pct_.push_back(100.0 * std::abs(o.diameter_m - o.gt_diameter_m) / o.gt_diameter_m);
    area_err_pct_.push_back(100.0 * std::abs(o.area_m2 - o.gt_area_m2) / o.gt_area_m2);
    diameter_diff_m_.push_back(o.diameter_m - o.gt_diameter_m);
    diameters_.emplace_back(o.diameter_m, o.gt_diameter_m);
  }
}

DetectorSummary DetectorAccumulator::summary() const {
  auto mean = [](const std::vector<double>& v) {
    return v.empty() ? kNaN : std::accumulate(v.begin(), v.end(), 0.0) / v.size();
  };
  DetectorSummary s;
  s.frames = frames_;
  s.failures = failures_;
  s.scored_frames = scored_frames_;
  s.zones = zones_;
  if (scored_frames_ > 0) s.zones_per_frame = static_cast<double>(zones_) / scored_frames_;
  if (zone_px_ > 0) s.precision = static_cast<double>(zone_free_px_) / zone_px_;
  if (zones_ > 0) s.clean_zone_rate = static_cast<double>(clean_zones_) / zones_;
  s.regions = regions_;
  s.regions_recalled = recalled_;
  if (regions_ > 0) s.recall = static_cast<double>(recalled_) / regions_;
  if (region_area_m2_ > 0) s.recall_area = recalled_area_m2_ / region_area_m2_;
  s.sized_zones = static_cast<long long>(diameter_err_pct_.size());
  s.zones_on_obstacle = on_obstacle_;
  s.diameter_error_mean_pct = mean(diameter_err_pct_);
  s.diameter_error_median_pct = quantile(diameter_err_pct_, 0.5);
  s.diameter_bias_m = mean(diameter_diff_m_);
  s.area_error_mean_pct = mean(area_err_pct_);
  s.area_error_median_pct = quantile(area_err_pct_, 0.5);
  s.latency_median_ms = quantile(latencies_ms_, 0.5);
  s.latency_p99_ms = quantile(latencies_ms_, 0.99);
  s.latency_mean_ms = mean(latencies_ms_);
  if (!latencies_ms_.empty()) s.latency_max_ms = *std::max_element(latencies_ms_.begin(), latencies_ms_.end());
  return s;
}

}  // namespace safeland::compare
