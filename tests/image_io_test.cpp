// Image reading without OpenCV's codecs (image_io.hpp): the pixels are cv::imread's, byte for byte,
// for generated files of every kind the direct decoders take or hand over, and for every image of
// the shared data; damaged JPEGs and oversize images are refused with the file named.
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include <safeland/data_dir.hpp>
#include <safeland/image_io.hpp>

using namespace safeland;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

namespace {

// Texture with edges and smooth gradients, so that chroma subsampling and colour conversion matter.
cv::Mat scene(int rows, int cols, int type) {
  cv::Mat image(rows, cols, CV_8UC3);
  cv::RNG(7).fill(image, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(image, image, cv::Size(5, 5), 1.5);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols / 3; ++c) image.at<cv::Vec3b>(r, c) = cv::Vec3b(r * 255 / rows, 40, c * 7 % 256);
  cv::circle(image, {cols / 2, rows / 2}, rows / 4, cv::Scalar(250, 10, 120), -1);
  cv::Mat out;
  if (CV_MAT_CN(type) == 1) cv::cvtColor(image, out, cv::COLOR_BGR2GRAY);
  else if (CV_MAT_CN(type) == 4) cv::cvtColor(image, out, cv::COLOR_BGR2BGRA);
  else out = image;
  if (CV_MAT_DEPTH(type) == CV_16U) out.convertTo(out, type, 257.0, 3.0);
  if (CV_MAT_DEPTH(type) == CV_32F) out.convertTo(out, type, 0.05, 0.5);
  return out;
}

int cvFlag(ImageReadMode mode) {
  return mode == ImageReadMode::kColor ? cv::IMREAD_COLOR : mode == ImageReadMode::kGrayscale ? cv::IMREAD_GRAYSCALE : cv::IMREAD_ANYDEPTH;
}

const char* modeName(ImageReadMode mode) {
  return mode == ImageReadMode::kColor ? "colour" : mode == ImageReadMode::kGrayscale ? "grayscale" : "any depth";
}

// readImage against cv::imread with the same flag: same size, type and bytes (NaNs included).
void expectSameAsImread(const std::string& path, ImageReadMode mode, const std::string& decoder = "") {
  SCOPED_TRACE(fmt::format("{} ({})", path, modeName(mode)));
  const cv::Mat expected = cv::imread(path, cvFlag(mode));
  ASSERT_FALSE(expected.empty()) << "cv::imread cannot read it";
  cv::Mat got;
  const Status status = readImage(path, mode, got);
  ASSERT_TRUE(status.isOk()) << status.message();
  if (!decoder.empty()) {
    EXPECT_EQ(lastImageDecoder(), decoder);
  }
  ASSERT_EQ(got.size(), expected.size());
  ASSERT_EQ(got.type(), expected.type());
  std::size_t differing_rows = 0;
  for (int r = 0; r < got.rows; ++r)
    differing_rows += std::memcmp(got.ptr(r), expected.ptr(r), got.cols * got.elemSize()) != 0;
  EXPECT_EQ(differing_rows, 0u) << "rows that differ from cv::imread";
}

std::vector<std::uint8_t> fileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

void writeBytes(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

// A JPEG with an APP1 EXIF segment (little-endian TIFF, IFD0 holding only Orientation) after SOI.
std::vector<std::uint8_t> withExifOrientation(const std::vector<std::uint8_t>& jpeg, std::uint8_t orientation) {
  const std::vector<std::uint8_t> payload = {'E', 'x', 'i', 'f', 0, 0, 'I', 'I', 0x2A, 0, 8, 0, 0, 0,  // TIFF header
                                             1, 0,                                                     // one entry
                                             0x12, 0x01, 3, 0, 1, 0, 0, 0, orientation, 0, 0, 0,       // Orientation, SHORT
                                             0, 0, 0, 0};                                              // no next IFD
  const std::size_t length = payload.size() + 2;
  std::vector<std::uint8_t> out = {0xFF, 0xD8, 0xFF, 0xE1, static_cast<std::uint8_t>(length >> 8),
                                   static_cast<std::uint8_t>(length & 0xFF)};  // SOI, APP1 and its length
  out.insert(out.end(), payload.begin(), payload.end());
  out.insert(out.end(), jpeg.begin() + 2, jpeg.end());
  return out;
}

class ImageIo : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / fmt::format("safeland_image_io_{}", ::getpid());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string write(const std::string& name, const cv::Mat& image, const std::vector<int>& params = {}) {
    const std::string path = (dir_ / name).string();
    EXPECT_TRUE(cv::imwrite(path, image, params)) << path;
    return path;
  }
  fs::path dir_;
};

constexpr ImageReadMode kModes[] = {ImageReadMode::kColor, ImageReadMode::kGrayscale, ImageReadMode::kAnyDepth};

}  // namespace

