// Metrics of `safeland compare` on ground-truth masks with known geometry.
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "compare_metrics.hpp"

using namespace safeland;
using namespace safeland::compare;

namespace {

GroundTruth makeTruth(const cv::Mat& mask, double metres_per_px) {
  GroundTruth t;
  t.valid = true;
  t.free_mask = mask;
  t.metres_per_px = metres_per_px;
  t.height_m = 20.0;
  return t;
}

LandingZone zone(double u, double v, double radius_px, double metres_per_px) {
  LandingZone z;
  z.center_px = {u, v};
  z.radius_px = radius_px;
  z.diameter_m = 2 * radius_px * metres_per_px;
  z.area_m2 = M_PI * z.diameter_m * z.diameter_m / 4;
  return z;
}

}  // namespace

TEST(CompareMetrics, FreeRadiusIsTheDistanceToTheNearestObstacleOrBorder) {
  cv::Mat mask(200, 200, CV_8UC1, cv::Scalar(255));
  mask.at<unsigned char>(50, 50) = 0;
  TruthAnalysis a;
  ASSERT_TRUE(a.analyse(makeTruth(mask, 0.1), 3.0).isOk());
  // 30 px right of the obstacle pixel: its centre is 30 px away, its edge 29.5 px.
  EXPECT_NEAR(a.freeRadiusPx({80, 50}), 29.5, 1e-3);
  // Near the left border: the first pixel outside the image (x = -1) is 11 px away.
  EXPECT_NEAR(a.freeRadiusPx({10, 150}), 10.5, 1e-3);
  EXPECT_EQ(a.freeRadiusPx({50, 50}), 0.0);
  EXPECT_EQ(a.freeRadiusPx({-5, 50}), 0.0);
  EXPECT_EQ(a.freeRadiusPx({500, 50}), 0.0);
}

TEST(CompareMetrics, RegionsOfAStripAreThreeTouchingMaximalCircles) {
  // 300 x 100 px all free: the largest inscribed circles have radius 49.5 px (half the height minus
  // half a pixel); three fit side by side without overlap. At 0.1 m/px each is 77 m^2; with a
  // 50 m^2 minimum the smaller circles in the gaps (< 20 px radius, < 13 m^2) do not count.
  cv::Mat mask(100, 300, CV_8UC1, cv::Scalar(255));
  TruthAnalysis a;
  ASSERT_TRUE(a.analyse(makeTruth(mask, 0.1), 50.0).isOk());
  ASSERT_EQ(a.regions().size(), 3u);
  for (const auto& r : a.regions()) {
    EXPECT_NEAR(r.radius_px, 49.5, 1e-3);
    EXPECT_NEAR(r.area_m2, M_PI * 4.95 * 4.95, 1e-2);
  }
  for (std::size_t i = 0; i < 3; ++i)
    for (std::size_t k = i + 1; k < 3; ++k) {
      const auto& p = a.regions()[i];
      const auto& q = a.regions()[k];
      EXPECT_GE(std::hypot(p.center_px.x - q.center_px.x, p.center_px.y - q.center_px.y), p.radius_px + q.radius_px - 1e-6);
    }
}

