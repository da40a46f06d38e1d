// Tests of safeland.occupancy.quadrant_grid on exact synthetic depth (flat ground at H with box
// obstacles, see safeland/test_scenes/box_depth.hpp) and on real sensor depth from the shared data.
#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/testing/stage_harness.hpp>

#include <safeland/test_scenes/occupancy_checks.hpp>
#include <safeland/test_scenes/box_depth.hpp>

namespace {

using safeland::CameraModel;
using safeland::CellState;
using safeland::Frame;
using safeland::OccupancyResult;
using safeland::OccupancyStage;
using safeland::Vec2;
using safeland::testing::dot;
using safeland::testing::expectFinite;
using safeland::testing::groundDirection;
using safeland::testing::makeFrame;
using safeland::testing::renderDepth;
using safeland::testing::smallCamera;
using safeland::testing::StageHarness;
using safeland::testing::SyntheticBox;

constexpr const char* kType = "safeland.occupancy.quadrant_grid";
constexpr double kH = 10.0;

std::shared_ptr<OccupancyStage> makeStage(const std::map<std::string, safeland::ParamValue>& p = {}) {
  return StageHarness::create<OccupancyStage>(kType, p);
}

TEST(QuadrantGrid, FlatGroundRaisesNothing) {
  auto stage = makeStage();
  const auto k = smallCamera();
  cv::Mat depth = renderDepth(k, kH, {});
  // Stereo-like noise (0.1 m sigma at 10 m) must not raise anything with the 0.5 m threshold.
  cv::Mat noise(depth.size(), CV_32FC1);
  cv::RNG rng(7);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 0.1);
  depth += noise;
  OccupancyResult r;
  ASSERT_TRUE(stage->evaluate(makeFrame(k, depth, kH, kH), nullptr, r).isOk()) << r.reason;
  ASSERT_TRUE(r.valid);
  ASSERT_EQ(r.rows, 2);
  ASSERT_EQ(r.cols, 2);
  ASSERT_EQ(r.cells.size(), 4u);
  for (const auto& c : r.cells) {
    EXPECT_EQ(c.state, CellState::kFree);
    EXPECT_EQ(c.valid_pixels, 160 * 90);
    EXPECT_EQ(c.invalid_pixels, 0);
    EXPECT_NEAR(c.mean_depth_m, kH, 0.005);  // mean of 14400 samples of sigma 0.1: 4 sigma
    EXPECT_DOUBLE_EQ(c.expected_depth_m, kH);
  }
  EXPECT_EQ(r.below, CellState::kFree);
  EXPECT_LT(r.rangefinder_disagreement_m, 0.05);
  EXPECT_EQ(r.steer_magnitude, 0.0);
  EXPECT_EQ(r.steer_direction_ground.x, 0.0);
  EXPECT_EQ(r.steer_direction_ground.y, 0.0);
  EXPECT_EQ(r.highest_obstacle_m, 0.0);
  EXPECT_GE(r.freest_cell, 0);
  expectFinite(r);
}

// Stereo-like noise grows with z^2 (sigma 0.4 m at 20 m, the simulator's default model): with the
// noise-scaled threshold (3 sigma = 1.2 m) flat ground stays free and a 2.5 m box is still found.
TEST(QuadrantGrid, NoisyDepthAtTwentyMetres) {
  const auto k = smallCamera();
  const double h = 20.0;
  cv::Mat noise(k.height_px, k.width_px, CV_32FC1);
  cv::RNG rng(11);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 0.001 * h * h);
  auto stage = makeStage();
  OccupancyResult r;
  ASSERT_TRUE(stage->evaluate(makeFrame(k, renderDepth(k, h, {}) + noise, h, h), nullptr, r).isOk());
  for (const auto& c : r.cells) EXPECT_EQ(c.state, CellState::kFree) << r.reason;
  EXPECT_EQ(r.below, CellState::kFree);
  EXPECT_EQ(r.steer_magnitude, 0.0);
  ASSERT_TRUE(
      stage->evaluate(makeFrame(k, renderDepth(k, h, {{-10.0, -6.0, -3.0, -1.6, 2.5}}) + noise, h, h), nullptr, r)
          .isOk());
  EXPECT_EQ(r.cells[0].state, CellState::kOccupied) << r.reason;
  EXPECT_EQ(r.cells[3].state, CellState::kFree);
  // Without the noise model the same flat ground would be full of "obstacles".
  auto naive = makeStage({{"depth_noise_k", 0.0}});
  ASSERT_TRUE(naive->evaluate(makeFrame(k, renderDepth(k, h, {}) + noise, h, h), nullptr, r).isOk());
  EXPECT_EQ(r.cells[0].state, CellState::kOccupied);
}

