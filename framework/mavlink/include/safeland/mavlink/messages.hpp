#pragma once
/// The MAVLink messages safeland reads and writes, written from the published definitions
/// (mavlink/mavlink message_definitions/v1.0: minimal.xml for HEARTBEAT, standard.xml for
/// GLOBAL_POSITION_INT, common.xml for the rest; see framework/mavlink/README.md).
///
/// Each message struct has:
///   kId, kName, kCrcExtra, kMinLength (payload bytes without extensions, what MAVLink 1 sends),
///   kMaxLength (with extensions), kFields (the fields as the XML lists them: type, name, array
///   length, extension or not; the CRC_EXTRA test recomputes kCrcExtra from it), and
///   wire(self, visitor): calls visitor(name, member) for every field in wire order (non-extension
///   fields by type size, largest first, stable; then the extensions in XML order). Encoding,
///   decoding and the tests' field-by-field comparisons all go through wire().
/// Units are the XML's, in the member comments.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace safeland::mavlink {

/// One field as the XML defines it. `type` is the XML type without the array suffix
/// ("float" for float[4]); `array_length` is 0 for a scalar.
struct FieldInfo {
  const char* type;
  const char* name;
  std::uint8_t array_length;
  bool extension;
};

/// A field's place in the payload, from wireLayout().
struct WireField {
  const FieldInfo* field;
  std::size_t offset;
  std::size_t size;  ///< bytes, whole array
};

/// Size in bytes of one element of an XML field type ("uint8_t_mavlink_version" is 1); 0 if unknown.
std::size_t fieldTypeSize(std::string_view type);
/// The wire order and offsets of `fields` (XML order): non-extension fields sorted by element size,
/// largest first, stable; then extension fields in XML order.
std::vector<WireField> wireLayout(const FieldInfo* fields, std::size_t count);
/// CRC_EXTRA: CRC-16/MCRF4XX over "NAME " and, for each non-extension field in wire order,
/// "type " "name " (uint8_t_mavlink_version as uint8_t) and, for arrays, the length as one byte;
/// then low byte XOR high byte.
std::uint8_t computeCrcExtra(std::string_view name, const FieldInfo* fields, std::size_t count);

/// Bytes of the STATUSTEXT text field as a string (up to the first NUL).
template <std::size_t N>
std::string fixedString(const std::array<char, N>& chars) {
  std::size_t n = 0;
  while (n < N && chars[n] != '\0') ++n;
  return std::string(chars.data(), n);
}
/// `text` into a fixed char array, cut at N bytes, the rest NUL.
template <std::size_t N>
std::array<char, N> toFixedString(std::string_view text) {
  std::array<char, N> out{};
  for (std::size_t i = 0; i < N && i < text.size(); ++i) out[i] = text[i];
  return out;
}

/// minimal.xml #0. A component's presence, type and mode.
struct Heartbeat {
  static constexpr std::uint32_t kId = 0;
  static constexpr const char* kName = "HEARTBEAT";
  static constexpr std::uint8_t kCrcExtra = 50;
  static constexpr std::uint8_t kMinLength = 9;
  static constexpr std::uint8_t kMaxLength = 9;
  static constexpr std::array<FieldInfo, 6> kFields{{
      {"uint8_t", "type", 0, false},
      {"uint8_t", "autopilot", 0, false},
      {"uint8_t", "base_mode", 0, false},
      {"uint32_t", "custom_mode", 0, false},
      {"uint8_t", "system_status", 0, false},
      {"uint8_t_mavlink_version", "mavlink_version", 0, false},
  }};
  std::uint8_t type = 0;             ///< MAV_TYPE
  std::uint8_t autopilot = 0;        ///< MAV_AUTOPILOT
  std::uint8_t base_mode = 0;        ///< MAV_MODE_FLAG bitmap
  std::uint32_t custom_mode = 0;     ///< autopilot-specific flags
  std::uint8_t system_status = 0;    ///< MAV_STATE
  std::uint8_t mavlink_version = 3;  ///< "added by the protocol": 3 for MAVLink 2 senders
  template <class Self, class V>
  static void wire(Self& s, V&& v) {
    v("custom_mode", s.custom_mode);
    v("type", s.type);
    v("autopilot", s.autopilot);
    v("base_mode", s.base_mode);
    v("system_status", s.system_status);
    v("mavlink_version", s.mavlink_version);
  }
};

