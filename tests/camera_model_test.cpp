#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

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

// ---- lens models (docs/cameras.md) ----

namespace {

constexpr double kDeg = M_PI / 180.0;

/// A wide-angle lens of moderate barrel distortion, monotonic over the whole 1280x720 image.
CameraIntrinsics radtanLens() {
  CameraIntrinsics k = makeIntrinsics(1280, 720, 900.0);
  k.fy_px = 905.0;
  k.cx_px = 641.3;
  k.cy_px = 357.9;
  k.distortion = DistortionModel::kRadTan;
  k.distortion_coeffs = {-0.12, 0.03, 5e-4, -3e-4, -0.004};
  return k;
}

/// The 150-degree fisheye of docs/cameras.md: equidistant with a little Kannala-Brandt shape.
CameraIntrinsics fisheyeLens() {
  CameraIntrinsics k = makeIntrinsics(1280, 720, 640.0 / (75.0 * kDeg));
  k.distortion = DistortionModel::kFisheye;
  k.distortion_coeffs = {0.02, -0.005, 0.001, -0.0002, 0.0};
  return k;
}

std::string writeTemp(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() / ("safeland_cam_" + std::to_string(::getpid()) + "_" + name);
  std::ofstream(path) << text;
  return path.string();
}

}  // namespace

TEST(CameraModel, DefaultPinholeIsTodaysFormulaBitForBit) {
  // No distortion must keep every zone and track bit-identical: the same expressions, exactly.
  const CameraIntrinsics k = makeIntrinsics(1280, 720, 1000.0);
  const CameraModel camera(k);
  for (double u : {0.0, 17.25, 639.5, 1279.0})
    for (double v : {0.0, 359.5, 719.0}) {
      const Vec2 g = camera.pixelToCameraGround({u, v}, 23.7);
      EXPECT_EQ(g.x, (u - k.cx_px) * 23.7 / k.fx_px);
      EXPECT_EQ(g.y, (v - k.cy_px) * 23.7 / k.fy_px);
      const Vec2 p = camera.cameraGroundToPixel({u * 0.01, v * 0.01}, 23.7);
      EXPECT_EQ(p.x, u * 0.01 * k.fx_px / 23.7 + k.cx_px);
      EXPECT_EQ(p.y, v * 0.01 * k.fy_px / 23.7 + k.cy_px);
    }
}

TEST(CameraModel, RoundTripPixelGroundPixelOverTheImageBothLenses) {
  VehicleState vehicle;
  vehicle.valid = true;
  vehicle.position_m = {3.0, -7.0, 20.0};
  vehicle.yaw_rad = 0.4;
  for (const CameraIntrinsics& k : {radtanLens(), fisheyeLens()}) {
    const CameraModel camera(k);
    double worst_px = 0.0;
    for (int v = 0; v <= 720; v += 40)
      for (int u = 0; u <= 1280; u += 40) {
        const Vec2 pixel{std::min(u, 1279) * 1.0, std::min(v, 719) * 1.0};
        const Vec2 ground = camera.pixelToGround(pixel, 20.0, vehicle);
        const Vec2 back = camera.groundToPixel(ground, 20.0, vehicle);
        worst_px = std::max(worst_px, std::hypot(back.x - pixel.x, back.y - pixel.y));
      }
    EXPECT_LT(worst_px, 1e-6) << toString(k.distortion);
  }
}

TEST(CameraModel, GroundToPixelMatchesOpenCvProjectPoints) {
  // Ground points seen from 20 m (camera axes = ground axes at yaw 0, vehicle at the origin): the
  // 3-D point (x, y, 20) in camera coordinates, projected by OpenCV itself.
  const double H = 20.0;
  std::vector<cv::Point3d> pts;
  for (double x = -30; x <= 30; x += 7.5)
    for (double y = -14; y <= 14; y += 3.5) pts.push_back({x, y, H});
  VehicleState at_origin;
  for (const CameraIntrinsics& k : {radtanLens(), fisheyeLens()}) {
    const cv::Matx33d K(k.fx_px, 0, k.cx_px, 0, k.fy_px, k.cy_px, 0, 0, 1);
    std::vector<cv::Point2d> expected;
    if (k.distortion == DistortionModel::kFisheye) {
      const cv::Vec4d D(k.distortion_coeffs[0], k.distortion_coeffs[1], k.distortion_coeffs[2], k.distortion_coeffs[3]);
      cv::fisheye::projectPoints(pts, expected, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D);
    } else {
      const std::vector<double> D(k.distortion_coeffs.begin(), k.distortion_coeffs.end());
      cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D, expected);
    }
    const CameraModel camera(k);
    for (size_t i = 0; i < pts.size(); ++i) {
      const Vec2 p = camera.groundToPixel({pts[i].x, pts[i].y}, H, at_origin);
      EXPECT_NEAR(p.x, expected[i].x, 1e-9) << toString(k.distortion) << " point " << i;
      EXPECT_NEAR(p.y, expected[i].y, 1e-9) << toString(k.distortion) << " point " << i;
    }
  }
}

