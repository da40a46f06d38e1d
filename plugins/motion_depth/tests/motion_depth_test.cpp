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

std::shared_ptr<FrameFilterStage> motionDepth(const std::string& mode = "replace") {
  return StageHarness::create<FrameFilterStage>("safeland.filter.motion_depth", {{"mode", mode}});
}

Score fly(const std::string& scene, double height_m, int frames, const std::string& extra_set = "") {
  auto source = flight(scene, height_m, extra_set);
  auto filter = motionDepth();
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

// Without a baseline there is no parallax: a hovering drone, a pure rotation, a drone without
// vehicle state and a textureless field get unknown depth (NaN), never flat ground.
TEST(MotionDepthUnknown, HoverRotationNoStateAndNoTextureAreUnknownNeverFlat) {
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
  const Score s = fly("urban", 30.0, 40);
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
  const Score flat_roofs = fly("urban", 30.0, 40);
  const Score s = fly("urban", 30.0, 40, ";render.roof_texture_per_m2=0.5");
  std::cout << "urban 30 m, textured roofs: " << describe(s) << "\n";
  ASSERT_GT(s.flat_known, 100000);
  EXPECT_LE(share(s.flat_elevated, s.flat_known), 0.05) << describe(s);
  EXPECT_GE(share(s.tall_detected, s.tall_known), 0.15) << describe(s);
  EXPECT_GE(s.tall_accurate, 1.8 * flat_roofs.tall_accurate) << describe(s) << "\nflat roofs: " << describe(flat_roofs);
}
