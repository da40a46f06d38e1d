#pragma once
// Exact nadir views of a textured box on textured ground, for motion_depth's tests and benchmark.
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/types.hpp>

namespace safeland::motion_depth_test {
// Exact nadir views of textured ground with one textured box on it (roof, walls, ground; no shading),
// and the true depth of every pixel: the plane + parallax geometry with nothing else in the way.
struct BoxScene {
  cv::Mat texture;                   // ground-frame texture, 0.05 m per texel, origin at (-50, -50) m
  cv::Rect2d footprint{2, -3, 6, 5};  // x, y, width, height in metres
  double box_height_m = 3.0;

  BoxScene() {
    texture.create(2000, 2000, CV_32FC1);
    cv::RNG(17).fill(texture, cv::RNG::UNIFORM, 0, 255);
    cv::GaussianBlur(texture, texture, cv::Size(0, 0), 1.5);
    cv::normalize(texture, texture, 20, 235, cv::NORM_MINMAX);
  }
  float sample(double x_m, double y_m) const {
    const float u = static_cast<float>((x_m + 50) / 0.05), v = static_cast<float>((y_m + 50) / 0.05);
    cv::Mat out;
    cv::getRectSubPix(texture, cv::Size(1, 1), cv::Point2f(u, v), out);
    return out.at<float>(0, 0);
  }
  /// Image and true depth seen from (x, y, height) with yaw 0, fx = fy = f.
  safeland::Frame view(double x_m, double y_m, double height_m, double f, cv::Mat& depth_true, cv::Size size = {640, 360}) const {
    safeland::Frame frame;
    frame.intrinsics = safeland::makeIntrinsics(size.width, size.height, f);
    frame.image_bgr.create(size, CV_8UC3);
    depth_true.create(size, CV_32FC1);
    const double roof_z = height_m - box_height_m;
    for (int v = 0; v < size.height; ++v)
      for (int u = 0; u < size.width; ++u) {
        const double dx = (u - frame.intrinsics.cx_px) / f, dy = (v - frame.intrinsics.cy_px) / f;
        float grey;
        double z = height_m;
        if (footprint.contains({x_m + dx * roof_z, y_m + dy * roof_z})) {
          z = roof_z;  // roof: its own texture (the ground texture shifted)
          grey = sample(x_m + dx * z + 17.0, y_m + dy * z + 11.0);
        } else {
          bool wall = false;  // does the ray pass through the box before the ground?
          for (int k = 1; k <= 16 && !wall; ++k) {
            const double zk = roof_z + box_height_m * k / 16.0;
            wall = footprint.contains({x_m + dx * zk, y_m + dy * zk});
            if (wall) z = zk;
          }
          grey = wall ? 0.5f * sample(x_m + dx * z + 31.0, y_m + dy * z - 7.0) : sample(x_m + dx * z, y_m + dy * z);
        }
        frame.image_bgr.at<cv::Vec3b>(v, u) = cv::Vec3b::all(cv::saturate_cast<uchar>(grey));
        depth_true.at<float>(v, u) = static_cast<float>(z);
      }
    frame.rangefinder_altitude_m = height_m;
    frame.vehicle.valid = true;
    frame.vehicle.position_m = {x_m, y_m, height_m};
    return frame;
  }
};

}  // namespace safeland::motion_depth_test
