// Tests of safeland.occupancy.octomap on exact synthetic depth (flat ground at H with box obstacles,
// see safeland/test_scenes/box_depth.hpp) and on real sensor depth; the saved .bt map is read back with OctoMap.
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>

#include <gtest/gtest.h>
#include <octomap/OcTree.h>
#include <opencv2/imgcodecs.hpp>
#include <unistd.h>

#include <safeland/camera_model.hpp>
#include <safeland/testing/stage_harness.hpp>

#include <safeland/test_scenes/occupancy_checks.hpp>
#include <safeland/test_scenes/box_depth.hpp>

namespace {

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

constexpr const char* kType = "safeland.occupancy.octomap";
constexpr double kH = 10.0;
constexpr double kRes = 0.25;

// smallCamera() (320x180 at fx 250) is down-sampled by 2 to 160x90 points.

std::shared_ptr<OccupancyStage> makeStage(const std::map<std::string, safeland::ParamValue>& p = {}) {
  return StageHarness::create<OccupancyStage>(kType, p);
}

std::string tempPath(const std::string& name) {
  static std::atomic<int> counter{0};
  return (std::filesystem::temp_directory_path() /
          ("safeland_octomap_" + std::to_string(::getpid()) + "_" + std::to_string(counter++) + "_" + name))
      .string();
}

TEST(OctomapOccupancy, FlatGroundColumnIsFree) {
  const auto k = smallCamera();
  auto stage = makeStage();
  OccupancyResult r;
  Frame f = makeFrame(k, renderDepth(k, kH, {}), kH, kH, 0.4, 3.0, -2.0);
  ASSERT_TRUE(stage->evaluate(f, nullptr, r).isOk()) << r.reason;
  ASSERT_TRUE(r.valid);
  EXPECT_EQ(r.below, CellState::kFree) << r.reason;
  ASSERT_EQ(r.cells.size(), 4u);
  for (const auto& c : r.cells) {
    EXPECT_EQ(c.state, CellState::kFree) << r.reason;
    // Every map column of the footprint has seen the ground (spacing of the samples 0.08 m < 0.25 m)
    // except at the rasterised border.
    EXPECT_GT(c.valid_pixels, 0.95 * (c.valid_pixels + c.invalid_pixels));
    EXPECT_EQ(c.obstacle_fraction, 0.0);
    EXPECT_NEAR(c.mean_depth_m, kH, 1e-9);
  }
  EXPECT_EQ(r.highest_obstacle_m, 0.0);
  EXPECT_EQ(r.steer_magnitude, 0.0);
  // The ground voxel's top is at most one voxel above the true ground.
  EXPECT_LE(r.rangefinder_disagreement_m, kRes + 1e-6);
  expectFinite(r);
}

// Stereo-like noise at 20 m (sigma 0.4 m): block means and the noise-scaled threshold keep flat
// ground free; a 3 m box under the drone is still found.
TEST(OctomapOccupancy, NoisyDepthAtTwentyMetres) {
  const auto k = smallCamera();
  const double h = 20.0;
  cv::Mat noise(k.height_px, k.width_px, CV_32FC1);
  cv::RNG rng(5);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 0.001 * h * h);
  OccupancyResult r;
  // Insertion is off above 12 m by default (bounded work): nothing is known, nothing is free.
  auto bounded = makeStage();
  ASSERT_TRUE(bounded->evaluate(makeFrame(k, renderDepth(k, h, {}) + noise, h, h), nullptr, r).isOk());
  EXPECT_EQ(r.below, CellState::kUnknown) << r.reason;
  for (const auto& c : r.cells) EXPECT_EQ(c.state, CellState::kUnknown);
  EXPECT_NE(r.reason.find("not inserted"), std::string::npos);
  auto stage = makeStage({{"max_insert_height_m", 0.0}});
  ASSERT_TRUE(stage->evaluate(makeFrame(k, renderDepth(k, h, {}) + noise, h, h), nullptr, r).isOk());
  EXPECT_EQ(r.below, CellState::kFree) << r.reason;
  for (const auto& c : r.cells) EXPECT_EQ(c.state, CellState::kFree) << r.reason;
  auto boxed = makeStage({{"max_insert_height_m", 0.0}});
  ASSERT_TRUE(
      boxed->evaluate(makeFrame(k, renderDepth(k, h, {{-1.5, -1.5, 1.5, 1.5, 3.0}}) + noise, h, h - 3.0), nullptr, r)
          .isOk());
  EXPECT_EQ(r.below, CellState::kOccupied) << r.reason;
  EXPECT_GE(r.highest_obstacle_m, 3.0 - 0.5);
}