// A 2 m box under each quadrant in turn, with the vehicle yawed: the guidance points away from the
// box in the ground frame, towards the opposite (diagonal) quadrant.
TEST(QuadrantGrid, ObstacleUnderOneQuadrantSteersAway) {
  const auto k = smallCamera();
  const double yaw = 0.7;
  for (int q = 0; q < 4; ++q) {
    const double sx = (q % 2 == 0) ? -1.0 : 1.0, sy = (q / 2 == 0) ? -1.0 : 1.0;
    SyntheticBox box{std::min(sx * 1.5, sx * 5.0), std::min(sy * 0.8, sy * 3.0), std::max(sx * 1.5, sx * 5.0),
                     std::max(sy * 0.8, sy * 3.0), 2.0};
    cv::Mat depth = renderDepth(k, kH, {box});
    auto stage = makeStage();
    OccupancyResult r;
    ASSERT_TRUE(stage->evaluate(makeFrame(k, depth, kH, kH, yaw), nullptr, r).isOk()) << r.reason;
    SCOPED_TRACE("quadrant " + std::to_string(q) + ": " + r.reason);
    // Independent count of obstacle pixels (more than 0.5 m above ground) in the box's quadrant.
    const int u0 = (q % 2) * 160, v0 = (q / 2) * 90;
    int obstacle_px = 0;
    for (int v = v0; v < v0 + 90; ++v)
      for (int u = u0; u < u0 + 160; ++u) obstacle_px += depth.at<float>(v, u) < kH - 0.5;
    ASSERT_GT(obstacle_px, 0);
    for (int i = 0; i < 4; ++i) {
      const auto& c = r.cells[static_cast<size_t>(i)];
      EXPECT_EQ(c.state, i == q ? CellState::kOccupied : CellState::kFree) << "cell " << i;
      if (i == q) {
        EXPECT_NEAR(c.obstacle_fraction, obstacle_px / (160.0 * 90.0), 1e-12);
      }
    }
    EXPECT_EQ(r.below, CellState::kFree);
    const Vec2 towards_box = groundDirection({(box.x0_m + box.x1_m) / 2, (box.y0_m + box.y1_m) / 2}, yaw);
    EXPECT_NEAR(std::hypot(r.steer_direction_ground.x, r.steer_direction_ground.y), 1.0, 1e-9);
    EXPECT_LT(dot(r.steer_direction_ground, towards_box), -0.95);
    EXPECT_NEAR(r.steer_magnitude, obstacle_px / (160.0 * 90.0), 1e-12);
    EXPECT_NE(r.freest_cell, q);
    // The top face is exactly 2 m above ground in the synthetic scene (float depth: 1e-5 m).
    EXPECT_NEAR(r.highest_obstacle_m, 2.0, 1e-4);
    expectFinite(r);
  }
}

// The paper's literal rule still never steers towards the obstacle.
TEST(QuadrantGrid, FreestCellModeAvoidsTheObstacle) {
  const auto k = smallCamera();
  SyntheticBox box{-5.0, -3.0, -1.5, -0.8, 2.0};
  auto stage = makeStage({{"steer_mode", std::string("freest_cell")}});
  OccupancyResult r;
  ASSERT_TRUE(stage->evaluate(makeFrame(k, renderDepth(k, kH, {box}), kH, kH), nullptr, r).isOk());
  ASSERT_GE(r.freest_cell, 1);
  EXPECT_EQ(r.cells[static_cast<size_t>(r.freest_cell)].state, CellState::kFree);
  EXPECT_LE(dot(r.steer_direction_ground, groundDirection({-3.25, -1.9}, 0.0)), 1e-9);
  EXPECT_GT(r.steer_magnitude, 0.0);
}