TEST(CompareMetrics, RegionsAreFreeDisjointAndLeaveNoRoomForAnother) {
  // Obstacles of several shapes; brute force checks of the greedy decomposition.
  cv::Mat mask(90, 140, CV_8UC1, cv::Scalar(255));
  cv::rectangle(mask, cv::Rect(30, 10, 20, 40), cv::Scalar(0), cv::FILLED);
  cv::circle(mask, {100, 60}, 12, cv::Scalar(0), cv::FILLED);
  cv::line(mask, {0, 75}, {70, 85}, cv::Scalar(0), 3);
  const double mpp = 0.1, min_m2 = 1.0;  // radius of at least 5.64 px
  const double r_min = std::sqrt(min_m2 / M_PI) / mpp;
  TruthAnalysis a;
  ASSERT_TRUE(a.analyse(makeTruth(mask, mpp), min_m2).isOk());
  ASSERT_GE(a.regions().size(), 4u);
  for (const auto& r : a.regions()) {
    EXPECT_GE(r.area_m2, min_m2);
    EXPECT_NEAR(r.area_m2, M_PI * std::pow(r.radius_px * mpp, 2), 1e-9);
  }
  for (std::size_t i = 0; i < a.regions().size(); ++i)
    for (std::size_t k = i + 1; k < a.regions().size(); ++k) {
      const auto& p = a.regions()[i];
      const auto& q = a.regions()[k];
      EXPECT_GE(std::hypot(p.center_px.x - q.center_px.x, p.center_px.y - q.center_px.y), p.radius_px + q.radius_px - 1e-4);
    }
  for (int y = 0; y < mask.rows; ++y)
    for (int x = 0; x < mask.cols; ++x) {
      // Every pixel whose centre lies inside a region (minus the half-pixel edge) is free.
      for (const auto& r : a.regions())
        if (std::hypot(x - r.center_px.x, y - r.center_px.y) <= r.radius_px - 0.5) {
          EXPECT_EQ(mask.at<unsigned char>(y, x), 255) << "region at (" << r.center_px.x << "," << r.center_px.y << ") covers obstacle pixel " << x << "," << y;
        }
      // Maximality: no pixel has room for one more region of the minimum size.
      double room = a.freeRadiusPx({double(x), double(y)});
      for (const auto& r : a.regions()) room = std::min(room, std::hypot(x - r.center_px.x, y - r.center_px.y) - r.radius_px);
      EXPECT_LT(room, r_min + 1e-6) << "room for another region at " << x << "," << y;
    }
}

TEST(CompareMetrics, PrecisionIsTheFreeShareOfTheZoneUnion) {
  cv::Mat mask(200, 200, CV_8UC1, cv::Scalar(0));
  mask(cv::Rect(0, 0, 100, 200)).setTo(255);  // left half free
  const double mpp = 0.05;
  TruthAnalysis a;
  ASSERT_TRUE(a.analyse(makeTruth(mask, mpp), 3.0).isOk());
  ZoneScorer scorer;
  FrameScore s;

  // A disc centred on the boundary (between pixel columns 99 and 100) is half free.
  scorer.score(a, {zone(99.5, 100, 40, mpp)}, s);
  EXPECT_NEAR(s.precision(), 0.5, 0.01);
  EXPECT_NEAR(static_cast<double>(s.zone_px), M_PI * 40 * 40, 0.01 * M_PI * 40 * 40);  // exact rasterisation
  ASSERT_EQ(s.outcomes.size(), 1u);
  EXPECT_NEAR(s.outcomes[0].free_fraction, 0.5, 0.01);

  // The same zone twice: the union counts its area once.
  FrameScore twice;
  scorer.score(a, {zone(99.5, 100, 40, mpp), zone(99.5, 100, 40, mpp)}, twice);
  EXPECT_EQ(twice.zone_px, s.zone_px);
  EXPECT_EQ(twice.zone_free_px, s.zone_free_px);

  // Add a disjoint, fully free zone of the same size: (0.5 A + A) / 2A = 0.75.
  FrameScore two;
  scorer.score(a, {zone(99.5, 100, 40, mpp), zone(45, 45, 40, mpp)}, two);
  EXPECT_NEAR(two.precision(), 0.75, 0.01);
  EXPECT_DOUBLE_EQ(two.outcomes[1].free_fraction, 1.0);

  // No zones: precision undefined.
  FrameScore none;
  scorer.score(a, {}, none);
  EXPECT_TRUE(std::isnan(none.precision()));
}

TEST(CompareMetrics, ZonePartsBeyondTheImageAreNotFree) {
  cv::Mat mask(200, 200, CV_8UC1, cv::Scalar(255));
  TruthAnalysis a;
  ASSERT_TRUE(a.analyse(makeTruth(mask, 0.05), 3.0).isOk());
  ZoneScorer scorer;
  FrameScore s;
  scorer.score(a, {zone(10, 100, 30, 0.05)}, s);
  // The part left of x = -0.5 is a circular segment at 10.5 px from the centre.
  const double r = 30, d = 10.5;
  const double outside = r * r * std::acos(d / r) - d * std::sqrt(r * r - d * d);
  EXPECT_NEAR(s.outcomes[0].free_fraction, 1.0 - outside / (M_PI * r * r), 0.02);
  EXPECT_DOUBLE_EQ(s.precision(), 1.0);  // precision counts only what is inside the image
}

