// Input sanity (input_checks.hpp): which whole frames are faults, and truncated image files.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <safeland/input_checks.hpp>

using namespace safeland;
using ::testing::HasSubstr;

namespace {
cv::Mat textured(int rows = 120, int cols = 160) {
  cv::Mat image(rows, cols, CV_8UC3);
  cv::RNG(11).fill(image, cv::RNG::UNIFORM, 30, 220);
  return image;
}
}  // namespace

TEST(InputChecks, ConstantSaturatedAndBlackImagesAreFaults) {
  EXPECT_EQ(imageFault(textured()), "");
  EXPECT_THAT(imageFault(cv::Mat(120, 160, CV_8UC3, cv::Scalar::all(128))), HasSubstr("nearly constant"));
  EXPECT_THAT(imageFault(cv::Mat(120, 160, CV_8UC3, cv::Scalar::all(255))), HasSubstr("saturated white"));
  EXPECT_THAT(imageFault(cv::Mat(120, 160, CV_8UC3, cv::Scalar::all(0))), HasSubstr("image black"));
  // A lens cap with sensor noise of +-1 grey level is still constant; a real dark scene is not.
  cv::Mat cap(120, 160, CV_8UC3, cv::Scalar::all(20));
  cv::Mat noise(cap.size(), CV_8UC3);
  cv::RNG(2).fill(noise, cv::RNG::UNIFORM, 0, 3);
  EXPECT_THAT(imageFault(cap + noise), HasSubstr("nearly constant"));
  cv::Mat dusk(120, 160, CV_8UC3);
  cv::RNG(3).fill(dusk, cv::RNG::UNIFORM, 8, 40);
  EXPECT_EQ(imageFault(dusk), "");
  // A frame that is mostly sky-white but shows ground in 5 % of it is not a fault.
  cv::Mat bright(120, 160, CV_8UC3, cv::Scalar::all(255));
  textured(12, 80).copyTo(bright(cv::Rect(0, 0, 80, 12)));
  EXPECT_EQ(imageFault(bright), "");
}

TEST(InputChecks, DepthWithoutAUsablePixelIsAFault) {
  EXPECT_EQ(depthFault(cv::Mat()), "");
  cv::Mat depth(60, 80, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  EXPECT_THAT(depthFault(depth), HasSubstr("no usable pixel"));
  depth.setTo(-3.0f);
  EXPECT_THAT(depthFault(depth), HasSubstr("no usable pixel"));
  depth.setTo(0.0f);
  EXPECT_THAT(depthFault(depth), HasSubstr("no usable pixel"));
  depth.at<float>(59, 79) = 12.5f;  // one reading is a reading: gaps are the stages' business
  EXPECT_EQ(depthFault(depth), "");
  Frame frame;
  frame.image_bgr = textured();
  frame.depth_m = cv::Mat(60, 80, CV_32FC1, cv::Scalar(std::numeric_limits<float>::infinity()));
  EXPECT_THAT(inputFault(frame), HasSubstr("depth: depth has no usable pixel"));
  frame.image_bgr.setTo(cv::Scalar::all(0));
  EXPECT_THAT(inputFault(frame), HasSubstr("image: image black"));
}

TEST(InputChecks, WholeFramesAreNotJudgedInTheLastMetresAboveTheGround) {
  Frame frame;
  frame.image_bgr = cv::Mat(120, 160, CV_8UC3, cv::Scalar::all(103));
  frame.depth_m = cv::Mat(60, 80, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  frame.rangefinder_altitude_m = 0.4;  // touching down: a defocused patch of lawn, depth inside its minimum range
  EXPECT_EQ(inputFault(frame), "");
  frame.image_bgr = textured();
  frame.rangefinder_altitude_m = kFrameCheckMinAltitudeM;
  EXPECT_THAT(inputFault(frame), HasSubstr("depth: depth has no usable pixel"));
  frame.image_bgr.setTo(cv::Scalar::all(103));
  EXPECT_THAT(inputFault(frame), HasSubstr("nearly constant"));
  frame.rangefinder_altitude_m.reset();  // height unknown: judged
  EXPECT_THAT(inputFault(frame), HasSubstr("nearly constant"));
}

TEST(InputChecks, TruncatedJpegAndPngFilesAreFound) {
  for (const std::string ext : {".jpg", ".png"}) {
    std::vector<std::uint8_t> bytes;
    ASSERT_TRUE(cv::imencode(ext, textured(), bytes));
    EXPECT_EQ(encodedImageTruncation(bytes), "") << ext;
    std::vector<std::uint8_t> padded = bytes;
    if (ext == ".jpg") padded.insert(padded.end(), {0x00, 0x00});  // some cameras pad after EOI
    EXPECT_EQ(encodedImageTruncation(padded), "") << ext;
    std::vector<std::uint8_t> half(bytes.begin(), bytes.begin() + bytes.size() / 2);
    EXPECT_THAT(encodedImageTruncation(half), HasSubstr("truncated")) << ext;
    // OpenCV decodes the truncated JPEG without complaint (the reason for the check).
    if (ext == ".jpg") { EXPECT_FALSE(cv::imdecode(half, cv::IMREAD_COLOR).empty()); }
  }
  EXPECT_EQ(encodedImageTruncation({'B', 'M', 1, 2, 3}), "") << "formats without a check pass";
}

// The size an encoded image declares, read from its header without decoding (so a source can refuse
// a huge frame first): the same as OpenCV's decoded size for the formats it reads.
TEST(InputChecks, EncodedImageSizeIsTheDecodedSize) {
  cv::Mat image(37, 53, CV_8UC3);
  cv::RNG(9).fill(image, cv::RNG::UNIFORM, 0, 255);
  cv::Mat depth16(37, 53, CV_16UC1, cv::Scalar(1234));
  const std::vector<std::pair<std::string, std::vector<int>>> formats = {
      {".png", {}}, {".jpg", {}}, {".jpg", {cv::IMWRITE_JPEG_PROGRESSIVE, 1}}, {".bmp", {}}};
  for (const auto& [ext, flags] : formats) {
    std::vector<std::uint8_t> bytes;
    ASSERT_TRUE(cv::imencode(ext, image, bytes, flags));
    std::int64_t width = 0, height = 0;
    ASSERT_TRUE(encodedImageSize(bytes, width, height)) << ext;
    const cv::Mat decoded = cv::imdecode(bytes, cv::IMREAD_COLOR);
    EXPECT_EQ(width, decoded.cols) << ext;
    EXPECT_EQ(height, decoded.rows) << ext;
    EXPECT_EQ(width, 53);
    EXPECT_EQ(height, 37);
  }
  std::vector<std::uint8_t> png16;
  ASSERT_TRUE(cv::imencode(".png", depth16, png16));
  std::int64_t width = 0, height = 0;
  ASSERT_TRUE(encodedImageSize(png16, width, height));
  EXPECT_EQ(width * 1000 + height, 53 * 1000 + 37);
  // Not readable: a TIFF (no header reader), a cut header, garbage.
  std::vector<std::uint8_t> tiff;
  ASSERT_TRUE(cv::imencode(".tiff", image, tiff));
  EXPECT_FALSE(encodedImageSize(tiff, width, height));
  std::vector<std::uint8_t> cut(png16.begin(), png16.begin() + 20);
  EXPECT_FALSE(encodedImageSize(cut, width, height));
  EXPECT_FALSE(encodedImageSize(std::vector<std::uint8_t>{0xFF, 0xD8, 0x00, 0x01, 0x02}, width, height));
}
