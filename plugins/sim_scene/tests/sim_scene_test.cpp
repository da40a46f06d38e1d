/// Tests of safeland.source.sim_scene through the real plugin loader. Small images and small
/// ground mosaics keep each test well under a second.
#include <algorithm>
#include <fstream>
#include <optional>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/testing/stage_harness.hpp>

namespace {

using safeland::ParamValue;
using Params = std::map<std::string, ParamValue>;
constexpr const char* kType = "safeland.source.sim_scene";

std::string scenarioDir() {
  // SAFELAND_PLUGIN_PATH is <build>/lib/safeland/plugins; the scenarios live in the source tree.
  return std::string(SAFELAND_SIM_SOURCE_DIR) + "/configs/scenarios";
}

std::shared_ptr<safeland::SourceStage> make(Params p) {
  return safeland::testing::StageHarness::create<safeland::SourceStage>(kType, p);
}

/// A plain scene without texture or noise: uniform asphalt, exact depth, no range-finder noise.
Params quietScene(const std::string& extra_set = "") {
  return {{"width_px", 320LL},
          {"height_px", 240LL},
          {"image_noise_sigma", 0.0},
          {"depth_noise_k", 0.0},
          {"depth_invalid_fraction", 0.0},
          {"rangefinder_noise_m", 0.0},
          {"set", std::string("ground.texture=asphalt;ground.contrast=0;ground.extent_m=[-20,-20,20,20];"
                              "ground.m_per_px=0.05;sensors.depth.max_range_m=200") +
                      (extra_set.empty() ? "" : ";" + extra_set)}};
}

// --- projection ------------------------------------------------------------------------------

struct ProjectionCase {
  double height_m;
  double fx_px;
  double yaw_deg;
  double x_m, y_m;  // marker position (ground frame)
};

class SimSceneProjection : public ::testing::TestWithParam<ProjectionCase> {};

TEST_P(SimSceneProjection, GroundMarkerLandsOnPredictedPixel) {
  const ProjectionCase c = GetParam();
  const double mpp = c.height_m / c.fx_px;  // ground metres per image pixel
  const double marker_d = 10.0 * mpp;       // a 10 px white disc
  const double half = 0.5 * std::hypot(320, 240) * mpp + 0.5;
  const std::string set = "ground.texture=asphalt;ground.contrast=0;ground.m_per_px=" + std::to_string(mpp / 2) +
                          ";ground.extent_m=[" + std::to_string(-half) + "," + std::to_string(-half) + "," +
                          std::to_string(half) + "," + std::to_string(half) + "]" +
                          ";ground.patches=[{color_bgr: [255, 255, 255], diameter_m: " + std::to_string(marker_d) +
                          ", center_m: [" + std::to_string(c.x_m) + "," + std::to_string(c.y_m) + "]}]" +
                          ";drone.start_yaw_deg=" + std::to_string(c.yaw_deg);
  auto src = make({{"width_px", 320LL},
                   {"height_px", 240LL},
                   {"fx_px", c.fx_px},
                   {"start_height_m", c.height_m},
                   {"image_noise_sigma", 0.0},
                   {"set", set}});
  safeland::Frame f;
  safeland::GroundTruth g;
  ASSERT_TRUE(src->read(f, g).isOk());
  cv::Mat gray, mask;
  cv::cvtColor(f.image_bgr, gray, cv::COLOR_BGR2GRAY);
  cv::threshold(gray, mask, 170, 255, cv::THRESH_BINARY);  // asphalt is 84, the marker 255
  // Intensity-weighted centroid of the marker (the resampled edge pixels carry sub-pixel position).
  cv::Mat weights;
  gray.convertTo(weights, CV_64F);
  weights -= 84.0;
  weights.setTo(0, weights < 0);
  cv::Mat grown;
  cv::dilate(mask, grown, cv::Mat(), cv::Point(-1, -1), 2);
  weights.setTo(0, grown == 0);
  const cv::Moments m = cv::moments(weights);
  ASSERT_GT(m.m00, 0.0) << "marker not visible";
  const safeland::CameraModel model(f.intrinsics);
  ASSERT_TRUE(f.vehicle.valid);
  const safeland::Vec2 expect = model.groundToPixel({c.x_m, c.y_m}, c.height_m, f.vehicle);
  std::printf("projection H=%.0f fx=%.0f yaw=%.0f: error %.3f, %.3f px\n", c.height_m, c.fx_px, c.yaw_deg,
              m.m10 / m.m00 - expect.x, m.m01 / m.m00 - expect.y);
  EXPECT_NEAR(m.m10 / m.m00, expect.x, 0.5);
  EXPECT_NEAR(m.m01 / m.m00, expect.y, 0.5);
  // The marker's size follows the height: 10 px across.
  const double diameter_px = 2.0 * std::sqrt(cv::countNonZero(mask) / M_PI);
  EXPECT_NEAR(diameter_px, 10.0, 1.0);
  EXPECT_NEAR(g.metres_per_px, mpp, 1e-9);
}

INSTANTIATE_TEST_SUITE_P(HeightsAndFocalLengths, SimSceneProjection,
                         ::testing::Values(ProjectionCase{10, 500, 0, 1.5, -1.0}, ProjectionCase{25, 500, 0, -4.0, 3.0},
                                           ProjectionCase{25, 1000, 0, 2.0, 1.7}, ProjectionCase{60, 1000, 0, -6.0, -4.0},
                                           ProjectionCase{8, 1800, 0, 0.5, 0.3}, ProjectionCase{40, 1800, 30, 2.0, -1.5},
                                           ProjectionCase{20, 800, -70, -3.0, 2.5}));

// --- depth -----------------------------------------------------------------------------------

TEST(SimSceneDepth, FlatGroundIsTheHeightAndABoxShortensIt) {
  auto src = make([] {
    Params p = quietScene("obstacles=[{kind: box, center_m: [0, 0], size_m: [4, 4], height_m: 3}]");
    p["start_height_m"] = 20.0;
    p["fx_px"] = 300.0;
    return p;
  }());
  safeland::Frame f;
  safeland::GroundTruth g;
  ASSERT_TRUE(src->read(f, g).isOk());
  ASSERT_EQ(f.depth_m.type(), CV_32FC1);
  // Box top at 3 m: seen from 20 m, its 4 m side spans 4 * fx / 17 px around the centre.
  const double fx = f.intrinsics.fx_px;
  const int half_top = static_cast<int>(2.0 * fx / 17.0) - 2;
  const int cu = static_cast<int>(f.intrinsics.cx_px), cv_ = static_cast<int>(f.intrinsics.cy_px);
  for (int dv = -half_top; dv <= half_top; dv += 4)
    for (int du = -half_top; du <= half_top; du += 4)
      ASSERT_NEAR(f.depth_m.at<float>(cv_ + dv, cu + du), 17.0f, 1e-4) << du << "," << dv;
  // Far from the box (outside its footprint and walls): flat ground at 20 m.
  const int far = static_cast<int>(2.0 * fx / 17.0) + 3;
  int ground_pixels = 0;
  for (int v = 0; v < f.depth_m.rows; ++v)
    for (int u = 0; u < f.depth_m.cols; ++u)
      if (std::abs(u - cu) > far || std::abs(v - cv_) > far) {
        ASSERT_NEAR(f.depth_m.at<float>(v, u), 20.0f, 1e-4);
        ++ground_pixels;
      }
  EXPECT_GT(ground_pixels, 1000);
  // The range finder reads the box top under the drone.
  ASSERT_TRUE(f.rangefinder_altitude_m.has_value());
  EXPECT_NEAR(*f.rangefinder_altitude_m, 17.0, 1e-9);
  EXPECT_NEAR(g.height_m, 20.0, 1e-12);
}

// render.roof_texture_per_m2 marks building roofs only: the roof gains texture, the ground around
// it, the depth and the truth stay as they were.
TEST(SimSceneImage, RoofTextureMarksTheRoofOnly) {
  auto frameWith = [](const std::string& render, safeland::Frame& f, safeland::GroundTruth& g) {
    Params p = quietScene("obstacles=[{kind: building, center_m: [0, 0], size_m: [10, 8], height_m: 6}]" + render);
    p["start_height_m"] = 30.0;
    p["fx_px"] = 300.0;
    ASSERT_TRUE(make(p)->read(f, g).isOk());
  };
  safeland::Frame flat, textured;
  safeland::GroundTruth gf, gt;
  frameWith("", flat, gf);
  frameWith(";render.roof_texture_per_m2=2", textured, gt);
  // The roof: 10 x 8 m seen from 24 m spans 125 x 100 px around the centre; a window well inside it.
  const cv::Rect roof(static_cast<int>(flat.intrinsics.cx_px) - 40, static_cast<int>(flat.intrinsics.cy_px) - 30, 80, 60);
  cv::Scalar mean, flat_std, textured_std;
  cv::meanStdDev(flat.image_bgr(roof), mean, flat_std);
  cv::meanStdDev(textured.image_bgr(roof), mean, textured_std);
  EXPECT_LT(flat_std[1], 1.0) << "a flat-coloured roof";
  EXPECT_GT(textured_std[1], 8.0) << "marks of 0.7-1.3 x the roof colour";
  cv::Mat differs;
  cv::compare(flat.image_bgr, textured.image_bgr, differs, cv::CMP_NE);
  cv::Mat any = differs.reshape(1, differs.rows * differs.cols);
  cv::reduce(any, any, 1, cv::REDUCE_MAX);
  cv::Rect changed = cv::boundingRect(any.reshape(1, flat.image_bgr.rows));
  const cv::Rect roof_box(static_cast<int>(flat.intrinsics.cx_px) - 63, static_cast<int>(flat.intrinsics.cy_px) - 51, 127, 103);
  EXPECT_EQ(changed & roof_box, changed) << "changed pixels " << changed << " outside the roof " << roof_box;
  EXPECT_EQ(cv::norm(flat.depth_m, textured.depth_m, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::countNonZero(gf.free_mask != gt.free_mask), 0);
  try {
    make(quietScene("render.roof_texture_per_m2=-1"));
    ADD_FAILURE() << "a negative roof texture density was accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("render.roof_texture_per_m2"), std::string::npos) << e.what();
  }
}

TEST(SimSceneDepth, WallDepthLiesBetweenRoofAndGround) {
  // A tall box off-centre: its inner wall is visible; wall depth must be in [H - h, H] and grow
  // towards the base.
  auto src = make([] {
    Params p = quietScene("obstacles=[{kind: box, center_m: [3, 0], size_m: [2, 2], height_m: 10}]");
    p["start_height_m"] = 20.0;
    p["fx_px"] = 300.0;
    return p;
  }());
  safeland::Frame f;
  safeland::GroundTruth g;
  ASSERT_TRUE(src->read(f, g).isOk());
  const double fx = f.intrinsics.fx_px, cx = f.intrinsics.cx_px;
  const int v = static_cast<int>(f.intrinsics.cy_px);
  // The wall at x = 2 m spans u from cx + fx*2/20 (base) to cx + fx*2/10 (top edge).
  const int u_base = static_cast<int>(std::ceil(cx + fx * 2.0 / 20.0)) + 1;
  const int u_top = static_cast<int>(std::floor(cx + fx * 2.0 / 10.0)) - 1;
  ASSERT_GT(u_top, u_base + 3);
  float prev = 1e9f;
  for (int u = u_base; u <= u_top; ++u) {
    const float z = f.depth_m.at<float>(v, u);
    // Exact: the ray through u meets the wall plane x = 2 at depth t = 2 * fx / (u - cx).
    EXPECT_NEAR(z, 2.0 * fx / (u - cx), 0.02) << "u=" << u;
    EXPECT_LE(z, prev + 1e-4f);
    prev = z;
    EXPECT_EQ(g.free_mask.at<std::uint8_t>(v, u), 0);
  }
}

TEST(SimSceneDepth, NoiseGrowsWithDistanceAndInvalidPixelsAreNaN) {
  for (double height : {10.0, 20.0}) {
    Params p = quietScene();
    p["start_height_m"] = height;
    p["depth_noise_k"] = 0.002;
    p["depth_invalid_fraction"] = 0.1;
    auto src = make(p);
    safeland::Frame f;
    safeland::GroundTruth g;
    ASSERT_TRUE(src->read(f, g).isOk());
    double sum = 0, sum2 = 0;
    long valid = 0, nan = 0;
    for (int v = 0; v < f.depth_m.rows; ++v)
      for (int u = 0; u < f.depth_m.cols; ++u) {
        const float z = f.depth_m.at<float>(v, u);
        if (std::isnan(z)) {
          ++nan;
          continue;
        }
        sum += z, sum2 += z * z, ++valid;
      }
    const double mean = sum / valid, sd = std::sqrt(sum2 / valid - mean * mean);
    const double sigma = 0.002 * height * height;  // 0.2 m at 10 m, 0.8 m at 20 m
    const double n = static_cast<double>(valid + nan);
    EXPECT_NEAR(mean, height, 4 * sigma / std::sqrt(valid));
    EXPECT_NEAR(sd, sigma, 0.03 * sigma);
    EXPECT_NEAR(nan / n, 0.1, 0.01);
  }
  // Beyond the maximum range every pixel is invalid.
  Params p = quietScene("sensors.depth.max_range_m=40");
  p["start_height_m"] = 45.0;
  auto src = make(p);
  safeland::Frame f;
  safeland::GroundTruth g;
  ASSERT_TRUE(src->read(f, g).isOk());
  EXPECT_EQ(cv::countNonZero(f.depth_m == f.depth_m), 0);  // NaN != NaN
}

// --- ground truth ----------------------------------------------------------------------------

TEST(SimSceneTruth, FreeMaskNeverContainsAnObstacleOrObjectPixel) {
  for (long long scene : {3LL, 8LL}) {
    Params p{{"random_seed", scene},    {"width_px", 320LL},        {"height_px", 180LL},
             {"fx_px", 250.0},          {"depth_noise_k", 0.0},     {"depth_invalid_fraction", 0.0},
             {"ground_m_per_px", 0.1},  {"control", std::string("script")}};
    // Fly low over the scene so that many obstacles and objects come into view.
    p["set"] = std::string(
        "drone.script=[{mode: velocity, velocity_mps: [4, 2, -0.6]}];run.max_duration_s=30;"
        "objects=[{kind: person, path_m: [[5, 3], [30, 15]], speed_kmh: 5},"
        " {kind: person, path_m: [[12, 0], [12, 20]], speed_kmh: 5},"
        " {kind: car, path_m: [[0, 8], [40, 8]], speed_kmh: 16},"
        " {kind: cyclist, path_m: [[20, -5], [20, 30]], speed_kmh: 10.2}]");
    auto src = make(p);
    safeland::Frame f;
    safeland::GroundTruth g;
    long checked_occupied = 0, free_pixels = 0;
    int objects_seen = 0;
    for (int frame = 0; frame < 180; frame += 1) {
      ASSERT_TRUE(src->read(f, g).isOk());
      if (frame % 10 != 0) continue;
      const double H = g.height_m;
      // 1. A free pixel shows flat ground: its exact depth is the height.
      for (int v = 0; v < g.free_mask.rows; ++v)
        for (int u = 0; u < g.free_mask.cols; ++u)
          if (g.free_mask.at<std::uint8_t>(v, u)) {
            ++free_pixels;
            ASSERT_NEAR(f.depth_m.at<float>(v, u), H, 1e-3 * H) << "free pixel shows something above ground";
          }
      // 2. Every footprint (projected independently with CameraModel, shrunk by 1 px) is not free.
      const safeland::CameraModel model(f.intrinsics);
      auto checkPolygon = [&](const std::vector<safeland::Vec2>& ground) {
        std::vector<cv::Point> px;
        for (const auto& q : ground) {
          const auto pp = model.groundToPixel(q, H, f.vehicle);
          px.emplace_back(static_cast<int>(std::lround(pp.x * 16)), static_cast<int>(std::lround(pp.y * 16)));
        }
        cv::Mat poly = cv::Mat::zeros(g.free_mask.size(), CV_8UC1);
        cv::fillConvexPoly(poly, px, cv::Scalar(255), cv::LINE_8, 4);
        cv::erode(poly, poly, cv::Mat());
        cv::Mat bad = poly & g.free_mask;
        checked_occupied += cv::countNonZero(poly);
        return cv::countNonZero(bad);
      };
      for (const auto& o : g.obstacles) {
        std::vector<safeland::Vec2> poly;
        const bool round = o.kind == "tree" || o.kind == "pole";
        const int n = round ? 24 : 4;
        for (int i = 0; i < n; ++i) {
          double lx, ly;
          if (round) {
            // Inside the renderer's 20-gon: radius * cos(pi / 20) covers the inscribed circle.
            const double a = 2 * M_PI * i / n, r = 0.5 * o.size_m.x * std::cos(M_PI / 12);
            lx = r * std::cos(a), ly = r * std::sin(a);
          } else {
            lx = (i == 1 || i == 2 ? 0.5 : -0.5) * o.size_m.x;
            ly = (i >= 2 ? 0.5 : -0.5) * o.size_m.y;
          }
          const double c = std::cos(o.yaw_rad), s = std::sin(o.yaw_rad);
          poly.push_back({o.center_m.x + c * lx - s * ly, o.center_m.y + s * lx + c * ly});
        }
        EXPECT_EQ(checkPolygon(poly), 0) << o.kind << " footprint marked free";
      }
      for (const auto& o : g.objects) {
        if (o.box_px.width_px > 0) ++objects_seen;
        // Disc of the object's inscribed size around its position (people, and the narrow side of vehicles).
        const double r = (o.kind == "person" ? 0.25 : 0.3) * 0.95;
        std::vector<safeland::Vec2> poly;
        for (int i = 0; i < 16; ++i)
          poly.push_back({o.position_m.x + r * std::cos(2 * M_PI * i / 16), o.position_m.y + r * std::sin(2 * M_PI * i / 16)});
        EXPECT_EQ(checkPolygon(poly), 0) << o.kind << " " << o.id << " marked free";
      }
    }
    EXPECT_GT(free_pixels, 10000);  // the mask is not trivially empty
    EXPECT_GT(checked_occupied, 1000);
    EXPECT_GT(objects_seen, 0) << "no moving object came into view; the test would not check objects";
  }
}

TEST(SimSceneTruth, ObjectStateMatchesItsPath) {
  // A person walking along x at 5 km/h, starting at (-3, 1).
  Params p = quietScene("objects=[{kind: person, path_m: [[-3, 1], [30, 1]], speed_kmh: 5}]");
  p["start_height_m"] = 15.0;
  auto src = make(p);
  safeland::Frame f;
  safeland::GroundTruth g;
  for (int i = 0; i <= 60; ++i) ASSERT_TRUE(src->read(f, g).isOk());
  ASSERT_EQ(g.objects.size(), 1u);
  const auto& o = g.objects[0];
  const double t = f.time_s;  // 2 s
  EXPECT_NEAR(o.position_m.x, -3 + 5 / 3.6 * t, 1e-9);
  EXPECT_NEAR(o.velocity_mps.x, 5 / 3.6, 1e-9);
  EXPECT_NEAR(o.velocity_mps.y, 0.0, 1e-9);
  EXPECT_TRUE(o.moving);
  const safeland::CameraModel model(f.intrinsics);
  const auto px = model.groundToPixel(o.position_m, 15.0, f.vehicle);
  EXPECT_NEAR(o.center_px.x, px.x, 1e-6);
  EXPECT_NEAR(o.center_px.y, px.y, 1e-6);
  EXPECT_NEAR(o.velocity_px_per_s.x, 5 / 3.6 * f.intrinsics.fx_px / 15.0, 1e-6);
  // The rendered silhouette box contains the footprint centre.
  EXPECT_LE(o.box_px.x_px, px.x);
  EXPECT_GE(o.box_px.x_px + o.box_px.width_px, px.x);
}

// --- determinism -----------------------------------------------------------------------------

TEST(SimSceneDeterminism, SameSeedSameFramesDifferentSeedDiffers) {
  auto run = [](long long seed) {
    auto src = make({{"random_seed", 5LL}, {"seed", seed}, {"width_px", 160LL}, {"height_px", 120LL},
                     {"ground_m_per_px", 0.1}, {"depth_invalid_fraction", 0.05}, {"rangefinder_dropout_probability", 0.2}});
    std::vector<cv::Mat> out;
    std::vector<double> rf;
    safeland::Frame f;
    safeland::GroundTruth g;
    for (int i = 0; i < 5; ++i) {
      EXPECT_TRUE(src->read(f, g).isOk());
      out.push_back(f.image_bgr.clone());
      out.push_back(f.depth_m.clone());
      rf.push_back(f.rangefinder_altitude_m.value_or(-1.0));
    }
    return std::make_pair(out, rf);
  };
  const auto a = run(1), b = run(1), c = run(2);
  ASSERT_EQ(a.first.size(), b.first.size());
  bool any_difference = false;
  for (size_t i = 0; i < a.first.size(); ++i) {
    const cv::Mat& x = a.first[i];
    const cv::Mat& y = b.first[i];
    ASSERT_EQ(x.total() * x.elemSize(), y.total() * y.elemSize());
    EXPECT_EQ(std::memcmp(x.data, y.data, x.total() * x.elemSize()), 0) << "mat " << i;  // NaN bits too
    const cv::Mat& z = c.first[i];
    any_difference = any_difference || std::memcmp(x.data, z.data, x.total() * x.elemSize()) != 0;
  }
  EXPECT_EQ(a.second, b.second);
  EXPECT_TRUE(any_difference);
  EXPECT_NE(a.second, c.second);
}

TEST(SimSceneDeterminism, ScalarAndVectorGroundResamplingAgree) {
  auto render = [](bool scalar) {
    if (scalar) setenv("SAFELAND_SIM_NO_AVX2", "1", 1);
    auto src = make({{"random_seed", 5LL}, {"width_px", 203LL}, {"height_px", 117LL}, {"ground_m_per_px", 0.1},
                     {"image_noise_sigma", 0.0}, {"control", std::string("script")},
                     {"set", std::string("drone.script=[{mode: velocity, velocity_mps: [3, -1, -1]}]")}});
    unsetenv("SAFELAND_SIM_NO_AVX2");
    std::vector<cv::Mat> out;
    safeland::Frame f;
    safeland::GroundTruth g;
    for (int i = 0; i < 90; ++i) {
      EXPECT_TRUE(src->read(f, g).isOk());
      if (i % 30 == 0) out.push_back(f.image_bgr.clone());
    }
    return out;
  };
  const auto scalar = render(true), vector = render(false);
  ASSERT_EQ(scalar.size(), vector.size());
  for (size_t i = 0; i < scalar.size(); ++i) EXPECT_EQ(cv::norm(scalar[i], vector[i], cv::NORM_INF), 0.0) << i;
}

// --- drone -----------------------------------------------------------------------------------

TEST(SimSceneDrone, PositionSetpointReachedWithinSpeedAndAccelerationLimits) {
  Params p = quietScene();
  p["width_px"] = 64LL;
  p["height_px"] = 48LL;
  p["start_height_m"] = 20.0;
  p["max_horizontal_speed_mps"] = 5.0;
  p["max_accel_mps2"] = 3.0;
  auto src = make(p);
  safeland::Decision d;
  d.state = safeland::MissionState::kApproach;
  d.setpoint.mode = safeland::SetpointMode::kPosition;
  d.setpoint.position_m = {20.0, 0.0, 20.0};
  safeland::Frame f;
  safeland::GroundTruth g;
  double reached_s = -1, max_speed = 0, max_accel = 0;
  safeland::Vec3 prev_v{};
  for (int i = 0; i < 30 * 15; ++i) {
    ASSERT_TRUE(src->read(f, g).isOk());
    src->applyFeedback(d);
    const auto& v = f.vehicle.velocity_mps;
    max_speed = std::max(max_speed, std::hypot(v.x, v.y));
    const double a = std::sqrt(std::pow(v.x - prev_v.x, 2) + std::pow(v.y - prev_v.y, 2) + std::pow(v.z - prev_v.z, 2)) * 30.0;
    max_accel = std::max(max_accel, a);
    prev_v = v;
    const double err = std::hypot(f.vehicle.position_m.x - 20.0, f.vehicle.position_m.y);
    if (reached_s < 0 && err < 0.1) reached_s = f.time_s;
  }
  // Lower bound: 20 m at 5 m/s. Upper bound: acceleration ramp (5/3 s) + cruise (4 s) + the
  // position loop's exponential tail from 5 m to 0.1 m at gain 1/s (ln 50 = 3.9 s).
  ASSERT_GT(reached_s, 0) << "setpoint never reached";
  EXPECT_GT(reached_s, 4.0);
  EXPECT_LT(reached_s, 5.0 / 3.0 + 4.0 + std::log(50.0) + 0.2);
  EXPECT_LE(max_speed, 5.0 + 1e-9);
  EXPECT_LE(max_accel, 3.0 + 1e-6);
  EXPECT_NEAR(f.vehicle.position_m.z, 20.0, 1e-6);
}

TEST(SimSceneDrone, TouchdownOnFreeGroundEndsTheStream) {
  Params p = quietScene();
  p["width_px"] = 64LL;
  p["height_px"] = 48LL;
  p["start_height_m"] = 4.0;
  p["max_vertical_speed_mps"] = 1.0;
  p["stop_after_landed_s"] = 0.5;
  auto src = make(p);
  safeland::Decision d;
  d.state = safeland::MissionState::kDescend;
  d.setpoint.mode = safeland::SetpointMode::kVelocity;
  d.setpoint.velocity_mps = {0.0, 0.0, -3.0};  // clamped to 1 m/s
  safeland::Frame f;
  safeland::GroundTruth g;
  double touchdown_s = -1;
  int frames = 0;
  safeland::Status st;
  while ((st = src->read(f, g)).isOk() && frames < 1000) {
    src->applyFeedback(d);
    ++frames;
    if (touchdown_s < 0 && g.touched_down) touchdown_s = f.time_s;
  }
  ASSERT_TRUE(st.isEndOfStream());
  ASSERT_GT(touchdown_s, 0);
  // 4 m at 1 m/s after a 1/3 s ramp at 3 m/s^2.
  EXPECT_NEAR(touchdown_s, 4.0 + 1.0 / 6.0, 0.15);
  EXPECT_NEAR(f.time_s - touchdown_s, 0.5, 1.5 / 30.0);
  EXPECT_TRUE(g.touchdown_footprint_free);
  EXPECT_NEAR(g.height_m, 0.0, 0.05);
}

TEST(SimSceneDrone, TouchdownNextToAnObstacleIsNotFree) {
  Params p = quietScene("obstacles=[{kind: car, center_m: [0.2, 1.4], yaw_deg: 0}]");  // 1.8 m wide: edge at y = 0.5
  p["width_px"] = 64LL;
  p["height_px"] = 48LL;
  p["start_height_m"] = 3.0;
  p["drone_radius_m"] = 0.6;
  auto src = make(p);
  safeland::Decision d;
  d.state = safeland::MissionState::kDescend;
  d.setpoint.mode = safeland::SetpointMode::kVelocity;
  d.setpoint.velocity_mps = {0.0, 0.0, -1.0};
  safeland::Frame f;
  safeland::GroundTruth g;
  for (int i = 0; i < 300 && src->read(f, g).isOk(); ++i) src->applyFeedback(d);
  ASSERT_TRUE(g.touched_down);
  EXPECT_FALSE(g.touchdown_footprint_free);
}

TEST(SimSceneDrone, ScriptedHoverWithoutFeedbackKeepsPosition) {
  Params p = quietScene();
  p["width_px"] = 64LL;
  p["height_px"] = 48LL;
  p["max_duration_s"] = 2.0;
  auto src = make(p);
  safeland::Frame f;
  safeland::GroundTruth g;
  int frames = 0;
  while (src->read(f, g).isOk()) ++frames;
  EXPECT_EQ(frames, 61);  // t = 0 .. 2 s at 30 fps
  EXPECT_NEAR(f.vehicle.position_m.z, 20.0, 1e-9);  // built-in default height
}

TEST(SimSceneSensors, MotionBlurSmearsAlongTheMotionOnly) {
  auto gradients = [](int blur) {
    auto src = make({{"width_px", 160LL}, {"height_px", 120LL}, {"fx_px", 300.0}, {"start_height_m", 10.0},
                     {"image_noise_sigma", 0.0}, {"motion_blur", static_cast<long long>(blur)}, {"exposure_s", 0.05},
                     {"control", std::string("script")},
                     {"set", std::string("ground.extent_m=[-8,-8,24,8];ground.m_per_px=0.03;"
                                         "drone.script=[{mode: velocity, velocity_mps: [5, 0, 0]}]")}});
    safeland::Frame f;
    safeland::GroundTruth g;
    for (int i = 0; i <= 90; ++i) EXPECT_TRUE(src->read(f, g).isOk());  // 3 s: cruising at 5 m/s
    EXPECT_NEAR(f.vehicle.velocity_mps.x, 5.0, 1e-6);
    cv::Mat gray, gx, gy;
    cv::cvtColor(f.image_bgr, gray, cv::COLOR_BGR2GRAY);
    cv::Sobel(gray, gx, CV_32F, 1, 0);
    cv::Sobel(gray, gy, CV_32F, 0, 1);
    return std::make_pair(cv::norm(gx), cv::norm(gy));
  };
  // 5 m/s at 10 m with fx 300: 150 px/s, i.e. a 7.5 px smear along u during 50 ms.
  const auto sharp = gradients(0), blurred = gradients(1);
  const double ratio_u = blurred.first / sharp.first, ratio_v = blurred.second / sharp.second;
  std::printf("motion blur: gradient energy kept along u %.2f, along v %.2f\n", ratio_u, ratio_v);
  EXPECT_LT(ratio_u, 0.6);
  EXPECT_GT(ratio_v, ratio_u + 0.1);  // smear along the motion, not across it
}

// --- range finder ----------------------------------------------------------------------------

TEST(SimSceneRangefinder, DropoutsYieldEmptyReadings) {
  for (double prob : {0.0, 0.3, 1.0}) {
    Params p = quietScene();
    p["width_px"] = 32LL;
    p["height_px"] = 24LL;
    p["rangefinder_dropout_probability"] = prob;
    p["rangefinder_noise_m"] = 0.05;
    auto src = make(p);
    safeland::Frame f;
    safeland::GroundTruth g;
    int empty = 0;
    const int n = 600;
    double sum = 0, sum2 = 0;
    int got = 0;
    for (int i = 0; i < n; ++i) {
      ASSERT_TRUE(src->read(f, g).isOk());
      if (!f.rangefinder_altitude_m) {
        ++empty;
        EXPECT_NEAR(f.altitudeM(), 20.0, 1e-9);  // falls back to the vehicle state
        continue;
      }
      sum += *f.rangefinder_altitude_m, sum2 += std::pow(*f.rangefinder_altitude_m, 2), ++got;
    }
    // Binomial: sd of the fraction is sqrt(p (1-p) / n) = 0.019 at p = 0.3; allow 4 sd.
    EXPECT_NEAR(empty / static_cast<double>(n), prob, 0.075);
    if (got > 100) {
      const double mean = sum / got, sd = std::sqrt(sum2 / got - mean * mean);
      EXPECT_NEAR(mean, 20.0, 0.02);
      EXPECT_NEAR(sd, 0.05, 0.01);
    }
  }
}

// --- scenarios and overrides -----------------------------------------------------------------

TEST(SimSceneScenario, EveryScenarioFileRendersFrames) {
  for (const char* name : {"rural", "urban", "suburban", "dynamic"}) {
    const std::string path = scenarioDir() + "/" + name + ".yaml";
    ASSERT_TRUE(std::filesystem::exists(path)) << path;
    auto src = make({{"scenario", path}, {"render_scale", 0.2}, {"ground_m_per_px", 0.2}});
    safeland::Frame f;
    safeland::GroundTruth g;
    ASSERT_TRUE(src->read(f, g).isOk()) << name;
    EXPECT_EQ(f.image_bgr.cols, 256) << name;
    EXPECT_EQ(f.image_bgr.rows, 144) << name;
    EXPECT_TRUE(g.valid);
    EXPECT_FALSE(g.obstacles.empty()) << name;
    EXPECT_GT(cv::countNonZero(g.free_mask), 0) << name;
  }
}

TEST(SimSceneScenario, DynamicSceneHasTheTableTwoSpeeds) {
  auto src = make({{"scenario", scenarioDir() + "/dynamic.yaml"}, {"render_scale", 0.1}, {"ground_m_per_px", 0.2}});
  safeland::Frame f;
  safeland::GroundTruth g;
  for (int i = 0; i < 30 * 10; ++i) ASSERT_TRUE(src->read(f, g).isOk());  // t = 10 s, everyone moving
  std::vector<double> speeds_kmh;
  for (const auto& o : g.objects) speeds_kmh.push_back(std::hypot(o.velocity_mps.x, o.velocity_mps.y) * 3.6);
  for (double want : {5.0, 10.2, 16.0})
    EXPECT_TRUE(std::any_of(speeds_kmh.begin(), speeds_kmh.end(), [&](double s) { return std::abs(s - want) < 1e-6; }))
        << want << " km/h missing";
}

TEST(SimSceneScenario, ParamsOverrideTheScenario) {
  auto src = make({{"scenario", scenarioDir() + "/dynamic.yaml"},
                   {"width_px", 200LL},
                   {"height_px", 100LL},
                   {"fx_px", 150.0},
                   {"ground_m_per_px", 0.2},
                   {"set", std::string("drone.start_m=[1, 2, 12];objects=[]")}});
  safeland::Frame f;
  safeland::GroundTruth g;
  ASSERT_TRUE(src->read(f, g).isOk());
  EXPECT_EQ(f.image_bgr.cols, 200);
  EXPECT_EQ(f.image_bgr.rows, 100);
  EXPECT_DOUBLE_EQ(f.intrinsics.fx_px, 150.0);
  EXPECT_DOUBLE_EQ(f.vehicle.position_m.x, 1.0);
  EXPECT_DOUBLE_EQ(f.vehicle.position_m.y, 2.0);
  EXPECT_DOUBLE_EQ(f.vehicle.position_m.z, 12.0);
  EXPECT_TRUE(g.objects.empty());
  // start_height_m keeps the scenario's x, y.
  auto src2 = make({{"scenario", scenarioDir() + "/dynamic.yaml"}, {"render_scale", 0.1}, {"ground_m_per_px", 0.2},
                    {"start_height_m", 7.5}});
  ASSERT_TRUE(src2->read(f, g).isOk());
  EXPECT_DOUBLE_EQ(f.vehicle.position_m.z, 7.5);
  EXPECT_EQ(f.image_bgr.cols, 128);
}

TEST(SimSceneScenario, RandomScenesHaveMoversCrossingTheStartArea) {
  for (long long scene = 0; scene < 5; ++scene) {
    auto src = make({{"random_seed", scene}, {"width_px", 32LL}, {"height_px", 24LL}, {"fps", 5.0},
                     {"ground_m_per_px", 0.5}, {"max_duration_s", 40.0}});
    safeland::Frame f;
    safeland::GroundTruth g;
    ASSERT_TRUE(src->read(f, g).isOk());
    EXPECT_GE(f.vehicle.position_m.z, 20.0);
    EXPECT_LE(f.vehicle.position_m.z, 30.0);
    EXPECT_GE(g.obstacles.size(), 5u) << "seed " << scene;  // >= 1 building + 3 trees + 1 car
    // Nothing stands in the drone's descent column at the start.
    for (const auto& o : g.obstacles)
      EXPECT_GT(std::hypot(o.center_m.x, o.center_m.y), 2.0) << o.kind << " at the start, seed " << scene;
    std::map<int, double> closest;
    for (const auto& o : g.objects) closest[o.id] = 1e9;
    ASSERT_GE(closest.size(), 2u);
    while (src->read(f, g).isOk())
      for (const auto& o : g.objects)
        if (f.time_s >= 4.8 && f.time_s <= 35.2)
          closest[o.id] = std::min(closest[o.id], std::hypot(o.position_m.x, o.position_m.y));
    // Each passes a point within (15, 12) m of the start between 5 and 35 s.
    for (const auto& [id, d] : closest) EXPECT_LE(d, std::hypot(15.0, 12.0) + 1.0) << "object " << id << ", seed " << scene;
  }
}

namespace {
// Configuring with `p` fails with a message that contains `needle`.
void expectError(const Params& p, const std::string& needle) {
  try {
    make(p);
    ADD_FAILURE() << "accepted: " << needle;
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}
}  // namespace

TEST(SimSceneScenario, BadScenarioValuesAreRejectedWithTheKey) {
  expectError({{"set", std::string("obstacles=[{kind: building, center_m: [1]}]")}}, "obstacles[0].center_m");
  expectError({{"set", std::string("drone.start_m=[0, 0, -3]")}}, "drone.start_m");
  expectError({{"set", std::string("ground.textur=grass")}}, "ground.textur");
  expectError({{"set", std::string("objects=[{kind: person, path_m: [[0, 0], [1, 1]], speed_kmh: -2}]")}}, "speed");
  expectError({{"scenario", std::string("/nonexistent/scene.yaml")}}, "not found");
  expectError({{"set", std::string("novalue")}}, "key.path=value");
  // Found by scenario_fuzz: walking into a list entry that is a plain number threw from yaml-cpp.
  expectError({{"set", std::string("objects=[1, 2];objects.0.x=1")}}, "entry 0 is a value");
  // Found by scenario_fuzz: `random:` holding a scalar used to throw yaml-cpp's "operator[] call on a scalar".
  const std::string scalar_random = ::testing::TempDir() + "/random_scalar.yaml";
  std::ofstream(scalar_random) << "seed: 11\nrandom: 5\n";
  expectError({{"scenario", scalar_random}}, "random_scalar.yaml:2:9: random: expected a map of options");
}

// The d709345 class (yaml-cpp's operator[] on a node whose kind was not checked), found by reading:
// each of these threw yaml-cpp's "operator[] call on a scalar" naming no key, or silently replaced
// (or emptied) a malformed scenario section.
TEST(SimSceneScenario, SectionsOfTheWrongKindAreRefusedNamingTheKey) {
  // A value where a list belongs read as an empty list (size() of a value is 0); a map threw.
  expectError({{"set", std::string("ground.patches=5")}}, "ground.patches: expected a list");
  expectError({{"set", std::string("ground.roads={a: 1}")}}, "ground.roads: expected a list");
  expectError({{"set", std::string("drone.script=7")}}, "drone.script: expected a list");
  // `set` walking through a value replaced it by a map; a name into a list turned the list into a map.
  expectError({{"set", std::string("sensors=5;sensors.depth.noise_k=1")}}, "'sensors.depth.noise_k': 'sensors' is a value");
  expectError({{"set", std::string("objects=[];objects.speed=1")}}, "'objects' is a list: expected an entry number, got 'speed'");
  expectError({{"set", std::string("objects=[{kind: car}];objects.x.kind=car")}}, "'objects' is a list: expected an entry number, got 'x'");
  // A parameter written into a scenario section that is a value: replaced in silence (sensors) or
  // yaml-cpp's BadSubscript out of configure (drone).
  const std::string file = ::testing::TempDir() + "/section_value.yaml";
  std::ofstream(file) << "sensors: 5\ndrone: 3\n";
  expectError({{"scenario", file}, {"depth_noise_k", 0.1}},
              "cannot set sensors.depth.noise_k from the parameters: 'sensors' in the scenario is a value, not a map (in " + file + ")");
  expectError({{"scenario", file}, {"start_height_m", 5.0}},
              "cannot set drone.start_m from the parameters: 'drone' in the scenario is a value, not a map");
  // A generated scene's seed had no check (as<long long>(0): -5 became 4294967291, [1] became 0).
  for (const char* seed : {"-5", "[1]", "1e20"}) {
    std::ofstream(file) << "seed: " << seed << "\nrandom: {generate: true}\n";
    expectError({{"scenario", file}}, file + ":1:7: seed: must be a number in 0..2^32-1");
  }
  // Null sections and lists still read as absent, and parameters still create what is missing.
  std::ofstream(file) << "ground:\n  patches:\n  roads: ~\ndrone:\n";
  EXPECT_NO_THROW(make({{"scenario", file}, {"width_px", 32LL}, {"height_px", 24LL}, {"ground_m_per_px", 0.5},
                        {"start_height_m", 5.0}, {"depth_noise_k", 0.0}}));
}

// `set` and the plugin's parameters walk their key paths with one walker (walkKeyPath): the same
// rules for an absent step, a value and a list entry, and the list step of a value written last.
TEST(SimSceneScenario, SetAndParametersShareOneKeyPathWalker) {
  // A list entry written last, and one walked through: both reach the obstacle.
  auto src = make({{"width_px", 32LL}, {"height_px", 24LL}, {"ground_m_per_px", 0.5},
                   {"set", std::string("objects=[];obstacles=[{kind: box, center_m: [50, 50]}];"
                                       "obstacles.0.center_m.1=60;obstacles.0.height_m=4")}});
  safeland::Frame f;
  safeland::GroundTruth g;
  ASSERT_TRUE(src->read(f, g).isOk());
  ASSERT_EQ(g.obstacles.size(), 1u);
  EXPECT_DOUBLE_EQ(g.obstacles[0].center_m.x, 50.0);
  EXPECT_DOUBLE_EQ(g.obstacles[0].center_m.y, 60.0);
  // The last step into a list names the index and the list's size, as a step in the middle does.
  expectError({{"set", std::string("obstacles=[{kind: box, center_m: [1, 2]}];obstacles.0.center_m.2=3")}},
              "'obstacles.0.center_m.2': index 2 out of range (2 entries)");
  expectError({{"set", std::string("obstacles=[];obstacles.0.kind=box")}}, "'obstacles.0.kind': index 0 out of range (0 entries)");
  // The parameters take map steps only: a list where a section belongs is refused, not indexed.
  const std::string file = ::testing::TempDir() + "/section_list.yaml";
  std::ofstream(file) << "sensors: [1]\n";
  expectError({{"scenario", file}, {"depth_noise_k", 0.1}},
              "cannot set sensors.depth.noise_k from the parameters: 'sensors' in the scenario is a list, not a map (in " + file + ")");
}

TEST(SimSceneScenario, DutCompositeReplaysTheRealTrajectories) {
  SAFELAND_REQUIRE_DATA("dut_campus_topview/intersection_01/intersection_01_traj_ped_filtered.csv");
  auto src = make({{"scenario", scenarioDir() + "/dut_composite.yaml"},
                   {"data_dir", safeland::testing::dataDir()},
                   {"render_scale", 0.25}});
  safeland::Frame f;
  safeland::GroundTruth g;
  ASSERT_TRUE(src->read(f, g).isOk());  // t = 0 = DUT frame 1
  // First row of the pedestrian file: id 0, frame 1, x 5.5523, y 7.7301, vx 1.66483, vy -0.00627.
  const safeland::GroundTruthObject* first = nullptr;
  for (const auto& o : g.objects)
    if (o.id == 1) first = &o;
  ASSERT_NE(first, nullptr);
  EXPECT_EQ(first->kind, "person");
  EXPECT_NEAR(first->position_m.x, 5.552294328451211, 1e-9);
  EXPECT_NEAR(first->position_m.y, 7.730082890621741, 1e-9);
  EXPECT_NEAR(first->velocity_mps.x, 1.6648272405977536, 1e-9);
  EXPECT_NEAR(first->velocity_mps.y, -0.00626984696821978, 1e-9);
  // The background is the real photo: mostly grey asphalt and paving, not the procedural grass.
  const cv::Scalar mean = cv::mean(f.image_bgr);
  EXPECT_LT(std::abs(mean[1] - mean[2]), 25.0);
  // Parked cars are in the truth as obstacles although the photo draws them.
  int cars = 0;
  for (const auto& o : g.obstacles) cars += o.kind == "car";
  EXPECT_EQ(cars, 2);
}

}  // namespace

TEST(SimSceneScenario, DuplicateKeyInAScenarioFileIsRefusedNamingTheLine) {
  const std::string path = ::testing::TempDir() + "/duplicate_scenario.yaml";
  std::ofstream(path) << "camera:\n  height_m: 20\n  height_m: 40\n";
  try {
    safeland::testing::StageHarness::create<safeland::SourceStage>(kType, {{"scenario", path}});
    FAIL() << "a scenario with a duplicate key was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path + ":3:3: duplicate key 'height_m' (first given on line 2"), std::string::npos) << e.what();
  }
}

// Limits instead of hangs (issue 16): scenario numbers beyond +-1e5 are refused naming the key; a
// road endpoint at 1e12 m used to hang `safeland validate` (the markings were drawn every 6 m along
// the whole road; 1e9 m took 19 s).
TEST(SimSceneLimits, CoordinatesBeyondTheLimitAreRefusedNamingTheKey) {
  const std::pair<const char*, const char*> cases[] = {
      {"ground.roads.0.points_m=[[-70,22],[1e12,22]]", "ground.roads[0].points_m[1][0]: must be within +-100000"},
      {"ground.roads.0.points_m=[[-70,22],[1e17,22]]", "ground.roads[0].points_m[1][0]: must be within +-100000"},
      {"ground.roads.0.points_m=[[-70,.nan],[70,22]]", "ground.roads[0].points_m[0][1]: must be finite"},
      {"ground.roads.0.width_m=1e300", "ground.roads[0].width_m: must be within +-100000"},
      {"ground.extent_m=[-1e6,-10,10,10]", "ground.extent_m[0]: must be within +-100000"},
      {"ground.m_per_px=1e-9", "ground.m_per_px: must be in 0.0001..100"},
      {"obstacles=[{kind: tree, center_m: [1e200, 0]}]", "obstacles[0].center_m[0]: must be within +-100000"},
      {"drone.start_m=[0, 0, .inf]", "drone.start_m[2]: must be finite"}};
  for (const auto& [set, message] : cases) {
    try {
      make({{"scenario", scenarioDir() + "/dynamic.yaml"}, {"set", std::string(set)}});
      ADD_FAILURE() << set << ": accepted";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << set << ": " << e.what();
    }
  }
}

// The ground's texture noise grids were sized in metres at fixed cells (6, 1.5, 0.35, 12 m), not in
// mosaic pixels: the largest allowed ground (+-1e5 m) wanted 1.3 TB however coarse the mosaic
// (libFuzzer's out-of-memory in scenario_fuzz; plugins/sim_scene/fuzz/corpus/regression_huge_extent.yaml).
// A cell is now never finer than a mosaic pixel, so a 2000 x 2000-pixel mosaic needs tens of MB.
TEST(SimSceneLimits, LargestGroundAtACoarseMosaicBuildsWithinItsPixelBudget) {
  auto src = make({{"width_px", 32LL}, {"height_px", 24LL}, {"ground_m_per_px", 100.0},
                   {"set", std::string("ground.extent_m=[-100000,-100000,100000,100000];objects=[];obstacles=[]")}});
  safeland::Frame f;
  safeland::GroundTruth g;
  ASSERT_TRUE(src->read(f, g).isOk());
  EXPECT_EQ(f.image_bgr.cols, 32);
}

// A road far longer than the ground (within the limit) renders the ground exactly as the same road
// ending at the ground's edge: only the dashes that can touch the mosaic are drawn.
TEST(SimSceneLimits, RoadFarBeyondTheGroundRendersAsOneEndingAtItsEdge) {
  auto frame = [](const std::string& road) {
    auto source = make({{"width_px", 320LL}, {"height_px", 240LL}, {"fx_px", 200.0}, {"image_noise_sigma", 0.0},
                        {"set", "ground.extent_m=[-30,-30,30,30];ground.m_per_px=0.05;objects=[];obstacles=[];"
                                "ground.roads=[{points_m: " + road + ", width_m: 7, markings: true}]"}});
    safeland::Frame f;
    safeland::GroundTruth truth;
    EXPECT_TRUE(source->read(f, truth).isOk());
    return f.image_bgr.clone();
  };
  const cv::Mat at_edge = frame("[[-30, 5], [30, 5], [30, -30]]");
  const cv::Mat far = frame("[[-30, 5], [99990, 5], [99990, -30]]");
  const cv::Mat diagonal_far = frame("[[-30, 5], [30, 5], [99000, -99000]]");
  ASSERT_FALSE(at_edge.empty());
  // The camera at 25 m sees +-20 m x +-15 m around the start: the road at y = 5 m with its markings.
  EXPECT_EQ(cv::norm(at_edge, far, cv::NORM_INF), 0.0) << "a road beyond the ground changed the ground under the camera";
  EXPECT_EQ(cv::norm(at_edge, diagonal_far, cv::NORM_INF), 0.0);
}

TEST(SimSceneLimits, RandomSceneOptionsAndScenarioFilesAreBounded) {
  const std::string path = ::testing::TempDir() + "/random_bounds.yaml";
  const std::pair<const char*, const char*> cases[] = {
      {"random: {generate: true, buildings: [1, 5000]}", "random.buildings: expected [min, max], whole numbers within 0..1000"},
      {"random: {generate: true, extent_m: 50000}", "random.extent_m: must be in (0, 10000]"},
      {"random: {generate: true, people: [a, b]}", "random.people[0]: expected a number"},
      {"- not a map", "is not a YAML map"},
      // The files a scenario names are refused before reading when they are a device (read with
      // getline / operator>>, /dev/zero was read until memory ran out).
      {"trajectory_sets: [{file: /dev/zero, kind: person, fps: 25}]",
       "trajectory_sets[0].file: trajectory file /dev/zero: not a regular file (a character device); refused before reading"},
      {"ground: {orthophoto: {path: /dev/null, pixels_per_m_file: /dev/zero}}",
       "ground.orthophoto.pixels_per_m_file: file /dev/zero: not a regular file (a character device)"}};
  for (const auto& [text, message] : cases) {
    std::ofstream(path) << text << "\n";
    try {
      make({{"scenario", path}});
      ADD_FAILURE() << text << ": accepted";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << text << ": " << e.what();
    }
  }
  // A device as the scenario is refused before reading (YAML::LoadFile read /dev/zero for ever).
  try {
    make({{"scenario", std::string("/dev/zero")}});
    ADD_FAILURE() << "/dev/zero accepted as a scenario";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("sim_scene: scenario /dev/zero: not a regular file (a character device)"), std::string::npos)
        << e.what();
  }
}

// --- lens models (docs/cameras.md) ---------------------------------------------------------

namespace {

/// Intensity-weighted centroid of the bright pixels (> 170) within `radius_px` of `near`.
bool brightCentroid(const cv::Mat& bgr, safeland::Vec2 near, int radius_px, safeland::Vec2& out) {
  cv::Mat gray;
  cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  const cv::Rect win = cv::Rect(static_cast<int>(near.x) - radius_px, static_cast<int>(near.y) - radius_px, 2 * radius_px + 1,
                                2 * radius_px + 1) &
                       cv::Rect(0, 0, gray.cols, gray.rows);
  cv::Mat mask, grown, weights;
  cv::threshold(gray(win), mask, 170, 255, cv::THRESH_BINARY);
  cv::dilate(mask, grown, cv::Mat(), cv::Point(-1, -1), 2);
  gray(win).convertTo(weights, CV_64F);
  weights -= 84.0;  // asphalt
  weights.setTo(0, weights < 0);
  weights.setTo(0, grown == 0);
  const cv::Moments m = cv::moments(weights);
  if (!(m.m00 > 0)) return false;
  out = {win.x + m.m10 / m.m00, win.y + m.m01 / m.m00};
  return true;
}

struct LensCase {
  std::string name;
  std::string camera_set;  ///< scenario camera.* overrides
  double box_off_axis_deg;  ///< where the flat box goes (inside this lens's image)
};

class SimSceneLens : public ::testing::TestWithParam<LensCase> {};

}  // namespace

TEST_P(SimSceneLens, GroundMarkersAndFreeMaskLandWhereTheCameraModelSays) {
  const double H = 20.0;
  // White discs on plain asphalt at 0-65 degrees off the optical axis, various azimuths; a flat
  // 1.5 m box (1 cm high) at 50 degrees that shows in the free mask.
  struct Marker {
    double off_axis_deg, azimuth_deg, diameter_m;
  };
  const std::vector<Marker> markers{{0, 0, 0.6}, {30, 20, 0.8}, {50, 160, 1.2}, {50, -35, 1.2}, {65, 0, 2.0}, {60, 200, 2.0}};
  std::string patches = "ground.patches=[";
  std::vector<safeland::Vec2> where;
  for (const Marker& m : markers) {
    const double r = H * std::tan(m.off_axis_deg * M_PI / 180), a = m.azimuth_deg * M_PI / 180;
    where.push_back({r * std::cos(a), r * std::sin(a)});
    patches += "{color_bgr: [255, 255, 255], diameter_m: " + std::to_string(m.diameter_m) + ", center_m: [" +
               std::to_string(where.back().x) + "," + std::to_string(where.back().y) + "]},";
  }
  patches.back() = ']';
  const double box_r = H * std::tan(GetParam().box_off_axis_deg * M_PI / 180);
  const safeland::Vec2 box{box_r * std::cos(10 * M_PI / 180), box_r * std::sin(10 * M_PI / 180)};
  const std::string set = GetParam().camera_set + ";ground.texture=asphalt;ground.contrast=0;ground.m_per_px=0.05;" +
                          "ground.extent_m=[-60,-60,60,60];sun.shadow_strength=0;" + patches +
                          ";obstacles=[{kind: box, center_m: [" + std::to_string(box.x) + "," + std::to_string(box.y) +
                          "], size_m: [1.5, 1.5], height_m: 0.01, color_bgr: [40, 40, 40]}]";
  auto src = make({{"width_px", 640LL}, {"height_px", 360LL}, {"start_height_m", H}, {"image_noise_sigma", 0.0}, {"set", set}});
  safeland::Frame f;
  safeland::GroundTruth g;
  ASSERT_TRUE(src->read(f, g).isOk());
  ASSERT_EQ(f.intrinsics.isDistorted(), GetParam().name != "pinhole");
  const safeland::CameraModel model(f.intrinsics);
  for (size_t i = 0; i < markers.size(); ++i) {
    const safeland::Vec2 expect = model.groundToPixel(where[i], H, f.vehicle);
    if (expect.x < 10 || expect.y < 10 || expect.x > 629 || expect.y > 349) continue;  // outside this lens's image
    safeland::Vec2 got;
    ASSERT_TRUE(brightCentroid(f.image_bgr, expect, 20, got)) << GetParam().name << " marker " << i;
    std::printf("%s marker at %.0f deg: error %.3f, %.3f px\n", GetParam().name.c_str(), markers[i].off_axis_deg,
                got.x - expect.x, got.y - expect.y);
    EXPECT_NEAR(got.x, expect.x, 0.5) << GetParam().name << " marker " << i;
    EXPECT_NEAR(got.y, expect.y, 0.5) << GetParam().name << " marker " << i;
  }
  // The free mask's hole for the flat box is centred where the model puts the box.
  const safeland::Vec2 expect = model.groundToPixel(box, H, f.vehicle);
  const cv::Rect win = cv::Rect(static_cast<int>(expect.x) - 25, static_cast<int>(expect.y) - 25, 51, 51) & cv::Rect(0, 0, 640, 360);
  cv::Mat hole = g.free_mask(win) == 0;
  const cv::Moments m = cv::moments(hole, true);
  ASSERT_GT(m.m00, 10.0) << GetParam().name << ": the box is not in the free mask";
  ASSERT_GT(g.free_mask.at<std::uint8_t>(cv::Point(static_cast<int>(expect.x), static_cast<int>(expect.y)) + cv::Point(0, 20)), 0)
      << "free ground next to the box";
  // Pixel centres of the nearest-neighbour mask: its centroid carries up to a few tenths of a pixel
  // of quantisation over a hole some 8 x 15 px across.
  std::printf("%s free-mask hole at %.0f deg: error %.3f, %.3f px\n", GetParam().name.c_str(), GetParam().box_off_axis_deg, win.x + m.m10 / m.m00 - expect.x,
              win.y + m.m01 / m.m00 - expect.y);
  // Against the model: cv::fillConvexPoly's rasterisation puts a filled polygon's pixels up to
  // a few tenths of a pixel up-left of the exact polygon; today's pinhole renderer shows -0.33 px
  // here too (the "pinhole" case), so the bound is 0.75 px, not the markers' 0.5 px.
  EXPECT_NEAR(win.x + m.m10 / m.m00, expect.x, 0.75);
  EXPECT_NEAR(win.y + m.m01 / m.m00, expect.y, 0.75);
  // Against the image: the dark box in the image and the hole in the mask are the same pixels.
  cv::Mat gray;
  cv::cvtColor(f.image_bgr(win), gray, cv::COLOR_BGR2GRAY);
  const cv::Moments dark = cv::moments(gray < 62, true);  // box 40, asphalt 84
  ASSERT_GT(dark.m00, 10.0);
  std::printf("%s free-mask hole vs dark box in the image: %.3f, %.3f px\n", GetParam().name.c_str(),
              m.m10 / m.m00 - dark.m10 / dark.m00, m.m01 / m.m00 - dark.m01 / dark.m00);
  EXPECT_NEAR(m.m10 / m.m00, dark.m10 / dark.m00, 0.25);
  EXPECT_NEAR(m.m01 / m.m00, dark.m01 / dark.m00, 0.25);
}

INSTANTIATE_TEST_SUITE_P(
    Lenses, SimSceneLens,
    ::testing::Values(LensCase{"fisheye150", "camera.model=fisheye;camera.hfov_deg=150;camera.distortion=[0.02,-0.005,0.001,-0.0002]", 50.0},
                      LensCase{"radtan", "camera.model=radtan;camera.fx_px=400;camera.distortion=[-0.2,0.05,0.001,-0.001,0]", 35.0},
                      LensCase{"pinhole", "camera.fx_px=400", 35.0}),
    [](const ::testing::TestParamInfo<LensCase>& i) { return i.param.name; });

TEST(SimSceneLens, FisheyeHfovPutsTheEdgePixelsAt75Degrees) {
  auto src = make({{"width_px", 640LL}, {"height_px", 360LL}, {"camera_model", std::string("fisheye")}, {"hfov_deg", 150.0},
                   {"distortion_coeffs", std::string("0.01, 0, 0, 0")},
                   {"image_noise_sigma", 0.0},
                   {"set", std::string("ground.extent_m=[-20,-20,20,20];ground.m_per_px=0.1")}});
  safeland::Frame f;
  safeland::GroundTruth g;
  ASSERT_TRUE(src->read(f, g).isOk());
  EXPECT_EQ(f.intrinsics.distortion, safeland::DistortionModel::kFisheye);
  EXPECT_EQ(f.intrinsics.distortion_coeffs[0], 0.01);  // the distortion_coeffs param reached the lens
  const safeland::CameraModel model(f.intrinsics);
  for (double u : {0.0, 639.0}) {
    const safeland::Vec2 ray = model.pixelToRay({u, f.intrinsics.cy_px});
    EXPECT_NEAR(std::atan(std::hypot(ray.x, ray.y)) * 180 / M_PI, 75.0, 1e-6);
  }
  // The corners look past max_render_angle_deg (80): not simulated, so black and not free.
  EXPECT_EQ(g.free_mask.at<std::uint8_t>(0, 0), 0);
  EXPECT_EQ(f.image_bgr.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));
  EXPECT_TRUE(std::isnan(f.depth_m.at<float>(0, 0)));
  EXPECT_EQ(g.free_mask.at<std::uint8_t>(180, 320), 255);
}

TEST(SimSceneLens, BadCalibrationFileIsNamed) {
  const std::string path = (std::filesystem::temp_directory_path() / "safeland_sim_badcal.yaml").string();
  std::ofstream(path) << "%YAML:1.0\nimage_width: 640\nimage_height: 360\n";
  try {
    safeland::testing::StageHarness::create<safeland::SourceStage>(kType, {{"calibration_file", path}});
    FAIL() << "a calibration file without camera_matrix was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path + ": missing field 'camera_matrix'"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
}

// --- optional parameters ----------------------------------------------------------------------

// Unset = the scenario's value; the old spelling -1 still means that, with a deprecation warning
// naming the stage and the parameter; 0 and 1 override the scenario.
TEST(SimSceneParams, DepthUnsetSentinelAndExplicitValues) {
  auto depthOf = [](std::optional<long long> depth, std::string* warning) {
    Params p{{"width_px", 64LL}, {"height_px", 48LL}};
    if (depth) p["depth"] = *depth;
    ::testing::internal::CaptureStderr();
    auto src = make(p);
    *warning = ::testing::internal::GetCapturedStderr();
    safeland::Frame f;
    safeland::GroundTruth g;
    EXPECT_TRUE(src->read(f, g).isOk());
    return !f.depth_m.empty();
  };
  std::string warning;
  EXPECT_TRUE(depthOf(std::nullopt, &warning));  // the built-in scene has depth on
  EXPECT_EQ(warning.find("deprecated"), std::string::npos) << warning;
  EXPECT_TRUE(depthOf(-1, &warning));  // the old spelling reads as unset: the scenario's depth
  // The deprecation warning, naming file, line, stage and parameter, comes from the pipeline
  // validator (ConfigValidation.OldSentinelSpellingIsUnsetWithADeprecationWarning), which this
  // harness-built stage does not pass through; the spec must declare the old spelling for it.
  const auto described = safeland::testing::StageHarness::describe(kType);
  const auto depth_spec = std::find_if(described.params.begin(), described.params.end(),
                                       [](const safeland::ParamSpec& s) { return s.name == "depth"; });
  ASSERT_NE(depth_spec, described.params.end());
  EXPECT_TRUE(depth_spec->isDeprecatedUnset(safeland::ParamValue(-1LL)));
  EXPECT_FALSE(depth_spec->isDeprecatedUnset(safeland::ParamValue(0LL)));
  EXPECT_FALSE(depthOf(0, &warning));
  EXPECT_EQ(warning.find("deprecated"), std::string::npos) << warning;
  EXPECT_TRUE(depthOf(1, &warning));
}

TEST(SimSceneParams, OptionalParametersHaveNoDefaultAndAnExplicitValueOverridesTheScenario) {
  const auto d = safeland::testing::StageHarness::describe(kType);
  for (const char* name : {"depth", "fps", "width_px", "seed", "random_seed"}) {
    auto it = std::find_if(d.params.begin(), d.params.end(), [&](const safeland::ParamSpec& s) { return s.name == name; });
    ASSERT_NE(it, d.params.end()) << name;
    EXPECT_FALSE(it->hasDefault()) << name;
  }
  safeland::Frame f;
  safeland::GroundTruth g;
  auto src = make({{"width_px", 100LL}, {"height_px", 60LL}, {"fps", 5.0}});
  ASSERT_TRUE(src->read(f, g).isOk());
  ASSERT_TRUE(src->read(f, g).isOk());
  EXPECT_EQ(f.image_bgr.cols, 100);  // the scenario's 1280 x 720 overridden
  EXPECT_EQ(f.image_bgr.rows, 60);
  EXPECT_NEAR(f.time_s, 0.2, 1e-9);  // frame 1 at 5 Hz, not the scenario's 30
}
