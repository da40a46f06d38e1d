#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <safeland/testing/stage_harness.hpp>

using safeland::Frame;
using safeland::GroundTruth;
using safeland::SourceStage;
using safeland::testing::StageHarness;
namespace fs = std::filesystem;

namespace {

class ReplayFolder : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("safeland_replay_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_ / "images");
    fs::create_directories(dir_ / "depth");
    for (int i = 0; i < 3; ++i) {
      cv::Mat image(48, 64, CV_8UC3, cv::Scalar(10 * i, 20, 30));
      cv::imwrite((dir_ / "images" / cv::format("f%03d.png", i)).string(), image);
      cv::Mat depth(48, 64, CV_16UC1, cv::Scalar(10000 + 1000 * i));  // 10 m, 11 m, 12 m
      depth.at<uint16_t>(0, 0) = 0;                                     // no reading
      cv::imwrite((dir_ / "depth" / cv::format("f%03d.png", i)).string(), depth);
    }
    std::ofstream csv(dir_ / "telemetry.csv");
    csv << "file,time_s,altitude_m,fx_px\n";
    for (int i = 0; i < 3; ++i) csv << cv::format("f%03d.png,%.1f,%.1f,500\n", i, 0.5 * i, 20.0 + i);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(ReplayFolder, ReadsImagesTelemetryAndDepth) {
  auto source = StageHarness::create<SourceStage>(
      "safeland.source.replay", {{"input", (dir_ / "images").string()},
                                 {"telemetry_csv", (dir_ / "telemetry.csv").string()},
                                 {"depth", (dir_ / "depth").string()}});
  Frame frame;
  GroundTruth truth;
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(source->read(frame, truth).isOk());
    EXPECT_EQ(frame.sequence, i);
    EXPECT_DOUBLE_EQ(frame.time_s, 0.5 * i);
    ASSERT_TRUE(frame.rangefinder_altitude_m);
    EXPECT_DOUBLE_EQ(*frame.rangefinder_altitude_m, 20.0 + i);
    EXPECT_DOUBLE_EQ(frame.intrinsics.fx_px, 500.0);
    EXPECT_EQ(frame.image_bgr.at<cv::Vec3b>(5, 5)[0], 10 * i);
    ASSERT_EQ(frame.depth_m.type(), CV_32FC1);
    EXPECT_NEAR(frame.depth_m.at<float>(10, 10), 10.0f + i, 1e-4);
    EXPECT_TRUE(std::isnan(frame.depth_m.at<float>(0, 0))) << "a 0 depth reading must become NaN (invalid)";
    EXPECT_FALSE(truth.valid);
  }
  EXPECT_TRUE(source->read(frame, truth).isEndOfStream());
}

TEST_F(ReplayFolder, MissingInputIsRejectedWithItsPath) {
  try {
    StageHarness::create<SourceStage>("safeland.source.replay", {{"input", (dir_ / "nope").string()}, {"fx_px", 500.0}});
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("nope"), std::string::npos) << e.what();
  }
}

TEST_F(ReplayFolder, BadTelemetryCellNamesRowAndColumn) {
  std::ofstream csv(dir_ / "bad.csv");
  csv << "file,time_s,altitude_m,fx_px\nf000.png,0,20,500\nf001.png,0.5,twenty,500\n";
  csv.close();
  try {
    StageHarness::create<SourceStage>("safeland.source.replay", {{"input", (dir_ / "images").string()},
                                                                 {"telemetry_csv", (dir_ / "bad.csv").string()}});
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("row 3"), std::string::npos) << what;
    EXPECT_NE(what.find("altitude_m"), std::string::npos) << what;
  }
}

TEST_F(ReplayFolder, DepthOfWrongSizeIsAnErrorNamingTheFile) {
  cv::imwrite((dir_ / "depth" / "f001.png").string(), cv::Mat(10, 10, CV_16UC1, cv::Scalar(5000)));
  auto source = StageHarness::create<SourceStage>(
      "safeland.source.replay", {{"input", (dir_ / "images").string()}, {"fx_px", 500.0}, {"depth", (dir_ / "depth").string()}});
  Frame frame;
  GroundTruth truth;
  ASSERT_TRUE(source->read(frame, truth).isOk());
  const auto status = source->read(frame, truth);
  EXPECT_EQ(status.code(), safeland::Status::Code::kInvalidInput);
  EXPECT_NE(status.message().find("f001.png"), std::string::npos) << status.message();
}

