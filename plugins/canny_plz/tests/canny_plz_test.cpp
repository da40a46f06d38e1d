// Tests of safeland.detector.canny_plz through the real plugin loader.
#include <algorithm>
#include <cmath>
#include <limits>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/testing/stage_harness.hpp>

#include <safeland/test_scenes/zone_scene.hpp>

namespace {

using safeland::DetectorStage;
using safeland::Frame;
using safeland::ZoneList;
using safeland::testing::StageHarness;
using safeland::synth::Scene;
using safeland::synth::Shape;

constexpr const char* kType = "safeland.detector.canny_plz";

std::shared_ptr<DetectorStage> makeDetector(const std::map<std::string, safeland::ParamValue>& p = {}) {
  return StageHarness::create<DetectorStage>(kType, p);
}

/// A width x height image with focal length fx seen from height_m, with one circular clearing of
/// the given diameter centred at ground (x, y).
Scene clearingScene(int width_px, int height_px, double fx_px, double height_m, double x_m, double y_m,
                    double diameter_m) {
  Scene scene;
  scene.width_px = width_px;
  scene.height_px = height_px;
  scene.fx_px = fx_px;
  scene.height_m = height_m;
  scene.obstacles.push_back(Shape::clearing(x_m, y_m, diameter_m));
  return scene;
}

// A circular clearing of known diameter, seen from a known height: the paper's Eq. 2. The
// accuracy is that of the unbiased estimate (edge_guard off); the guarded radius is tested below.
TEST(CannyPlz, ClearingDiameterMatchesTruth) {
  // 0.015 m/px; the clearing is 266.7 px across, off the pixel grid
  const Scene scene = clearingScene(640, 400, 800.0, 12.0, 0.37, -0.21, 4.0);
  auto det = makeDetector({{"edge_guard", false}});
  ZoneList zones;
  ASSERT_TRUE(det->detect(scene.frame(), zones).isOk());
  ASSERT_FALSE(zones.empty());
  const auto& z = zones.front();
  // Sub-pixel edges: 0.5 % of the diameter is 1.3 px; the method's claim is 0.97 %.
  EXPECT_NEAR(z.diameter_m, 4.0, 0.005 * 4.0);
  EXPECT_NEAR(z.area_m2, M_PI * 4.0, 0.01 * M_PI * 4.0);
  const cv::Point2d truth_px = scene.toPixel(0.37, -0.21);
  EXPECT_NEAR(z.center_px.x, truth_px.x, 1.0);
  EXPECT_NEAR(z.center_px.y, truth_px.y, 1.0);
  EXPECT_NEAR(z.center_ground_m.x, 0.37, 0.02);
  EXPECT_NEAR(z.center_ground_m.y, -0.21, 0.02);
  EXPECT_NEAR(z.radius_px, 0.5 * z.diameter_m / scene.metresPerPixel(), 1e-6);
  EXPECT_DOUBLE_EQ(z.score, z.area_m2);
}

// The default edge guard shrinks every radius by exactly the documented bound (3x3 blur: 1 px,
// 3x3 Sobel: 1 px, parabola offset: 0.5 px, averaging gain: 0.2 px; no resampling) and leaves the
// centre alone.
TEST(CannyPlz, EdgeGuardShrinksRadiusByTheBound) {
  const Scene scene = clearingScene(640, 400, 800.0, 12.0, 0.37, -0.21, 4.0);
  ZoneList guarded, raw;
  ASSERT_TRUE(makeDetector()->detect(scene.frame(), guarded).isOk());
  ASSERT_TRUE(makeDetector({{"edge_guard", false}})->detect(scene.frame(), raw).isOk());
  ASSERT_FALSE(guarded.empty());
  ASSERT_FALSE(raw.empty());
  EXPECT_NEAR(guarded.front().radius_px, raw.front().radius_px - 2.7, 1e-9);
  EXPECT_DOUBLE_EQ(guarded.front().center_px.x, raw.front().center_px.x);
  EXPECT_DOUBLE_EQ(guarded.front().center_px.y, raw.front().center_px.y);
  EXPECT_LT(guarded.front().diameter_m, 4.0);  // conservative: inside the true clearing
}

// Metric size follows H / f: the same image at twice the height gives twice the diameter.
TEST(CannyPlz, DiameterScalesWithAltitude) {
  const Scene scene = clearingScene(480, 360, 600.0, 10.0, 0.0, 0.0, 4.0);
  Frame f = scene.frame();
  auto det = makeDetector({{"min_area_m2", 0.5}});
  ZoneList a, b;
  ASSERT_TRUE(det->detect(f, a).isOk());
  f.rangefinder_altitude_m = 20.0;
  ASSERT_TRUE(det->detect(f, b).isOk());
  ASSERT_FALSE(a.empty());
  ASSERT_FALSE(b.empty());
  EXPECT_NEAR(b.front().diameter_m, 2.0 * a.front().diameter_m, 1e-9);
  EXPECT_NEAR(b.front().area_m2, 4.0 * a.front().area_m2, 1e-9);
}

// Random scenes with cars, buildings, trees: zones are disjoint, inside the image, above the area
// threshold and never overlap a drawn obstacle: tolerance 0 (1e-9 for floating point). The
// truth is the exact analytic clearance and the edge guard subtracts the bound on how far blur,
// Sobel and the sub-pixel stage can move an edge towards the free side, so no tolerance for edge
// localisation is needed. (Without the guard the unbiased estimate goes up to 1.31 px into
// obstacle corners rounded by the blur; see docs/zone-accuracy.md.)
TEST(CannyPlz, ZonesNeverOverlapObstacles) {
  int total = 0;
  for (unsigned seed = 1; seed <= 6; ++seed) {
    const Scene scene = safeland::synth::randomScene(seed, 8.0 + 6.0 * seed, 640, 360, 500.0);
    auto det = makeDetector({{"min_area_m2", 1.0}});
    ZoneList zones;
    ASSERT_TRUE(det->detect(scene.frame(), zones).isOk());
    for (size_t i = 0; i < zones.size(); ++i) {
      const auto& z = zones[i];
      ++total;
      EXPECT_GE(z.area_m2, 1.0);
      EXPECT_GE(2.0 * z.radius_px, 30.0 - 1e-9);  // never narrower than the cluster distance
      if (i > 0) {
        EXPECT_LE(z.score, zones[i - 1].score);
      }
      EXPECT_GE(z.center_px.x - z.radius_px, -0.5 - 1e-6);
      EXPECT_LE(z.center_px.x + z.radius_px, scene.width_px - 0.5 + 1e-6);
      const cv::Point2d g = scene.toGround(z.center_px.x, z.center_px.y);
      EXPECT_GE(scene.clearance(g.x, g.y), 0.5 * z.diameter_m - 1e-9)
          << "seed " << seed << " zone " << i << " at " << z.center_px.x << "," << z.center_px.y;
      for (size_t j = 0; j < i; ++j) {
        const double d = std::hypot(z.center_px.x - zones[j].center_px.x, z.center_px.y - zones[j].center_px.y);
        EXPECT_GE(d, z.radius_px + zones[j].radius_px - 1e-6);
      }
    }
  }
  EXPECT_GT(total, 6);
}

// The working-resolution option keeps the metric size (within the coarser pixel).
TEST(CannyPlz, WorkingResolutionKeepsMetricSize) {
  // 0.02 m/px
  const Scene scene = clearingScene(800, 600, 700.0, 14.0, 0.5, 0.3, 6.0);
  // Accuracy of the unbiased estimate; the guard would take 3.2 working px (0.16 m) off the radius.
  auto det = makeDetector({{"ground_resolution_m", 0.05}, {"blur_ksize_px", 3}, {"edge_guard", false}});
  ZoneList zones;
  ASSERT_TRUE(det->detect(scene.frame(), zones).isOk());
  ASSERT_FALSE(zones.empty());
  // One working pixel is 0.05 m; sub-pixel edges keep the diameter within a fraction of it.
  EXPECT_NEAR(zones.front().diameter_m, 6.0, 0.05);
  EXPECT_NEAR(zones.front().center_ground_m.x, 0.5, 0.05);
}

// An edge-free flat top (a roof) looks like a clearing to the image; depth, when the frame has it,
// says the surface stands 5 m above the ground and the zone is dropped.
TEST(CannyPlz, DepthCheckDropsRaisedZones) {
  const Scene scene = clearingScene(480, 320, 500.0, 20.0, 0.0, 0.0, 8.0);
  Frame f = scene.frame();
  auto det = makeDetector({{"edge_guard", false}});  // unbiased diameter, checked below
  ZoneList zones;
  f.depth_m = cv::Mat(f.image_bgr.size(), CV_32FC1, cv::Scalar(20.0));  // flat ground
  ASSERT_TRUE(det->detect(f, zones).isOk());
  ASSERT_FALSE(zones.empty());
  EXPECT_NEAR(zones.front().diameter_m, 8.0, 0.005 * 8.0);
  f.depth_m.setTo(15.0);  // a roof 5 m up
  ASSERT_TRUE(det->detect(f, zones).isOk());
  EXPECT_TRUE(zones.empty());
  f.depth_m.setTo(std::nan(""));  // no depth anywhere: unobserved ground is never landable
  ASSERT_TRUE(det->detect(f, zones).isOk());
  EXPECT_TRUE(zones.empty());
  auto image_only = makeDetector({{"depth_check_m", 0.0}, {"edge_guard", false}});
  ASSERT_TRUE(image_only->detect(f, zones).isOk());  // the paper's method: the image decides alone
  EXPECT_FALSE(zones.empty());
  f.depth_m.setTo(15.0);
  ASSERT_TRUE(image_only->detect(f, zones).isOk());
  EXPECT_FALSE(zones.empty());
}

// The depth check reads depth by the one size rule (safeland/depth.hpp): a half-size depth
// decides as the full-size one does (the roof 5 m up is dropped, flat ground keeps the same zone);
// depth the check cannot trust (another aspect ratio, not CV_32FC1 metres) is refused naming the
// problem, where before it was used with per-axis scales or silently ignored; with the check off
// (depth_check_m 0) the depth is not read at all.
TEST(CannyPlz, DepthCheckFollowsTheDepthSizeRule) {
  const Scene scene = clearingScene(480, 320, 500.0, 20.0, 0.0, 0.0, 8.0);
  Frame f = scene.frame();
  auto det = makeDetector({{"edge_guard", false}});
  ZoneList full, half;
  f.depth_m = cv::Mat(f.image_bgr.size(), CV_32FC1, cv::Scalar(20.0));
  ASSERT_TRUE(det->detect(f, full).isOk());
  f.depth_m = cv::Mat(160, 240, CV_32FC1, cv::Scalar(20.0));
  const safeland::Status st = det->detect(f, half);
  ASSERT_TRUE(st.isOk()) << st.message();
  ASSERT_FALSE(full.empty());
  ASSERT_EQ(half.size(), full.size());
  EXPECT_EQ(half.front().diameter_m, full.front().diameter_m);
  f.depth_m.setTo(15.0);  // the roof, at half size
  ASSERT_TRUE(det->detect(f, half).isOk());
  EXPECT_TRUE(half.empty());

  for (const cv::Mat& bad : {cv::Mat(100, 240, CV_32FC1, cv::Scalar(20.0)), cv::Mat(320, 480, CV_8UC1, cv::Scalar(20))}) {
    f.depth_m = bad;
    ZoneList zones;
    const safeland::Status refused = det->detect(f, zones);
    EXPECT_EQ(refused.code(), safeland::Status::Code::kInvalidInput);
    EXPECT_EQ(refused.message().rfind("canny_plz: depth image ", 0), 0u) << refused.message();
    EXPECT_TRUE(zones.empty());
    auto image_only = makeDetector({{"depth_check_m", 0.0}, {"edge_guard", false}});
    ASSERT_TRUE(image_only->detect(f, zones).isOk());
    EXPECT_EQ(zones.size(), full.size());
  }
}

/// Distance in pixels from p to the rectangle [x0, x1] x [y0, y1] (0 inside).
double rectDistancePx(double u, double v, double x0, double y0, double x1, double y1) {
  return std::hypot(std::max({x0 - u, 0.0, u - x1}), std::max({y0 - v, 0.0, v - y1}));
}

// Issue 16 item 7 with canny_plz's depth check: an 8 m clearing at 20 m (0.04 m/px) whose depth has
// a 1.2 m square of no return 1.5 m from its centre (a dark box could stand in it). With the gap
// check off (max_depth_gap_m above the hole) the zone covers the hole; with the default 0.5 m no
// zone reaches into it. A 0.3 m hole and 1 % scattered missing pixels (sensor noise) change nothing.
TEST(CannyPlz, DepthGapWiderThanTheLimitIsAnObstacle) {
  const Scene scene = clearingScene(480, 320, 500.0, 20.0, 0.0, 0.0, 8.0);
  Frame f = scene.frame();
  const double cx = f.intrinsics.cx_px, cy = f.intrinsics.cy_px, px_per_m = 500.0 / 20.0;
  auto withHole = [&](double side_m, double noise_fraction) {
    cv::Mat depth(f.image_bgr.size(), CV_32FC1, cv::Scalar(20.0));
    cv::RNG rng(3);
    for (int v = 0; v < depth.rows; ++v)
      for (int u = 0; u < depth.cols; ++u) {
        const double x = (u - cx) / px_per_m - 1.5, y = (v - cy) / px_per_m;
        if ((std::abs(x) < 0.5 * side_m && std::abs(y) < 0.5 * side_m) || rng.uniform(0.0, 1.0) < noise_fraction)
          depth.at<float>(v, u) = std::numeric_limits<float>::quiet_NaN();
      }
    return depth;
  };
  // The hole in pixels (pixel centres inside it, +-half a pixel for the pixel's extent).
  const double hx0 = cx + (1.5 - 0.6) * px_per_m - 0.5, hx1 = cx + (1.5 + 0.6) * px_per_m + 0.5;
  const double hy0 = cy - 0.6 * px_per_m - 0.5, hy1 = cy + 0.6 * px_per_m + 0.5;
  ZoneList reference, zones;
  auto det = makeDetector({{"edge_guard", false}});
  f.depth_m = withHole(0.0, 0.0);
  ASSERT_TRUE(det->detect(f, reference).isOk());
  ASSERT_FALSE(reference.empty());
  EXPECT_NEAR(reference.front().diameter_m, 8.0, 0.005 * 8.0);

  f.depth_m = withHole(1.2, 0.0);
  auto unchecked = makeDetector({{"edge_guard", false}, {"max_depth_gap_m", 2.0}});
  ASSERT_TRUE(unchecked->detect(f, zones).isOk());
  ASSERT_FALSE(zones.empty());  // the old behaviour: the hole is inside the zone
  EXPECT_LT(rectDistancePx(zones.front().center_px.x, zones.front().center_px.y, hx0, hy0, hx1, hy1),
            zones.front().radius_px);
  ASSERT_TRUE(det->detect(f, zones).isOk());
  for (const auto& z : zones)
    EXPECT_GE(rectDistancePx(z.center_px.x, z.center_px.y, hx0, hy0, hx1, hy1), z.radius_px)
        << "zone at (" << z.center_px.x << ", " << z.center_px.y << ") px, r " << z.radius_px << " px reaches into the hole";

  for (const cv::Mat& noisy : {withHole(0.3, 0.0), withHole(0.0, 0.01)}) {
    f.depth_m = noisy;
    ASSERT_TRUE(det->detect(f, zones).isOk());
    ASSERT_EQ(zones.size(), reference.size());
    EXPECT_DOUBLE_EQ(zones.front().diameter_m, reference.front().diameter_m);
  }
}

TEST(CannyPlz, RejectsInvalidInput) {
  auto det = makeDetector();
  Scene scene;
  scene.width_px = 64;
  scene.height_px = 48;
  scene.fx_px = 60.0;
  Frame good = scene.frame();
  ZoneList zones;
  ASSERT_TRUE(det->detect(good, zones).isOk());

  Frame empty = good;
  empty.image_bgr = cv::Mat();
  auto st = det->detect(empty, zones);
  EXPECT_EQ(st.code(), safeland::Status::Code::kInvalidInput);
  EXPECT_NE(st.message().find("image"), std::string::npos);

  Frame bad_k = good;
  bad_k.intrinsics.fx_px = 0.0;
  st = det->detect(bad_k, zones);
  EXPECT_EQ(st.code(), safeland::Status::Code::kInvalidInput);
  EXPECT_NE(st.message().find("intrinsics"), std::string::npos);

  Frame wrong_size = good;
  wrong_size.intrinsics.width_px = 128;
  EXPECT_EQ(det->detect(wrong_size, zones).code(), safeland::Status::Code::kInvalidInput);

  for (double h : {std::nan(""), 0.0, -3.0}) {
    Frame f = good;
    f.rangefinder_altitude_m = h;
    f.vehicle.position_m.z = h;
    st = det->detect(f, zones);
    EXPECT_EQ(st.code(), safeland::Status::Code::kInvalidInput) << h;
    EXPECT_NE(st.message().find("altitude"), std::string::npos);
    EXPECT_TRUE(zones.empty());
  }
  Frame f16 = good;
  good.image_bgr.convertTo(f16.image_bgr, CV_16UC3);
  EXPECT_EQ(det->detect(f16, zones).code(), safeland::Status::Code::kInvalidInput);

  EXPECT_THROW(makeDetector({{"canny_low", -1.0}}), std::runtime_error);
}

// ---- Real photos (ODM Toledo, about 120 m up) --------------------------------------------------

struct PhotoInfo {
  double height_m = 0.0;
  double fx_px = 0.0;
};

PhotoInfo readExif(const std::string& csv, const std::string& file) {
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  PhotoInfo info;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::vector<std::string> cols;
    std::string c;
    while (std::getline(ss, c, ',')) cols.push_back(c);
    if (cols.size() > 21 && cols[0] == file && cols[1] == "FC350") {
      info.height_m = std::stod(cols[6]);
      info.fx_px = std::stod(cols[21]);
    }
  }
  return info;
}

