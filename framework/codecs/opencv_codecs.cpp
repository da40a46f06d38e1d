// OpenCV's imgcodecs and video writer behind a C interface (image_io.hpp): the framework opens this library only
// when an image is not JPEG or PNG, or the direct decoders hand it over, or an image is written, so
// that the ~140 libraries imgcodecs pulls in are linked only by the processes that need them.
#include <cstdio>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

namespace {

void setError(char* error, std::size_t error_size, const char* text) {
  if (error && error_size > 0) std::snprintf(error, error_size, "%s", text);
}

}  // namespace

extern "C" __attribute__((visibility("default"))) int safeland_opencv_decode(const unsigned char* data, std::size_t size,
                                                                            int flags, cv::Mat* out, char* error,
                                                                            std::size_t error_size) {
  try {
    const cv::Mat buffer(1, static_cast<int>(size), CV_8UC1, const_cast<unsigned char*>(data));
    *out = cv::imdecode(buffer, flags);
    if (out->empty()) setError(error, error_size, "OpenCV's imgcodecs could not decode it");
    return out->empty() ? 0 : 1;
  } catch (const cv::Exception& e) {
    setError(error, error_size, e.err.c_str());
  } catch (const std::exception& e) {
    setError(error, error_size, e.what());
  }
  return 0;
}

extern "C" __attribute__((visibility("default"))) int safeland_opencv_write(const char* path, const cv::Mat* image,
                                                                           char* error, std::size_t error_size) {
  try {
    if (cv::imwrite(path, *image)) return 1;
    setError(error, error_size, "OpenCV's imgcodecs could not write it (format or type not supported)");
  } catch (const cv::Exception& e) {
    setError(error, error_size, e.err.c_str());
  } catch (const std::exception& e) {
    setError(error, error_size, e.what());
  }
  return 0;
}

extern "C" __attribute__((visibility("default"))) void* safeland_opencv_video_open(const char* path, int api_preference,
                                                                                  int fourcc, double fps, int width,
                                                                                  int height, int is_color, char* error,
                                                                                  std::size_t error_size) {
  try {
    auto* writer = new cv::VideoWriter();
    if (writer->open(path, api_preference, fourcc, fps, cv::Size(width, height), is_color != 0) && writer->isOpened())
      return writer;
    delete writer;
    setError(error, error_size, "OpenCV's videoio could not open it");
  } catch (const cv::Exception& e) {
    setError(error, error_size, e.err.c_str());
  } catch (const std::exception& e) {
    setError(error, error_size, e.what());
  }
  return nullptr;
}

extern "C" __attribute__((visibility("default"))) void safeland_opencv_video_write(void* writer, const cv::Mat* image) {
  try {
    static_cast<cv::VideoWriter*>(writer)->write(*image);
  } catch (const std::exception&) {  // as a VideoWriter that drops a frame it cannot encode
  }
}

extern "C" __attribute__((visibility("default"))) void safeland_opencv_video_close(void* writer) {
  auto* w = static_cast<cv::VideoWriter*>(writer);
  try {
    w->release();
  } catch (const std::exception&) {
  }
  delete w;
}
