#pragma once
/// Per-row pixel loops of the change detection, the tracker's hottest code. Each has a SIMD path
/// (OpenCV universal intrinsics, 16 pixels at a time) and the scalar reference it must match bit
/// for bit (tests/motion_tracker_test.cpp compares them).
#include <opencv2/core.hpp>

namespace safeland::motion {

/// Change detection on one row. A background pixel below -1 (outside the previous view after the
/// warp) takes the current pixel, with no difference and no foreground. Otherwise the difference
/// is the largest per-channel |current - background| (colour matters: a red shirt can have the
/// grass's grey) and the pixel is foreground (255) when it exceeds threshold + gradient_weight * grad.
void changeRow(const cv::Vec3b* current, cv::Vec3f* background, const unsigned char* gradient, float* difference,
               unsigned char* foreground, int width, float threshold, float gradient_weight, bool vectorized = true);

/// Running-mean background update on one row: rate a_fg on foreground pixels, a_bg elsewhere.
void updateRow(const cv::Vec3b* current, cv::Vec3f* background, const unsigned char* foreground, int width,
               float a_fg, float a_bg, bool vectorized = true);

}  // namespace safeland::motion
