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