// 30 % of the pixels invalid (NaN, 0, negative, inf) at random: every 2x2 block still has a valid
// mean almost everywhere, no invalid pixel becomes a point, the ground stays free and nothing is NaN.
TEST(OctomapOccupancy, InvalidPixelsAreExcluded) {
  const auto k = smallCamera();
  cv::Mat depth = renderDepth(k, kH, {});
  cv::Mat u(depth.size(), CV_32FC1);
  cv::RNG rng(9);
  rng.fill(u, cv::RNG::UNIFORM, 0.0, 1.0);
  depth.setTo(std::numeric_limits<float>::quiet_NaN(), u < 0.1);
  depth.setTo(0.0f, (u >= 0.1) & (u < 0.2));
  depth.setTo(-1.0f, (u >= 0.2) & (u < 0.25));
  depth.setTo(std::numeric_limits<float>::infinity(), (u >= 0.25) & (u < 0.3));
  auto stage = makeStage();
  OccupancyResult r;
  ASSERT_TRUE(stage->evaluate(makeFrame(k, depth, kH, kH), nullptr, r).isOk()) << r.reason;
  EXPECT_EQ(r.below, CellState::kFree) << r.reason;
  for (const auto& c : r.cells) {
    EXPECT_EQ(c.state, CellState::kFree);
    EXPECT_EQ(c.obstacle_fraction, 0.0);  // a 0 or -1 taken as depth would be a point at the camera
  }
  EXPECT_EQ(r.highest_obstacle_m, 0.0);
  expectFinite(r);
}

// Ray-length depth read with depth_is_ray_length gives the same map as optical-axis depth.
TEST(OctomapOccupancy, RayLengthDepth) {
  const auto k = smallCamera();
  const std::vector<SyntheticBox> boxes{{-0.6, -0.6, 0.6, 0.6, 2.0}, {-5.0, -3.0, -1.5, -0.8, 2.0}};
  auto z_stage = makeStage();
  auto ray_stage = makeStage({{"depth_is_ray_length", true}});
  OccupancyResult rz, rr;
  ASSERT_TRUE(z_stage->evaluate(makeFrame(k, renderDepth(k, kH, boxes), kH, kH - 2.0), nullptr, rz).isOk());
  ASSERT_TRUE(ray_stage->evaluate(makeFrame(k, renderDepth(k, kH, boxes, true), kH, kH - 2.0), nullptr, rr).isOk());
  EXPECT_EQ(rr.below, CellState::kOccupied) << rr.reason;
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(rr.cells[i].state, rz.cells[i].state) << i;
    EXPECT_NEAR(rr.cells[i].obstacle_fraction, rz.cells[i].obstacle_fraction, 0.02) << i;
  }
  EXPECT_EQ(rr.cells[0].state, CellState::kOccupied);
  EXPECT_NEAR(rr.highest_obstacle_m, rz.highest_obstacle_m, kRes + 1e-3);
}

