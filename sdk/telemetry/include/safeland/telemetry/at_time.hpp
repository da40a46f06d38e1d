#pragma once
// The vehicle's state at a given time from MAVLink telemetry (safeland::telemetry, an SDK library):
// LOCAL_POSITION_NED and ATTITUDE interpolated to the time, height above ground from
// DISTANCE_SENSOR or ALTITUDE (never NED z), NED to ground through ground_frame.hpp. Pure functions
// over timed samples, on whatever clock the caller chose (the live source: the companion's steady
// clock, arrival or TIMESYNC-mapped autopilot times; safeland tlog-to-csv: the log's UNIX clock), so
// the live source, the tlog converter, their tests and the benchmark share one implementation.
// Rules: plugins/live_source/README.md, "Telemetry at the frame's time".
#include <chrono>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include <safeland/mavlink/ground_frame.hpp>
#include <safeland/mavlink/link.hpp>
#include <safeland/types.hpp>

namespace safeland::telemetry {

using Clock = std::chrono::steady_clock;

inline double seconds(Clock::time_point t) { return std::chrono::duration<double>(t.time_since_epoch()).count(); }

struct TelemetryOptions {
  double max_age_s = 0.5;            ///< a sample farther than this from the frame's time is not used
  std::string height_source = "auto";  ///< auto, distance_sensor, altitude
  int rangefinder_orientation = 25;  ///< MAV_SENSOR_ROTATION_PITCH_270 (down); -1 = any
  bool tilt_compensation = true;     ///< DISTANCE_SENSOR: height = range cos(roll) cos(pitch)
  double camera_yaw_rad = 1.57079632679489661923;
};

/// A time series sample: time (s, steady clock) and the values interpolated.
template <std::size_t N>
struct Sample {
  double t = 0.0;
  double v[N] = {};
};

/// The value at `t`: linear between the samples around it when both lie within max_age_s of `t`,
/// else the nearest sample when it does, else nothing (stale). `angle` marks entries interpolated
/// the short way round (wrapped to (-pi, pi]). `series` is oldest first.
template <std::size_t N>
std::optional<Sample<N>> valueAt(const std::vector<Sample<N>>& series, double t, double max_age_s,
                                 const bool (&angle)[N]) {
  const Sample<N>* before = nullptr;
  const Sample<N>* after = nullptr;
  for (const Sample<N>& s : series) {
    if (s.t <= t) before = &s;
    else if (!after) after = &s;
  }
  const bool before_ok = before && t - before->t <= max_age_s;
  const bool after_ok = after && after->t - t <= max_age_s;
  if (before_ok && after_ok && after->t > before->t) {
    const double f = (t - before->t) / (after->t - before->t);
    Sample<N> out;
    out.t = t;
    for (std::size_t i = 0; i < N; ++i) {
      const double d = angle[i] ? mavlink::wrapAngle(after->v[i] - before->v[i]) : after->v[i] - before->v[i];
      out.v[i] = before->v[i] + f * d;
      if (angle[i]) out.v[i] = mavlink::wrapAngle(out.v[i]);
    }
    return out;
  }
  if (before_ok && (!after_ok || t - before->t <= after->t - t)) return *before;
  if (after_ok) return *after;
  return std::nullopt;
}

/// A message with the time it describes, in seconds on the caller's clock.
template <class M>
struct Timed {
  double t_s = 0.0;
  M message;
};

/// The messages around the time asked for, each series oldest first.
struct TelemetryInput {
  std::vector<Timed<mavlink::LocalPositionNed>> position;
  std::vector<Timed<mavlink::Attitude>> attitude;
  std::vector<Timed<mavlink::DistanceSensor>> distance;
  std::vector<Timed<mavlink::Altitude>> altitude;
};

/// A link's history timed by arrival on the steady clock (seconds of its time_since_epoch).
template <class M>
std::vector<Timed<M>> byArrival(const std::vector<mavlink::Stamped<M>>& history) {
  std::vector<Timed<M>> out;
  out.reserve(history.size());
  for (const auto& s : history) out.push_back({seconds(s.time.steady), s.message});
  return out;
}

struct TelemetryResult {
  std::optional<double> height_m;  ///< height above ground, when a fresh measurement exists
  VehicleState vehicle;            ///< valid only with fresh position, attitude and height
  std::string missing;             ///< why the vehicle state is invalid (empty when valid)
};

inline bool finite(float v) { return std::isfinite(static_cast<double>(v)); }

/// DISTANCE_SENSOR -> metres along the sensor axis; none outside [min_distance, max_distance].
inline std::optional<double> rangeM(const mavlink::DistanceSensor& d, int orientation) {
  if (orientation >= 0 && d.orientation != orientation) return std::nullopt;
  if (d.current_distance == 0 || d.current_distance < d.min_distance || d.current_distance > d.max_distance)
    return std::nullopt;
  return d.current_distance * 0.01;
}

/// ALTITUDE -> height above ground: bottom_clearance (>= 0), else altitude_terrain (> -1000).
inline std::optional<double> altitudeAboveGroundM(const mavlink::Altitude& a) {
  if (finite(a.bottom_clearance) && a.bottom_clearance >= 0.0f) return a.bottom_clearance;
  if (finite(a.altitude_terrain) && a.altitude_terrain > -1000.0f) return a.altitude_terrain;
  return std::nullopt;
}

inline TelemetryResult telemetryAt(const TelemetryInput& in, double t, const TelemetryOptions& o) {
  TelemetryResult r;
  std::vector<Sample<6>> pos;
  for (const auto& s : in.position) {
    const auto& m = s.message;
    if (!finite(m.x) || !finite(m.y) || !finite(m.z) || !finite(m.vx) || !finite(m.vy) || !finite(m.vz)) continue;
    pos.push_back({s.t_s, {m.x, m.y, m.z, m.vx, m.vy, m.vz}});
  }
  std::vector<Sample<3>> att;
  for (const auto& s : in.attitude) {
    const auto& m = s.message;
    if (!finite(m.roll) || !finite(m.pitch) || !finite(m.yaw)) continue;
    att.push_back({s.t_s, {m.roll, m.pitch, m.yaw}});
  }
  static constexpr bool kLinear6[6] = {false, false, false, false, false, false};
  static constexpr bool kAngles3[3] = {true, true, true};
  static constexpr bool kLinear1[1] = {false};
  const auto p = valueAt(pos, t, o.max_age_s, kLinear6);
  const auto a = valueAt(att, t, o.max_age_s, kAngles3);

  std::optional<double> height;
  std::string height_missing;
  if (o.height_source != "altitude") {
    std::vector<Sample<1>> range;
    for (const auto& s : in.distance)
      if (const auto d = rangeM(s.message, o.rangefinder_orientation)) range.push_back({s.t_s, {*d}});
    if (const auto d = valueAt(range, t, o.max_age_s, kLinear1)) {
      if (!o.tilt_compensation) height = d->v[0];
      else if (a) height = d->v[0] * std::cos(a->v[0]) * std::cos(a->v[1]);
      else height_missing = "DISTANCE_SENSOR without a fresh ATTITUDE to tilt-compensate it";
    } else if (height_missing.empty()) {
      height_missing = "no fresh DISTANCE_SENSOR in range";
    }
  }
  if (!height && o.height_source != "distance_sensor") {
    std::vector<Sample<1>> alt;
    for (const auto& s : in.altitude)
      if (const auto h = altitudeAboveGroundM(s.message)) alt.push_back({s.t_s, {*h}});
    if (const auto h = valueAt(alt, t, o.max_age_s, kLinear1)) height = h->v[0];
    else height_missing += std::string(height_missing.empty() ? "" : ", ") + "no fresh ALTITUDE with bottom_clearance or altitude_terrain";
  }
  r.height_m = height;

  std::string missing;
  auto add = [&](const std::string& what) { missing += (missing.empty() ? "" : "; ") + what; };
  if (!p) add("no fresh LOCAL_POSITION_NED");
  if (!a) add("no fresh ATTITUDE");
  if (!height) add("no height above ground (" + height_missing + ")");
  r.missing = missing;
  if (!missing.empty()) return r;

  mavlink::GroundFrame g;
  g.ground_down_m = p->v[2] + *height;
  g.camera_yaw_rad = o.camera_yaw_rad;
  const mavlink::GroundVector position = g.positionToGround({p->v[0], p->v[1], p->v[2]});
  const mavlink::GroundVector velocity = mavlink::GroundFrame::velocityToGround({p->v[3], p->v[4], p->v[5]});
  r.vehicle.valid = true;
  r.vehicle.position_m = {position.x, position.y, position.z};
  r.vehicle.velocity_mps = {velocity.x, velocity.y, velocity.z};
  r.vehicle.yaw_rad = g.yawToGround(a->v[2]);
  return r;
}

}  // namespace safeland::telemetry