TEST(CompareMetrics, RecallCountsRegionsContainingAZoneCentre) {
  // Two free 100 x 100 squares in an obstacle field: one region each (r = 49.5 px = 2.475 m,
  // 19.2 m^2); the corner gaps hold circles under 9 px (< 0.6 m^2), below the 3 m^2 minimum.
  cv::Mat mask(120, 260, CV_8UC1, cv::Scalar(0));
  mask(cv::Rect(10, 10, 100, 100)).setTo(255);
  mask(cv::Rect(150, 10, 100, 100)).setTo(255);
  const double mpp = 0.05;
  TruthAnalysis a;
  ASSERT_TRUE(a.analyse(makeTruth(mask, mpp), 3.0).isOk());
  ASSERT_EQ(a.regions().size(), 2u);
  ZoneScorer scorer;
  FrameScore s;
  // One zone in the left square (off centre, still inside the region), one on the obstacle between.
  scorer.score(a, {zone(40, 70, 10, mpp), zone(130, 60, 8, mpp)}, s);
  EXPECT_EQ(s.regions, 2);
  EXPECT_EQ(s.regions_recalled, 1);
  EXPECT_DOUBLE_EQ(s.recall(), 0.5);
  EXPECT_NEAR(s.recalled_area_m2 / s.region_area_m2, 0.5, 1e-9);
  // A centre just outside the region's circle (in the square's corner) does not recall it.
  FrameScore corner;
  scorer.score(a, {zone(14, 14, 3, mpp)}, corner);
  EXPECT_EQ(corner.regions_recalled, 0);
}

TEST(CompareMetrics, SizeErrorAgainstTheFreeDiameterAtTheZoneCentre) {
  // A free disc: the pixels whose centres lie within 60 px of (100, 100). Its free diameter at the
  // centre is 6.0 m at 0.05 m/px, within one pixel (0.05 m): a pixel disc's edge is jagged by
  // half a pixel.
  cv::Mat mask(200, 200, CV_8UC1, cv::Scalar(0));
  for (int y = 0; y < 200; ++y)
    for (int x = 0; x < 200; ++x)
      if ((x - 100) * (x - 100) + (y - 100) * (y - 100) <= 60 * 60) mask.at<unsigned char>(y, x) = 255;
  const double mpp = 0.05;
  TruthAnalysis a;
  ASSERT_TRUE(a.analyse(makeTruth(mask, mpp), 3.0).isOk());
  ZoneScorer scorer;
  FrameScore s;
  LandingZone smaller = zone(100, 100, 54, mpp);  // 5.4 m: keeps a margin
  LandingZone on_obstacle = zone(5, 5, 4, mpp);
  scorer.score(a, {smaller, on_obstacle}, s);
  ASSERT_EQ(s.outcomes.size(), 2u);
  EXPECT_NEAR(s.outcomes[0].gt_diameter_m, 6.0, mpp);
  EXPECT_NEAR(s.outcomes[0].gt_area_m2, M_PI * std::pow(s.outcomes[0].gt_diameter_m / 2, 2), 1e-9);
  EXPECT_EQ(s.outcomes[1].gt_diameter_m, 0.0);

  DetectorAccumulator acc;
  acc.add(2.0, false, &s);
  const DetectorSummary sum = acc.summary();
  EXPECT_EQ(sum.sized_zones, 1);
  EXPECT_EQ(sum.zones_on_obstacle, 1);
  const double gt = s.outcomes[0].gt_diameter_m;
  EXPECT_NEAR(sum.diameter_error_mean_pct, 100 * (gt - 5.4) / gt, 1e-9);
  EXPECT_NEAR(sum.diameter_error_mean_pct, 100 * 0.6 / 6.0, 1.0);  // 10 % within the one-pixel uncertainty
  EXPECT_NEAR(sum.diameter_bias_m, 5.4 - gt, 1e-9);
  EXPECT_NEAR(sum.area_error_mean_pct, 100 * (1 - std::pow(5.4 / gt, 2)), 1e-6);
  EXPECT_DOUBLE_EQ(sum.clean_zone_rate, 0.5);  // the zone on the obstacle is not clean
}

