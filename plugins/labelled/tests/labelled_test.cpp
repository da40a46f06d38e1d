// safeland.source.labelled: frames and ground truth from a labelled folder made here (exact), the
// errors a user meets, and the shared real images with the project's class tables.
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <safeland/testing/stage_harness.hpp>

namespace {

using namespace safeland;
using safeland::testing::StageHarness;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

class LabelledFolder : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) / ("labelled_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    cv::Mat image(60, 80, CV_8UC3);
    cv::RNG(4).fill(image, cv::RNG::UNIFORM, 30, 220);
    cv::imwrite((dir_ / "a_img.png").string(), image);
    labels_ = cv::Mat(60, 80, CV_8UC1, cv::Scalar(2));           // lawn
    labels_(cv::Rect(0, 0, 20, 60)).setTo(1);                     // road strip
    labels_(cv::Rect(40, 10, 20, 20)).setTo(4);                   // a building
    cv::rectangle(labels_, cv::Rect(10, 40, 3, 4), 5, cv::FILLED);  // a person
    cv::rectangle(labels_, cv::Rect(70, 50, 4, 3), 5, cv::FILLED);  // another
    cv::imwrite((dir_ / "a_gt.bmp").string(), labels_);
    std::ofstream(dir_ / "classes.yaml") << "encoding: id\nclasses:\n"
                                            "  - {value: 1, name: road, role: road}\n"
                                            "  - {value: 2, name: lawn, role: landable}\n"
                                            "  - {value: 4, name: building, role: obstacle}\n"
                                            "  - {value: 5, name: person, role: moving}\n";
  }
  std::map<std::string, ParamValue> params() const {
    return {{"images", dir_.string()}, {"image_suffix", std::string("_img")}, {"label_suffix", std::string("_gt")},
            {"classes", (dir_ / "classes.yaml").string()}, {"metres_per_px", 0.05}};
  }
  fs::path dir_;
  cv::Mat labels_;
};

}  // namespace

TEST_F(LabelledFolder, FrameAndTruthFollowTheLabels) {
  auto source = StageHarness::create<SourceStage>("safeland.source.labelled", params());
  Frame frame;
  GroundTruth truth;
  ASSERT_TRUE(source->read(frame, truth).isOk());
  EXPECT_EQ(frame.image_bgr.size(), cv::Size(80, 60));
  EXPECT_DOUBLE_EQ(frame.altitudeM(), 0.05 * 1000.0);
  EXPECT_DOUBLE_EQ(frame.intrinsics.fx_px, 1000.0);
  ASSERT_TRUE(truth.valid);
  EXPECT_DOUBLE_EQ(truth.metres_per_px, 0.05);
  // Free = lawn and road; the building and the two people are not free.
  const int free_expected = 80 * 60 - 20 * 20 - 3 * 4 - 4 * 3;
  EXPECT_EQ(cv::countNonZero(truth.free_mask), free_expected);
  EXPECT_EQ(truth.free_mask.at<uchar>(20, 50), 0);
  EXPECT_EQ(truth.free_mask.at<uchar>(30, 5), 255) << "road is free ground";
  ASSERT_EQ(truth.objects.size(), 2u);
  EXPECT_NEAR(truth.objects[0].center_px.x, 11.0, 1e-9);
  EXPECT_NEAR(truth.objects[0].center_px.y, 41.5, 1e-9);
  EXPECT_DOUBLE_EQ(truth.objects[0].radius_m, 0.5 * 4 * 0.05);
  EXPECT_TRUE(source->read(frame, truth).isEndOfStream());
  source->reset();
  EXPECT_TRUE(source->read(frame, truth).isOk()) << "reset replays";
}