/// common.xml #30. Attitude in the aeronautical frame (Z down, ZYX intrinsic).
struct Attitude {
  static constexpr std::uint32_t kId = 30;
  static constexpr const char* kName = "ATTITUDE";
  static constexpr std::uint8_t kCrcExtra = 39;
  static constexpr std::uint8_t kMinLength = 28;
  static constexpr std::uint8_t kMaxLength = 28;
  static constexpr std::array<FieldInfo, 7> kFields{{
      {"uint32_t", "time_boot_ms", 0, false},
      {"float", "roll", 0, false},
      {"float", "pitch", 0, false},
      {"float", "yaw", 0, false},
      {"float", "rollspeed", 0, false},
      {"float", "pitchspeed", 0, false},
      {"float", "yawspeed", 0, false},
  }};
  std::uint32_t time_boot_ms = 0;  ///< ms since system boot
  float roll = 0;                  ///< rad (-pi..pi)
  float pitch = 0;                 ///< rad (-pi..pi)
  float yaw = 0;                   ///< rad (-pi..pi)
  float rollspeed = 0;             ///< rad/s
  float pitchspeed = 0;            ///< rad/s
  float yawspeed = 0;              ///< rad/s
  template <class Self, class V>
  static void wire(Self& s, V&& v) {
    v("time_boot_ms", s.time_boot_ms);
    v("roll", s.roll);
    v("pitch", s.pitch);
    v("yaw", s.yaw);
    v("rollspeed", s.rollspeed);
    v("pitchspeed", s.pitchspeed);
    v("yawspeed", s.yawspeed);
  }
};

/// common.xml #32. Filtered local position, NED (z down), relative to the estimator's origin.
struct LocalPositionNed {
  static constexpr std::uint32_t kId = 32;
  static constexpr const char* kName = "LOCAL_POSITION_NED";
  static constexpr std::uint8_t kCrcExtra = 185;
  static constexpr std::uint8_t kMinLength = 28;
  static constexpr std::uint8_t kMaxLength = 28;
  static constexpr std::array<FieldInfo, 7> kFields{{
      {"uint32_t", "time_boot_ms", 0, false},
      {"float", "x", 0, false},
      {"float", "y", 0, false},
      {"float", "z", 0, false},
      {"float", "vx", 0, false},
      {"float", "vy", 0, false},
      {"float", "vz", 0, false},
  }};
  std::uint32_t time_boot_ms = 0;  ///< ms since system boot
  float x = 0;                     ///< m
  float y = 0;                     ///< m
  float z = 0;                     ///< m
  float vx = 0;                    ///< m/s
  float vy = 0;                    ///< m/s
  float vz = 0;                    ///< m/s
  template <class Self, class V>
  static void wire(Self& s, V&& v) {
    v("time_boot_ms", s.time_boot_ms);
    v("x", s.x);
    v("y", s.y);
    v("z", s.z);
    v("vx", s.vx);
    v("vy", s.vy);
    v("vz", s.vz);
  }
};

