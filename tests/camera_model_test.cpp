#include <gtest/gtest.h>

#include <safeland/camera_model.hpp>

using namespace safeland;

TEST(CameraModel, PaperEquation2MetricDiameter) {
  // D = d_px * H / f: 100 px at 30 m with f = 700 px is 4.2857 m.
  const CameraModel camera(makeIntrinsics(1280, 720, 700.0));
  EXPECT_NEAR(100 * camera.metresPerPixel(30.0), 4.285714, 1e-6);
}

TEST(CameraModel, PixelGroundRoundTripWithYawAndOffset) {
  const CameraModel camera(makeIntrinsics(1280, 720, 900.0));
  VehicleState vehicle;
  vehicle.valid = true;
  vehicle.position_m = {12.0, -3.0, 25.0};
  vehicle.yaw_rad = 0.7;
  for (double u : {0.0, 333.3, 639.5, 1279.0})
    for (double v : {0.0, 359.5, 700.0}) {
      const Vec2 ground = camera.pixelToGround({u, v}, 25.0, vehicle);
      const Vec2 back = camera.groundToPixel(ground, 25.0, vehicle);
      EXPECT_NEAR(back.x, u, 1e-9);
      EXPECT_NEAR(back.y, v, 1e-9);
    }
  // The principal point looks straight down at the vehicle.
  const Vec2 below = camera.pixelToGround({639.5, 359.5}, 25.0, vehicle);
  EXPECT_NEAR(below.x, 12.0, 1e-12);
  EXPECT_NEAR(below.y, -3.0, 1e-12);
}

TEST(CameraModel, YawRotatesImageAxesIntoGround) {
  const CameraModel camera(makeIntrinsics(101, 101, 100.0));
  VehicleState vehicle;
  vehicle.yaw_rad = M_PI / 2;  // image right (+u) points along ground +y
  const Vec2 ground = camera.pixelToGround({60.0, 50.0}, 10.0, vehicle);  // 10 px right at 10 m = 1 m
  EXPECT_NEAR(ground.x, 0.0, 1e-12);
  EXPECT_NEAR(ground.y, 1.0, 1e-12);
}

TEST(CameraModel, FlatGroundRayLengthIsHOverCosTheta) {
  const CameraModel camera(makeIntrinsics(1001, 1001, 500.0));
  // 500 px off-centre with f = 500 px is 45 degrees: H / cos(45) = H * sqrt(2).
  EXPECT_NEAR(camera.flatGroundRayLengthM({1000.0, 500.0}, 10.0), 10.0 * std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(camera.flatGroundRayLengthM({500.0, 500.0}, 10.0), 10.0, 1e-12);
}

TEST(CameraIntrinsics, SizeMismatchNamesBothSizes) {
  const CameraIntrinsics k = makeIntrinsics(1280, 720, 1000.0);
  EXPECT_EQ(intrinsicsSizeMismatch(k, 1280, 720, "image"), "");
  EXPECT_EQ(intrinsicsSizeMismatch(k, 640, 360, "depth image"),
            "depth image is 640x360 but the camera intrinsics are for 1280x720");
  EXPECT_NE(intrinsicsSizeMismatch(k, 1280, 719, "image"), "");
}
