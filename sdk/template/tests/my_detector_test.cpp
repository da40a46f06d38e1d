// The plugin is loaded through the real loader, configured from a parameter map, and called.
#include <gtest/gtest.h>

#include <safeland/camera_model.hpp>
#include <safeland/testing/stage_harness.hpp>

namespace {

safeland::Frame frameFrom(double height_m, int width_px = 160, int height_px = 120, double fx_px = 100.0) {
  safeland::Frame frame;
  frame.image_bgr = cv::Mat(height_px, width_px, CV_8UC3, cv::Scalar(60, 140, 60));
  frame.intrinsics = safeland::makeIntrinsics(width_px, height_px, fx_px);
  frame.rangefinder_altitude_m = height_m;
  return frame;
}

TEST(MyDetector, ZoneHasTheConfiguredGroundSize) {
  auto detector = safeland::testing::StageHarness::create<safeland::DetectorStage>(
      "safeland.detector.my_detector", {{"diameter_m", 4.0}});
  safeland::ZoneList zones;
  ASSERT_TRUE(detector->detect(frameFrom(20.0), zones).isOk());
  ASSERT_EQ(zones.size(), 1u);
  // 4 m seen from 20 m with fx = 100 px: 0.2 m per pixel, so a radius of 2 m / 0.2 = 10 px.
  EXPECT_NEAR(zones[0].radius_px, 10.0, 1e-9);
  EXPECT_NEAR(zones[0].center_px.x, 79.5, 1e-9);
  EXPECT_NEAR(zones[0].center_px.y, 59.5, 1e-9);
}

TEST(MyDetector, NoZoneWhenItDoesNotFitAndInvalidInputWithoutHeight) {
  auto detector = safeland::testing::StageHarness::create<safeland::DetectorStage>("safeland.detector.my_detector");
  safeland::ZoneList zones;
  // 5 m from 2 m: radius 125 px, larger than the 120 px image.
  ASSERT_TRUE(detector->detect(frameFrom(2.0), zones).isOk());
  EXPECT_TRUE(zones.empty());
  safeland::Frame no_height = frameFrom(20.0);
  no_height.rangefinder_altitude_m.reset();
  EXPECT_EQ(detector->detect(no_height, zones).code(), safeland::Status::Code::kInvalidInput);
}

}  // namespace