TEST_F(LabelledFolder, MissingLabelsAndBadClassTablesAreErrorsNamingTheFile) {
  fs::remove(dir_ / "a_gt.bmp");
  try {
    StageHarness::create<SourceStage>("safeland.source.labelled", params());
    FAIL() << "accepted an image without labels";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("no label file a_gt.*"));
  }
  cv::imwrite((dir_ / "a_gt.png").string(), labels_);
  std::ofstream(dir_ / "classes.yaml") << "classes:\n  - {value: 1, name: road, role: tarmac}\n";
  try {
    StageHarness::create<SourceStage>("safeland.source.labelled", params());
    FAIL() << "accepted an unknown role";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("classes.yaml:2: role 'tarmac' is none of landable, road, obstacle, moving, water, ignore"));
  }
}

// A class table that is a plain value or a list: yaml-cpp's operator[] threw "operator[] call on a
// scalar" (naming neither file nor key) for the value, and turned the list into a map.
TEST_F(LabelledFolder, ClassTableThatIsNoMapIsRefusedNamingTheFile) {
  for (const char* text : {"5\n", "- {value: 1, name: road, role: road}\n"}) {
    std::ofstream(dir_ / "classes.yaml") << text;
    try {
      StageHarness::create<SourceStage>("safeland.source.labelled", params());
      ADD_FAILURE() << "accepted the class table " << text;
    } catch (const std::runtime_error& e) {
      EXPECT_THAT(e.what(), HasSubstr((dir_ / "classes.yaml").string() + ": expected a map with 'classes'")) << text;
    }
  }
}

// The shared labelled images with the project's class tables (configs/classes): the truth's free
// share equals the share of landable and road labels, counted here from the label image itself.
TEST(LabelledSharedData, VaihingenAndTuGrazFreeMasksMatchTheirLabels) {
  SAFELAND_REQUIRE_DATA("aerial_labelled/isprs_vaihingen/area1_crop_labels.png");
  const std::string data = safeland::testing::dataDir() + "/aerial_labelled/";
  const std::string classes = std::string(SAFELAND_SOURCE_DIR) + "/configs/classes/";
  {
    auto source = StageHarness::create<SourceStage>(
        "safeland.source.labelled", {{"images", data + "isprs_vaihingen"}, {"image_suffix", std::string("_image")},
                                     {"label_suffix", std::string("_labels")}, {"classes", classes + "isprs_vaihingen.yaml"},
                                     {"metres_per_px", 0.09}});
    Frame frame;
    GroundTruth truth;
    ASSERT_TRUE(source->read(frame, truth).isOk());
    const cv::Mat labels = cv::imread(data + "isprs_vaihingen/area1_crop_labels.png", cv::IMREAD_GRAYSCALE);
    EXPECT_EQ(cv::countNonZero(truth.free_mask), cv::countNonZero((labels == 1) | (labels == 3)));
    EXPECT_GT(truth.objects.size(), 5u) << "the crop has parked cars";
    EXPECT_TRUE(source->read(frame, truth).isEndOfStream());
  }
  {
    auto source = StageHarness::create<SourceStage>(
        "safeland.source.labelled", {{"images", data + "tugraz_drone_5class/images"}, {"labels", data + "tugraz_drone_5class/labels"},
                                     {"classes", classes + "tugraz_5class.yaml"}, {"metres_per_px", 0.06}});
    Frame frame;
    GroundTruth truth;
    int images = 0;
    while (source->read(frame, truth).isOk()) {
      ++images;
      EXPECT_GT(cv::countNonZero(truth.free_mask), 0.3 * truth.free_mask.total());
    }
    EXPECT_EQ(images, 4);
  }
}

