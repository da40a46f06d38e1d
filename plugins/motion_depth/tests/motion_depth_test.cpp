// safeland.filter.motion_depth: exact views of a textured box (the plane + parallax geometry alone),
// the simulator's scenes flown with a single camera (its depth is the truth, never the filter's
// input), and the cases with no parallax (hover, pure rotation, no vehicle state, no texture).
#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/testing/stage_harness.hpp>

#include "box_scene.hpp"
#include "../src/parallax.hpp"

namespace {

using namespace safeland;
using safeland::testing::StageHarness;

std::string scenario(const std::string& name) { return std::string(SAFELAND_SOURCE_DIR) + "/configs/scenarios/" + name + ".yaml"; }

struct Score {
  long long tall = 0, tall_known = 0, tall_detected = 0, tall_accurate = 0;
  long long flat = 0, flat_known = 0, flat_elevated = 0;
  // The same away from the objects' edges, where dense flow smears one surface's motion into the
  // next (README.md, "Edges"): flat ground farther than kEdgeBandM from any object, and object
  // pixels farther than kEdgeBandM inside their object.
  long long open_flat_known = 0, open_flat_elevated = 0;
  long long inner_tall_known = 0, inner_tall_flat = 0;
};

constexpr double kEdgeBandM = 1.0;

// f_px: the focal length of the depth image; a ground distance of 1 m spans f / height pixels.
void score(const cv::Mat& estimate, const cv::Mat& truth, double height_m, double f_px, Score& s) {
  cv::Mat raised(truth.size(), CV_8UC1), tall(truth.size(), CV_8UC1);
  for (int y = 0; y < truth.rows; ++y)
    for (int x = 0; x < truth.cols; ++x) {
      const float z_true = truth.at<float>(y, x);
      raised.at<unsigned char>(y, x) = std::isfinite(z_true) && height_m - z_true >= 0.1 ? 0 : 255;
      tall.at<unsigned char>(y, x) = std::isfinite(z_true) && height_m - z_true >= 1.5 ? 255 : 0;
    }
  cv::Mat from_objects_px, inside_objects_px;  // distance to the nearest raised pixel; to the nearest non-tall one
  cv::distanceTransform(raised, from_objects_px, cv::DIST_L2, 5);
  cv::distanceTransform(tall, inside_objects_px, cv::DIST_L2, 5);
  const double band_px = kEdgeBandM * f_px / height_m;
  for (int y = 0; y < truth.rows; ++y)
    for (int x = 0; x < truth.cols; ++x) {
      const float z_true = truth.at<float>(y, x), z = estimate.at<float>(y, x);
      if (!std::isfinite(z_true)) continue;
      const double h_true = height_m - z_true, h = height_m - z;
      const bool known = std::isfinite(z);
      if (h_true >= 1.5) {
        ++s.tall;
        s.tall_known += known;
        if (known && h >= 0.75) ++s.tall_detected;
        if (known && std::abs(h - h_true) <= 0.1 * h_true + 0.3) ++s.tall_accurate;
        if (known && inside_objects_px.at<float>(y, x) > band_px) ++s.inner_tall_known, s.inner_tall_flat += h < 0.75;
      } else if (h_true < 0.1) {
        ++s.flat;
        s.flat_known += known;
        if (known && h >= 0.5) ++s.flat_elevated;
        if (known && from_objects_px.at<float>(y, x) > band_px) ++s.open_flat_known, s.open_flat_elevated += h >= 0.5;
      }
    }
}

std::shared_ptr<SourceStage> flight(const std::string& scene, double height_m, const std::string& extra_set) {
  // A scripted straight flight at 3 m/s without moving objects; the simulator's exact depth is the truth.
  const std::string set = "drone.control=script;drone.script=[{mode: velocity, velocity_mps: [3, 0, 0]}];objects=[]" + extra_set;
  return StageHarness::create<SourceStage>(
      "safeland.source.sim_scene", {{"scenario", scenario(scene)}, {"set", set}, {"start_height_m", height_m}, {"depth", 1LL},
                                    {"depth_noise_k", 0.0}, {"depth_invalid_fraction", 0.0}, {"depth_max_range_m", 1000.0},
                                    {"render_scale", 0.5}, {"fps", 10.0}});
}

std::shared_ptr<FrameFilterStage> motionDepth(const std::string& mode = "replace", double min_gradient = 6.0) {
  return StageHarness::create<FrameFilterStage>("safeland.filter.motion_depth", {{"mode", mode}, {"min_gradient", min_gradient}});
}

Score fly(const std::string& scene, double height_m, int frames, const std::string& extra_set = "", double min_gradient = 6.0) {
  auto source = flight(scene, height_m, extra_set);
  auto filter = motionDepth("replace", min_gradient);
  Score s;
  Frame frame, filtered;
  GroundTruth truth;
  for (int i = 0; i < frames; ++i) {
    EXPECT_TRUE(source->read(frame, truth).isOk());
    Frame camera_only = frame;
    camera_only.depth_m = cv::Mat();  // the filter never sees the simulator's depth
    EXPECT_TRUE(filter->filter(camera_only, filtered).isOk());
    if (i >= frames / 2) score(filtered.depth_m, frame.depth_m, frame.altitudeM(), frame.intrinsics.fx_px, s);
  }
  return s;
}

std::string describe(const Score& s) {
  return fmt::format("of {} pixels on objects >= 1.5 m: {} known, {} detected (>= 0.75 m), {} within 10 % + 0.3 m; of {} flat "
                     "ground pixels: {} known, {} marked >= 0.5 m; more than {} m from the edges: object pixels {} known, {} read "
                     "< 0.75 m; flat ground {} known, {} marked >= 0.5 m",
                     s.tall, s.tall_known, s.tall_detected, s.tall_accurate, s.flat, s.flat_known, s.flat_elevated, kEdgeBandM,
                     s.inner_tall_known, s.inner_tall_flat, s.open_flat_known, s.open_flat_elevated);
}

double share(long long part, long long whole) { return whole > 0 ? static_cast<double>(part) / whole : 0.0; }

// The urban flight at 30 m with the defaults, which three tests compare against: flown once.
const Score& urbanDefaults() {
  static const Score score = fly("urban", 30.0, 40);
  return score;
}

}  // namespace



