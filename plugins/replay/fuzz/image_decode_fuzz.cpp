// Fuzz target: image and depth decoding as the replay source calls it (replay_io.cpp): the
// truncation check, the header's size against the pixel limit, then OpenCV's decoders; each input
// as a colour image and as a depth frame (so any image file is a seed as it is). The limit is 4 megapixels here (the source's default
// is 1e8) so that one input stays within libFuzzer's memory limit; the code path is the same.
// Invariant: when the header reader gives a size and the decoder succeeds, they agree (else the
// limit could be bypassed).
#include <cstddef>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include <safeland/input_checks.hpp>

#include <safeland/testing/fuzz_check.hpp>
#include "../src/replay_io.hpp"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  cv::setNumThreads(1);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  constexpr double kMaxPixels = 4e6;
  const std::vector<std::uint8_t> bytes(data, data + size);
  std::int64_t width = 0, height = 0;
  const bool have_size = safeland::encodedImageSize(bytes, width, height);
  cv::Mat image;
  if (safeland::replay::decodeImage(bytes, "fuzz.png", kMaxPixels, image).isOk()) {
    SAFELAND_FUZZ_CHECK(static_cast<double>(image.total()) <= kMaxPixels, "the pixel limit holds");
    SAFELAND_FUZZ_CHECK(image.type() == CV_8UC3, "a colour image is 8-bit BGR");
    if (have_size) SAFELAND_FUZZ_CHECK(image.cols == width && image.rows == height, "the header's size is the decoded size");
  }
  // Depth is decoded against the image size (from the header when there is one).
  const cv::Size expected = have_size && width > 0 && height > 0 && width < (1 << 20) && height < (1 << 20)
                                ? cv::Size(static_cast<int>(width), static_cast<int>(height))
                                : cv::Size(16, 12);
  cv::Mat depth;
  if (safeland::replay::decodeDepth(bytes, "fuzz.png", expected, 0.001, kMaxPixels, depth).isOk())
    SAFELAND_FUZZ_CHECK(depth.type() == CV_32FC1 && depth.size() == expected, "depth is float metres of the image's size");
  return 0;
}