TEST_F(ReplayFolder, ImageWithoutTelemetryRowIsAnError) {
  std::ofstream csv(dir_ / "short.csv");
  csv << "file,altitude_m,fx_px\nf000.png,20,500\n";
  csv.close();
  auto source = StageHarness::create<SourceStage>(
      "safeland.source.replay", {{"input", (dir_ / "images").string()}, {"telemetry_csv", (dir_ / "short.csv").string()}});
  Frame frame;
  GroundTruth truth;
  ASSERT_TRUE(source->read(frame, truth).isOk());
  const auto status = source->read(frame, truth);
  EXPECT_FALSE(status.isOk());
  EXPECT_NE(status.message().find("f001.png"), std::string::npos) << status.message();
  // The bad frame is skipped, not retried for ever: the next read is the next frame (here also
  // without a row), then the end.
  const auto next = source->read(frame, truth);
  EXPECT_NE(next.message().find("f002.png"), std::string::npos) << next.message();
  EXPECT_TRUE(source->read(frame, truth).isEndOfStream());
}

TEST(ReplaySharedData, OdmPhotosGetHeightAndFocalLengthFromExifCsv) {
  SAFELAND_REQUIRE_DATA("odm_toledo_nadir/exif_metadata_all57.csv");
  const std::string dir = safeland::testing::dataDir() + "/odm_toledo_nadir";
  auto source = StageHarness::create<SourceStage>(
      "safeland.source.replay", {{"input", dir},
                                 {"telemetry_csv", dir + "/exif_metadata_all57.csv"},
                                 {"altitude_column", std::string("exif_gps_altitude_m")},
                                 {"fx_column", std::string("fx_px_from_sensor")},
                                 {"max_frames", 2LL}});
  Frame frame;
  GroundTruth truth;
  ASSERT_TRUE(source->read(frame, truth).isOk());  // 1JI_0064.JPG sorts first
  EXPECT_EQ(frame.image_bgr.cols, 2400);
  EXPECT_EQ(frame.image_bgr.rows, 1800);
  EXPECT_DOUBLE_EQ(*frame.rangefinder_altitude_m, 122.3);
  EXPECT_DOUBLE_EQ(frame.intrinsics.fx_px, 1404.2);
  ASSERT_TRUE(source->read(frame, truth).isOk());  // DJI_0061.JPG
  EXPECT_DOUBLE_EQ(*frame.rangefinder_altitude_m, 119.7);
  EXPECT_TRUE(source->read(frame, truth).isEndOfStream());
}

TEST(ReplaySharedData, PetsVideoFrames) {
  SAFELAND_REQUIRE_DATA("pets2009_s2l1_vtest/vtest.avi");
  auto source = StageHarness::create<SourceStage>(
      "safeland.source.replay", {{"input", safeland::testing::dataDir() + "/pets2009_s2l1_vtest/vtest.avi"},
                                 {"fx_px", 800.0}, {"frame_step", 100LL}});
  Frame frame;
  GroundTruth truth;
  int frames = 0;
  while (source->read(frame, truth).isOk()) {
    EXPECT_EQ(frame.image_bgr.cols, 768);
    EXPECT_EQ(frame.image_bgr.rows, 576);
    EXPECT_NEAR(frame.time_s, frames * 100 / 10.0, 1e-6);  // 10 fps
    ++frames;
  }
  EXPECT_EQ(frames, 8);  // 795 frames, every 100th: 0, 100, ..., 700
  EXPECT_FALSE(frame.rangefinder_altitude_m) << "no altitude was given";
}

}  // namespace

TEST_F(ReplayFolder, TruncatedJpegIsRefusedNamingTheFile) {
  cv::Mat image(48, 64, CV_8UC3);
  cv::RNG(1).fill(image, cv::RNG::UNIFORM, 0, 255);
  std::vector<std::uint8_t> bytes;
  ASSERT_TRUE(cv::imencode(".jpg", image, bytes));
  for (const auto& f : fs::directory_iterator(dir_ / "images")) fs::remove(f.path());
  std::ofstream(dir_ / "images" / "a_whole.jpg", std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  std::ofstream(dir_ / "images" / "b_cut.jpg", std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), bytes.size() / 2);
  auto source = StageHarness::create<SourceStage>("safeland.source.replay", {{"input", (dir_ / "images").string()}, {"fx_px", 500.0}});
  Frame frame;
  GroundTruth truth;
  ASSERT_TRUE(source->read(frame, truth).isOk());
  const auto status = source->read(frame, truth);
  EXPECT_EQ(status.code(), safeland::Status::Code::kInvalidInput);
  EXPECT_NE(status.message().find("b_cut.jpg: JPEG file is truncated"), std::string::npos) << status.message();
}

