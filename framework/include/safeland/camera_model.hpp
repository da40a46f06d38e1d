#pragma once
#include <string>
#include <vector>

#include "safeland/status.hpp"
#include "safeland/types.hpp"

namespace safeland {

/// Model of a camera looking straight down at flat ground: pixel <-> ray <-> ground point.
///
/// A ray is the normalised image point (x, y) = (X/Z, Y/Z) of a 3-D point in camera axes (x along
/// u, y along v, Z along the optical axis). Without distortion (the default) pixel (u, v) has the ray
/// ((u - cx) / fx, (v - cy) / fy) and, seen from height H, the ground offset
///   d_cam = ((u - cx) * H / fx, (v - cy) * H / fy)
/// from the point right below the camera, rotated by the vehicle yaw into the ground frame and
/// added to the vehicle position. metresPerPixel(H) = H / fx is the paper's Eq. 2 factor.
/// With a lens model (CameraIntrinsics::distortion) pixels and rays are converted by OpenCV:
/// cv::projectPoints / cv::undistortPoints (radial-tangential) and cv::fisheye::projectPoints /
/// cv::fisheye::undistortPoints (Kannala-Brandt); the ground offset is then ray * H.
class CameraModel {
 public:
  CameraModel() = default;
  explicit CameraModel(const CameraIntrinsics& intrinsics) : k_(intrinsics) {}

  const CameraIntrinsics& intrinsics() const { return k_; }

  /// Ground metres per image pixel at the image centre for height_m above ground (both lens models
  /// have unit slope at the principal point, so this holds for them too, at the centre only).
  double metresPerPixel(double height_m) const { return height_m / k_.fx_px; }

  /// Normalised ray (x, y, 1) of a pixel, and the pixel of a ray. A fisheye pixel whose ray is at
  /// 90 degrees or more from the optical axis has no such ray: NaN.
  Vec2 pixelToRay(Vec2 pixel) const;
  Vec2 rayToPixel(Vec2 ray) const;
  /// The same for many points at once (one OpenCV call; what maps and masks use).
  std::vector<Vec2> pixelsToRays(const std::vector<Vec2>& pixels) const;
  std::vector<Vec2> raysToPixels(const std::vector<Vec2>& rays) const;

  /// Offset on the ground (camera axes, metres) of a pixel seen from height_m.
  Vec2 pixelToCameraGround(Vec2 pixel, double height_m) const;
  Vec2 cameraGroundToPixel(Vec2 offset_m, double height_m) const;

  /// Pixel to ground-frame metres for a vehicle at `vehicle` (uses position x, y and yaw).
  Vec2 pixelToGround(Vec2 pixel, double height_m, const VehicleState& vehicle) const;
  Vec2 groundToPixel(Vec2 ground_m, double height_m, const VehicleState& vehicle) const;

  /// Rotate a camera-axes vector into the ground frame and back.
  static Vec2 cameraToGroundAxes(Vec2 v, double yaw_rad);
  static Vec2 groundToCameraAxes(Vec2 v, double yaw_rad);

  /// Expected depth along the optical axis of flat ground at height_m: equals height_m for every
  /// pixel (the depth image stores z, not ray length).
  /// Ray length of pixel (u, v) to flat ground, the paper's Eq. 5: H / cos(theta).
  double flatGroundRayLengthM(Vec2 pixel, double height_m) const;

 private:
  CameraIntrinsics k_;
};

/// Intrinsics of an ideal camera with the principal point at the image centre.
CameraIntrinsics makeIntrinsics(int width_px, int height_px, double fx_px);

/// "none" / "pinhole", "radtan" / "plumb_bob", "fisheye" / "equidistant" / "kannala_brandt".
/// False for any other name.
bool distortionModelFromName(const std::string& name, DistortionModel& model);
const char* toString(DistortionModel model);

/// Reads a camera calibration file into `out` (fx, fy, cx, cy, size, lens model, coefficients):
/// - OpenCV FileStorage YAML (first line `%YAML:1.0`, as written by OpenCV's calibration tools):
///   `image_width`, `image_height`, `camera_matrix` (3x3 !!opencv-matrix), `distortion_coefficients`
///   (1x4, 1x5 or more; radtan uses k1 k2 p1 p2 k3, more non-zero terms are refused) and optionally
///   `distortion_model` (a name above; default radtan, or fisheye for cv::fisheye calibrations);
/// - ROS camera_info YAML (`image_width`, `image_height`, `camera_matrix: {rows, cols, data}`,
///   `distortion_model: plumb_bob | equidistant`, `distortion_coefficients: {rows, cols, data}`).
/// Every error names the file and the field (and the line where the file format gives one).
Status loadCameraCalibration(const std::string& path, CameraIntrinsics& out);

/// The camera parameters a source offers (documented in each source's README): a lens model name
/// (empty = keep `k`'s), coefficients as text ("k1,k2,p1,p2,k3" or "k1,k2,k3,k4"; empty = zeros)
/// and a calibration file (empty = none; when given it supplies fx, fy, cx, cy and the lens, scaled
/// to k's image width when the file was calibrated at another size with the same aspect ratio).
/// Errors name `who` and the parameter.
/// `calibration` (for its own image size) for images of cols x rows: the same size as is; the same
/// aspect ratio scales fx, fy, cx, cy (the lens coefficients are in normalised units and stay);
/// another aspect ratio is refused naming both sizes.
Status scaleCalibration(const std::string& who, const CameraIntrinsics& calibration, int cols, int rows,
                        CameraIntrinsics& out);

Status applyCameraParams(const std::string& who, const std::string& model_name, const std::string& coeffs_text,
                         const std::string& calibration_file, CameraIntrinsics& k);

}  // namespace safeland
