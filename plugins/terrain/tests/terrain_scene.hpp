#pragma once
// Synthetic true-colour ground for the terrain filter's tests and benchmark: mown lawn, and groves of
// crowns with a sunlit and a shaded half, seen from 40 m with fx 800 px (0.05 m/px).
#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace safeland::terrain_test {

constexpr double kHeightM = 40.0;
constexpr double kFxPx = 800.0;  // 0.05 m/px
constexpr double kMpp = kHeightM / kFxPx;
constexpr int kW = 960, kH = 720;

/// Mown lawn: green with fine grain (true colour).
inline cv::Mat lawn(int width = kW, int height = kH) {
  cv::Mat image(height, width, CV_8UC3);
  cv::RNG rng(7);
  cv::Mat noise(height, width, CV_32FC1);
  rng.fill(noise, cv::RNG::NORMAL, 0, 8);
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c) {
      const float n = noise.at<float>(r, c);
      image.at<cv::Vec3b>(r, c) = cv::Vec3b(cv::saturate_cast<uchar>(60 + n), cv::saturate_cast<uchar>(140 + n),
                                            cv::saturate_cast<uchar>(90 + n));
    }
  return image;
}

inline cv::Point px(double x_m, double y_m) { return {static_cast<int>(std::lround(x_m / kMpp)), static_cast<int>(std::lround(y_m / kMpp))}; }

/// A grove: crowns 4 m across, each a sunlit half and a shaded half, 4.5 m apart, over `rows` x `cols`.
inline void grove(cv::Mat& image, double x0_m, double y0_m, int rows, int cols) {
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      const cv::Point c = px(x0_m + 4.5 * j, y0_m + 4.5 * i);
      const int r = static_cast<int>(2.0 / kMpp);
      cv::circle(image, c, r, cv::Scalar(20, 70, 30), cv::FILLED);  // shade
      cv::circle(image, c - cv::Point(r / 3, r / 3), r * 2 / 3, cv::Scalar(50, 150, 70), cv::FILLED);  // sunlit top
    }
}

/// A plaza seen straight down with shadows falling towards +y: three trees (when `trees`) with their
/// shadows 2.5 m towards +y, a 10 m brown roof (12..22 m in y) with a light 0.3 m rim and its 4 m
/// shadow, and (with the trees) a lawn with a shadow beside it. The terrain tests' shadow-caster scene.
inline cv::Mat plazaWithRoof(bool trees, int width = kW, int height = kH) {
  cv::Mat image(height, width, CV_8UC3, cv::Scalar(98, 92, 88));  // asphalt
  cv::Mat grain(image.size(), CV_8UC3);
  cv::randn(grain, cv::Scalar::all(0), cv::Scalar::all(4));
  image += grain;
  const cv::Scalar shadow(35, 33, 32);
  if (trees)
    for (const double x_m : {6.0, 18.0, 42.0}) {
      cv::circle(image, px(x_m, 7.5), static_cast<int>(2.0 / kMpp), shadow, cv::FILLED);  // its shadow, 2.5 m towards +y
      grove(image, x_m, 5.0, 1, 1);
    }
  cv::rectangle(image, px(22, 22), px(32, 26), shadow, cv::FILLED);                  // the roof's shadow
  cv::rectangle(image, px(22, 12), px(32, 22), cv::Scalar(150, 150, 150), cv::FILLED);  // rim, 0.3 m
  cv::rectangle(image, px(22.3, 12.3), px(31.7, 21.7), cv::Scalar(70, 80, 150), cv::FILLED);  // roof (brown, BGR)
  if (trees) {
    cv::rectangle(image, px(36, 12), px(46, 22), cv::Scalar(60, 140, 90), cv::FILLED);  // lawn ...
    cv::rectangle(image, px(36, 22), px(46, 26), shadow, cv::FILLED);                  // ... with a shadow beside it
  }
  return image;
}

}  // namespace safeland::terrain_test