/// standard.xml #33 (was in common.xml). Filtered global position, scaled integers.
struct GlobalPositionInt {
  static constexpr std::uint32_t kId = 33;
  static constexpr const char* kName = "GLOBAL_POSITION_INT";
  static constexpr std::uint8_t kCrcExtra = 104;
  static constexpr std::uint8_t kMinLength = 28;
  static constexpr std::uint8_t kMaxLength = 28;
  static constexpr std::array<FieldInfo, 9> kFields{{
      {"uint32_t", "time_boot_ms", 0, false},
      {"int32_t", "lat", 0, false},
      {"int32_t", "lon", 0, false},
      {"int32_t", "alt", 0, false},
      {"int32_t", "relative_alt", 0, false},
      {"int16_t", "vx", 0, false},
      {"int16_t", "vy", 0, false},
      {"int16_t", "vz", 0, false},
      {"uint16_t", "hdg", 0, false},
  }};
  std::uint32_t time_boot_ms = 0;  ///< ms since system boot
  std::int32_t lat = 0;            ///< degE7
  std::int32_t lon = 0;            ///< degE7
  std::int32_t alt = 0;            ///< mm, MSL
  std::int32_t relative_alt = 0;   ///< mm above home
  std::int16_t vx = 0;             ///< cm/s, positive north
  std::int16_t vy = 0;             ///< cm/s, positive east
  std::int16_t vz = 0;             ///< cm/s, positive down
  std::uint16_t hdg = 0;           ///< cdeg, 0..35999; UINT16_MAX unknown
  template <class Self, class V>
  static void wire(Self& s, V&& v) {
    v("time_boot_ms", s.time_boot_ms);
    v("lat", s.lat);
    v("lon", s.lon);
    v("alt", s.alt);
    v("relative_alt", s.relative_alt);
    v("vx", s.vx);
    v("vy", s.vy);
    v("vz", s.vz);
    v("hdg", s.hdg);
  }
};

/// common.xml #132. An onboard range finder's reading.
struct DistanceSensor {
  static constexpr std::uint32_t kId = 132;
  static constexpr const char* kName = "DISTANCE_SENSOR";
  static constexpr std::uint8_t kCrcExtra = 85;
  static constexpr std::uint8_t kMinLength = 14;
  static constexpr std::uint8_t kMaxLength = 39;
  static constexpr std::array<FieldInfo, 12> kFields{{
      {"uint32_t", "time_boot_ms", 0, false},
      {"uint16_t", "min_distance", 0, false},
      {"uint16_t", "max_distance", 0, false},
      {"uint16_t", "current_distance", 0, false},
      {"uint8_t", "type", 0, false},
      {"uint8_t", "id", 0, false},
      {"uint8_t", "orientation", 0, false},
      {"uint8_t", "covariance", 0, false},
      {"float", "horizontal_fov", 0, true},
      {"float", "vertical_fov", 0, true},
      {"float", "quaternion", 4, true},
      {"uint8_t", "signal_quality", 0, true},
  }};
  std::uint32_t time_boot_ms = 0;      ///< ms since system boot
  std::uint16_t min_distance = 0;      ///< cm
  std::uint16_t max_distance = 0;      ///< cm
  std::uint16_t current_distance = 0;  ///< cm
  std::uint8_t type = 0;               ///< MAV_DISTANCE_SENSOR
  std::uint8_t id = 0;                 ///< onboard sensor id
  std::uint8_t orientation = 0;        ///< MAV_SENSOR_ORIENTATION; downward: ROTATION_PITCH_270 (25)
  std::uint8_t covariance = 0;         ///< cm^2; UINT8_MAX unknown
  float horizontal_fov = 0;            ///< rad; 0 unknown (extension)
  float vertical_fov = 0;              ///< rad; 0 unknown (extension)
  std::array<float, 4> quaternion{};   ///< w, x, y, z in body frame; 0 invalid (extension)
  std::uint8_t signal_quality = 0;     ///< %; 0 unknown, 1 invalid (extension)
  template <class Self, class V>
  static void wire(Self& s, V&& v) {
    v("time_boot_ms", s.time_boot_ms);
    v("min_distance", s.min_distance);
    v("max_distance", s.max_distance);
    v("current_distance", s.current_distance);
    v("type", s.type);
    v("id", s.id);
    v("orientation", s.orientation);
    v("covariance", s.covariance);
    v("horizontal_fov", s.horizontal_fov);
    v("vertical_fov", s.vertical_fov);
    v("quaternion", s.quaternion);
    v("signal_quality", s.signal_quality);
  }
};