// Mean depth in the below window, recomputed here: a square of half-width
// lround(below_radius_m * f / H) pixels around the rounded principal point.
double windowMean(const cv::Mat& depth, const safeland::CameraIntrinsics& k, double height_m, double radius_m) {
  const int hu = static_cast<int>(std::lround(radius_m * k.fx_px / height_m));
  const int hv = static_cast<int>(std::lround(radius_m * k.fy_px / height_m));
  const int cu = static_cast<int>(std::lround(k.cx_px)), cv_ = static_cast<int>(std::lround(k.cy_px));
  double sum = 0.0;
  int n = 0;
  for (int v = cv_ - hv; v <= cv_ + hv; ++v)
    for (int u = cu - hu; u <= cu + hu; ++u) {
      const float d = depth.at<float>(v, u);
      if (d > 0.0f && std::isfinite(d)) {
        sum += d;
        ++n;
      }
    }
  return sum / n;
}

// Something under the drone that the range-finder beam misses: the camera-depth cross-check fires
// on the first frame, with the disagreement the geometry predicts. The obstacle threshold is raised
// to 5 m so that only the cross-check can raise it.
TEST(QuadrantGrid, ObstacleBelowRaisesCrossCheckWithinOneFrame) {
  const auto k = smallCamera();
  SyntheticBox box{0.3, -1.0, 1.0, 1.0, 3.0};  // right half of the 1 m window, beam at x = 0 is clear
  cv::Mat depth = renderDepth(k, kH, {box});
  ASSERT_FLOAT_EQ(depth.at<float>(90, 160), static_cast<float>(kH));  // the beam sees the ground
  auto stage = makeStage({{"obstacle_threshold_m", 5.0}});
  OccupancyResult r;
  ASSERT_TRUE(stage->evaluate(makeFrame(k, depth, kH, kH), nullptr, r).isOk());
  const double expected = std::fabs(kH - windowMean(depth, k, kH, 1.0));
  ASSERT_GT(expected, 0.5);
  EXPECT_EQ(r.below, CellState::kOccupied) << r.reason;
  EXPECT_NEAR(r.rangefinder_disagreement_m, expected, 1e-4);
  EXPECT_EQ(r.steer_magnitude, 1.0);  // below occupied: move a full cell
  EXPECT_NEAR(std::hypot(r.steer_direction_ground.x, r.steer_direction_ground.y), 1.0, 1e-9);

  // Same scene without the box: the cross-check stays quiet.
  OccupancyResult flat;
  ASSERT_TRUE(stage->evaluate(makeFrame(k, renderDepth(k, kH, {}), kH, kH), nullptr, flat).isOk());
  EXPECT_EQ(flat.below, CellState::kFree);
  EXPECT_NEAR(flat.rangefinder_disagreement_m, 0.0, 1e-5);
}

// A box wider than the window straight below, under the beam too: camera and range finder agree
// (both see the roof), but both stand 3 m short of the vehicle's height above ground.
TEST(QuadrantGrid, WideObstacleBelowIsOccupied) {
  const auto k = smallCamera();
  SyntheticBox box{-2.0, -2.0, 2.0, 2.0, 3.0};
  cv::Mat depth = renderDepth(k, kH, {box});
  auto stage = makeStage();
  OccupancyResult r;
  ASSERT_TRUE(stage->evaluate(makeFrame(k, depth, kH, kH - 3.0), nullptr, r).isOk());
  EXPECT_EQ(r.below, CellState::kOccupied) << r.reason;
  EXPECT_NEAR(r.rangefinder_disagreement_m, 0.0, 1e-4);
  EXPECT_NEAR(r.highest_obstacle_m, 3.0, 1e-4);
  for (const auto& c : r.cells) EXPECT_EQ(c.state, CellState::kOccupied);
}