Frame photoFrame(const std::string& file) {
  const std::string dir = safeland::testing::dataDir() + "/odm_toledo_nadir/";
  const PhotoInfo info = readExif(dir + "exif_metadata_all57.csv", file);
  Frame f;
  f.image_bgr = cv::imread(dir + file, cv::IMREAD_COLOR);
  f.intrinsics = safeland::makeIntrinsics(f.image_bgr.cols, f.image_bgr.rows, info.fx_px);
  f.rangefinder_altitude_m = info.height_m;
  return f;
}

/// Boxes marked by hand (full-resolution pixels) around things no zone may cover.
struct Box {
  const char* what;
  cv::Rect2d r;
};

bool circleTouchesBox(const safeland::LandingZone& z, const cv::Rect2d& b) {
  const double nx = std::clamp(z.center_px.x, b.x, b.x + b.width);
  const double ny = std::clamp(z.center_px.y, b.y, b.y + b.height);
  return std::hypot(z.center_px.x - nx, z.center_px.y - ny) < z.radius_px;
}

// The settings README.md recommends for real photos: 0.35 m working resolution, 5x5 pre-blur and a
// 1.5 m margin (edges of a blurred 0.35 m/px image are located to about 4 working pixels on cars).
const std::map<std::string, safeland::ParamValue> kPhotoParams = {
    {"ground_resolution_m", 0.35}, {"blur_ksize_px", 5}, {"margin_m", 1.5}};