TEST(CompareMetrics, QuantilesInterpolateBetweenRanks) {
  std::vector<double> v;
  for (int i = 100; i >= 1; --i) v.push_back(i);
  EXPECT_DOUBLE_EQ(quantile(v, 0.5), 50.5);
  EXPECT_NEAR(quantile(v, 0.99), 99.01, 1e-9);
  EXPECT_DOUBLE_EQ(quantile(v, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(quantile(v, 1.0), 100.0);
  EXPECT_TRUE(std::isnan(quantile({}, 0.5)));
  EXPECT_DOUBLE_EQ(quantile({3.0, std::nan(""), 1.0}, 0.5), 2.0);  // NaN (no timing) ignored
}

TEST(CompareMetrics, AccumulatorMicroAveragesOverFrames) {
  cv::Mat mask(200, 200, CV_8UC1, cv::Scalar(0));
  mask(cv::Rect(0, 0, 100, 200)).setTo(255);
  TruthAnalysis a;
  ASSERT_TRUE(a.analyse(makeTruth(mask, 0.05), 3.0).isOk());
  ZoneScorer scorer;
  DetectorAccumulator acc;
  FrameScore s;
  scorer.score(a, {zone(45, 45, 40, 0.05)}, s);  // all free
  acc.add(1.0, false, &s);
  const long long px1 = s.zone_px;
  scorer.score(a, {zone(150, 100, 20, 0.05)}, s);  // all obstacle, a quarter of the area
  acc.add(3.0, false, &s);
  const long long px2 = s.zone_px;
  acc.add(10.0, true, nullptr);  // a failed frame: latency only
  const DetectorSummary sum = acc.summary();
  EXPECT_EQ(sum.frames, 3);
  EXPECT_EQ(sum.failures, 1);
  EXPECT_EQ(sum.scored_frames, 2);
  EXPECT_EQ(sum.zones, 2);
  EXPECT_NEAR(sum.precision, static_cast<double>(px1) / (px1 + px2), 1e-12);  // ~0.8, not the frame mean 0.5
  EXPECT_DOUBLE_EQ(sum.latency_median_ms, 3.0);
  EXPECT_DOUBLE_EQ(sum.latency_max_ms, 10.0);
}

TEST(CompareMetrics, RejectsUnusableTruth) {
  TruthAnalysis a;
  GroundTruth t;
  EXPECT_EQ(a.analyse(t, 3.0).code(), Status::Code::kInvalidInput);
  t = makeTruth(cv::Mat(10, 10, CV_8UC1, cv::Scalar(255)), std::nan(""));
  EXPECT_EQ(a.analyse(t, 3.0).code(), Status::Code::kInvalidInput);
  t = makeTruth(cv::Mat(10, 10, CV_32FC1, cv::Scalar(1)), 0.1);
  EXPECT_EQ(a.analyse(t, 3.0).code(), Status::Code::kInvalidInput);
}

TEST(CompareMetrics, BrokenZonesAreScoredAsUnusableNotCrashes) {
  cv::Mat mask(100, 100, CV_8UC1, cv::Scalar(255));
  TruthAnalysis a;
  ASSERT_TRUE(a.analyse(makeTruth(mask, 0.05), 3.0).isOk());
  ZoneScorer scorer;
  FrameScore s;
  LandingZone nan_centre = zone(std::nan(""), 50, 10, 0.05);
  LandingZone nan_size = zone(50, 50, 10, 0.05);
  nan_size.diameter_m = std::nan("");
  LandingZone zero_radius = zone(50, 50, 0, 0.05);
  scorer.score(a, {nan_centre, nan_size, zero_radius}, s);
  EXPECT_EQ(s.zones, 3);
  EXPECT_EQ(s.outcomes[0].free_fraction, 0.0);
  EXPECT_EQ(s.outcomes[0].gt_diameter_m, 0.0);
  DetectorAccumulator acc;
  acc.add(1.0, false, &s);
  const DetectorSummary sum = acc.summary();
  EXPECT_EQ(sum.zones_on_obstacle, 2);  // the NaN centre and the NaN size
  EXPECT_EQ(sum.sized_zones, 1);        // the zero-radius zone at a free centre
  EXPECT_TRUE(std::isfinite(sum.diameter_error_mean_pct));
}
