// Tests of safeland.detector.texture_zones through the real loader (StageHarness), on synthetic
// images whose smooth patches have a known size: the expected zone follows from the geometry.
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/testing/stage_harness.hpp>

namespace {

using safeland::testing::StageHarness;
constexpr const char* kType = "safeland.detector.texture_zones";
constexpr int kWidthPx = 160;
constexpr int kHeightPx = 120;
constexpr double kFxPx = 100.0;

/// Strong random texture (grey levels 0..255 in every channel, sigma ~74): never smooth.
cv::Mat texturedBackground(unsigned seed = 7) {
  cv::Mat image(kHeightPx, kWidthPx, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(image, cv::RNG::UNIFORM, 0, 256);
  return image;
}

/// A smooth square patch of `colour` with faint noise (sigma 1.5 grey levels, far below max_stddev).
void addPatch(cv::Mat& image, cv::Rect rect, cv::Scalar colour, unsigned seed = 11) {
  cv::Mat noise(rect.size(), CV_16SC3);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0, 1.5);
  cv::Mat patch(rect.size(), CV_16SC3, colour);
  patch += noise;
  patch.convertTo(image(rect), CV_8UC3);
}

safeland::Frame makeFrame(const cv::Mat& image, double height_m) {
  safeland::Frame frame;
  frame.image_bgr = image;
  frame.intrinsics = safeland::makeIntrinsics(image.cols, image.rows, kFxPx);
  frame.rangefinder_altitude_m = height_m;
  return frame;
}

safeland::ZoneList detect(const safeland::Frame& frame, const std::map<std::string, safeland::ParamValue>& params = {}) {
  auto detector = StageHarness::create<safeland::DetectorStage>(kType, params);
  safeland::ZoneList zones;
  const safeland::Status status = detector->detect(frame, zones);
  EXPECT_TRUE(status.isOk()) << status.message();
  return zones;
}

const cv::Scalar kGreenBgr(40, 140, 40);
const cv::Scalar kGreyBgr(128, 128, 128);
const cv::Scalar kRedBgr(40, 40, 200);
// A 60 px square at columns 50..109, rows 30..89: centre (79.5, 59.5).
const cv::Rect kSquare(50, 30, 60, 60);
// With the default 9 px window, pixels within 4 px of the texture see it: the smooth region
// shrinks to 52 px, whose inscribed disc has radius 26 px (distance to the first rejected pixel).
constexpr double kExpectedRadiusPx = 30.0 - 4.0;

TEST(TextureZones, GreenSquareGivesItsInscribedDiscInMetres) {
  cv::Mat image = texturedBackground();
  addPatch(image, kSquare, kGreenBgr);
  const double height_m = 20.0;
  const safeland::ZoneList zones = detect(makeFrame(image, height_m));
  ASSERT_GE(zones.size(), 1u);
  const auto& z = zones.front();
  // Centre on the square's centre within one pixel (the maximum of the distance transform of an
  // even-sized square is one of its four central pixels).
  EXPECT_NEAR(z.center_px.x, 79.5, 1.0);
  EXPECT_NEAR(z.center_px.y, 59.5, 1.0);
  EXPECT_NEAR(z.radius_px, kExpectedRadiusPx, 1.5);
  // D = d_px * H / f_px, exactly, from the reported radius.
  EXPECT_NEAR(z.diameter_m, 2.0 * z.radius_px * height_m / kFxPx, 1e-9);
  EXPECT_NEAR(z.diameter_m, 2.0 * kExpectedRadiusPx * height_m / kFxPx, 2.0 * 1.5 * height_m / kFxPx);
  EXPECT_NEAR(z.area_m2, M_PI * z.diameter_m * z.diameter_m / 4.0, 1e-9);
  // Nothing else in the image is smooth: any further zone must lie inside the square.
  for (std::size_t i = 1; i < zones.size(); ++i) {
    EXPECT_TRUE(kSquare.contains(cv::Point(static_cast<int>(zones[i].center_px.x), static_cast<int>(zones[i].center_px.y))));
  }
}

TEST(TextureZones, DiameterScalesWithHeight) {
  cv::Mat image = texturedBackground();
  addPatch(image, kSquare, kGreenBgr);
  const auto low = detect(makeFrame(image, 10.0));
  const auto high = detect(makeFrame(image, 40.0));
  ASSERT_FALSE(low.empty());
  ASSERT_FALSE(high.empty());
  EXPECT_NEAR(high.front().diameter_m / low.front().diameter_m, 4.0, 1e-9);
  EXPECT_DOUBLE_EQ(high.front().radius_px, low.front().radius_px);
}

TEST(TextureZones, ZonesBelowMinDiameterAreDropped) {
  cv::Mat image = texturedBackground();
  addPatch(image, kSquare, kGreenBgr);
  // At 10 m the disc is 2 * 26 * 0.1 = 5.2 m across.
  EXPECT_FALSE(detect(makeFrame(image, 10.0), {{"min_diameter_m", 5.0}}).empty());
  EXPECT_TRUE(detect(makeFrame(image, 10.0), {{"min_diameter_m", 5.5}}).empty());
}

TEST(TextureZones, ColourRule) {
  cv::Mat grey = texturedBackground();
  addPatch(grey, kSquare, kGreyBgr);
  EXPECT_FALSE(detect(makeFrame(grey, 20.0)).empty());
  EXPECT_FALSE(detect(makeFrame(grey, 20.0), {{"surface", std::string("grey")}}).empty());
  EXPECT_TRUE(detect(makeFrame(grey, 20.0), {{"surface", std::string("green")}}).empty());

  cv::Mat red = texturedBackground();
  addPatch(red, kSquare, kRedBgr);
  EXPECT_TRUE(detect(makeFrame(red, 20.0)).empty());
  const auto any = detect(makeFrame(red, 20.0), {{"surface", std::string("any")}});
  ASSERT_FALSE(any.empty());
  EXPECT_NEAR(any.front().radius_px, kExpectedRadiusPx, 1.5);
}

TEST(TextureZones, TextureOnlyGivesNoZone) {
  EXPECT_TRUE(detect(makeFrame(texturedBackground(), 20.0), {{"surface", std::string("any")}, {"min_diameter_m", 0.01}}).empty());
}

TEST(TextureZones, TwoPatchesGiveTwoDiscsThatDoNotOverlap) {
  cv::Mat image = texturedBackground();
  addPatch(image, cv::Rect(5, 10, 70, 70), kGreenBgr, 1);
  addPatch(image, cv::Rect(95, 40, 50, 50), kGreyBgr, 2);
  const auto zones = detect(makeFrame(image, 20.0));
  ASSERT_GE(zones.size(), 2u);
  // Largest first: the 70 px patch (radius 35 - 4 = 31), then the 50 px one (25 - 4 = 21).
  EXPECT_NEAR(zones[0].radius_px, 31.0, 1.5);
  EXPECT_NEAR(zones[1].radius_px, 21.0, 1.5);
  for (std::size_t i = 0; i < zones.size(); ++i)
    for (std::size_t j = i + 1; j < zones.size(); ++j) {
      const double d = std::hypot(zones[i].center_px.x - zones[j].center_px.x, zones[i].center_px.y - zones[j].center_px.y);
      EXPECT_GE(d + 1e-6, zones[i].radius_px + zones[j].radius_px) << "zones " << i << " and " << j << " overlap";
    }
}

TEST(TextureZones, GroundPositionUsesVehicleState) {
  cv::Mat image = texturedBackground();
  addPatch(image, kSquare, kGreenBgr);
  safeland::Frame frame = makeFrame(image, 20.0);
  frame.vehicle.valid = true;
  frame.vehicle.position_m = {100.0, -50.0, 20.0};
  const auto zones = detect(frame);
  ASSERT_FALSE(zones.empty());
  const safeland::CameraModel camera(frame.intrinsics);
  const safeland::Vec2 expected = camera.pixelToGround(zones.front().center_px, 20.0, frame.vehicle);
  EXPECT_NEAR(zones.front().center_ground_m.x, expected.x, 1e-9);
  EXPECT_NEAR(zones.front().center_ground_m.y, expected.y, 1e-9);
  // The square's centre is 0 px / 0 px from the principal point (79.5, 59.5): right below the drone.
  EXPECT_NEAR(zones.front().center_ground_m.x, 100.0, 0.2 * 1.0);
  EXPECT_NEAR(zones.front().center_ground_m.y, -50.0, 0.2 * 1.0);
}

TEST(TextureZones, BadFramesAreInvalidInput) {
  auto detector = StageHarness::create<safeland::DetectorStage>(kType);
  cv::Mat image = texturedBackground();
  addPatch(image, kSquare, kGreenBgr);
  safeland::ZoneList zones;

  EXPECT_EQ(detector->detect(safeland::Frame{}, zones).code(), safeland::Status::Code::kInvalidInput);

  safeland::Frame no_intrinsics = makeFrame(image, 20.0);
  no_intrinsics.intrinsics.fx_px = 0.0;
  EXPECT_EQ(detector->detect(no_intrinsics, zones).code(), safeland::Status::Code::kInvalidInput);

  safeland::Frame no_height = makeFrame(image, 20.0);
  no_height.rangefinder_altitude_m.reset();
  EXPECT_EQ(detector->detect(no_height, zones).code(), safeland::Status::Code::kInvalidInput);

  safeland::Frame wrong_size = makeFrame(image, 20.0);
  wrong_size.intrinsics = safeland::makeIntrinsics(kWidthPx * 2, kHeightPx * 2, kFxPx);
  EXPECT_EQ(detector->detect(wrong_size, zones).code(), safeland::Status::Code::kInvalidInput);
  EXPECT_TRUE(zones.empty());
}

TEST(TextureZones, ContradictoryHueRangeIsRejectedAtConfigure) {
  EXPECT_THROW(StageHarness::create<safeland::DetectorStage>(kType, {{"green_hue_min_deg", 200.0}, {"green_hue_max_deg", 100.0}}),
               std::runtime_error);
}

}  // namespace