/// common.xml #141. The system's altitudes.
struct Altitude {
  static constexpr std::uint32_t kId = 141;
  static constexpr const char* kName = "ALTITUDE";
  static constexpr std::uint8_t kCrcExtra = 47;
  static constexpr std::uint8_t kMinLength = 32;
  static constexpr std::uint8_t kMaxLength = 32;
  static constexpr std::array<FieldInfo, 7> kFields{{
      {"uint64_t", "time_usec", 0, false},
      {"float", "altitude_monotonic", 0, false},
      {"float", "altitude_amsl", 0, false},
      {"float", "altitude_local", 0, false},
      {"float", "altitude_relative", 0, false},
      {"float", "altitude_terrain", 0, false},
      {"float", "bottom_clearance", 0, false},
  }};
  std::uint64_t time_usec = 0;     ///< us, UNIX epoch or since boot
  float altitude_monotonic = 0;    ///< m, never reset within a flight
  float altitude_amsl = 0;         ///< m above mean sea level
  float altitude_local = 0;        ///< m, local frame, up positive
  float altitude_relative = 0;     ///< m above home
  float altitude_terrain = 0;      ///< m above terrain; below -1000 unknown
  float bottom_clearance = 0;      ///< m of clear space below; negative: no measurement
  template <class Self, class V>
  static void wire(Self& s, V&& v) {
    v("time_usec", s.time_usec);
    v("altitude_monotonic", s.altitude_monotonic);
    v("altitude_amsl", s.altitude_amsl);
    v("altitude_local", s.altitude_local);
    v("altitude_relative", s.altitude_relative);
    v("altitude_terrain", s.altitude_terrain);
    v("bottom_clearance", s.bottom_clearance);
  }
};

/// common.xml #245. VTOL and landed state.
struct ExtendedSysState {
  static constexpr std::uint32_t kId = 245;
  static constexpr const char* kName = "EXTENDED_SYS_STATE";
  static constexpr std::uint8_t kCrcExtra = 130;
  static constexpr std::uint8_t kMinLength = 2;
  static constexpr std::uint8_t kMaxLength = 2;
  static constexpr std::array<FieldInfo, 2> kFields{{
      {"uint8_t", "vtol_state", 0, false},
      {"uint8_t", "landed_state", 0, false},
  }};
  std::uint8_t vtol_state = 0;    ///< MAV_VTOL_STATE
  std::uint8_t landed_state = 0;  ///< MAV_LANDED_STATE (0 undefined, 1 on ground, 2 in air, 3 takeoff, 4 landing)
  template <class Self, class V>
  static void wire(Self& s, V&& v) {
    v("vtol_state", s.vtol_state);
    v("landed_state", s.landed_state);
  }
};

/// common.xml #149. Where a landing target is (angles from the image centre, and/or a position).
struct LandingTarget {
  static constexpr std::uint32_t kId = 149;
  static constexpr const char* kName = "LANDING_TARGET";
  static constexpr std::uint8_t kCrcExtra = 200;
  static constexpr std::uint8_t kMinLength = 30;
  static constexpr std::uint8_t kMaxLength = 60;
  static constexpr std::array<FieldInfo, 14> kFields{{
      {"uint64_t", "time_usec", 0, false},
      {"uint8_t", "target_num", 0, false},
      {"uint8_t", "frame", 0, false},
      {"float", "angle_x", 0, false},
      {"float", "angle_y", 0, false},
      {"float", "distance", 0, false},
      {"float", "size_x", 0, false},
      {"float", "size_y", 0, false},
      {"float", "x", 0, true},
      {"float", "y", 0, true},
      {"float", "z", 0, true},
      {"float", "q", 4, true},
      {"uint8_t", "type", 0, true},
      {"uint8_t", "position_valid", 0, true},
  }};
  std::uint64_t time_usec = 0;      ///< us, UNIX epoch or since boot
  std::uint8_t target_num = 0;      ///< target id
  std::uint8_t frame = 0;           ///< MAV_FRAME of the following fields
  float angle_x = 0;                ///< rad, x offset from the image centre
  float angle_y = 0;                ///< rad, y offset from the image centre
  float distance = 0;               ///< m, vehicle to target
  float size_x = 0;                 ///< rad
  float size_y = 0;                 ///< rad
  float x = 0;                      ///< m in `frame` (extension)
  float y = 0;                      ///< m in `frame` (extension)
  float z = 0;                      ///< m in `frame` (extension)
  std::array<float, 4> q{};         ///< orientation w, x, y, z (extension)
  std::uint8_t type = 0;            ///< LANDING_TARGET_TYPE (extension)
  std::uint8_t position_valid = 0;  ///< MAV_BOOL: x, y, z, q, type valid (extension)
  template <class Self, class V>
  static void wire(Self& s, V&& v) {
    v("time_usec", s.time_usec);
    v("angle_x", s.angle_x);
    v("angle_y", s.angle_y);
    v("distance", s.distance);
    v("size_x", s.size_x);
    v("size_y", s.size_y);
    v("target_num", s.target_num);
    v("frame", s.frame);
    v("x", s.x);
    v("y", s.y);
    v("z", s.z);
    v("q", s.q);
    v("type", s.type);
    v("position_valid", s.position_valid);
  }
};