TEST(CameraModel, FisheyeEdgePixelLooks75DegreesOffAxis) {
  // Equidistant (k = 0) with fx = 640 px / 75 deg: the middle of the left and right edges look 75
  // degrees off the optical axis, a 150-degree horizontal field of view.
  CameraIntrinsics k = makeIntrinsics(1281, 721, 640.0 / (75.0 * kDeg));
  k.distortion = DistortionModel::kFisheye;
  const CameraModel camera(k);
  for (double u : {0.0, 1280.0}) {
    const Vec2 ray = camera.pixelToRay({u, 360.0});
    EXPECT_NEAR(std::atan(std::hypot(ray.x, ray.y)) / kDeg, 75.0, 1e-9);
  }
  // 20 m below, 75 degrees off axis is 20 tan(75) = 74.6 m away; a ray length H / cos(theta).
  EXPECT_NEAR(camera.pixelToCameraGround({1280.0, 360.0}, 20.0).x, 20.0 * std::tan(75.0 * kDeg), 1e-7);
  EXPECT_NEAR(camera.flatGroundRayLengthM({1280.0, 360.0}, 20.0), 20.0 / std::cos(75.0 * kDeg), 1e-7);
}

TEST(CameraCalibration, ReadsOpenCvFileStorageYaml) {
  const std::string path = writeTemp("cv.yaml", "");
  {
    cv::FileStorage fs(path, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
    fs << "image_width" << 1280 << "image_height" << 720;
    fs << "camera_matrix" << cv::Mat(cv::Matx33d(900, 0, 641.3, 0, 905, 357.9, 0, 0, 1));
    fs << "distortion_coefficients" << cv::Mat(cv::Matx<double, 1, 5>(-0.12, 0.03, 5e-4, -3e-4, -0.004));
  }
  std::ifstream in(path);
  std::string first;
  std::getline(in, first);
  ASSERT_EQ(first, "%YAML:1.0");  // the header yaml-cpp refuses
  CameraIntrinsics k;
  ASSERT_TRUE(loadCameraCalibration(path, k).isOk()) << loadCameraCalibration(path, k).message();
  const CameraIntrinsics want = radtanLens();
  EXPECT_EQ(k.width_px, 1280);
  EXPECT_EQ(k.height_px, 720);
  EXPECT_EQ(k.fx_px, want.fx_px);
  EXPECT_EQ(k.fy_px, want.fy_px);
  EXPECT_EQ(k.cx_px, want.cx_px);
  EXPECT_EQ(k.cy_px, want.cy_px);
  EXPECT_EQ(k.distortion, DistortionModel::kRadTan);
  EXPECT_EQ(k.distortion_coeffs, want.distortion_coeffs);
  std::filesystem::remove(path);
}

TEST(CameraCalibration, ReadsOpenCvFisheyeAndRosCameraInfo) {
  const std::string cvpath = writeTemp("cvfish.yaml",
                                       "%YAML:1.0\n---\nimage_width: 1280\nimage_height: 720\n"
                                       "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                                       "   data: [ 488.9, 0., 639.5, 0., 488.9, 359.5, 0., 0., 1. ]\n"
                                       "distortion_model: fisheye\n"
                                       "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 4\n   dt: d\n"
                                       "   data: [ 0.02, -0.005, 0.001, -0.0002 ]\n");
  CameraIntrinsics k;
  ASSERT_TRUE(loadCameraCalibration(cvpath, k).isOk()) << loadCameraCalibration(cvpath, k).message();
  EXPECT_EQ(k.distortion, DistortionModel::kFisheye);
  EXPECT_EQ(k.distortion_coeffs[3], -0.0002);
  EXPECT_EQ(k.fx_px, 488.9);

  const std::string ros = writeTemp("ros.yaml",
                                    "image_width: 640\nimage_height: 480\ncamera_name: down\n"
                                    "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [500.5, 0, 320.25, 0, 501.0, 240.75, 0, 0, 1]\n"
                                    "distortion_model: plumb_bob\n"
                                    "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [-0.2, 0.05, 0.001, -0.002, 0]\n"
                                    "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n");
  ASSERT_TRUE(loadCameraCalibration(ros, k).isOk()) << loadCameraCalibration(ros, k).message();
  EXPECT_EQ(k.width_px, 640);
  EXPECT_EQ(k.fy_px, 501.0);
  EXPECT_EQ(k.cx_px, 320.25);
  EXPECT_EQ(k.distortion, DistortionModel::kRadTan);
  EXPECT_EQ(k.distortion_coeffs[0], -0.2);
  EXPECT_EQ(k.distortion_coeffs[3], -0.002);

  // A calibration at 640x480 used on 1280x960 images scales the matrix, not the lens.
  CameraIntrinsics big = makeIntrinsics(1280, 960, 1.0);
  ASSERT_TRUE(applyCameraParams("test", "", "", ros, big).isOk());
  EXPECT_DOUBLE_EQ(big.fx_px, 1001.0);
  EXPECT_DOUBLE_EQ(big.cx_px, (320.25 + 0.5) * 2 - 0.5);
  EXPECT_EQ(big.distortion_coeffs[0], -0.2);
  CameraIntrinsics wide = makeIntrinsics(1280, 720, 1.0);
  const Status aspect = applyCameraParams("test", "", "", ros, wide);
  EXPECT_FALSE(aspect.isOk());
  EXPECT_NE(aspect.message().find("640x480"), std::string::npos) << aspect.message();
  std::filesystem::remove(cvpath);
  std::filesystem::remove(ros);
}

TEST(CameraCalibration, BadHeaderAndMissingFieldsAreNamed) {
  // An OpenCV file whose %YAML:1.0 line was lost: read as ROS YAML, it has no camera_matrix.data.
  const std::string noheader = writeTemp("noheader.yaml",
                                         "image_width: 1280\nimage_height: 720\n"
                                         "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                                         "   mat: [ 900., 0., 639.5, 0., 900., 359.5, 0., 0., 1. ]\n"
                                         "distortion_model: plumb_bob\n"
                                         "distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n");
  CameraIntrinsics k;
  Status s = loadCameraCalibration(noheader, k);
  ASSERT_FALSE(s.isOk());
  EXPECT_NE(s.message().find(noheader), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("camera_matrix.data"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("%YAML:1.0"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find(":3:"), std::string::npos) << s.message();  // the line of camera_matrix

  const std::string broken = writeTemp("broken.yaml", "%YAML:1.0\nimage_width: [1280\n");
  s = loadCameraCalibration(broken, k);
  ASSERT_FALSE(s.isOk());
  EXPECT_NE(s.message().find(broken), std::string::npos) << s.message();

  const std::string nodist = writeTemp("nodist.yaml",
                                       "%YAML:1.0\n---\nimage_width: 1280\nimage_height: 720\n"
                                       "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                                       "   data: [ 900., 0., 639.5, 0., 900., 359.5, 0., 0., 1. ]\n");
  s = loadCameraCalibration(nodist, k);
  ASSERT_FALSE(s.isOk());
  EXPECT_NE(s.message().find(nodist + ": missing field 'distortion_coefficients'"), std::string::npos) << s.message();

  const std::string rational = writeTemp("rational.yaml",
                                         "image_width: 640\nimage_height: 480\n"
                                         "camera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}\n"
                                         "distortion_model: rational_polynomial\n"
                                         "distortion_coefficients: {rows: 1, cols: 8, data: [0, 0, 0, 0, 0, 0, 0, 0]}\n");
  s = loadCameraCalibration(rational, k);
  ASSERT_FALSE(s.isOk());
  EXPECT_NE(s.message().find(rational + ":4: field 'distortion_model' is 'rational_polynomial'"), std::string::npos)
      << s.message();
  for (const auto& p : {noheader, broken, nodist, rational}) std::filesystem::remove(p);
}

TEST(CameraCalibration, SourceParamsNameTheParameter) {
  CameraIntrinsics k = makeIntrinsics(1280, 720, 500.0);
  ASSERT_TRUE(applyCameraParams("src", "fisheye", "0.1, 0.01, 0, 0", "", k).isOk());
  EXPECT_EQ(k.distortion, DistortionModel::kFisheye);
  EXPECT_EQ(k.distortion_coeffs[0], 0.1);
  Status s = applyCameraParams("src", "fishy", "", "", k);
  EXPECT_NE(s.message().find("src: parameter 'distortion_model' is 'fishy'"), std::string::npos) << s.message();
  s = applyCameraParams("src", "fisheye", "0.1, x", "", k);
  EXPECT_NE(s.message().find("parameter 'distortion_coeffs': 'x' is not a number"), std::string::npos) << s.message();
  s = applyCameraParams("src", "fisheye", "0.1, 0.2", "", k);
  EXPECT_NE(s.message().find("needs 4 coefficients"), std::string::npos) << s.message();
  s = applyCameraParams("src", "", "", "/nonexistent/cal.yaml", k);
  EXPECT_NE(s.message().find("parameter 'calibration_file'"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("/nonexistent/cal.yaml"), std::string::npos) << s.message();
}
