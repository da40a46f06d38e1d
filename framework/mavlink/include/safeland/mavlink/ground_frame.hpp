#pragma once
/// MAVLink's local NED frame and safeland's ground frame (framework/include/safeland/types.hpp).
///
/// Ground frame, as safeland defines it: x, y on the ground plane, z up = height above that
/// plane; a vehicle's yaw is the direction of the camera image's u axis (columns, to the right):
/// CameraModel rotates a camera-axes offset (du, dv) into the ground frame by
///   (x, y) = (cos(yaw) du - sin(yaw) dv, sin(yaw) du + cos(yaw) dv).
///
/// The transform (one for the whole project, used by the live source and the MAVLink sink):
///   x = north, y = east                 (horizontal origin: the estimator's NED origin)
///   z = ground_down_m - down            (up; 0 on the ground plane, whose NED down is ground_down_m)
///   velocity: (vx, vy, vz) = (v_north, v_east, -v_down)
///   yaw_ground = yaw_ned + camera_yaw_rad, wrapped to (-pi, pi]
/// where yaw_ned is the vehicle's heading (MAVLink ATTITUDE.yaw: 0 north, +pi/2 east) and
/// camera_yaw_rad is the heading of the image's u axis relative to the vehicle's nose, clockwise
/// seen from above. The default, +pi/2, is a camera whose image top points to the nose, so that
/// image right is the vehicle's right (the mount ArduPilot's LANDING_TARGET angles assume).
/// With it, at yaw_ned 0 a pixel right of the image centre lies east of the vehicle and a pixel
/// below it south, as CameraModel computes with yaw_ground = +pi/2.
///
/// (x, y, z) = (north, east, up) is NED with z negated: a left-handed frame, as safeland's ground
/// frame is by its definition (image u, v on x, y seen by a camera looking down, z up). Nothing in
/// safeland takes a cross product in it.
///
/// Height above ground never comes from NED down alone (its origin is wherever the estimator
/// started): ground_down_m is the NED down of the ground under the vehicle, i.e. the vehicle's NED
/// down plus its measured height above ground (DISTANCE_SENSOR, ALTITUDE.bottom_clearance or
/// altitude_terrain); 0 puts the ground at the origin's height (take-off point on flat ground).
#include <cmath>

namespace safeland::mavlink {

struct NedVector {
  double north = 0.0;
  double east = 0.0;
  double down = 0.0;
};

struct GroundVector {
  double x = 0.0;
  double y = 0.0;
  double z = 0.0;  ///< up
};

/// An angle in (-pi, pi].
inline double wrapAngle(double rad) {
  const double pi = 3.14159265358979323846;
  double a = std::remainder(rad, 2.0 * pi);  // [-pi, pi]
  if (a <= -pi) a += 2.0 * pi;
  return a;
}

struct GroundFrame {
  double ground_down_m = 0.0;                              ///< NED down of the ground plane (m)
  double camera_yaw_rad = 1.57079632679489661923;          ///< image u axis heading relative to the nose

  GroundVector positionToGround(const NedVector& ned) const { return {ned.north, ned.east, ground_down_m - ned.down}; }
  NedVector positionToNed(const GroundVector& g) const { return {g.x, g.y, ground_down_m - g.z}; }
  static GroundVector velocityToGround(const NedVector& ned) { return {ned.north, ned.east, -ned.down}; }
  static NedVector velocityToNed(const GroundVector& g) { return {g.x, g.y, -g.z}; }
  double yawToGround(double yaw_ned_rad) const { return wrapAngle(yaw_ned_rad + camera_yaw_rad); }
  double yawToNed(double yaw_ground_rad) const { return wrapAngle(yaw_ground_rad - camera_yaw_rad); }
};

}  // namespace safeland::mavlink