TEST_F(ReplayFolder, ByteOrderMarkDuplicateColumnsAndRowsAreRefused) {
  const std::pair<const char*, const char*> cases[] = {
      {"\xEF\xBB\xBF" "file,altitude_m,fx_px\nf000.png,20,500\n", "UTF-8 byte order mark"},
      {"file,altitude_m,altitude_m,fx_px\nf000.png,20,59,500\n", "column 'altitude_m' appears twice in the header (columns 2 and 3)"},
      {"file,altitude_m,fx_px\nf000.png,20,500\nf000.png,59,500\n", "row 3: file 'f000.png' has a row already"}};
  for (const auto& [text, expected] : cases) {
    std::ofstream(dir_ / "bad.csv") << text;
    try {
      StageHarness::create<SourceStage>("safeland.source.replay", {{"input", (dir_ / "images").string()},
                                                                   {"telemetry_csv", (dir_ / "bad.csv").string()}});
      ADD_FAILURE() << "accepted: " << expected;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  }
}

namespace {
std::string huge_header_png() { return std::string(SAFELAND_REPLAY_TEST_DATA) + "/huge_header_60000x60000.png"; }
}  // namespace

// Limits instead of hangs (issue 16): a PNG whose header declares 60000x60000 pixels (69 bytes on
// disk) is refused before it is decoded, naming the file; OpenCV 4.6 threw an assertion without
// the file name (its own limit, OPENCV_IO_MAX_IMAGE_PIXELS, is 2^30 pixels).
TEST_F(ReplayFolder, ImageOrDepthLargerThanTheLimitIsRefusedBeforeDecodingNamingTheFile) {
  fs::copy_file(huge_header_png(), dir_ / "images" / "f001.png", fs::copy_options::overwrite_existing);
  auto source = StageHarness::create<SourceStage>("safeland.source.replay", {{"input", (dir_ / "images").string()}, {"fx_px", 500.0}});
  Frame frame;
  GroundTruth truth;
  ASSERT_TRUE(source->read(frame, truth).isOk());
  safeland::Status status = source->read(frame, truth);
  EXPECT_EQ(status.code(), safeland::Status::Code::kInvalidInput);
  EXPECT_NE(status.message().find("f001.png: image is 60000x60000 pixels, more than the limit of 100000000 (max_image_pixels); not decoded"),
            std::string::npos) << status.message();
  EXPECT_TRUE(source->read(frame, truth).isOk()) << "the next frame is read";

  // The same as a depth frame; and a limit the ordinary 64x48 frames exceed.
  fs::copy_file(dir_ / "images" / "f000.png", dir_ / "images" / "f001.png", fs::copy_options::overwrite_existing);
  fs::copy_file(huge_header_png(), dir_ / "depth" / "f001.png", fs::copy_options::overwrite_existing);
  source = StageHarness::create<SourceStage>("safeland.source.replay", {{"input", (dir_ / "images").string()}, {"fx_px", 500.0},
                                                                        {"depth", (dir_ / "depth").string()}});
  ASSERT_TRUE(source->read(frame, truth).isOk());
  status = source->read(frame, truth);
  EXPECT_NE(status.message().find("depth/f001.png: depth image is 60000x60000 pixels, more than the limit"), std::string::npos)
      << status.message();
  source = StageHarness::create<SourceStage>("safeland.source.replay",
                                             {{"input", (dir_ / "images").string()}, {"fx_px", 500.0}, {"max_image_pixels", 3000.0}});
  status = source->read(frame, truth);
  EXPECT_NE(status.message().find("f000.png: image is 64x48 pixels, more than the limit of 3000"), std::string::npos) << status.message();
}

TEST_F(ReplayFolder, TelemetryBeyondTheLimitsOrNotARegularFileIsRefused) {
  const std::pair<const char*, const char*> cases[] = {
      {"file,altitude_m,fx_px\nf000.png,inf,500\n", "row 2, column 'altitude_m': 'inf' is beyond the limit of +-1e+07"},
      {"file,altitude_m,fx_px\nf000.png,20,1e400\n", "row 2, column 'fx_px': '1e400' is out of range"},
      {"file,altitude_m,x_m\nf000.png,20,-2e7\n", "row 2, column 'x_m': '-2e7' is beyond the limit of +-1e+07"}};
  for (const auto& [text, expected] : cases) {
    std::ofstream(dir_ / "bad.csv") << text;
    try {
      StageHarness::create<SourceStage>("safeland.source.replay", {{"input", (dir_ / "images").string()}, {"fx_px", 500.0},
                                                                   {"telemetry_csv", (dir_ / "bad.csv").string()}});
      ADD_FAILURE() << "accepted: " << expected;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  }
  for (const char* device : {"/dev/zero", "/dev/urandom"}) {
    try {
      StageHarness::create<SourceStage>("safeland.source.replay", {{"input", (dir_ / "images").string()}, {"fx_px", 500.0},
                                                                   {"telemetry_csv", std::string(device)}});
      ADD_FAILURE() << device << " accepted as telemetry";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(std::string("telemetry_csv ") + device + ": not a regular file (a character device)"),
                std::string::npos) << e.what();
    }
  }
}

// cv::imdecode chooses its decoder by content, among every format OpenCV has (and feeds some of them
// through a temporary file in /tmp): a frame that is none of the source's formats is not decoded.
TEST_F(ReplayFolder, FrameInAnotherFormatThanItsExtensionsIsNotDecoded) {
  std::vector<std::uint8_t> hdr;
  ASSERT_TRUE(cv::imencode(".hdr", cv::Mat(48, 64, CV_32FC3, cv::Scalar(0.2, 0.5, 0.7)), hdr));
  ASSERT_FALSE(cv::imdecode(hdr, cv::IMREAD_COLOR).empty()) << "OpenCV decodes it, whatever its name";
  std::ofstream(dir_ / "images" / "f001.png", std::ios::binary).write(reinterpret_cast<const char*>(hdr.data()), hdr.size());
  auto source = StageHarness::create<SourceStage>("safeland.source.replay", {{"input", (dir_ / "images").string()}, {"fx_px", 500.0}});
  Frame frame;
  GroundTruth truth;
  ASSERT_TRUE(source->read(frame, truth).isOk());
  const safeland::Status status = source->read(frame, truth);
  EXPECT_NE(status.message().find("f001.png: image is not a PNG, JPEG, BMP, TIFF or OpenEXR file"), std::string::npos)
      << status.message();
}

// fx_px, altitude_m and max_frames are optional (unset = telemetry, none, all). The old -1 still
// means unset; a fixed value wins over the telemetry column; other values <= 0, which used to be
// read as "from telemetry" too, are refused naming the parameter.
TEST_F(ReplayFolder, OptionalFocalLengthHeightAndFrameCount) {
  const std::string images = (dir_ / "images").string(), csv = (dir_ / "telemetry.csv").string();
  Frame frame;
  GroundTruth truth;
  auto old_spelling = StageHarness::create<SourceStage>(
      "safeland.source.replay", {{"input", images}, {"telemetry_csv", csv}, {"fx_px", -1.0}, {"altitude_m", -1.0}, {"max_frames", -1LL}});
  int frames = 0;
  while (old_spelling->read(frame, truth).isOk()) {
    EXPECT_DOUBLE_EQ(frame.intrinsics.fx_px, 500.0);  // the telemetry's
    ASSERT_TRUE(frame.rangefinder_altitude_m);
    EXPECT_DOUBLE_EQ(*frame.rangefinder_altitude_m, 20.0 + frames);
    ++frames;
  }
  EXPECT_EQ(frames, 3);  // all
  auto fixed = StageHarness::create<SourceStage>(
      "safeland.source.replay", {{"input", images}, {"telemetry_csv", csv}, {"fx_px", 640.0}, {"altitude_m", 7.5}, {"max_frames", 2LL}});
  frames = 0;
  while (fixed->read(frame, truth).isOk()) {
    EXPECT_DOUBLE_EQ(frame.intrinsics.fx_px, 640.0);
    ASSERT_TRUE(frame.rangefinder_altitude_m);
    EXPECT_DOUBLE_EQ(*frame.rangefinder_altitude_m, 7.5);
    ++frames;
  }
  EXPECT_EQ(frames, 2);
  for (const char* name : {"fx_px", "altitude_m"}) {
    try {
      StageHarness::create<SourceStage>("safeland.source.replay", {{"input", images}, {"telemetry_csv", csv}, {name, 0.0}});
      FAIL() << name << " = 0 was accepted";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(std::string("parameter '") + name + "' must be positive"), std::string::npos) << e.what();
    }
  }
}