TEST(QuadrantGrid, RangefinderDropoutIsUnknownNotFree) {
  const auto k = smallCamera();
  cv::Mat depth = renderDepth(k, kH, {});
  auto stage = makeStage();
  for (std::optional<double> rf : {std::optional<double>{}, std::optional<double>{std::nan("")},
                                   std::optional<double>{-1.0}}) {
    OccupancyResult r;
    ASSERT_TRUE(stage->evaluate(makeFrame(k, depth, kH, rf), nullptr, r).isOk());
    EXPECT_EQ(r.below, CellState::kUnknown) << r.reason;
    EXPECT_TRUE(std::isnan(r.rangefinder_disagreement_m));
    for (const auto& c : r.cells) EXPECT_EQ(c.state, CellState::kFree);  // the camera still sees the cells
    expectFinite(r);
  }
  // The camera can still prove the area below occupied without the range finder.
  OccupancyResult r;
  ASSERT_TRUE(stage->evaluate(makeFrame(k, renderDepth(k, kH, {{-2, -2, 2, 2, 3}}), kH, std::nullopt), nullptr, r)
                  .isOk());
  EXPECT_EQ(r.below, CellState::kOccupied);
  // Opting out of the requirement makes a camera-only "free" possible.
  auto camera_only = makeStage({{"require_rangefinder", false}});
  ASSERT_TRUE(camera_only->evaluate(makeFrame(k, depth, kH, std::nullopt), nullptr, r).isOk());
  EXPECT_EQ(r.below, CellState::kFree);
}

TEST(QuadrantGrid, InvalidPixelsAreExcluded) {
  const auto k = smallCamera();
  cv::Mat depth = renderDepth(k, kH, {});
  // Top-left quadrant without any depth; top-right with 30 % invalid pixels of every kind.
  depth(cv::Rect(0, 0, 160, 90)).setTo(std::numeric_limits<float>::quiet_NaN());
  std::mt19937 gen(3);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  const float bad[] = {std::numeric_limits<float>::quiet_NaN(), 0.0f, -2.0f, std::numeric_limits<float>::infinity()};
  int invalid_tr = 0;
  for (int v = 0; v < 90; ++v)
    for (int u = 160; u < 320; ++u)
      if (uni(gen) < 0.3) {
        depth.at<float>(v, u) = bad[invalid_tr % 4];
        ++invalid_tr;
      }
  // And an obstacle in the bottom right: the drone must not be sent into the unknown quadrant.
  cv::Mat obstacle = renderDepth(k, kH, {{1.5, 0.8, 5.0, 3.0, 2.0}});
  obstacle(cv::Rect(160, 90, 160, 90)).copyTo(depth(cv::Rect(160, 90, 160, 90)));
  auto stage = makeStage();
  OccupancyResult r;
  ASSERT_TRUE(stage->evaluate(makeFrame(k, depth, kH, kH), nullptr, r).isOk());
  EXPECT_EQ(r.cells[0].state, CellState::kUnknown);
  EXPECT_EQ(r.cells[0].valid_pixels, 0);
  EXPECT_EQ(r.cells[0].invalid_pixels, 160 * 90);
  EXPECT_TRUE(std::isnan(r.cells[0].mean_depth_m));
  EXPECT_EQ(r.cells[1].state, CellState::kFree);
  EXPECT_EQ(r.cells[1].invalid_pixels, invalid_tr);
  EXPECT_EQ(r.cells[1].valid_pixels, 160 * 90 - invalid_tr);
  EXPECT_NEAR(r.cells[1].mean_depth_m, kH, 1e-5);
  EXPECT_EQ(r.cells[3].state, CellState::kOccupied);
  ASSERT_GT(r.steer_magnitude, 0.0);
  // Steers exactly to the top-right or bottom-left free quadrant, never to the unknown top-left one
  // (the gradient points there) nor towards the obstacle.
  const double to_tr = dot(r.steer_direction_ground, groundDirection({1.0, -0.5625}, 0.0));
  const double to_bl = dot(r.steer_direction_ground, groundDirection({-1.0, 0.5625}, 0.0));
  EXPECT_GT(std::max(to_tr, to_bl), 1.0 - 1e-9);
  EXPECT_LT(dot(r.steer_direction_ground, groundDirection({1.0, 0.5625}, 0.0)), 0.0);
  expectFinite(r);

  // min_valid_fraction: 70 % valid is below 0.8, so the top-right cell turns unknown.
  auto strict = makeStage({{"min_valid_fraction", 0.8}});
  ASSERT_TRUE(strict->evaluate(makeFrame(k, depth, kH, kH), nullptr, r).isOk());
  EXPECT_EQ(r.cells[1].state, CellState::kUnknown);
}