TEST(OctomapOccupancy, ObstacleUnderTheDroneIsOccupied) {
  const auto k = smallCamera();
  auto stage = makeStage();
  OccupancyResult r;
  // A 2 m box under the drone, the range finder on its roof.
  Frame f = makeFrame(k, renderDepth(k, kH, {{-0.6, -0.6, 0.6, 0.6, 2.0}}), kH, kH - 2.0);
  ASSERT_TRUE(stage->evaluate(f, nullptr, r).isOk()) << r.reason;
  EXPECT_EQ(r.below, CellState::kOccupied) << r.reason;
  // The roof at 2.0 m lands in the voxel [2.0, 2.25) (or [1.75, 2.0) by float rounding); the map
  // reports the voxel's top: within one voxel above the truth, never below it by more than rounding.
  EXPECT_GE(r.highest_obstacle_m, 2.0 - 1e-3);
  EXPECT_LE(r.highest_obstacle_m, 2.0 + kRes + 1e-3);
  EXPECT_LE(r.rangefinder_disagreement_m, kRes + 1e-3);  // map and range finder agree on the roof
  EXPECT_EQ(r.steer_magnitude, 1.0);
  expectFinite(r);
}

// A box just outside the 1 m descent column: the column is free, its sector is occupied and the
// guidance points away from it; quadrant_grid says the same about the same frame.
TEST(OctomapOccupancy, ObstacleInOneSectorAgreesWithQuadrantGrid) {
  const auto k = smallCamera();
  const double yaw = -0.9;
  auto quadrant = StageHarness::create<OccupancyStage>("safeland.occupancy.quadrant_grid");
  for (int q = 0; q < 4; ++q) {
    const double sx = (q % 2 == 0) ? -1.0 : 1.0, sy = (q / 2 == 0) ? -1.0 : 1.0;
    SyntheticBox box{std::min(sx * 1.5, sx * 5.0), std::min(sy * 0.8, sy * 3.0), std::max(sx * 1.5, sx * 5.0),
                     std::max(sy * 0.8, sy * 3.0), 2.0};
    Frame f = makeFrame(k, renderDepth(k, kH, {box}), kH, kH, yaw, -4.0, 7.0);
    auto stage = makeStage();
    OccupancyResult r, qr;
    ASSERT_TRUE(stage->evaluate(f, nullptr, r).isOk());
    ASSERT_TRUE(quadrant->evaluate(f, nullptr, qr).isOk());
    SCOPED_TRACE("quadrant " + std::to_string(q) + ": " + r.reason);
    for (size_t i = 0; i < 4; ++i) {
      EXPECT_EQ(r.cells[i].state, i == static_cast<size_t>(q) ? CellState::kOccupied : CellState::kFree) << i;
      EXPECT_EQ(r.cells[i].state, qr.cells[i].state) << i;
    }
    EXPECT_EQ(r.below, CellState::kFree);
    const Vec2 towards_box = groundDirection({(box.x0_m + box.x1_m) / 2, (box.y0_m + box.y1_m) / 2}, yaw);
    EXPECT_LT(dot(r.steer_direction_ground, towards_box), -0.95);
    EXPECT_NEAR(dot(r.steer_direction_ground, qr.steer_direction_ground), 1.0, 1e-9);
    // Share of the sector's known ground covered by the box: the box footprint, out of the sector's
    // ground (6.4 m x 3.6 m) minus the ground the box hides from the camera (sampled here on a 2 cm
    // grid from the geometry). The map quantises the box to 0.25 m columns: a footprint edge may
    // grow by up to one column, so the tolerance is one voxel along the box's width plus length.
    double box_area = 0.0, known_area = 0.0;
    const double step = 0.02;
    for (double x = (q % 2) * 6.4 - 6.4 + step / 2; x < (q % 2) * 6.4; x += step)
      for (double y = (q / 2) * 3.6 - 3.6 + step / 2; y < (q / 2) * 3.6; y += step) {
        const bool in_box = x >= box.x0_m && x <= box.x1_m && y >= box.y0_m && y <= box.y1_m;
        const bool hidden = !in_box && safeland::testing::rayBoxDepth(x / kH, y / kH, kH, box) < kH - 1e-9;
        box_area += in_box ? step * step : 0.0;
        known_area += hidden ? 0.0 : step * step;
      }
    const double expected_fraction = box_area / known_area;
    const double tolerance = kRes * ((box.x1_m - box.x0_m) + (box.y1_m - box.y0_m)) / known_area;
    EXPECT_NEAR(r.cells[static_cast<size_t>(q)].obstacle_fraction, expected_fraction, tolerance)
        << "expected " << expected_fraction << " +- " << tolerance;
    EXPECT_GT(r.steer_magnitude, 0.25);
    EXPECT_GE(r.highest_obstacle_m, 0.0);
    expectFinite(r);
  }
}

