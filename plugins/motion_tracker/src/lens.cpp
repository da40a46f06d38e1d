#include "lens.hpp"

#include <vector>

namespace safeland::motion {

namespace {
bool sameCamera(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  return a.fx_px == b.fx_px && a.fy_px == b.fy_px && a.cx_px == b.cx_px && a.cy_px == b.cy_px &&
         a.width_px == b.width_px && a.height_px == b.height_px && a.distortion == b.distortion &&
         a.distortion_coeffs == b.distortion_coeffs;
}
}  // namespace

void Lens::prepare(const CameraIntrinsics& k, cv::Size work, double scale_x, double scale_y) {
  active_ = k.isDistorted();
  if (!active_) return;
  if (sameCamera(k, k_) && plane_x_.size() == work) return;
  k_ = k;
  cam_ = CameraModel(k);
  // Once per camera: the ray of every working pixel (one OpenCV call), as plane pixels.
  std::vector<Vec2> px(static_cast<size_t>(work.area()));
  for (int y = 0; y < work.height; ++y)
    for (int x = 0; x < work.width; ++x)
      px[static_cast<size_t>(y) * work.width + x] = {(x + 0.5) / scale_x - 0.5, (y + 0.5) / scale_y - 0.5};
  const std::vector<Vec2> rays = cam_.pixelsToRays(px);
  plane_x_.create(work, CV_32FC1);
  plane_y_.create(work, CV_32FC1);
  for (int y = 0; y < work.height; ++y) {
    float* ox = plane_x_.ptr<float>(y);
    float* oy = plane_y_.ptr<float>(y);
    for (int x = 0; x < work.width; ++x) {
      const Vec2& r = rays[static_cast<size_t>(y) * work.width + x];
      ox[x] = static_cast<float>(k.cx_px + k.fx_px * r.x);  // NaN stays NaN
      oy[x] = static_cast<float>(k.cy_px + k.fy_px * r.y);
    }
  }
}

Eigen::Vector2d Lens::imageToPlane(const Vec2& image_px) const {
  const Vec2 r = cam_.pixelToRay(image_px);
  return {k_.cx_px + k_.fx_px * r.x, k_.cy_px + k_.fy_px * r.y};
}

Vec2 Lens::planeToImage(const Eigen::Vector2d& p) const {
  return cam_.rayToPixel({(p.x() - k_.cx_px) / k_.fx_px, (p.y() - k_.cy_px) / k_.fy_px});
}

bool Lens::planeToImageJacobian(const Eigen::Vector2d& p, Eigen::Matrix2d& j) const {
  constexpr double d = 0.5;  // plane px: the lens is smooth at this scale, rounding is not
  for (int axis = 0; axis < 2; ++axis) {
    Eigen::Vector2d e = Eigen::Vector2d::Zero();
    e(axis) = d;
    const Vec2 a = planeToImage(p + e), b = planeToImage(p - e);
    j(0, axis) = (a.x - b.x) / (2 * d);
    j(1, axis) = (a.y - b.y) / (2 * d);
  }
  return j.allFinite();
}

}  // namespace safeland::motion