TEST(QuadrantGrid, RayLengthDepth) {
  const auto k = smallCamera();
  const CameraModel cam(k);
  cv::Mat ray = renderDepth(k, kH, {{-5.0, -3.0, -1.5, -0.8, 2.0}}, /*ray_length=*/true);
  auto stage = makeStage({{"depth_is_ray_length", true}});
  OccupancyResult r;
  ASSERT_TRUE(stage->evaluate(makeFrame(k, ray, kH, kH), nullptr, r).isOk()) << r.reason;
  EXPECT_EQ(r.cells[0].state, CellState::kOccupied);
  EXPECT_EQ(r.cells[1].state, CellState::kFree);
  EXPECT_EQ(r.cells[2].state, CellState::kFree);
  EXPECT_EQ(r.cells[3].state, CellState::kFree);
  EXPECT_EQ(r.below, CellState::kFree);
  EXPECT_NEAR(r.highest_obstacle_m, 2.0, 1e-4);
  // Flat-ground expectation of the bottom-right cell: mean of Eq. 5 over its pixels.
  double sum = 0.0;
  for (int v = 90; v < 180; ++v)
    for (int u = 160; u < 320; ++u) sum += cam.flatGroundRayLengthM({double(u), double(v)}, kH);
  EXPECT_NEAR(r.cells[3].expected_depth_m, sum / (160 * 90), 1e-4);
  EXPECT_NEAR(r.cells[3].mean_depth_m, r.cells[3].expected_depth_m, 1e-4);

  // The same flat z-depth image read as ray length shows the image corners 23 % short: the
  // parameter matters (that is why it exists and defaults to the framework's z convention).
  OccupancyResult wrong;
  ASSERT_TRUE(stage->evaluate(makeFrame(k, renderDepth(k, kH, {}), kH, kH), nullptr, wrong).isOk());
  EXPECT_EQ(wrong.cells[3].state, CellState::kOccupied);
}

TEST(QuadrantGrid, GridSizeAndCentreCell) {
  const auto k = smallCamera();
  auto stage = makeStage({{"rows", 3}, {"cols", 3}});
  OccupancyResult r;
  // A box only in the top-left ninth.
  ASSERT_TRUE(stage->evaluate(makeFrame(k, renderDepth(k, kH, {{-6.0, -3.4, -3.0, -1.5, 2.0}}), kH, kH), nullptr, r)
                  .isOk());
  ASSERT_EQ(r.cells.size(), 9u);
  EXPECT_EQ(r.cells[0].state, CellState::kOccupied);
  for (size_t i = 1; i < 9; ++i) EXPECT_EQ(r.cells[i].state, CellState::kFree) << i;
  EXPECT_EQ(r.cells[4].row, 1);
  EXPECT_EQ(r.cells[4].col, 1);
  // Away from the top-left: towards the bottom-right cell (2, 2).
  EXPECT_GT(dot(r.steer_direction_ground, groundDirection({1.0, 0.5625}, 0.0)), 0.99);
}

// Half-size depth gives the full-size result (the one size rule, safeland/depth.hpp).
TEST(QuadrantGrid, DepthSizeRule) { safeland::testing::expectHalfSizeDepthLikeFullSize(kType); }