// The plane + parallax geometry alone: exact views of a textured 3 m box on textured ground, a pair
// with baseline / height 0.07 (README.md has the figures measured when this was written). Bounds a
// little below those figures.
TEST(MotionDepthBox, ExactPairGivesTheBoxHeightAndLeavesTheGroundFlat) {
  const motion_depth_test::BoxScene scene;
  struct Case { double height_m, min_detected, min_accurate; };
  for (const Case c : {Case{15.0, 0.93, 0.92}, Case{30.0, 0.95, 0.90}}) {
    auto filter = motionDepth();
    cv::Mat truth;
    Frame out;
    ASSERT_TRUE(filter->filter(scene.view(0, 0, c.height_m, 400.0, truth), out).isOk());
    ASSERT_TRUE(filter->filter(scene.view(0.07 * c.height_m, 0, c.height_m, 400.0, truth), out).isOk());
    Score s;
    score(out.depth_m, truth, c.height_m, 400.0, s);
    const std::string what = fmt::format("at {} m: {}", c.height_m, describe(s));
    std::cout << what << "\n";
    ASSERT_GT(s.tall, 5000) << what;
    EXPECT_GE(share(s.tall_detected, s.tall), c.min_detected) << what;
    EXPECT_GE(share(s.tall_accurate, s.tall), c.min_accurate) << what;
    EXPECT_GE(share(s.flat_known, s.flat), 0.8) << what;
    // Every flat pixel marked raised lies within kEdgeBandM of the box (the flow's smear and the
    // height map's cells at its edges; 1.68 % of all flat pixels at 15 m, 0.48 % at 30 m), and no
    // pixel of the box's inside reads flat.
    EXPECT_EQ(s.open_flat_elevated, 0) << what;
    ASSERT_GT(s.inner_tall_known, 2000) << what;
    EXPECT_EQ(s.inner_tall_flat, 0) << what;
  }
}

