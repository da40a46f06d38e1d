#pragma once
// One message of every type with non-trivial values in every field (extensions included), and a
// field-by-field dump for readable comparisons.
#include <cmath>
#include <cstdint>
#include <cstring>
#include <sstream>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "safeland/mavlink/messages.hpp"

namespace safeland::mavlink::testing {

inline std::vector<Message> sampleMessages() {
  std::vector<Message> out;
  Heartbeat hb;
  hb.type = 18;  // MAV_TYPE_ONBOARD_CONTROLLER
  hb.autopilot = 8;
  hb.base_mode = 0x81;
  hb.custom_mode = 0xDEADBEEF;
  hb.system_status = 4;
  hb.mavlink_version = 3;
  out.push_back(hb);
  Attitude at;
  at.time_boot_ms = 123456789;
  at.roll = static_cast<float>(0.1234567890123);
  at.pitch = static_cast<float>(-0.5);
  at.yaw = static_cast<float>(3.14159265358979);
  at.rollspeed = static_cast<float>(1e-7);
  at.pitchspeed = static_cast<float>(-2.25e3);
  at.yawspeed = static_cast<float>(0.333333333333);
  out.push_back(at);
  LocalPositionNed lp;
  lp.time_boot_ms = 4000000000u;
  lp.x = 12.75f;
  lp.y = static_cast<float>(-3.1);
  lp.z = static_cast<float>(-29.95);
  lp.vx = static_cast<float>(0.01);
  lp.vy = static_cast<float>(-0.02);
  lp.vz = static_cast<float>(1.5e-3);
  out.push_back(lp);
  GlobalPositionInt gp;
  gp.time_boot_ms = 77;
  gp.lat = 473977418;
  gp.lon = -1224537;
  gp.alt = -12345;
  gp.relative_alt = 30001;
  gp.vx = -32768;
  gp.vy = 32767;
  gp.vz = -5;
  gp.hdg = 35999;
  out.push_back(gp);
  DistanceSensor ds;
  ds.time_boot_ms = 1;
  ds.min_distance = 20;
  ds.max_distance = 4000;
  ds.current_distance = 2995;
  ds.type = 0;  // laser; zero on purpose (a zero in the middle of the payload)
  ds.id = 7;
  ds.orientation = 25;
  ds.covariance = 255;
  ds.horizontal_fov = static_cast<float>(0.0523599);
  ds.vertical_fov = static_cast<float>(0.0261799);
  ds.quaternion = {1.0f, static_cast<float>(-0.1), static_cast<float>(0.2), static_cast<float>(-0.3)};
  ds.signal_quality = 98;
  out.push_back(ds);
  Altitude al;
  al.time_usec = 0xFEDCBA9876543210ull;
  al.altitude_monotonic = static_cast<float>(401.3);
  al.altitude_amsl = static_cast<float>(432.1);
  al.altitude_local = static_cast<float>(29.9);
  al.altitude_relative = static_cast<float>(30.2);
  al.altitude_terrain = static_cast<float>(-1001.5);
  al.bottom_clearance = static_cast<float>(28.7);
  out.push_back(al);
  ExtendedSysState es;
  es.vtol_state = 3;
  es.landed_state = 4;
  out.push_back(es);
  LandingTarget lt;
  lt.time_usec = 1700000000123456ull;
  lt.target_num = 2;
  lt.frame = 1;
  lt.angle_x = static_cast<float>(-0.0712);
  lt.angle_y = static_cast<float>(0.0451);
  lt.distance = static_cast<float>(31.25);
  lt.size_x = static_cast<float>(0.2);
  lt.size_y = static_cast<float>(0.15);
  lt.x = static_cast<float>(10.5);
  lt.y = static_cast<float>(-4.25);
  lt.z = static_cast<float>(0.75);
  lt.q = {static_cast<float>(0.7071068), 0.0f, 0.0f, static_cast<float>(0.7071068)};
  lt.type = 3;
  lt.position_valid = 1;
  out.push_back(lt);
  SetPositionTargetLocalNed sp;
  sp.time_boot_ms = 987654;
  sp.target_system = 1;
  sp.target_component = 1;
  sp.coordinate_frame = 1;
  sp.type_mask = 0x0DF8;
  sp.x = static_cast<float>(10.1);
  sp.y = static_cast<float>(-20.2);
  sp.z = static_cast<float>(-30.3);
  sp.vx = static_cast<float>(0.4);
  sp.vy = static_cast<float>(-0.5);
  sp.vz = static_cast<float>(0.6);
  sp.afx = static_cast<float>(0.07);
  sp.afy = static_cast<float>(-0.08);
  sp.afz = static_cast<float>(9.81);
  sp.yaw = static_cast<float>(1.5707963);
  sp.yaw_rate = static_cast<float>(-0.1);
  out.push_back(sp);
  CommandLong cl;
  cl.target_system = 1;
  cl.target_component = 1;
  cl.command = 21;  // MAV_CMD_NAV_LAND
  cl.confirmation = 2;
  cl.param1 = 1.0f;
  cl.param2 = static_cast<float>(-2.5);
  cl.param3 = static_cast<float>(3.75);
  cl.param4 = static_cast<float>(-4.125);
  cl.param5 = static_cast<float>(47.3977418);
  cl.param6 = static_cast<float>(8.5455938);
  cl.param7 = static_cast<float>(488.1);
  out.push_back(cl);
  CommandAck ca;
  ca.command = 511;
  ca.result = 5;
  ca.progress = 42;
  ca.result_param2 = -123456;
  ca.target_system = 255;
  ca.target_component = 190;
  out.push_back(ca);
  Timesync ts;
  ts.tc1 = -9007199254740993ll;  // beyond a double's exact integers
  ts.ts1 = 9223372036854775807ll;
  ts.target_system = 1;
  ts.target_component = 191;
  out.push_back(ts);
  StatusText st;
  st.severity = 6;
  st.text = toFixedString<50>("safeland: descending to zone 3 (r=2.4 m, 0 tracks)");
  st.id = 513;
  st.chunk_seq = 1;
  out.push_back(st);
  SetupSigning ss;
  ss.target_system = 1;
  ss.target_component = 1;
  for (std::size_t i = 0; i < ss.secret_key.size(); ++i) ss.secret_key[i] = static_cast<std::uint8_t>(0xA0 + 3 * i);
  ss.initial_timestamp = 0xFFFFFFFFFFFFull;  // the largest 48-bit timestamp
  out.push_back(ss);
  return out;
}

/// name=value for every field in wire order; floats as their value and their bits.
struct FieldDump {
  std::vector<std::pair<std::string, std::string>> fields;
  template <class T>
  static std::string text(const T& v) {
    std::ostringstream s;
    if constexpr (std::is_floating_point_v<T>) {
      std::uint32_t bits = 0;
      std::memcpy(&bits, &v, sizeof bits);
      s.precision(9);
      s << v << " (0x" << std::hex << bits << ")";
    } else {
      s << +v;
    }
    return s.str();
  }
  template <class T>
  void operator()(const char* name, const T& v) {
    fields.emplace_back(name, text(v));
  }
  template <std::size_t N>
  void operator()(const char* name, const std::array<char, N>& v) {
    fields.emplace_back(name, std::string(v.data(), N));
  }
  template <class T, std::size_t N>
  void operator()(const char* name, const std::array<T, N>& v) {
    std::string all;
    for (const T& e : v) all += text(e) + ",";
    fields.emplace_back(name, all);
  }
};

inline std::vector<std::pair<std::string, std::string>> dump(const Message& m) {
  FieldDump d;
  std::visit([&d](const auto& msg) { std::decay_t<decltype(msg)>::wire(msg, d); }, m);
  return d.fields;
}

}  // namespace safeland::mavlink::testing
