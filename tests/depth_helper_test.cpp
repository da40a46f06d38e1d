// Tests of the public depth helper (sdk/depth, safeland/depth.hpp) against values computed here.
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include <safeland/camera_model.hpp>
#include <safeland/depth.hpp>

namespace {

namespace depth = safeland::depth;
using safeland::CameraIntrinsics;
using safeland::Frame;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

TEST(DepthHelper, ValidMeansFiniteAndPositive) {
  for (float z : {kNaN, 0.0f, -0.0f, -1.0f, kInf, -kInf}) EXPECT_FALSE(depth::isValid(z)) << z;
  for (float z : {1e-6f, 0.5f, 12.0f, std::numeric_limits<float>::max()}) EXPECT_TRUE(depth::isValid(z)) << z;
  cv::Mat d(1, 6, CV_32FC1);
  const float values[6] = {kNaN, 0.0f, -2.0f, kInf, 3.0f, 0.25f};
  for (int i = 0; i < 6; ++i) d.at<float>(0, i) = values[i];
  cv::Mat mask, scratch;
  depth::validMask(d, mask, scratch);
  ASSERT_EQ(mask.type(), CV_8UC1);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(mask.at<std::uint8_t>(0, i) != 0, depth::isValid(values[i])) << i;
}

// The one size rule: the image at one scale, to pixel rounding; another aspect ratio is refused.
TEST(DepthHelper, SizeRuleIsOneScaleToPixelRounding) {
  const CameraIntrinsics k = safeland::makeIntrinsics(1280, 720, 1000.0);
  for (auto [cols, rows] : {std::pair{1280, 720}, {640, 360}, {960, 540}, {427, 240}, {426, 240}, {320, 180}, {2560, 1440}})
    EXPECT_EQ(depth::sizeMismatch(k, cols, rows), "") << cols << "x" << rows;
  // 848x480 is within 2 % of 16:9 (the depth detectors' old rule accepted it) but 3 rows off.
  for (auto [cols, rows] : {std::pair{848, 480}, {1280, 716}, {640, 480}, {100, 30}, {0, 0}, {1280, 0}}) {
    const std::string why = depth::sizeMismatch(k, cols, rows);
    EXPECT_NE(why.find(std::to_string(cols) + "x" + std::to_string(rows)), std::string::npos) << why;
    EXPECT_NE(why.find("1280x720"), std::string::npos) << why;
  }
  // An odd width halved by cv::resize rounds: 1281 -> 641 (or 640 by flooring).
  const CameraIntrinsics odd = safeland::makeIntrinsics(1281, 721, 1000.0);
  EXPECT_EQ(depth::sizeMismatch(odd, 641, 361), "");
  EXPECT_EQ(depth::sizeMismatch(odd, 640, 360), "");
}

TEST(DepthHelper, CheckFrameNamesTheStageAndTheProblem) {
  Frame f;
  f.intrinsics = safeland::makeIntrinsics(160, 120, 100.0);
  auto message = [&] { return depth::checkFrame(f, "my_stage").message(); };
  EXPECT_EQ(message(), "my_stage: frame has no depth image");
  f.depth_m = cv::Mat(120, 160, CV_64FC1, cv::Scalar(5.0));
  EXPECT_EQ(message(), "my_stage: depth image is not CV_32FC1 metres");
  f.depth_m = cv::Mat(30, 100, CV_32FC1, cv::Scalar(5.0));
  EXPECT_EQ(message().rfind("my_stage: depth image is 100x30, not the 160x120 image at one scale", 0), 0u) << message();
  f.depth_m = cv::Mat(60, 80, CV_32FC1, cv::Scalar(5.0));
  EXPECT_TRUE(depth::checkFrame(f, "my_stage").isOk());
  f.intrinsics.fx_px = 0.0;
  EXPECT_EQ(message(), "my_stage: invalid camera intrinsics");
  EXPECT_EQ(depth::checkFrame(f, "").message(), "invalid camera intrinsics");
}

// A ground point seen through the image's pinhole lands, after the pixel-centre mapping, on the
// depth pixel that back-projects to it: the depth's pinhole is the image's at the depth's scale.
TEST(DepthHelper, DepthCameraBackProjectsThroughTheScaledPinhole) {
  CameraIntrinsics k = safeland::makeIntrinsics(1280, 720, 1000.0);
  k.cx_px = 650.25, k.cy_px = 351.75, k.fy_px = 990.0;  // off-centre, non-square pixels
  const depth::DepthCamera same = depth::DepthCamera::of(k, 1280, 720);
  EXPECT_FALSE(same.scaled());
  EXPECT_EQ(same.fx_px, k.fx_px);  // bit-identical at scale 1
  EXPECT_EQ(same.cx_px, k.cx_px);
  EXPECT_EQ(same.intrinsics.width_px, 1280);
  for (auto [cols, rows] : {std::pair{640, 360}, {320, 180}, {960, 540}}) {
    const depth::DepthCamera cam = depth::DepthCamera::of(k, cols, rows);
    EXPECT_EQ(cam.intrinsics.width_px, cols);
    EXPECT_EQ(cam.intrinsics.height_px, rows);
    const double z = 20.0;
    for (auto [x, y] : {std::pair{0.0, 0.0}, {-6.5, 3.25}, {9.0, -4.0}}) {
      const safeland::Vec2 image_px{k.cx_px + x * k.fx_px / z, k.cy_px + y * k.fy_px / z};  // pinhole, image pixels
      const safeland::Vec2 d = cam.toDepth(image_px);
      EXPECT_NEAR(cam.x(d.x, z), x, 1e-9) << cols;
      EXPECT_NEAR(cam.y(d.y, z), y, 1e-9) << cols;
      const safeland::Vec2 back = cam.toImage(cam.project(x, y, z));
      EXPECT_NEAR(back.x, image_px.x, 1e-9);
      EXPECT_NEAR(back.y, image_px.y, 1e-9);
    }
    // The outer edges of the first and last pixels are the same rays at every scale.
    EXPECT_NEAR(cam.x(-0.5, 1.0), (-0.5 - k.cx_px) / k.fx_px, 1e-12);
    EXPECT_NEAR(cam.x(cols - 0.5, 1.0), (1280 - 0.5 - k.cx_px) / k.fx_px, 1e-12);
  }
}

TEST(DepthHelper, ForEachPointSkipsInvalidSamplesAndHonoursTheStride) {
  const CameraIntrinsics k = safeland::makeIntrinsics(8, 6, 4.0);
  cv::Mat d(6, 8, CV_32FC1, cv::Scalar(2.0f));
  d.at<float>(0, 0) = kNaN;
  d.at<float>(2, 4) = 0.0f;
  d.at<float>(1, 1) = -1.0f;  // not on the stride-2 grid
  const depth::DepthCamera cam = depth::DepthCamera::of(k, 8, 6);
  std::vector<std::array<float, 3>> pts;
  const std::size_t n = depth::forEachPoint(d, cam, 2, [&](float x, float y, float z) { pts.push_back({x, y, z}); });
  EXPECT_EQ(n, 4u * 3u - 2u);  // 12 grid samples, two of them invalid
  ASSERT_EQ(pts.size(), n);
  // The first valid grid sample is (u, v) = (2, 0): x = (2 - 3.5) * 2 / 4, y = (0 - 2.5) * 2 / 4.
  EXPECT_FLOAT_EQ(pts[0][0], -0.75f);
  EXPECT_FLOAT_EQ(pts[0][1], -1.25f);
  EXPECT_FLOAT_EQ(pts[0][2], 2.0f);
  EXPECT_EQ(depth::forEachPoint(d, cam, 1, [](float, float, float) {}), 48u - 3u);
}

TEST(DepthHelper, MedianOfValidSamplesInADisc) {
  std::vector<float> v{5.0f, 1.0f, 4.0f, 2.0f, 3.0f};
  EXPECT_EQ(depth::medianInPlace(v), 3.0f);
  v = {4.0f, 1.0f, 3.0f, 2.0f};
  EXPECT_EQ(depth::medianInPlace(v), 3.0f);  // rank n/2 of an even count: the upper middle
  v.clear();
  EXPECT_FALSE(depth::medianInPlace(v));

  // Depth = the column index: a disc centred on column 50 has the median 50 by symmetry; NaN on
  // the left third moves the median right, to the median of the valid columns, computed here.
  cv::Mat d(100, 100, CV_32FC1);
  for (int r = 0; r < 100; ++r)
    for (int c = 0; c < 100; ++c) d.at<float>(r, c) = static_cast<float>(c);
  std::vector<float> scratch;
  EXPECT_EQ(depth::medianInDisc(d, 50.0, 40.0, 20.0, scratch), 50.0f);
  EXPECT_GT(scratch.size(), 250u);  // a 2 px grid over a 20 px disc: about pi * 10^2 samples
  d.colRange(0, 45).setTo(kNaN);
  std::vector<float> expected;
  for (double y = 20.0; y <= 60.0; y += 2.0)
    for (double x = 30.0; x <= 70.0; x += 2.0)
      if ((x - 50) * (x - 50) + (y - 40) * (y - 40) <= 400.0 && x >= 45.0) expected.push_back(static_cast<float>(x));
  EXPECT_EQ(depth::medianInDisc(d, 50.0, 40.0, 20.0, scratch), depth::medianInPlace(expected));
  // Fewer valid samples than asked for: nothing.
  d.setTo(kNaN);
  d.at<float>(40, 50) = 7.0f;
  EXPECT_FALSE(depth::medianInDisc(d, 50.0, 40.0, 20.0, scratch, 10));
  EXPECT_EQ(depth::medianInDisc(d, 50.0, 40.0, 20.0, scratch, 1), 7.0f);
  // Partly outside the image: only the pixels inside count.
  EXPECT_EQ(depth::medianInDisc(d, -5.0, -5.0, 3.0, scratch, 1), std::nullopt);
}

}  // namespace