TEST(QuadrantGrid, BadInputIsRejected) {
  const auto k = smallCamera();
  auto stage = makeStage();
  OccupancyResult r;
  Frame f = makeFrame(k, cv::Mat(), kH, kH);
  auto s = stage->evaluate(f, nullptr, r);
  EXPECT_EQ(s.code(), safeland::Status::Code::kInvalidInput);
  EXPECT_NE(s.message().find("depth"), std::string::npos);
  EXPECT_FALSE(r.valid);

  f = makeFrame(k, cv::Mat(180, 320, CV_64FC1, cv::Scalar(10.0)), kH, kH);
  EXPECT_EQ(stage->evaluate(f, nullptr, r).code(), safeland::Status::Code::kInvalidInput);
  // Another aspect ratio than the image's (a half-size depth is well formed: DepthSizeRule).
  f = makeFrame(k, cv::Mat(100, 160, CV_32FC1, cv::Scalar(10.0)), kH, kH);
  s = stage->evaluate(f, nullptr, r);
  EXPECT_EQ(s.code(), safeland::Status::Code::kInvalidInput);
  EXPECT_NE(s.message().find("quadrant_grid: depth image is 160x100, not the 320x180 image"), std::string::npos) << s.message();
  f = makeFrame(k, renderDepth(k, kH, {}), kH, kH);
  f.intrinsics.fx_px = 0.0;
  EXPECT_EQ(stage->evaluate(f, nullptr, r).code(), safeland::Status::Code::kInvalidInput);
  // No altitude at all: no range finder and no vehicle state.
  f = makeFrame(k, renderDepth(k, kH, {}), kH, std::nullopt);
  f.vehicle.valid = false;
  s = stage->evaluate(f, nullptr, r);
  EXPECT_EQ(s.code(), safeland::Status::Code::kInvalidInput);
  EXPECT_NE(s.message().find("altitude"), std::string::npos);
  EXPECT_FALSE(r.valid);
  f = makeFrame(k, renderDepth(k, kH, {}), kH, kH, std::nan(""));
  EXPECT_EQ(stage->evaluate(f, nullptr, r).code(), safeland::Status::Code::kInvalidInput);
}

// Real sensor depth (TUM RGB-D via Open3D's test data, indoor): holes are excluded, statistics
// match an independent computation, and no NaN reaches the output.
TEST(QuadrantGrid, RealDepthTum) {
  SAFELAND_REQUIRE_DATA("rgbd_open3d_testdata/other_formats/TUM_depth.png");
  const cv::Mat raw = cv::imread(safeland::testing::dataDir() + "/rgbd_open3d_testdata/other_formats/TUM_depth.png",
                                 cv::IMREAD_UNCHANGED);
  ASSERT_EQ(raw.type(), CV_16UC1);
  cv::Mat depth;
  raw.convertTo(depth, CV_32FC1, 1.0 / 5000.0);  // SOURCE.txt: metres = v / 5000, 0 = no reading
  safeland::CameraIntrinsics k{525.0, 525.0, 319.5, 239.5, raw.cols, raw.rows};
  auto stage = makeStage();
  OccupancyResult r;
  const double h = 2.4;  // pretend the camera hangs 2.4 m above a floor (the median depth)
  ASSERT_TRUE(stage->evaluate(makeFrame(k, depth, h, h), nullptr, r).isOk()) << r.reason;
  ASSERT_TRUE(r.valid);
  int total_invalid = 0;
  for (int q = 0; q < 4; ++q) {
    const int u0 = (q % 2) * raw.cols / 2, v0 = (q / 2) * raw.rows / 2;
    double sum = 0.0;
    int valid = 0, invalid = 0, obstacle = 0;
    for (int v = v0; v < v0 + raw.rows / 2; ++v)
      for (int u = u0; u < u0 + raw.cols / 2; ++u) {
        const uint16_t value = raw.at<uint16_t>(v, u);
        if (value == 0) {
          ++invalid;
          continue;
        }
        const double m = value / 5000.0;
        sum += m;
        ++valid;
        obstacle += m < h - 0.5;
      }
    const auto& c = r.cells[static_cast<size_t>(q)];
    EXPECT_EQ(c.valid_pixels, valid);
    EXPECT_EQ(c.invalid_pixels, invalid);
    EXPECT_NEAR(c.mean_depth_m, sum / valid, 1e-4);
    EXPECT_NEAR(c.obstacle_fraction, static_cast<double>(obstacle) / valid, 1e-12);
    total_invalid += invalid;
  }
  EXPECT_GT(total_invalid, 1000);  // the frame really has holes
  expectFinite(r);
  EXPECT_LT(r.highest_obstacle_m, h);
}

}  // namespace
