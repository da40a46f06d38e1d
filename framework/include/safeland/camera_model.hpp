#pragma once
#include "safeland/types.hpp"

namespace safeland {

/// Pinhole model of a camera looking straight down at flat ground.
///
/// A pixel (u, v) seen from height H maps to the ground offset
///   d_cam = ((u - cx) * H / fx, (v - cy) * H / fy)
/// from the point right below the camera, rotated by the vehicle yaw into the ground frame and
/// added to the vehicle position. metresPerPixel(H) = H / fx is the paper's Eq. 2 factor.
class CameraModel {
 public:
  CameraModel() = default;
  explicit CameraModel(const CameraIntrinsics& intrinsics) : k_(intrinsics) {}

  const CameraIntrinsics& intrinsics() const { return k_; }

  /// Ground metres per image pixel at the image centre for height_m above ground.
  double metresPerPixel(double height_m) const { return height_m / k_.fx_px; }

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

}  // namespace safeland
