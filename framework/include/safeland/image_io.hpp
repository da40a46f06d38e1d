#pragma once
/// Image reading and writing without linking OpenCV's codecs (libopencv_imgcodecs pulls GDAL,
/// OpenEXR and about 140 shared libraries, 90-120 ms of dynamic linking at every start).
///
/// JPEG is decoded with libjpeg-turbo and PNG with libpng directly, with the calls OpenCV 4.6's
/// decoders make, so the pixels are those of cv::imread / cv::imdecode with the same flag (tested
/// byte for byte in tests/image_io_test.cpp). Anything the direct path does not take (other
/// formats, CMYK JPEG, an EXIF orientation other than "top-left", a PNG with an eXIf chunk) is handed to OpenCV's imgcodecs through a small library opened on first use
/// (libsafeland_opencv_codecs.so beside the framework library), so no format that OpenCV reads
/// stops working; that first use pays the linking cost once. Writing images and video goes through
/// the same library.
///
/// A JPEG or PNG that libjpeg or libpng cannot decode is an error with their reason (OpenCV uses
/// the same libraries and would fail alike). Unlike cv::imread, a JPEG for which libjpeg emits a warning (truncated data, a corrupt entropy
/// segment, extraneous bytes) is an error naming libjpeg's message: OpenCV decodes it into an image
/// whose missing part is grey and only prints the warning.
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "safeland/status.hpp"

namespace safeland {

/// How to read, as the cv::IMREAD_* flag of the same name.
enum class ImageReadMode {
  kColor,      ///< cv::IMREAD_COLOR: 8-bit BGR, EXIF orientation applied
  kGrayscale,  ///< cv::IMREAD_GRAYSCALE: 8-bit, one channel
  kAnyDepth,   ///< cv::IMREAD_ANYDEPTH: one channel at the file's depth (16-bit depth PNG, float TIFF)
};

/// OpenCV's own default limit (OPENCV_IO_MAX_IMAGE_PIXELS, 2^30 pixels).
inline constexpr double kDefaultMaxImagePixels = 1073741824.0;

/// Decodes `bytes` as cv::imdecode(bytes, mode) would. `name` (a file name) starts every error
/// message. An image whose header declares more than `max_pixels` pixels is refused before any
/// pixel buffer is allocated (JPEG, PNG; other formats are checked after decoding).
Status decodeImage(const std::vector<std::uint8_t>& bytes, const std::string& name, ImageReadMode mode, double max_pixels,
                   cv::Mat& out);

/// Reads the file `path` (a regular file of at most `max_bytes`, see input_files.hpp) and decodes it
/// as decodeImage does; as cv::imread(path, mode) but with an error that says why.
Status readImage(const std::string& path, ImageReadMode mode, cv::Mat& out, double max_pixels = kDefaultMaxImagePixels,
                 std::uint64_t max_bytes = 1ull << 31);

/// cv::imwrite(path, image) through the lazily opened codec library (every format OpenCV writes;
/// the extension picks it).
Status writeImage(const std::string& path, const cv::Mat& image);

/// cv::VideoWriter through the lazily opened codec library (the overlay sink's video), so that a
/// plugin that writes video does not link OpenCV's videoio (and with it imgcodecs) when opened.
class VideoFileWriter {
 public:
  static constexpr int kApiAny = 0;        ///< cv::CAP_ANY
  static constexpr int kApiFfmpeg = 1900;  ///< cv::CAP_FFMPEG
  /// cv::VideoWriter::fourcc
  static constexpr int fourcc(char c1, char c2, char c3, char c4) {
    return (c1 & 255) + ((c2 & 255) << 8) + ((c3 & 255) << 16) + ((c4 & 255) << 24);
  }
  VideoFileWriter() = default;
  VideoFileWriter(const VideoFileWriter&) = delete;
  VideoFileWriter& operator=(const VideoFileWriter&) = delete;
  ~VideoFileWriter() { release(); }
  /// As cv::VideoWriter::open; false (with problem() saying why) when the codec library cannot be
  /// opened or OpenCV cannot open the file.
  bool open(const std::string& path, int api_preference, int fourcc, double fps, cv::Size size, bool is_color);
  bool isOpened() const { return handle_ != nullptr; }
  void write(const cv::Mat& image);
  /// Finishes the file (the container's index); a no-op when not open.
  void release();
  const std::string& problem() const { return problem_; }

 private:
  void* handle_ = nullptr;
  std::string problem_;
};

/// Which decoder read the last image on this thread: "jpeg" or "png" for the direct path,
/// "opencv" for the codec library. For tests and diagnostics.
const char* lastImageDecoder();

}  // namespace safeland