TEST_F(ImageIo, GeneratedPngsDecodeDirectlyAsImreadDoes) {
  const std::vector<std::pair<std::string, cv::Mat>> files = {
      {"bgr8.png", scene(61, 97, CV_8UC3)},   {"gray8.png", scene(61, 97, CV_8UC1)}, {"bgra8.png", scene(61, 97, CV_8UC4)},
      {"gray16.png", scene(61, 97, CV_16UC1)}, {"bgr16.png", scene(61, 97, CV_16UC3)}, {"bgra16.png", scene(33, 20, CV_16UC4)}};
  for (const auto& [name, image] : files) {
    const std::string path = write(name, image);
    for (ImageReadMode mode : kModes) expectSameAsImread(path, mode, "png");
  }
  // A 1-bit grayscale PNG (libpng expands it) and the strongest compression.
  cv::Mat bits = scene(40, 50, CV_8UC1) > 128;
  const std::string path = write("bilevel.png", bits, {cv::IMWRITE_PNG_BILEVEL, 1, cv::IMWRITE_PNG_COMPRESSION, 9});
  for (ImageReadMode mode : kModes) expectSameAsImread(path, mode, "png");
}

TEST_F(ImageIo, GeneratedJpegsDecodeDirectlyAsImreadDoes) {
  const cv::Mat colour = scene(61, 97, CV_8UC3);
  const std::vector<std::string> paths = {
      write("q90.jpg", colour, {cv::IMWRITE_JPEG_QUALITY, 90}),
      write("gray.jpg", scene(61, 97, CV_8UC1)),
      write("progressive.jpg", colour, {cv::IMWRITE_JPEG_PROGRESSIVE, 1}),
      write("restart.jpg", colour, {cv::IMWRITE_JPEG_RST_INTERVAL, 2, cv::IMWRITE_JPEG_OPTIMIZE, 1}),
      // Different luma and chroma quality disables chroma subsampling (4:4:4).
      write("444.jpg", colour, {cv::IMWRITE_JPEG_LUMA_QUALITY, 80, cv::IMWRITE_JPEG_CHROMA_QUALITY, 60}),
      write("large.jpg", scene(720, 1280, CV_8UC3))};
  for (const std::string& path : paths)
    for (ImageReadMode mode : kModes) expectSameAsImread(path, mode, "jpeg");
  // EXIF orientation 1 (top-left) is read directly; 6 (rotate 90) is applied by OpenCV, through the codec library.
  const std::vector<std::uint8_t> plain = fileBytes(paths[0]);
  writeBytes((dir_ / "exif1.jpg").string(), withExifOrientation(plain, 1));
  writeBytes((dir_ / "exif6.jpg").string(), withExifOrientation(plain, 6));
  for (ImageReadMode mode : kModes) {
    expectSameAsImread((dir_ / "exif1.jpg").string(), mode, "jpeg");
    expectSameAsImread((dir_ / "exif6.jpg").string(), mode, "opencv");
  }
  cv::Mat rotated;
  ASSERT_TRUE(readImage((dir_ / "exif6.jpg").string(), ImageReadMode::kColor, rotated).isOk());
  EXPECT_EQ(rotated.size(), cv::Size(61, 97));  // the orientation was applied: rows and columns swapped
}