/// common.xml #84. A setpoint in a local NED frame for an external controller (offboard/guided).
struct SetPositionTargetLocalNed {
  static constexpr std::uint32_t kId = 84;
  static constexpr const char* kName = "SET_POSITION_TARGET_LOCAL_NED";
  static constexpr std::uint8_t kCrcExtra = 143;
  static constexpr std::uint8_t kMinLength = 53;
  static constexpr std::uint8_t kMaxLength = 53;
  static constexpr std::array<FieldInfo, 16> kFields{{
      {"uint32_t", "time_boot_ms", 0, false},
      {"uint8_t", "target_system", 0, false},
      {"uint8_t", "target_component", 0, false},
      {"uint8_t", "coordinate_frame", 0, false},
      {"uint16_t", "type_mask", 0, false},
      {"float", "x", 0, false},
      {"float", "y", 0, false},
      {"float", "z", 0, false},
      {"float", "vx", 0, false},
      {"float", "vy", 0, false},
      {"float", "vz", 0, false},
      {"float", "afx", 0, false},
      {"float", "afy", 0, false},
      {"float", "afz", 0, false},
      {"float", "yaw", 0, false},
      {"float", "yaw_rate", 0, false},
  }};
  std::uint32_t time_boot_ms = 0;     ///< ms since system boot
  std::uint8_t target_system = 0;     ///< system id
  std::uint8_t target_component = 0;  ///< component id
  std::uint8_t coordinate_frame = 0;  ///< MAV_FRAME: LOCAL_NED 1, LOCAL_OFFSET_NED 7, BODY_NED 8, BODY_OFFSET_NED 9
  std::uint16_t type_mask = 0;        ///< POSITION_TARGET_TYPEMASK: set bits are ignored dimensions
  float x = 0;                        ///< m, NED
  float y = 0;                        ///< m, NED
  float z = 0;                        ///< m, NED (altitude is negative)
  float vx = 0;                       ///< m/s
  float vy = 0;                       ///< m/s
  float vz = 0;                       ///< m/s
  float afx = 0;                      ///< m/s/s (or N if bit 10 of type_mask)
  float afy = 0;                      ///< m/s/s
  float afz = 0;                      ///< m/s/s
  float yaw = 0;                      ///< rad
  float yaw_rate = 0;                 ///< rad/s
  template <class Self, class V>
  static void wire(Self& s, V&& v) {
    v("time_boot_ms", s.time_boot_ms);
    v("x", s.x);
    v("y", s.y);
    v("z", s.z);
    v("vx", s.vx);
    v("vy", s.vy);
    v("vz", s.vz);
    v("afx", s.afx);
    v("afy", s.afy);
    v("afz", s.afz);
    v("yaw", s.yaw);
    v("yaw_rate", s.yaw_rate);
    v("type_mask", s.type_mask);
    v("target_system", s.target_system);
    v("target_component", s.target_component);
    v("coordinate_frame", s.coordinate_frame);
  }
};