TEST_F(LabelledFolder, ScaleShowsTheSameGroundFromHigherUp) {
  auto p = params();
  p["scale"] = 0.5;
  auto source = StageHarness::create<SourceStage>("safeland.source.labelled", p);
  Frame frame;
  GroundTruth truth;
  ASSERT_TRUE(source->read(frame, truth).isOk());
  EXPECT_EQ(frame.image_bgr.size(), cv::Size(40, 30));
  EXPECT_DOUBLE_EQ(truth.metres_per_px, 0.1);
  EXPECT_DOUBLE_EQ(frame.altitudeM(), 0.1 * 1000.0) << "twice as high with the same focal length";
  EXPECT_EQ(frame.intrinsics.width_px, 40);
  // The building (40..59, 10..29) covers 2x2 blocks exactly: 10x10 new pixels not free. A person of
  // 3x4 px at (10, 40) and one of 4x3 at (70, 50) each touch 2x2 new pixels, none of them free.
  EXPECT_EQ(truth.free_mask.at<uchar>(10, 25), 0);
  EXPECT_EQ(truth.free_mask.at<uchar>(5, 5), 255);
  const int person_cells = 2 * 2 + 2 * 2;  // (10..12) x (40..43) -> cells 5..6 x 20..21; (70..73) x (50..52) -> 35..36 x 25..26
  EXPECT_EQ(cv::countNonZero(truth.free_mask), 40 * 30 - 10 * 10 - person_cells);
  ASSERT_EQ(truth.objects.size(), 2u) << "small moving objects are kept, not lost in the resampling";
  EXPECT_DOUBLE_EQ(truth.objects[0].radius_m, 0.5 * 2 * 0.1);
}

// At a factor that is no whole number the new pixels' borders cut through old pixels: a person of
// one pixel anywhere must still mark every new pixel it touches as not free and moving.
TEST_F(LabelledFolder, ScaleKeepsAOnePixelPersonAtAFactorThatIsNoWholeNumber) {
  constexpr double kScale = 0.49;
  // Around (38, 28): the new pixels' borders fall at 38.97 and 28.97, so that pixel reaches three
  // neighbours by a sliver only (a corner of 0.03 x 0.03 px), which an 8-bit average rounds away.
  for (int y = 26; y < 30; ++y)
    for (int x = 36; x < 40; ++x) {
      cv::Mat labels(60, 80, CV_8UC1, cv::Scalar(2));  // lawn
      labels.at<std::uint8_t>(y, x) = 5;               // one person's pixel
      cv::imwrite((dir_ / "a_gt.bmp").string(), labels);
      auto p = params();
      p["scale"] = kScale;
      auto source = StageHarness::create<SourceStage>("safeland.source.labelled", p);
      Frame frame;
      GroundTruth truth;
      ASSERT_TRUE(source->read(frame, truth).isOk());
      ASSERT_EQ(frame.image_bgr.size(), cv::Size(39, 29));
      EXPECT_DOUBLE_EQ(truth.metres_per_px, 0.05 * 80 / 39) << "from the frame's width, not the nominal factor";
      // The new pixels the old one overlaps: [x, x + 1) * 39 / 80 in new coordinates, and so for y.
      const double sx = 39.0 / 80, sy = 29.0 / 60;
      const int x0 = static_cast<int>(std::floor(x * sx)), x1 = static_cast<int>(std::ceil((x + 1) * sx)) - 1;
      const int y0 = static_cast<int>(std::floor(y * sy)), y1 = static_cast<int>(std::ceil((y + 1) * sy)) - 1;
      const int touched = (x1 - x0 + 1) * (y1 - y0 + 1);
      EXPECT_EQ(frame.image_bgr.total() - cv::countNonZero(truth.free_mask), static_cast<std::size_t>(touched)) << x << ", " << y;
      for (int v = y0; v <= y1; ++v)
        for (int u = x0; u <= x1; ++u) EXPECT_EQ(truth.free_mask.at<uchar>(v, u), 0) << u << ", " << v;
      ASSERT_EQ(truth.objects.size(), 1u) << x << ", " << y;
      EXPECT_EQ(truth.objects[0].box_px.width_px, x1 - x0 + 1);
      EXPECT_EQ(truth.objects[0].box_px.height_px, y1 - y0 + 1);
    }
}