TEST(CannyPlzPhotos, OpenFieldYieldsLargeZones) {
  SAFELAND_REQUIRE_DATA("odm_toledo_nadir/DJI_0066.JPG");
  const Frame f = photoFrame("DJI_0066.JPG");
  ASSERT_FALSE(f.image_bgr.empty());
  auto det = makeDetector(kPhotoParams);
  ZoneList zones;
  ASSERT_TRUE(det->detect(f, zones).isOk());
  ASSERT_FALSE(zones.empty());
  // The open field fills the upper half of the frame: the best zone is tens of metres wide
  // (measured 31.1 m, 760 m^2 with the default edge guard; 34.1 m, 913 m^2 without).
  EXPECT_GT(zones.front().diameter_m, 30.0);
  EXPECT_GT(zones.front().area_m2, 700.0);
  EXPECT_LT(zones.front().center_px.y, 900.0);  // in the field, not in the yard
}

struct PhotoCase {
  const char* file;
  std::vector<Box> boxes;  // full-resolution pixels, marked by hand
};

TEST(CannyPlzPhotos, NoZoneCoversCarsOrHouse) {
  const std::vector<PhotoCase> cases = {
      {"DJI_0061.JPG",
       {{"house roof", {1170, 740, 255, 260}},
        {"garage roof", {1100, 1045, 85, 170}},
        {"red car by the house", {1065, 875, 30, 40}},
        {"two parked cars", {2328, 722, 72, 78}},
        {"parked car", {2330, 865, 48, 55}},
        {"utility vehicle", {2095, 760, 105, 55}}}},
      {"DJI_0066.JPG",
       {{"garage roof", {1250, 970, 85, 175}},
        {"house roof", {1025, 1250, 245, 200}},
        {"red car by the house", {1330, 1230, 50, 55}},
        {"parked car (top)", {100, 1250, 48, 52}},
        {"parked car (left)", {0, 1368, 42, 64}},
        {"parked car (middle)", {48, 1365, 54, 82}},
        {"parked car (right)", {96, 1370, 50, 72}},
        {"utility vehicle", {272, 1348, 100, 50}}}},
  };
  for (const PhotoCase& c : cases) {
    const std::string rel = std::string("odm_toledo_nadir/") + c.file;
    SAFELAND_REQUIRE_DATA(rel);
    const Frame f = photoFrame(c.file);
    ASSERT_FALSE(f.image_bgr.empty()) << c.file;
    auto det = makeDetector(kPhotoParams);
    ZoneList zones;
    ASSERT_TRUE(det->detect(f, zones).isOk());
    EXPECT_GE(zones.size(), 10u) << c.file;
    for (const auto& z : zones)
      for (const auto& b : c.boxes)
        EXPECT_FALSE(circleTouchesBox(z, b.r)) << c.file << ": " << b.what << " covered by zone at "
                                               << z.center_px.x << "," << z.center_px.y << " r " << z.radius_px;
  }
}

}  // namespace
