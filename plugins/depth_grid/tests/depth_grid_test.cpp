// Tests of safeland.detector.depth_grid through the real plugin loader, on exact synthetic depth.
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include <safeland/depth_gaps.hpp>
#include <safeland/testing/stage_harness.hpp>

#include <safeland/test_scenes/depth_detector_checks.hpp>
#include <safeland/test_scenes/depth_scene.hpp>

namespace {

using safeland::DetectorStage;
using safeland::ZoneList;
using safeland::synth::DepthBox;
using safeland::synth::DepthScene;
using safeland::synth::boxDistance;
using safeland::synth::isFinite;
using safeland::testing::StageHarness;

std::shared_ptr<DetectorStage> makeDetector(const std::map<std::string, safeland::ParamValue>& p = {}) {
  return StageHarness::create<DetectorStage>("safeland.detector.depth_grid", p);
}



// 16 x 12 m of flat ground: the largest zone spans the short side of the footprint.
TEST(DepthGrid, FlatGroundGivesFootprintSizedZone) {
  DepthScene scene;  // 320x240, fx 200, 10 m: 16 x 12 m, 0.05 m/px
  auto det = makeDetector();
  ZoneList zones;
  ASSERT_TRUE(det->detect(scene.frame(), zones).isOk());
  ASSERT_FALSE(zones.empty());
  // The grid covers the footprint (12 m, 48 cells); a circle of cells keeps half a cell from the
  // grid edge: 12 m - 0.25 m, within one cell.
  EXPECT_NEAR(zones.front().diameter_m, 11.75, 0.25);
  EXPECT_NEAR(zones.front().area_m2, M_PI * 0.25 * zones.front().diameter_m * zones.front().diameter_m, 1e-9);
  EXPECT_NEAR(zones.front().center_ground_m.y, 0.0, 0.25);
  // Image and ground geometry agree: radius_px = radius_m * f / H.
  EXPECT_NEAR(zones.front().radius_px, 0.5 * zones.front().diameter_m * 200.0 / 10.0, 1e-6);
  for (const auto& z : zones) EXPECT_TRUE(isFinite(z));
}

// A 1 m box and a 30 deg slope: zones keep off both.
TEST(DepthGrid, ZonesAvoidBoxAndSteepSlope) {
  DepthScene scene;
  scene.boxes.push_back({2.0, -1.0, 4.0, 1.0, 1.0});
  scene.slope_start_x_m = -4.0;
  scene.slope_deg = 30.0;
  auto det = makeDetector({{"max_zones", 0LL}});
  ZoneList zones;
  ASSERT_TRUE(det->detect(scene.frame(), zones).isOk());
  ASSERT_FALSE(zones.empty());
  for (const auto& z : zones) {
    EXPECT_TRUE(isFinite(z));
    const double r = 0.5 * z.diameter_m;
    // Cells straddling the box edge are steps; a zone keeps half a cell from their centres, i.e.
    // it may touch the box footprint but not enter it.
    EXPECT_GE(boxDistance(z.center_ground_m.x, z.center_ground_m.y, scene.boxes[0]), r - 1e-6)
        << "zone at " << z.center_ground_m.x << "," << z.center_ground_m.y << " r " << r;
    // The slope starts at x = -4 m; the cell containing the kink may be flat enough.
    EXPECT_GE(z.center_ground_m.x - r, -4.0 - 0.25) << "zone on the slope at x " << z.center_ground_m.x;
  }
}

// A gentle 8 deg incline over the left half is landable (as flat ground); a 30 deg one is not,
// so the largest zone must fit in the flat right half (8 m wide).
TEST(DepthGrid, GentleSlopeLandableSteepSlopeNot) {
  DepthScene scene;
  scene.slope_start_x_m = 0.0;
  scene.slope_deg = 8.0;
  auto det = makeDetector();
  ZoneList gentle, steep;
  ASSERT_TRUE(det->detect(scene.frame(), gentle).isOk());
  scene.slope_deg = 30.0;
  ASSERT_TRUE(det->detect(scene.frame(), steep).isOk());
  ASSERT_FALSE(gentle.empty());
  ASSERT_FALSE(steep.empty());
  EXPECT_NEAR(gentle.front().diameter_m, 11.75, 0.25);
  EXPECT_LE(steep.front().diameter_m, 8.0);
  EXPECT_GE(steep.front().center_ground_m.x - 0.5 * steep.front().diameter_m, -0.25);
}

TEST(DepthGrid, NoisyDepthWithHoles) { safeland::synth::expectNoisyDepthWithHolesGivesZonesOffTheBox("safeland.detector.depth_grid"); }

// Half-size depth accepted, another aspect ratio refused (the one size rule, safeland/depth.hpp).
TEST(DepthGrid, DepthSizeRule) { safeland::synth::expectDepthSizeRule("safeland.detector.depth_grid"); }

TEST(DepthGrid, RejectsInvalidInput) {
  safeland::synth::expectBadInputIsRejected("safeland.detector.depth_grid");
  EXPECT_THROW(makeDetector({{"neighbourhood_cells", 10LL}}), std::runtime_error);
}


// Issue 16 item 7 (sdk/test_scenes depth_detector_checks.hpp). With 1 m cells (plane_fit's half-window size)
// the hole leaves points in every cell it touches, so the per-cell checks alone see no empty cell
// (with the default 0.25 m cells its inner cells are empty, hence unknown).
TEST(DepthGrid, HoleOfMissingDepthHidingABoxIsAnObstacle) {
  safeland::synth::expectHoleHidingABoxIsAnObstacle("safeland.detector.depth_grid", {{"cell_size_m", 1.0}});
}

TEST(DepthGrid, SmallGapsFromSensorNoiseAreNoObstacle) { safeland::synth::expectSmallGapsAreNoObstacle("safeland.detector.depth_grid"); }


// safeland::depth_gaps on exact geometry: 0.1 m per pixel (f 100 px at 10 m), limit 0.5 m. A gap's
// width is the distance between the valid samples on either side: a strip of 4 missing columns is
// 0.5 m wide (not wider than the limit), one of 5 is 0.6 m; 0, negative and infinite depths are
// missing like NaN. The wide part is the strip minus its rounded ends, and nothing outside it.
TEST(DepthGaps, WidthIsTheDistanceBetweenValidSamplesAndOnlyWideGapsAreFound) {
  safeland::DepthGapFinder finder;
  for (int columns : {4, 5}) {
    cv::Mat depth(100, 100, CV_32FC1, cv::Scalar(10.0f));
    const float missing[] = {std::numeric_limits<float>::quiet_NaN(), 0.0f, -1.0f, std::numeric_limits<float>::infinity()};
    for (int v = 20; v < 80; ++v)
      for (int u = 40; u < 40 + columns; ++u) depth.at<float>(v, u) = missing[(u + v) % 4];
    const int found = finder.find(depth, 100.0, 10.0, 0.5);
    EXPECT_DOUBLE_EQ(finder.radiusPx(), 2.5);
    if (columns == 4) {
      EXPECT_EQ(found, 0);
      EXPECT_EQ(cv::countNonZero(finder.mask()), 0);
      continue;
    }
    EXPECT_GT(found, 0);
    const cv::Mat& mask = finder.mask();
    for (int v = 0; v < 100; ++v)
      for (int u = 0; u < 100; ++u) {
        const bool in_strip = v >= 20 && v < 80 && u >= 40 && u < 45;
        if (!in_strip) {
          ASSERT_EQ(mask.at<std::uint8_t>(v, u), 0) << u << "," << v;
        } else if (v >= 23 && v < 77) {  // away from its ends
          ASSERT_EQ(mask.at<std::uint8_t>(v, u), 255) << u << "," << v;
        }
      }
  }
  // 1 % of the pixels missing at random: single pixels, 0.2 m gaps at most in practice.
  cv::Mat noisy(100, 100, CV_32FC1, cv::Scalar(10.0f));
  cv::RNG rng(5);
  for (int v = 0; v < 100; ++v)
    for (int u = 0; u < 100; ++u)
      if (rng.uniform(0.0, 1.0) < 0.01) noisy.at<float>(v, u) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(finder.find(noisy, 100.0, 10.0, 0.5), 0);
}

}  // namespace