TEST(OctomapOccupancy, NeverObservedIsUnknown) {
  const auto k = smallCamera();
  auto stage = makeStage({{"insert_every_n_frames", 1000}});
  OccupancyResult r;
  ASSERT_TRUE(stage->evaluate(makeFrame(k, renderDepth(k, kH, {}), kH, kH), nullptr, r).isOk());
  ASSERT_EQ(r.below, CellState::kFree);
  // 100 m away the map has never seen anything (this frame is not inserted).
  Frame away = makeFrame(k, renderDepth(k, kH, {}), kH, kH, 0.0, 100.0, 0.0);
  away.time_s = 0.1;
  ASSERT_TRUE(stage->evaluate(away, nullptr, r).isOk());
  EXPECT_EQ(r.below, CellState::kUnknown) << r.reason;
  for (const auto& c : r.cells) {
    EXPECT_EQ(c.state, CellState::kUnknown);
    EXPECT_EQ(c.valid_pixels, 0);
    EXPECT_TRUE(std::isnan(c.mean_depth_m));
  }
  EXPECT_EQ(r.freest_cell, -1);
  EXPECT_EQ(r.steer_magnitude, 0.0);
  EXPECT_TRUE(std::isnan(r.rangefinder_disagreement_m));
  expectFinite(r);

  // A fresh map fed only invalid depth (NaN, 0, negative) knows nothing either.
  auto fresh = makeStage();
  cv::Mat bad(k.height_px, k.width_px, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  bad.colRange(0, 100).setTo(0.0f);
  bad.colRange(100, 150).setTo(-3.0f);
  ASSERT_TRUE(fresh->evaluate(makeFrame(k, bad, kH, kH), nullptr, r).isOk());
  EXPECT_EQ(r.below, CellState::kUnknown);
  for (const auto& c : r.cells) EXPECT_EQ(c.state, CellState::kUnknown);
  expectFinite(r);
}

TEST(OctomapOccupancy, RangefinderDropoutIsUnknownNotFree) {
  const auto k = smallCamera();
  auto stage = makeStage();
  OccupancyResult r;
  ASSERT_TRUE(stage->evaluate(makeFrame(k, renderDepth(k, kH, {}), kH, std::nullopt), nullptr, r).isOk());
  EXPECT_EQ(r.below, CellState::kUnknown) << r.reason;
  EXPECT_TRUE(std::isnan(r.rangefinder_disagreement_m));
  for (const auto& c : r.cells) EXPECT_EQ(c.state, CellState::kFree);
}

// Insertion every 3rd frame: a box that appears on a frame that is not inserted is caught by the
// range finder against the map within that frame, and by the map once the next insertion runs.
TEST(OctomapOccupancy, RangefinderCatchesWhatTheMapHasNotSeenYet) {
  const auto k = smallCamera();
  auto stage = makeStage({{"insert_every_n_frames", 3}});
  OccupancyResult r;
  Frame flat = makeFrame(k, renderDepth(k, kH, {}), kH, kH);
  ASSERT_TRUE(stage->evaluate(flat, nullptr, r).isOk());
  ASSERT_EQ(r.below, CellState::kFree);
  Frame box = makeFrame(k, renderDepth(k, kH, {{-1.5, -1.5, 1.5, 1.5, 3.0}}), kH, kH - 3.0);
  for (int i = 1; i <= 3; ++i) {
    box.time_s = i / 30.0;
    ASSERT_TRUE(stage->evaluate(box, nullptr, r).isOk());
    EXPECT_EQ(r.below, CellState::kOccupied) << i << ": " << r.reason;
    if (i < 3) {
      EXPECT_NEAR(r.rangefinder_disagreement_m, 3.0, kRes + 1e-3) << i;  // map still shows the ground
      EXPECT_EQ(r.highest_obstacle_m, 3.0);  // from the range finder, H - range
    } else {
      EXPECT_LE(r.rangefinder_disagreement_m, kRes + 1e-3);  // inserted: the map shows the roof
      EXPECT_GE(r.highest_obstacle_m, 3.0 - 1e-3);
    }
  }
}

TEST(OctomapOccupancy, HighestObstacleInZoneFootprint) {
  const auto k = smallCamera();
  auto stage = makeStage();
  // A 3 m box centred 3 m to the right (camera x) of the drone at (10, 20), yaw 0.
  Frame f = makeFrame(k, renderDepth(k, kH, {{2.5, -0.5, 3.5, 0.5, 3.0}}), kH, kH, 0.0, 10.0, 20.0);
  OccupancyResult r;
  safeland::ZoneList zones(1);
  zones[0].id = 7;
  zones[0].center_ground_m = {13.0, 20.0};
  zones[0].diameter_m = 2.0;
  ASSERT_TRUE(stage->evaluate(f, &zones, r).isOk()) << r.reason;
  EXPECT_GE(r.highest_obstacle_m, 3.0 - 1e-3) << r.reason;
  EXPECT_LE(r.highest_obstacle_m, 3.0 + kRes + 1e-3);
  EXPECT_NE(r.reason.find("7:"), std::string::npos);
  // A zone on open ground on the other side holds nothing; the column below is free.
  zones[0].center_ground_m = {7.0, 20.0};
  f.time_s = 0.1;
  ASSERT_TRUE(stage->evaluate(f, &zones, r).isOk());
  EXPECT_EQ(r.highest_obstacle_m, 0.0);
  EXPECT_EQ(r.below, CellState::kFree);
  // Without zones the area looked at is the column and the occupied sectors (as quadrant_grid):
  // the box (1 m^2 of the right sectors' 23 m^2) is below the 5 % that makes a sector occupied.
  f.time_s = 0.2;
  ASSERT_TRUE(stage->evaluate(f, nullptr, r).isOk());
  for (const auto& c : r.cells) EXPECT_EQ(c.state, CellState::kFree);
  EXPECT_EQ(r.highest_obstacle_m, 0.0);
  auto coarse = makeStage({{"occupied_fraction", 0.01}});
  ASSERT_TRUE(coarse->evaluate(f, nullptr, r).isOk());
  EXPECT_EQ(r.cells[1].state, CellState::kOccupied);
  EXPECT_GE(r.highest_obstacle_m, 3.0 - 1e-3);
  EXPECT_LE(r.highest_obstacle_m, 3.0 + kRes + 1e-3);
}

TEST(OctomapOccupancy, SavesABtFileOctomapCanRead) {
  const auto k = smallCamera();
  const std::string path = tempPath("map.bt");
  {
    auto stage = makeStage({{"save_path", path}});
    OccupancyResult r;
    Frame f = makeFrame(k, renderDepth(k, kH, {{2.5, -0.5, 3.5, 0.5, 3.0}}), kH, kH, 0.0, 10.0, 20.0);
    ASSERT_TRUE(stage->evaluate(f, nullptr, r).isOk());
    EXPECT_FALSE(std::filesystem::exists(path));  // save_every_n_frames = 0: only on reset / destruction
    stage->reset();
    ASSERT_TRUE(std::filesystem::exists(path));
    std::filesystem::remove(path);
    ASSERT_TRUE(stage->evaluate(f, nullptr, r).isOk());  // time may restart after a reset
  }  // destruction writes the map again
  ASSERT_TRUE(std::filesystem::exists(path));
  octomap::OcTree tree(0.1);
  ASSERT_TRUE(tree.readBinary(path));
  EXPECT_DOUBLE_EQ(tree.getResolution(), kRes);
  // The roof of the box (ground 13, 20, top 3 m) is occupied, the air above the open ground is free,
  // and a place the camera never saw is unknown (no node).
  // The roof points (z = 3.0) land in the voxel just above or (float rounding) just below 3 m.
  octomap::OcTreeNode* roof_above = tree.search(13.0, 20.0, 3.0 + 0.5 * kRes);
  octomap::OcTreeNode* roof_below = tree.search(13.0, 20.0, 3.0 - 0.5 * kRes);
  EXPECT_TRUE((roof_above && tree.isNodeOccupied(roof_above)) || (roof_below && tree.isNodeOccupied(roof_below)));
  EXPECT_EQ(tree.search(13.0, 20.0, 1.0), nullptr);  // inside the box: never observed
  octomap::OcTreeNode* air = tree.search(7.0, 20.0, 3.0);
  ASSERT_NE(air, nullptr);
  EXPECT_FALSE(tree.isNodeOccupied(air));
  EXPECT_EQ(tree.search(50.0, 50.0, 1.0), nullptr);
  // OctoMap's own command-line tool reads it too (octomap-tools, when installed).
  if (std::system("command -v convert_octree > /dev/null 2>&1") == 0) {
    const std::string ot = path + ".ot";
    EXPECT_EQ(std::system(("convert_octree '" + path + "' '" + ot + "' > /dev/null 2>&1").c_str()), 0);
    EXPECT_GT(std::filesystem::file_size(ot), 100u);
    std::filesystem::remove(ot);
  }
  std::filesystem::remove(path);

  // Periodic saving.
  auto periodic = makeStage({{"save_path", path}, {"save_every_n_frames", 2}});
  OccupancyResult r;
  Frame f = makeFrame(k, renderDepth(k, kH, {}), kH, kH);
  ASSERT_TRUE(periodic->evaluate(f, nullptr, r).isOk());
  EXPECT_FALSE(std::filesystem::exists(path));
  f.time_s = 0.1;
  ASSERT_TRUE(periodic->evaluate(f, nullptr, r).isOk());
  EXPECT_TRUE(std::filesystem::exists(path));
  std::filesystem::remove(path);
  periodic.reset();
  std::filesystem::remove(path);
}

// Half-size depth gives the full-size result (the one size rule, safeland/depth.hpp).
TEST(OctomapOccupancy, DepthSizeRule) { safeland::testing::expectHalfSizeDepthLikeFullSize("safeland.occupancy.octomap"); }

TEST(OctomapOccupancy, BadInputIsRejected) {
  const auto k = smallCamera();
  auto stage = makeStage();
  OccupancyResult r;
  auto code = [&](const Frame& f) { return stage->evaluate(f, nullptr, r).code(); };
  const auto kInvalid = safeland::Status::Code::kInvalidInput;
  EXPECT_EQ(code(makeFrame(k, cv::Mat(), kH, kH)), kInvalid);
  EXPECT_FALSE(r.valid);
  EXPECT_NE(r.reason.find("depth"), std::string::npos);
  Frame f = makeFrame(k, renderDepth(k, kH, {}), kH, kH);
  f.vehicle.valid = false;
  EXPECT_EQ(code(f), kInvalid);
  EXPECT_NE(r.reason.find("vehicle"), std::string::npos);
  f = makeFrame(k, renderDepth(k, kH, {}), kH, kH, std::nan(""));
  EXPECT_EQ(code(f), kInvalid);
  f = makeFrame(k, cv::Mat(100, 160, CV_32FC1, cv::Scalar(10.0)), kH, kH);  // not the image at one scale
  EXPECT_EQ(code(f), kInvalid);
  EXPECT_NE(r.reason.find("octomap: depth image is 160x100"), std::string::npos) << r.reason;
  f = makeFrame(k, renderDepth(k, kH, {}), kH, kH);
  f.intrinsics.fy_px = -1.0;
  EXPECT_EQ(code(f), kInvalid);
  // Time going backwards.
  f = makeFrame(k, renderDepth(k, kH, {}), kH, kH);
  f.time_s = 5.0;
  ASSERT_TRUE(stage->evaluate(f, nullptr, r).isOk());
  f.time_s = 4.0;
  EXPECT_EQ(code(f), kInvalid);
  EXPECT_NE(r.reason.find("backwards"), std::string::npos);
  EXPECT_FALSE(r.valid);
}

// Real sensor depth (TUM RGB-D, indoor, 640x480, holes = 0): the map's occupied voxels span the
// extent of the point cloud computed here independently from the raw 16-bit depth, and no hole
// becomes a point (a hole at depth 0 would put an occupied voxel at the sensor).
TEST(OctomapOccupancy, RealDepthTumExtent) {
  SAFELAND_REQUIRE_DATA("rgbd_open3d_testdata/other_formats/TUM_depth.png");
  const cv::Mat raw = cv::imread(safeland::testing::dataDir() + "/rgbd_open3d_testdata/other_formats/TUM_depth.png",
                                 cv::IMREAD_UNCHANGED);
  ASSERT_EQ(raw.type(), CV_16UC1);
  cv::Mat depth;
  raw.convertTo(depth, CV_32FC1, 1.0 / 5000.0);
  const safeland::CameraIntrinsics k{525.0, 525.0, 319.5, 239.5, raw.cols, raw.rows};
  const double h = 5.0, px = 1.0, py = 2.0;
  const std::string path = tempPath("tum.bt");
  OccupancyResult r;
  {
    auto stage = makeStage({{"save_path", path}});
    ASSERT_TRUE(stage->evaluate(makeFrame(k, depth, h, h, 0.0, px, py), nullptr, r).isOk()) << r.reason;
    expectFinite(r);
  }
  // Expected cloud: stride max(ceil(640/160), ceil(480/90)) = 6; each 6x6 block gives the mean of
  // its valid depths at the block centre (README); extent of those points in the ground frame.
  const int s = 6;
  double lo[3] = {1e9, 1e9, 1e9}, hi[3] = {-1e9, -1e9, -1e9};
  int points = 0;
  for (int by = 0; by < raw.rows / s; ++by)
    for (int bx = 0; bx < raw.cols / s; ++bx) {
      double sum = 0.0;
      int count = 0;
      for (int v = by * s; v < (by + 1) * s; ++v)
        for (int u = bx * s; u < (bx + 1) * s; ++u) {
          const int value = raw.at<uint16_t>(v, u);
          if (value > 0) {
            sum += value / 5000.0;
            ++count;
          }
        }
      if (count == 0) continue;
      const double z = sum / count;
      const double p[3] = {px + (bx * s + 2.5 - k.cx_px) / k.fx_px * z, py + (by * s + 2.5 - k.cy_px) / k.fy_px * z,
                           h - z};
      for (int i = 0; i < 3; ++i) {
        lo[i] = std::min(lo[i], p[i]);
        hi[i] = std::max(hi[i], p[i]);
      }
      ++points;
    }
  ASSERT_GT(points, 1000);
  octomap::OcTree tree(0.1);
  ASSERT_TRUE(tree.readBinary(path));
  std::filesystem::remove(path);
  double mlo[3] = {1e9, 1e9, 1e9}, mhi[3] = {-1e9, -1e9, -1e9};
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    if (!tree.isNodeOccupied(*it)) continue;
    const octomap::point3d c = it.getCoordinate();
    const double half = 0.5 * it.getSize();
    for (int i = 0; i < 3; ++i) {
      mlo[i] = std::min(mlo[i], c(i) - half);
      mhi[i] = std::max(mhi[i], c(i) + half);
    }
  }
  // A voxel-grid centroid lies within its 0.25 m leaf of the points, and the octree voxel holding it
  // extends at most 0.25 m further: each bound agrees within 0.5 m.
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(mlo[i], lo[i], 2 * kRes) << "axis " << i;
    EXPECT_NEAR(mhi[i], hi[i], 2 * kRes) << "axis " << i;
  }
  EXPECT_LT(mhi[2], h - 0.3);  // nothing at the sensor: holes were not turned into points
}

}  // namespace