TEST_F(ImageIo, OtherFormatsGoThroughOpenCvUnchanged) {
  expectSameAsImread(write("depth.tiff", scene(61, 97, CV_32FC1)), ImageReadMode::kAnyDepth, "opencv");
  expectSameAsImread(write("depth16.tiff", scene(61, 97, CV_16UC1)), ImageReadMode::kAnyDepth, "opencv");
  const std::string bmp = write("image.bmp", scene(61, 97, CV_8UC3));
  for (ImageReadMode mode : kModes) expectSameAsImread(bmp, mode, "opencv");
  // writeImage is cv::imwrite through the same library.
  const cv::Mat image = scene(30, 40, CV_16UC1);
  const std::string path = (dir_ / "written.png").string();
  ASSERT_TRUE(writeImage(path, image).isOk());
  EXPECT_EQ(cv::norm(cv::imread(path, cv::IMREAD_ANYDEPTH), image, cv::NORM_INF), 0.0);
  EXPECT_THAT(writeImage((dir_ / "no_such_folder" / "x.png").string(), image).message(), HasSubstr("x.png: cannot write"));
}

TEST_F(ImageIo, DamagedJpegsAreRefusedWithLibjpegsReason) {
  const std::vector<std::uint8_t> jpeg = fileBytes(write("whole.jpg", scene(240, 320, CV_8UC3), {cv::IMWRITE_JPEG_QUALITY, 95}));
  cv::Mat image;
  ASSERT_TRUE(decodeImage(jpeg, "whole.jpg", ImageReadMode::kColor, kDefaultMaxImagePixels, image).isOk());
  // Cut at 60 %: cv::imdecode returns an image whose lower part is grey; here it is an error.
  const std::vector<std::uint8_t> cut(jpeg.begin(), jpeg.begin() + static_cast<long>(jpeg.size() * 6 / 10));
  ASSERT_FALSE(cv::imdecode(cut, cv::IMREAD_COLOR).empty()) << "OpenCV hides the truncation";
  Status status = decodeImage(cut, "cut.jpg", ImageReadMode::kColor, kDefaultMaxImagePixels, image);
  EXPECT_THAT(status.message(), HasSubstr("cut.jpg: damaged JPEG (libjpeg: Premature end of JPEG file"));
  EXPECT_TRUE(image.empty());
  // Corrupt entropy-coded data with the end-of-image marker still in place (a structural check of
  // the last two bytes passes it): a marker planted mid-scan.
  std::vector<std::uint8_t> corrupt = jpeg;
  const std::size_t middle = corrupt.size() / 2;
  corrupt[middle] = 0xFF;
  corrupt[middle + 1] = 0xD5;
  ASSERT_EQ(corrupt[corrupt.size() - 2], 0xFF);
  ASSERT_EQ(corrupt.back(), 0xD9);
  status = decodeImage(corrupt, "corrupt.jpg", ImageReadMode::kGrayscale, kDefaultMaxImagePixels, image);
  EXPECT_THAT(status.message(), HasSubstr("corrupt.jpg: damaged JPEG (libjpeg: Corrupt JPEG data"));
  // Not an image at all: OpenCV's codecs do not know it either; the file is named.
  status = decodeImage({'n', 'o', 't', ' ', 'a', 'n', ' ', 'i', 'm', 'a', 'g', 'e'}, "text.png", ImageReadMode::kColor,
                       kDefaultMaxImagePixels, image);
  EXPECT_THAT(status.message(), HasSubstr("text.png: cannot decode"));
  EXPECT_THAT(readImage((dir_ / "absent.png").string(), ImageReadMode::kColor, image).message(), HasSubstr("absent.png: no such file"));
}