// An uncalibrated wide lens: both views through the same barrel distortion (ideal = distorted * (1 +
// k1 r^2), r in focal lengths; 93 px at the image corners), which no homography explains. The smooth
// ground residual (ground_residual_degree) absorbs it. Measured (0.7): flat ground marked raised
// 1.8 % with it, 34 % without; box pixels detected 98 % either way.
TEST(MotionDepthBox, SmoothGroundResidualAbsorbsLensDistortion) {
  const motion_depth_test::BoxScene scene;
  const double height_m = 15.0, f = 400.0, k1 = 0.3;
  auto distort = [&](Frame frame, cv::Mat& truth) {
    cv::Mat map_x(frame.image_bgr.size(), CV_32FC1), map_y(frame.image_bgr.size(), CV_32FC1);
    const double cx = frame.intrinsics.cx_px, cy = frame.intrinsics.cy_px;
    for (int v = 0; v < map_x.rows; ++v)
      for (int u = 0; u < map_x.cols; ++u) {
        const double x = (u - cx) / f, y = (v - cy) / f, scale = 1.0 + k1 * (x * x + y * y);
        map_x.at<float>(v, u) = static_cast<float>(cx + x * scale * f), map_y.at<float>(v, u) = static_cast<float>(cy + y * scale * f);
      }
    cv::Mat image, depth;
    cv::remap(frame.image_bgr, image, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    cv::remap(truth, depth, map_x, map_y, cv::INTER_NEAREST, cv::BORDER_REPLICATE);
    frame.image_bgr = image, truth = depth;
    return frame;
  };
  Score with_model, without_model;
  for (const long long degree : {2LL, 0LL}) {
    auto filter = StageHarness::create<FrameFilterStage>("safeland.filter.motion_depth",
                                                         {{"mode", "replace"}, {"ground_residual_degree", degree}});
    cv::Mat truth;
    Frame out;
    ASSERT_TRUE(filter->filter(distort(scene.view(0, 0, height_m, f, truth), truth), out).isOk());
    ASSERT_TRUE(filter->filter(distort(scene.view(0.07 * height_m, 0, height_m, f, truth), truth), out).isOk());
    score(out.depth_m, truth, height_m, f, degree > 0 ? with_model : without_model);
  }
  std::cout << "with the ground residual: " << describe(with_model) << "\nwithout: " << describe(without_model) << "\n";
  EXPECT_GE(share(with_model.flat_known, with_model.flat), 0.7) << describe(with_model);
  EXPECT_LE(share(with_model.flat_elevated, with_model.flat_known), 0.02) << describe(with_model);
  EXPECT_GE(share(without_model.flat_elevated, without_model.flat_known), 0.2) << "the distortion must matter: " << describe(without_model);
  EXPECT_GE(share(with_model.tall_detected, with_model.tall), 0.9) << describe(with_model);
}

// The 5x5 median leaves unknown neighbours out: they count neither as ground nor as high. Until
// 0.7 OpenCV's medianBlur got them as NaN, and a measured pixel with a few unknown neighbours came
// out NaN and was written as ground (README.md, "The maths", step 3).
TEST(MotionDepthMedian, UnknownNeighboursAreLeftOutAndTooFewMeasuredIsUnknown) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cv::Mat values(7, 7, CV_32FC1, cv::Scalar(nan)), median, padded;
  values.at<float>(3, 3) = 3.0f;  // its window (rows and columns 1..5) also holds the four below
  values.at<float>(1, 1) = 2.0f, values.at<float>(5, 5) = 10.0f, values.at<float>(1, 5) = 4.0f, values.at<float>(5, 1) = 3.0f;
  safeland::motion_depth::medianOfMeasured(values, 3, median, padded);
  EXPECT_FLOAT_EQ(median.at<float>(3, 3), 3.0f) << "median of {2, 3, 3, 4, 10}";
  EXPECT_TRUE(std::isnan(median.at<float>(1, 1))) << "two measured pixels in its window (2 and 3): fewer than 3";
  EXPECT_TRUE(std::isnan(median.at<float>(2, 2))) << "an unmeasured pixel stays unknown";
  safeland::motion_depth::medianOfMeasured(values, 6, median, padded);
  EXPECT_TRUE(std::isnan(median.at<float>(3, 3))) << "five measured, six needed";
  safeland::motion_depth::medianOfMeasured(values, 1, median, padded);
  EXPECT_FLOAT_EQ(median.at<float>(1, 1), 3.0f) << "an even count takes the upper median (towards raised)";

  // With every pixel measured it is OpenCV's 5x5 median (away from the border, which it replicates).
  cv::Mat full(40, 40, CV_32FC1);
  cv::RNG(5).fill(full, cv::RNG::UNIFORM, -2.0, 6.0);
  cv::Mat reference;
  cv::medianBlur(full, reference, 5);
  safeland::motion_depth::medianOfMeasured(full, 25, median, padded);
  const cv::Rect inner(2, 2, 36, 36);
  EXPECT_EQ(cv::norm(median(inner), reference(inner), cv::NORM_INF), 0.0);

  // A third of the pixels unknown: every pixel against the median written out by hand.
  cv::Mat gaps(40, 40, CV_32FC1);
  cv::RNG(6).fill(gaps, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::Mat partial = full.clone();
  partial.setTo(nan, gaps < 1.0 / 3);
  safeland::motion_depth::medianOfMeasured(partial, 3, median, padded);
  int checked = 0;
  for (int y = 0; y < partial.rows; ++y)
    for (int x = 0; x < partial.cols; ++x) {
      std::vector<float> window;
      for (int wy = std::max(0, y - 2); wy <= std::min(partial.rows - 1, y + 2); ++wy)
        for (int wx = std::max(0, x - 2); wx <= std::min(partial.cols - 1, x + 2); ++wx)
          if (std::isfinite(partial.at<float>(wy, wx))) window.push_back(partial.at<float>(wy, wx));
      std::sort(window.begin(), window.end());
      const bool expect_value = std::isfinite(partial.at<float>(y, x)) && window.size() >= 3;
      const float got = median.at<float>(y, x);
      if (!expect_value) {
        EXPECT_TRUE(std::isnan(got)) << y << "," << x;
        continue;
      }
      EXPECT_EQ(got, window[window.size() / 2]) << y << "," << x;
      ++checked;
    }
  EXPECT_GT(checked, 900);
}

// Without a baseline there is no parallax: a hovering drone, a pure rotation, a drone without
// vehicle state, a textureless field and a pair that does not overlap get unknown depth (NaN), never
// flat ground.
TEST(MotionDepthUnknown, HoverRotationNoStateNoTextureOrNoOverlapAreUnknownNeverFlat) {
  const motion_depth_test::BoxScene scene;
  cv::Mat truth;
  const Frame first = scene.view(0, 0, 20, 400.0, truth);
  const auto allUnknown = [](const Frame& f) { return cv::countNonZero(f.depth_m == f.depth_m) == 0; };
  {
    auto filter = motionDepth();
    Frame out;
    for (int i = 0; i < 5; ++i) ASSERT_TRUE(filter->filter(first, out).isOk());
    EXPECT_TRUE(allUnknown(out)) << "hover";
    Frame turned = first;
    turned.vehicle.yaw_rad = 0.5;  // the same place, turned: no baseline
    ASSERT_TRUE(filter->filter(turned, out).isOk());
    EXPECT_TRUE(allUnknown(out)) << "pure rotation";
  }
  {
    auto filter = motionDepth();
    Frame out, blind = first;
    blind.vehicle.valid = false;
    ASSERT_TRUE(filter->filter(blind, out).isOk());
    blind = scene.view(2, 0, 20, 400.0, truth);
    blind.vehicle.valid = false;
    ASSERT_TRUE(filter->filter(blind, out).isOk());
    EXPECT_TRUE(allUnknown(out)) << "no vehicle state";
  }
  {
    auto filter = motionDepth();
    Frame out, field = first;
    field.image_bgr = cv::Mat(360, 640, CV_8UC3, cv::Scalar(60, 140, 80));
    ASSERT_TRUE(filter->filter(field, out).isOk());
    field.vehicle.position_m.x = 2.0;
    ASSERT_TRUE(filter->filter(field, out).isOk());
    EXPECT_TRUE(allUnknown(out)) << "textureless field";
  }
  {
    // A pair with no overlap although the vehicle state says 2 m: the second photo is of ground 60 m
    // away (a wrong position, a different place). No ground plane fits the matches.
    auto filter = motionDepth();
    Frame out;
    ASSERT_TRUE(filter->filter(first, out).isOk());
    Frame elsewhere = scene.view(-45, 40, 20, 400.0, truth);
    elsewhere.vehicle.position_m = {2.0, 0.0, 20.0};
    ASSERT_TRUE(filter->filter(elsewhere, out).isOk());
    EXPECT_TRUE(allUnknown(out)) << "no overlap";
  }
}

TEST(MotionDepthFill, SensorDepthIsKeptWhereValidAndFilledElsewhere) {
  const motion_depth_test::BoxScene scene;
  cv::Mat truth;
  auto filter = motionDepth("fill");
  Frame out;
  Frame a = scene.view(0, 0, 30, 400.0, truth), b = scene.view(2.1, 0, 30, 400.0, truth);
  b.depth_m = cv::Mat(360, 640, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  b.depth_m(cv::Rect(0, 0, 320, 360)).setTo(29.5f);  // a sensor that sees the left half only
  ASSERT_TRUE(filter->filter(a, out).isOk());
  ASSERT_TRUE(filter->filter(b, out).isOk());
  EXPECT_FLOAT_EQ(out.depth_m.at<float>(100, 100), 29.5f);
  EXPECT_NEAR(out.depth_m.at<float>(300, 600), truth.at<float>(300, 600), 0.5) << "flat ground, right half: from the motion";
  EXPECT_NE(out.depth_m.data, b.depth_m.data) << "the filter writes into its own buffer";
}

// The simulator's urban scene with a single camera. Its roofs, concrete and asphalt are rendered
// without texture, so most of them stay unknown; the figures are in README.md, and the test guards
// that what is measured stays mostly right. Measured when written: of the known object pixels more
// than 1 m inside their object 1.3 % read flat (89 % before the median left unknown neighbours out:
// the defect this bound would have caught), of the known open ground 0.20 % raised; 65 % of all
// known object pixels detected. Flat ground within 1 m of objects is often marked raised (6.6 % of
// all known flat pixels, README.md "Edges"): bounded by the test of the exact box.
TEST(MotionDepthSim, UrbanFlightAt30m) {
  const Score& s = urbanDefaults();
  std::cout << "urban 30 m: " << describe(s) << "\n";
  ASSERT_GT(s.flat_known, 100000);
  ASSERT_GT(s.inner_tall_known, 5000);
  EXPECT_LE(share(s.inner_tall_flat, s.inner_tall_known), 0.03) << describe(s);
  EXPECT_LE(share(s.open_flat_elevated, s.open_flat_known), 0.005) << describe(s);
  EXPECT_GE(share(s.tall_detected, s.tall_known), 0.6) << describe(s);
}

// The same flight over roofs with texture (gravel, vents, patches: render.roof_texture_per_m2), as
// real roofs have: the filter then measures more of the roofs. Measured when written (README.md):
// pixels on objects within 10 % + 0.3 m of their height 41,974 -> 80,741 (1.9x), detected share of
// the known 0.78, inner object pixels read flat 0.06 %, open ground raised 0.12 %; bounds a little
// below.
TEST(MotionDepthSim, UrbanFlightAt30mOverTexturedRoofs) {
  const Score& flat_roofs = urbanDefaults();
  const Score s = fly("urban", 30.0, 40, ";render.roof_texture_per_m2=0.5");
  std::cout << "urban 30 m, textured roofs: " << describe(s) << "\n";
  ASSERT_GT(s.flat_known, 100000);
  EXPECT_LE(share(s.inner_tall_flat, s.inner_tall_known), 0.01) << describe(s);
  EXPECT_LE(share(s.open_flat_elevated, s.open_flat_known), 0.005) << describe(s);
  EXPECT_GE(share(s.tall_detected, s.tall_known), 0.7) << describe(s);
  EXPECT_GE(s.tall_accurate, 1.8 * flat_roofs.tall_accurate) << describe(s) << "\nflat roofs: " << describe(flat_roofs);
}

// The simulator's ground texture is weak (a few grey levels per pixel): with min_gradient 2, as
// configs/camera_only.yaml sets it, most of the flat ground is measured. The target for flat
// ground (at most 1 % marked raised) holds on open ground (0.17 %), not within 1 m of objects (all
// known flat pixels: 3.5 %). Measured when written (README.md): 65.9 % of the flat ground known
// (20.8 % with the default 6), 55,503 object pixels within 10 % + 0.3 m (41,974), 1.0 % of the
// inner object pixels read flat.
TEST(MotionDepthSim, UrbanFlightAt30mMeasuringWeakTexture) {
  const Score& strict = urbanDefaults();
  const Score s = fly("urban", 30.0, 40, "", 2.0);
  std::cout << "urban 30 m, min_gradient 2: " << describe(s) << "\n";
  EXPECT_GE(share(s.flat_known, s.flat), 0.6) << describe(s);
  EXPECT_GE(s.flat_known, 3 * strict.flat_known) << describe(s) << "\nmin_gradient 6: " << describe(strict);
  EXPECT_LE(share(s.open_flat_elevated, s.open_flat_known), 0.005) << describe(s);
  EXPECT_LE(share(s.inner_tall_flat, s.inner_tall_known), 0.03) << describe(s);
  EXPECT_GE(s.tall_accurate, 1.25 * strict.tall_accurate) << describe(s) << "\nmin_gradient 6: " << describe(strict);
}
