// Input sanity checks (input_checks.hpp): cheap enough for every frame (an 8-pixel grid).
#include "safeland/input_checks.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <opencv2/core.hpp>

namespace safeland {

std::string imageFault(const cv::Mat& image) {
  if (image.empty()) return "empty image";
  if (image.depth() != CV_8U) return {};  // the checks below are for 8-bit images
  // An 8-pixel grid (14,400 samples of a 1280x720 frame, plenty for these statistics); finer on
  // small images, so that there are at least 32 samples across the short side.
  const int kStep = std::clamp(std::min(image.rows, image.cols) / 32, 1, 8);
  const int channels = image.channels();
  // Integer sums of the channel sum (3 x luminance for colour): no division per pixel.
  long long sum = 0, sum_sq = 0, n = 0, white = 0, black = 0;
  const int white_at = 250 * channels, black_at = 5 * channels;
  for (int r = 0; r < image.rows; r += kStep) {
    const std::uint8_t* row = image.ptr<std::uint8_t>(r);
    for (int c = 0; c < image.cols; c += kStep, ++n) {
      const std::uint8_t* px = row + c * channels;
      int v = px[0];
      for (int k = 1; k < channels; ++k) v += px[k];
      sum += v;
      sum_sq += static_cast<long long>(v) * v;
      white += v >= white_at;
      black += v <= black_at;
    }
  }
  const double mean_sum = static_cast<double>(sum) / n;
  const double mean = mean_sum / channels;
  const double stddev = std::sqrt(std::max(0.0, static_cast<double>(sum_sq) / n - mean_sum * mean_sum)) / channels;
  if (white > 0.98 * n) return fmt::format("image saturated white ({:.1f} % of pixels at 250 or more)", 100.0 * white / n);
  if (black > 0.98 * n) return fmt::format("image black ({:.1f} % of pixels at 5 or less)", 100.0 * black / n);
  if (stddev < 2.0)
    return fmt::format("image nearly constant (luminance {:.1f} +- {:.2f} grey levels): lens cap, exposure failure or dead sensor",
                       mean, stddev);
  return {};
}

std::string depthFault(const cv::Mat& depth_m) {
  if (depth_m.empty() || depth_m.type() != CV_32FC1) return {};  // absent, or malformed (stages reject that)
  for (int r = 0; r < depth_m.rows; ++r) {
    const float* row = depth_m.ptr<float>(r);
    for (int c = 0; c < depth_m.cols; ++c)
      if (std::isfinite(row[c]) && row[c] > 0.0f) return {};
  }
  return "depth has no usable pixel (every value NaN, infinite, zero or negative)";
}

std::string inputFault(const Frame& frame) {
  // Close to the ground a downward camera sees a small, defocused patch that may well be uniform, a
  // depth camera is inside its minimum range, and the last metres are flown on the range finder:
  // whole frames are judged from kFrameCheckMinAltitudeM up (and whenever the altitude is unknown).
  const double altitude_m = frame.altitudeM();
  if (altitude_m < kFrameCheckMinAltitudeM) return {};
  if (std::string why = imageFault(frame.image_bgr); !why.empty() && !frame.image_bgr.empty()) return "image: " + why;
  if (std::string why = depthFault(frame.depth_m); !why.empty()) return "depth: " + why;
  return {};
}

std::string encodedImageTruncation(const std::vector<std::uint8_t>& bytes) {
  const auto starts = [&](std::initializer_list<std::uint8_t> magic) {
    return bytes.size() >= magic.size() && std::equal(magic.begin(), magic.end(), bytes.begin());
  };
  if (starts({0xFF, 0xD8})) {  // JPEG: the last marker is EOI (trailing padding allowed)
    std::size_t end = bytes.size();
    while (end > 2 && (bytes[end - 1] == 0x00 || bytes[end - 1] == 0xFF) && !(bytes[end - 2] == 0xFF && bytes[end - 1] == 0xD9))
      --end;
    if (end >= 4 && bytes[end - 2] == 0xFF && bytes[end - 1] == 0xD9) return {};
    return "JPEG file is truncated (no end-of-image marker)";
  }
  if (starts({0x89, 'P', 'N', 'G'})) {  // PNG: the last chunk is IEND (4-byte length, "IEND", 4-byte CRC)
    static const std::uint8_t kIend[] = {'I', 'E', 'N', 'D'};
    if (bytes.size() >= 12 && std::equal(kIend, kIend + 4, bytes.end() - 8)) return {};
    return "PNG file is truncated (no IEND chunk)";
  }
  return {};  // other formats: no structural check
}

}  // namespace safeland