/// common.xml #76. A command with up to seven float parameters.
struct CommandLong {
  static constexpr std::uint32_t kId = 76;
  static constexpr const char* kName = "COMMAND_LONG";
  static constexpr std::uint8_t kCrcExtra = 152;
  static constexpr std::uint8_t kMinLength = 33;
  static constexpr std::uint8_t kMaxLength = 33;
  static constexpr std::array<FieldInfo, 11> kFields{{
      {"uint8_t", "target_system", 0, false},
      {"uint8_t", "target_component", 0, false},
      {"uint16_t", "command", 0, false},
      {"uint8_t", "confirmation", 0, false},
      {"float", "param1", 0, false},
      {"float", "param2", 0, false},
      {"float", "param3", 0, false},
      {"float", "param4", 0, false},
      {"float", "param5", 0, false},
      {"float", "param6", 0, false},
      {"float", "param7", 0, false},
  }};
  std::uint8_t target_system = 0;     ///< system to execute the command
  std::uint8_t target_component = 0;  ///< component, 0 for all
  std::uint16_t command = 0;          ///< MAV_CMD
  std::uint8_t confirmation = 0;      ///< 0 first transmission, 1-255 confirmations
  float param1 = 0;
  float param2 = 0;
  float param3 = 0;
  float param4 = 0;
  float param5 = 0;
  float param6 = 0;
  float param7 = 0;
  template <class Self, class V>
  static void wire(Self& s, V&& v) {
    v("param1", s.param1);
    v("param2", s.param2);
    v("param3", s.param3);
    v("param4", s.param4);
    v("param5", s.param5);
    v("param6", s.param6);
    v("param7", s.param7);
    v("command", s.command);
    v("target_system", s.target_system);
    v("target_component", s.target_component);
    v("confirmation", s.confirmation);
  }
};

/// common.xml #77. The result of a command.
struct CommandAck {
  static constexpr std::uint32_t kId = 77;
  static constexpr const char* kName = "COMMAND_ACK";
  static constexpr std::uint8_t kCrcExtra = 143;
  static constexpr std::uint8_t kMinLength = 3;
  static constexpr std::uint8_t kMaxLength = 10;
  static constexpr std::array<FieldInfo, 6> kFields{{
      {"uint16_t", "command", 0, false},
      {"uint8_t", "result", 0, false},
      {"uint8_t", "progress", 0, true},
      {"int32_t", "result_param2", 0, true},
      {"uint8_t", "target_system", 0, true},
      {"uint8_t", "target_component", 0, true},
  }};
  std::uint16_t command = 0;          ///< MAV_CMD acknowledged
  std::uint8_t result = 0;            ///< MAV_RESULT
  std::uint8_t progress = 0;          ///< % when IN_PROGRESS; UINT8_MAX unknown (extension)
  std::int32_t result_param2 = 0;     ///< command-specific (extension)
  std::uint8_t target_system = 0;     ///< system that sent the command (extension)
  std::uint8_t target_component = 0;  ///< component that sent the command (extension)
  template <class Self, class V>
  static void wire(Self& s, V&& v) {
    v("command", s.command);
    v("result", s.result);
    v("progress", s.progress);
    v("result_param2", s.result_param2);
    v("target_system", s.target_system);
    v("target_component", s.target_component);
  }
};

/// common.xml #111. Time synchronisation request (tc1 = 0) or response.
struct Timesync {
  static constexpr std::uint32_t kId = 111;
  static constexpr const char* kName = "TIMESYNC";
  static constexpr std::uint8_t kCrcExtra = 34;
  static constexpr std::uint8_t kMinLength = 16;
  static constexpr std::uint8_t kMaxLength = 18;
  static constexpr std::array<FieldInfo, 4> kFields{{
      {"int64_t", "tc1", 0, false},
      {"int64_t", "ts1", 0, false},
      {"uint8_t", "target_system", 0, true},
      {"uint8_t", "target_component", 0, true},
  }};
  std::int64_t tc1 = 0;               ///< ns; request: 0, response: responder's time
  std::int64_t ts1 = 0;               ///< ns; requester's time (mirrored in the response)
  std::uint8_t target_system = 0;     ///< 0 broadcast (extension)
  std::uint8_t target_component = 0;  ///< 0 broadcast (extension)
  template <class Self, class V>
  static void wire(Self& s, V&& v) {
    v("tc1", s.tc1);
    v("ts1", s.ts1);
    v("target_system", s.target_system);
    v("target_component", s.target_component);
  }
};

