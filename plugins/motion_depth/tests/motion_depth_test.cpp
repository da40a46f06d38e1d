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

namespace {

using namespace safeland;
using safeland::testing::StageHarness;

std::string scenario(const std::string& name) { return std::string(SAFELAND_SOURCE_DIR) + "/configs/scenarios/" + name + ".yaml"; }

struct Score {
  long long tall = 0, tall_known = 0, tall_detected = 0, tall_accurate = 0;
  long long flat = 0, flat_known = 0, flat_elevated = 0;
};

void score(const cv::Mat& estimate, const cv::Mat& truth, double height_m, Score& s) {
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
      } else if (h_true < 0.1) {
        ++s.flat;
        s.flat_known += known;
        if (known && h >= 0.5) ++s.flat_elevated;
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
    if (i >= frames / 2) score(filtered.depth_m, frame.depth_m, frame.altitudeM(), s);
  }
  return s;
}

std::string describe(const Score& s) {
  return fmt::format("of {} pixels on objects >= 1.5 m: {} known, {} detected (>= 0.75 m), {} within 10 % + 0.3 m; of {} flat "
                     "ground pixels: {} known, {} marked >= 0.5 m",
                     s.tall, s.tall_known, s.tall_detected, s.tall_accurate, s.flat, s.flat_known, s.flat_elevated);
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
    score(out.depth_m, truth, c.height_m, s);
    const std::string what = fmt::format("at {} m: {}", c.height_m, describe(s));
    std::cout << what << "\n";
    ASSERT_GT(s.tall, 5000) << what;
    EXPECT_GE(share(s.tall_detected, s.tall), c.min_detected) << what;
    EXPECT_GE(share(s.tall_accurate, s.tall), c.min_accurate) << what;
    EXPECT_GE(share(s.flat_known, s.flat), 0.8) << what;
    EXPECT_LE(share(s.flat_elevated, s.flat_known), 0.01) << what;
  }
}

// An uncalibrated wide lens: both views through the same barrel distortion (ideal = distorted * (1 +
// k1 r^2), r in focal lengths; 93 px at the image corners), which no homography explains. The smooth
// ground residual (ground_residual_degree) absorbs it. Measured when written: flat ground marked
// raised 1.2 % with it, 33 % without; box pixels detected 96 % either way.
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
    score(out.depth_m, truth, height_m, degree > 0 ? with_model : without_model);
  }
  std::cout << "with the ground residual: " << describe(with_model) << "\nwithout: " << describe(without_model) << "\n";
  EXPECT_GE(share(with_model.flat_known, with_model.flat), 0.7) << describe(with_model);
  EXPECT_LE(share(with_model.flat_elevated, with_model.flat_known), 0.02) << describe(with_model);
  EXPECT_GE(share(without_model.flat_elevated, without_model.flat_known), 0.2) << "the distortion must matter: " << describe(without_model);
  EXPECT_GE(share(with_model.tall_detected, with_model.tall), 0.9) << describe(with_model);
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
// that what is measured stays mostly right.
TEST(MotionDepthSim, UrbanFlightAt30m) {
  const Score& s = urbanDefaults();
  std::cout << "urban 30 m: " << describe(s) << "\n";
  ASSERT_GT(s.flat_known, 100000);
  EXPECT_LE(share(s.flat_elevated, s.flat_known), 0.05) << describe(s);
  EXPECT_GE(share(s.tall_detected, s.tall_known), 0.10) << describe(s);
}

// The same flight over roofs with texture (gravel, vents, patches: render.roof_texture_per_m2), as
// real roofs have: the filter then measures more of the roofs. Measured when written (README.md):
// pixels on objects within 10 % + 0.3 m of their height 12,337 -> 27,101 (2.2x), detected share of
// the known 0.179; bounds a little below.
TEST(MotionDepthSim, UrbanFlightAt30mOverTexturedRoofs) {
  const Score& flat_roofs = urbanDefaults();
  const Score s = fly("urban", 30.0, 40, ";render.roof_texture_per_m2=0.5");
  std::cout << "urban 30 m, textured roofs: " << describe(s) << "\n";
  ASSERT_GT(s.flat_known, 100000);
  EXPECT_LE(share(s.flat_elevated, s.flat_known), 0.05) << describe(s);
  EXPECT_GE(share(s.tall_detected, s.tall_known), 0.15) << describe(s);
  EXPECT_GE(s.tall_accurate, 1.8 * flat_roofs.tall_accurate) << describe(s) << "\nflat roofs: " << describe(flat_roofs);
}

// The simulator's ground texture is weak (a few grey levels per pixel): with min_gradient 2, as
// configs/camera_only.yaml sets it, most of the flat ground is measured, and the target for
// flat ground (at most 1 % marked raised) holds here. Measured when written (README.md): 75.7 % of the
// flat ground known (21.6 % with the default 6), 0.77 % of it raised (2.1 %), 23,488 object pixels
// within 10 % + 0.3 m (11,063).
TEST(MotionDepthSim, UrbanFlightAt30mMeasuringWeakTexture) {
  const Score& strict = urbanDefaults();
  const Score s = fly("urban", 30.0, 40, "", 2.0);
  std::cout << "urban 30 m, min_gradient 2: " << describe(s) << "\n";
  EXPECT_GE(share(s.flat_known, s.flat), 0.6) << describe(s);
  EXPECT_LE(share(s.flat_elevated, s.flat_known), 0.01) << describe(s);
  EXPECT_GE(s.tall_accurate, 1.8 * strict.tall_accurate) << describe(s) << "\nmin_gradient 6: " << describe(strict);
}
