#pragma once
// What safeland.sink.mavlink puts in its messages, as plain functions (the plugin and its tests
// use the same code). Units and frames: plugins/mavlink_sink/README.md.
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include <safeland/mavlink/ground_frame.hpp>
#include <safeland/mavlink/messages.hpp>
#include <safeland/types.hpp>

namespace safeland::mavlink_sink {

namespace ml = safeland::mavlink;

// minimal.xml / common.xml enum values used here.
inline constexpr std::uint8_t kMavTypeOnboardController = 18;  // MAV_TYPE_ONBOARD_CONTROLLER
inline constexpr std::uint8_t kMavAutopilotInvalid = 8;        // MAV_AUTOPILOT_INVALID
inline constexpr std::uint8_t kMavStateActive = 4;             // MAV_STATE_ACTIVE
inline constexpr std::uint8_t kMavFrameLocalNed = 1;           // MAV_FRAME_LOCAL_NED
inline constexpr std::uint8_t kMavFrameBodyFrd = 12;           // MAV_FRAME_BODY_FRD
inline constexpr std::uint8_t kLandingTargetVisionOther = 3;   // LANDING_TARGET_TYPE_VISION_OTHER
inline constexpr std::uint8_t kSeverityWarning = 4;            // MAV_SEVERITY_WARNING
inline constexpr std::uint8_t kSeverityNotice = 5;             // MAV_SEVERITY_NOTICE
inline constexpr std::uint8_t kSeverityInfo = 6;               // MAV_SEVERITY_INFO

// POSITION_TARGET_TYPEMASK: a set bit means "ignore this dimension".
inline constexpr std::uint16_t kIgnoreX = 1, kIgnoreY = 2, kIgnoreZ = 4, kIgnoreVx = 8, kIgnoreVy = 16,
                               kIgnoreVz = 32, kIgnoreAx = 64, kIgnoreAy = 128, kIgnoreAz = 256,
                               kIgnoreYaw = 1024, kIgnoreYawRate = 2048;
/// Position only (x, y, z); velocity, acceleration, yaw and yaw rate ignored: 3576.
inline constexpr std::uint16_t kMaskPosition =
    kIgnoreVx | kIgnoreVy | kIgnoreVz | kIgnoreAx | kIgnoreAy | kIgnoreAz | kIgnoreYaw | kIgnoreYawRate;
/// Velocity only (vx, vy, vz); position, acceleration, yaw and yaw rate ignored: 3527.
inline constexpr std::uint16_t kMaskVelocity =
    kIgnoreX | kIgnoreY | kIgnoreZ | kIgnoreAx | kIgnoreAy | kIgnoreAz | kIgnoreYaw | kIgnoreYawRate;

/// `text` cut to at most `max_bytes` bytes, never inside a UTF-8 sequence.
inline std::string cutUtf8(std::string_view text, std::size_t max_bytes) {
  if (text.size() <= max_bytes) return std::string(text);
  std::size_t n = max_bytes;
  while (n > 0 && (static_cast<unsigned char>(text[n]) & 0xC0) == 0x80) --n;  // text[n] starts the cut-off part
  return std::string(text.substr(0, n));
}

/// MAV_SEVERITY of a STATUSTEXT announcing `state`.
inline std::uint8_t severityFor(MissionState state) {
  switch (state) {
    case MissionState::kAbort:
    case MissionState::kClimb: return kSeverityWarning;
    case MissionState::kHold:
    case MissionState::kRelocate:
    case MissionState::kLanded: return kSeverityNotice;
    default: return kSeverityInfo;
  }
}

inline ml::StatusText statusText(std::uint8_t severity, std::string_view text) {
  ml::StatusText m;
  m.severity = severity;
  m.text = ml::toFixedString<50>(cutUtf8(text, 50));
  return m;
}

/// LANDING_TARGET's image form (ArduPilot): angle_x positive towards the vehicle's right,
/// angle_y positive towards its tail (ArduPilot's AC_PrecLand_Companion takes the body-frame line
/// of sight as (-tan(angle_y), tan(angle_x), 1)); the pixel's camera-axes direction is rotated by
/// the camera's mount (camera_yaw_rad, see ground_frame.hpp: +pi/2 = image top at the nose, where
/// angle_x/angle_y are the image's own x/y angles).
struct ImageAngles {
  double angle_x_rad = 0.0;
  double angle_y_rad = 0.0;
  double distance_m = 0.0;  ///< slant range to the zone centre on flat ground; 0 when the height is unknown
  double size_x_rad = 0.0;  ///< the zone's angular diameter along the image x axis
  double size_y_rad = 0.0;
};

/// Empty when the frame's intrinsics are unusable or the zone has no finite pixel position.
inline std::optional<ImageAngles> imageAngles(const LandingZone& zone, const Frame& frame, double camera_yaw_rad) {
  const CameraIntrinsics& k = frame.intrinsics;
  if (!k.isValid() || !std::isfinite(zone.center_px.x) || !std::isfinite(zone.center_px.y)) return std::nullopt;
  const double xn = (zone.center_px.x - k.cx_px) / k.fx_px;  // tan of the angle along the image u axis
  const double yn = (zone.center_px.y - k.cy_px) / k.fy_px;  // along v
  const double s = std::sin(camera_yaw_rad), c = std::cos(camera_yaw_rad);
  const double right = xn * s + yn * c;   // towards the vehicle's right
  const double back = yn * s - xn * c;    // towards its tail
  ImageAngles a;
  a.angle_x_rad = std::atan(right);
  a.angle_y_rad = std::atan(back);
  const double height_m = frame.altitudeM();
  a.distance_m = std::isfinite(height_m) && height_m > 0.0 ? height_m * std::sqrt(1.0 + xn * xn + yn * yn) : 0.0;
  const double r = std::isfinite(zone.radius_px) && zone.radius_px > 0.0 ? zone.radius_px : 0.0;
  a.size_x_rad = 2.0 * std::atan(r / k.fx_px);
  a.size_y_rad = 2.0 * std::atan(r / k.fy_px);
  return a;
}

/// A zero-velocity setpoint (stop and hold where the vehicle is), NED.
inline ml::SetPositionTargetLocalNed holdSetpoint() {
  ml::SetPositionTargetLocalNed m;
  m.coordinate_frame = kMavFrameLocalNed;
  m.type_mask = kMaskVelocity;
  return m;
}

/// The decision's setpoint as SET_POSITION_TARGET_LOCAL_NED (target ids and time left 0).
/// Position mode needs the ground's NED down (`ground`); without it, or for SetpointMode::kNone,
/// the result is the zero-velocity hold and `why` says so. Yaw is never sent (the mission rules
/// leave Setpoint::yaw_rad at 0): the yaw bits of the mask are set, the vehicle keeps its heading.
inline ml::SetPositionTargetLocalNed setpointMessage(const Setpoint& sp, const std::optional<ml::GroundFrame>& ground,
                                                     std::string* why) {
  ml::SetPositionTargetLocalNed m = holdSetpoint();
  auto finite = [](const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); };
  if (sp.mode == SetpointMode::kVelocity && finite(sp.velocity_mps)) {
    const ml::NedVector v = ml::GroundFrame::velocityToNed({sp.velocity_mps.x, sp.velocity_mps.y, sp.velocity_mps.z});
    m.vx = static_cast<float>(v.north);
    m.vy = static_cast<float>(v.east);
    m.vz = static_cast<float>(v.down);
    return m;
  }
  if (sp.mode == SetpointMode::kPosition && finite(sp.position_m)) {
    if (!ground) {
      if (why) *why = "no LOCAL_POSITION_NED and height: position setpoint sent as zero velocity";
      return m;
    }
    const ml::NedVector p = ground->positionToNed({sp.position_m.x, sp.position_m.y, sp.position_m.z});
    m.type_mask = kMaskPosition;
    m.x = static_cast<float>(p.north);
    m.y = static_cast<float>(p.east);
    m.z = static_cast<float>(p.down);
    return m;
  }
  if (why) *why = std::string("setpoint ") + toString(sp.mode) + (sp.mode == SetpointMode::kNone ? "" : " not finite") +
                  ": zero velocity sent";
  return m;
}

}  // namespace safeland::mavlink_sink