TEST_F(ImageIo, TruncatedPngIsRefused) {
  const std::vector<std::uint8_t> png = fileBytes(write("whole.png", scene(120, 160, CV_8UC3)));
  const std::vector<std::uint8_t> cut(png.begin(), png.begin() + static_cast<long>(png.size() / 2));
  cv::Mat image;
  const Status status = decodeImage(cut, "cut.png", ImageReadMode::kColor, kDefaultMaxImagePixels, image);
  EXPECT_THAT(status.message(), HasSubstr("cut.png: cannot decode (libpng: PNG input buffer is incomplete)"));
  EXPECT_TRUE(image.empty());
}

TEST_F(ImageIo, OversizeImagesAreRefusedBeforeDecoding) {
  // A PNG header declaring 60000 x 60000 pixels (3.6e9, beyond OpenCV's 2^30) and nothing after it.
  std::vector<std::uint8_t> png = fileBytes(write("small.png", scene(8, 8, CV_8UC3)));
  png[16] = 0, png[17] = 0, png[18] = 0xEA, png[19] = 0x60;  // width 60000 (the IHDR CRC is not checked first)
  png[20] = 0, png[21] = 0, png[22] = 0xEA, png[23] = 0x60;
  const uLong crc = crc32(0, png.data() + 12, 17);  // the IHDR chunk's CRC over its type and data
  for (int k = 0; k < 4; ++k) png[29 + k] = static_cast<std::uint8_t>(crc >> (24 - 8 * k));
  cv::Mat image;
  Status status = decodeImage(png, "huge.png", ImageReadMode::kColor, kDefaultMaxImagePixels, image);
  EXPECT_THAT(status.message(), HasSubstr("huge.png: is 60000x60000 pixels, more than the limit of 1073741824 pixels"));
  EXPECT_TRUE(image.empty());
  // A real 1280x720 JPEG and PNG (921600 pixels) against a limit of 9e5 pixels: refused by their header.
  for (const std::string name : {"limit.jpg", "limit.png"}) {
    const std::vector<std::uint8_t> bytes = fileBytes(write(name, scene(720, 1280, CV_8UC3)));
    status = decodeImage(bytes, name, ImageReadMode::kColor, 9e5, image);
    EXPECT_THAT(status.message(), HasSubstr(name + ": is 1280x720 pixels, more than the limit of 900000 pixels"));
    EXPECT_TRUE(image.empty());
    EXPECT_TRUE(decodeImage(bytes, name, ImageReadMode::kColor, 1280 * 720, image).isOk());
  }
}

// Every image file of the shared data (SAFELAND_DATA_DIR, default ../shared/data) in each mode.
TEST(ImageIoSharedData, EveryImageDecodesAsImreadDoes) {
  const fs::path root = sharedDataDir();
  if (!fs::is_directory(root)) GTEST_SKIP() << "no shared data at " << root << " (set SAFELAND_DATA_DIR)";
  std::vector<fs::path> images;
  for (const auto& entry : fs::recursive_directory_iterator(root)) {
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (entry.is_regular_file() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" || ext == ".tiff" ||
                                    ext == ".bmp" || ext == ".pgm" || ext == ".ppm"))
      images.push_back(entry.path());
  }
  std::sort(images.begin(), images.end());
  if (images.empty()) GTEST_SKIP() << "no image files under " << root;
  int direct = 0;
  for (const fs::path& path : images)
    for (ImageReadMode mode : kModes) {
      expectSameAsImread(path.string(), mode);
      direct += std::string(lastImageDecoder()) != "opencv";
    }
  // The shared data is JPEG and PNG but for a few: nearly all of it takes the direct path.
  std::cout << images.size() << " images, " << direct << " of " << 3 * images.size() << " reads decoded directly\n";
  EXPECT_GE(direct, static_cast<int>(3 * images.size()) - 3 * 4);
}
