#pragma once
/// Lens handling: with a distorted camera the tracks live in plane pixels, the pixels of the
/// pinhole with the same fx, fy, cx, cy (p = c + f * ray(image pixel), through CameraModel).
#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/types.hpp>

namespace safeland::motion {

class Lens {
 public:
  /// (Re)computes the plane-pixel maps when the camera or the working size changes; active() =
  /// the camera is distorted. scale_x, scale_y: working px per full-res px.
  void prepare(const CameraIntrinsics& k, cv::Size work, double scale_x, double scale_y);
  bool active() const { return active_; }
  Eigen::Vector2d imageToPlane(const Vec2& image_px) const;
  Vec2 planeToImage(const Eigen::Vector2d& plane_px) const;
  /// d image px / d plane px at a plane point (central differences); false where it has no image.
  bool planeToImageJacobian(const Eigen::Vector2d& plane_px, Eigen::Matrix2d& j) const;
  /// CV_32FC1, working resolution: plane px (full-res) of each working pixel; NaN = no ray.
  const cv::Mat& planeX() const { return plane_x_; }
  const cv::Mat& planeY() const { return plane_y_; }

 private:
  bool active_ = false;
  CameraIntrinsics k_;  ///< camera of plane_x_, plane_y_
  CameraModel cam_;
  cv::Mat plane_x_, plane_y_;
};

}  // namespace safeland::motion