/// common.xml #253. A human-readable status line (UTF-8, not NUL-terminated when 50 bytes long).
struct StatusText {
  static constexpr std::uint32_t kId = 253;
  static constexpr const char* kName = "STATUSTEXT";
  static constexpr std::uint8_t kCrcExtra = 83;
  static constexpr std::uint8_t kMinLength = 51;
  static constexpr std::uint8_t kMaxLength = 54;
  static constexpr std::array<FieldInfo, 4> kFields{{
      {"uint8_t", "severity", 0, false},
      {"char", "text", 50, false},
      {"uint16_t", "id", 0, true},
      {"uint8_t", "chunk_seq", 0, true},
  }};
  std::uint8_t severity = 0;    ///< MAV_SEVERITY (RFC 5424: 0 emergency .. 7 debug)
  std::array<char, 50> text{};  ///< see fixedString() / toFixedString<50>()
  std::uint16_t id = 0;         ///< chunked message id, 0 single chunk (extension)
  std::uint8_t chunk_seq = 0;   ///< chunk index (extension)
  template <class Self, class V>
  static void wire(Self& s, V&& v) {
    v("severity", s.severity);
    v("text", s.text);
    v("id", s.id);
    v("chunk_seq", s.chunk_seq);
  }
};

/// common.xml #256. Gives a system the signing key and a starting timestamp. The key travels in
/// clear: send it only over a link nobody else can read or write (a USB cable, a wire), never over
/// a radio or a network.
struct SetupSigning {
  static constexpr std::uint32_t kId = 256;
  static constexpr const char* kName = "SETUP_SIGNING";
  static constexpr std::uint8_t kCrcExtra = 71;
  static constexpr std::uint8_t kMinLength = 42;
  static constexpr std::uint8_t kMaxLength = 42;
  static constexpr std::array<FieldInfo, 4> kFields{{
      {"uint8_t", "target_system", 0, false},
      {"uint8_t", "target_component", 0, false},
      {"uint8_t", "secret_key", 32, false},
      {"uint64_t", "initial_timestamp", 0, false},
  }};
  std::uint8_t target_system = 0;
  std::uint8_t target_component = 0;
  std::array<std::uint8_t, 32> secret_key{};  ///< the 32-byte key (signing.hpp's SigningKey)
  std::uint64_t initial_timestamp = 0;         ///< signing timestamp, 10 us units since 2015-01-01 UTC
  template <class Self, class V>
  static void wire(Self& s, V&& v) {
    v("initial_timestamp", s.initial_timestamp);
    v("target_system", s.target_system);
    v("target_component", s.target_component);
    v("secret_key", s.secret_key);
  }
};

/// Every message this codec knows.
using Message = std::variant<Heartbeat, Attitude, LocalPositionNed, GlobalPositionInt, DistanceSensor,
                             Altitude, ExtendedSysState, LandingTarget, SetPositionTargetLocalNed,
                             CommandLong, CommandAck, Timesync, StatusText, SetupSigning>;

/// What the framing needs to know of a message id.
struct MessageInfo {
  std::uint32_t id;
  const char* name;
  std::uint8_t crc_extra;
  std::uint8_t min_length;
  std::uint8_t max_length;
  const FieldInfo* fields;
  std::size_t field_count;
};

/// The known message ids, in Message's order.
const std::vector<MessageInfo>& knownMessages();
/// nullptr for an id this codec does not know.
const MessageInfo* findMessage(std::uint32_t id);

/// The message's full payload (kMaxLength bytes, extensions included) into `out`; returns kMaxLength.
template <class M>
std::size_t encodePayload(const M& message, std::uint8_t* out);
/// The message from `in`, which must hold kMaxLength bytes (zero-extend a shorter payload first).
template <class M>
M decodePayload(const std::uint8_t* in);

/// Message of id `id` from `in` (max_length bytes, zero-extended); false for an unknown id.
bool decodeMessage(std::uint32_t id, const std::uint8_t* in, Message& out);
/// Id of the message held.
std::uint32_t messageId(const Message& message);
/// Name of the message held ("HEARTBEAT", ...).
const char* messageName(const Message& message);

}  // namespace safeland::mavlink
