#include "scenario.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <stdexcept>

#include <safeland/yaml_checks.hpp>

namespace safeland::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;

/// Parse failure with the key path; converted to Status::invalidInput at the top.
struct ParseError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

[[noreturn]] void fail(const std::string& key, const std::string& what) { throw ParseError(key + ": " + what); }

double getReal(const YAML::Node& node, const std::string& key) {
  try {
    return node.as<double>();
  } catch (const YAML::Exception&) {
    fail(key, "expected a number");
  }
}

// Every number of a scenario (metres, seconds, degrees, km/h, pixels) is finite and within
// +-kMaxScenarioMagnitude: larger coordinates make the ground mosaic's work unbounded (road markings
// every 6 m along a road to 1e12 m never finish) and overflow the renderer's pixel arithmetic.
void checkMagnitude(double v, const std::string& key) {
  if (!std::isfinite(v)) fail(key, "must be finite");
  if (std::fabs(v) > kMaxScenarioMagnitude)
    fail(key, "must be within +-" + std::to_string(static_cast<long long>(kMaxScenarioMagnitude)) + " (the limit on scenario numbers)");
}

double real(const YAML::Node& map, const char* name, double fallback, const std::string& ctx) {
  const YAML::Node n = map[name];
  if (!n || n.IsNull()) return fallback;
  const double v = getReal(n, ctx + name);
  checkMagnitude(v, ctx + name);
  return v;
}

bool boolean(const YAML::Node& map, const char* name, bool fallback, const std::string& ctx) {
  const YAML::Node n = map[name];
  if (!n || n.IsNull()) return fallback;
  try {
    return n.as<bool>();
  } catch (const YAML::Exception&) {
    fail(ctx + name, "expected true or false");
  }
}

std::string text(const YAML::Node& map, const char* name, const std::string& fallback, const std::string& ctx) {
  const YAML::Node n = map[name];
  if (!n || n.IsNull()) return fallback;
  if (!n.IsScalar()) fail(ctx + name, "expected a string");
  return n.as<std::string>();
}

std::vector<double> numbers(const YAML::Node& n, const std::string& key, size_t count) {
  if (!n.IsSequence() || n.size() != count) fail(key, "expected a list of " + std::to_string(count) + " numbers");
  std::vector<double> out;
  for (size_t i = 0; i < count; ++i) {
    const std::string item = key + "[" + std::to_string(i) + "]";
    out.push_back(getReal(n[i], item));
    checkMagnitude(out.back(), item);
  }
  return out;
}

Vec2 vec2(const YAML::Node& map, const char* name, Vec2 fallback, const std::string& ctx) {
  const YAML::Node n = map[name];
  if (!n || n.IsNull()) return fallback;
  const auto v = numbers(n, ctx + name, 2);
  return {v[0], v[1]};
}

Vec3 vec3(const YAML::Node& map, const char* name, Vec3 fallback, const std::string& ctx) {
  const YAML::Node n = map[name];
  if (!n || n.IsNull()) return fallback;
  const auto v = numbers(n, ctx + name, 3);
  return {v[0], v[1], v[2]};
}

cv::Scalar color(const YAML::Node& map, const char* name, cv::Scalar fallback, const std::string& ctx) {
  const YAML::Node n = map[name];
  if (!n || n.IsNull()) return fallback;
  const auto v = numbers(n, ctx + name, 3);
  for (double c : v)
    if (c < 0 || c > 255) fail(ctx + name, "colour components must be in 0..255");
  return cv::Scalar(v[0], v[1], v[2]);
}

void checkKeys(const YAML::Node& map, const std::string& ctx, std::initializer_list<const char*> allowed) {
  if (!map) return;
  if (!map.IsMap()) fail(ctx.empty() ? "scenario" : ctx.substr(0, ctx.size() - 1), "expected a map");
  for (const auto& kv : map) {
    const std::string key = kv.first.as<std::string>();
    bool ok = false;
    for (const char* a : allowed) ok = ok || key == a;
    if (!ok) {
      std::string list;
      for (const char* a : allowed) list += std::string(list.empty() ? "" : ", ") + a;
      fail(ctx + key, "unknown key (allowed: " + list + ")");
    }
  }
}

Material material(const std::string& name, const std::string& key) {
  static const std::map<std::string, Material> kMap = {
      {"grass", Material::kGrass},       {"soil", Material::kSoil},         {"asphalt", Material::kAsphalt},
      {"gravel", Material::kGravel},     {"concrete", Material::kConcrete}, {"marking", Material::kMarking}};
  const auto it = kMap.find(name);
  if (it == kMap.end()) fail(key, "unknown texture '" + name + "' (grass, soil, asphalt, gravel, concrete, marking)");
  return it->second;
}

std::string substitute(std::string s, const std::string& data_dir, const std::string& key) {
  size_t pos = 0;
  while ((pos = s.find("${", pos)) != std::string::npos) {
    const size_t end = s.find('}', pos);
    if (end == std::string::npos) fail(key, "unterminated ${ in '" + s + "'");
    const std::string var = s.substr(pos + 2, end - pos - 2);
    std::string value;
    if (var == "data_dir") {
      value = data_dir;
    } else {
      const char* env = std::getenv(var.c_str());
      if (!env) fail(key, "environment variable " + var + " is not set (in '" + s + "')");
      value = env;
    }
    s.replace(pos, end - pos + 1, value);
    pos += value.size();
  }
  return s;
}

std::string resolvePath(const std::string& raw, const std::string& base_dir, const std::string& data_dir,
                        const std::string& key) {
  std::filesystem::path p(substitute(raw, data_dir, key));
  if (p.is_relative() && !base_dir.empty()) p = std::filesystem::path(base_dir) / p;
  return p.lexically_normal().string();
}

PrismShape parseShape(const YAML::Node& n, const std::string& kind, const std::string& ctx) {
  PrismShape s = defaultShape(kind);
  if (n["diameter_m"]) {
    const double d = real(n, "diameter_m", 0, ctx);
    if (d <= 0) fail(ctx + "diameter_m", "must be > 0");
    s.round = true;
    s.size_m = {d, d};
  }
  if (n["size_m"]) {
    const Vec2 sz = vec2(n, "size_m", {}, ctx);
    if (sz.x <= 0 || sz.y <= 0) fail(ctx + "size_m", "sides must be > 0");
    s.round = false;
    s.size_m = sz;
  }
  s.height_m = real(n, "height_m", s.height_m, ctx);
  if (s.height_m <= 0) fail(ctx + "height_m", "must be > 0");
  s.top_bgr = color(n, "color_bgr", s.top_bgr, ctx);
  if (n["color_bgr"]) s.wall_bgr = s.top_bgr * 0.7;
  return s;
}

/// Reads a DUT filtered CSV (pedestrian: id,frame,label,x_est,y_est,vx_est,vy_est; vehicle:
/// id,frame,label,x_est,y_est,psi_est,vel_est) into per-id sample lists.
std::map<int, std::vector<TrajectorySample>> readDutCsv(const std::string& path, double fps, Vec2 offset,
                                                        double time_offset_s, const std::string& key) {
  std::ifstream in(path);
  if (!in) fail(key, "cannot open trajectory file " + path);
  std::string line;
  if (!std::getline(in, line)) fail(key, "empty trajectory file " + path);
  std::vector<std::string> header;
  {
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) {
      while (!cell.empty() && (cell.back() == '\r' || cell.back() == ' ')) cell.pop_back();
      header.push_back(cell);
    }
  }
  auto col = [&](const std::string& name) -> int {
    for (size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return static_cast<int>(i);
    return -1;
  };
  const int c_id = col("id"), c_frame = col("frame"), c_x = col("x_est"), c_y = col("y_est");
  const int c_vx = col("vx_est"), c_vy = col("vy_est"), c_psi = col("psi_est"), c_vel = col("vel_est");
  const bool ped = c_vx >= 0 && c_vy >= 0;
  const bool veh = c_psi >= 0 && c_vel >= 0;
  if (c_id < 0 || c_frame < 0 || c_x < 0 || c_y < 0 || (!ped && !veh))
    fail(key, path + ": not a DUT filtered trajectory file (need id,frame,x_est,y_est and vx_est,vy_est or psi_est,vel_est)");
  struct Row {
    int id;
    double frame, x, y, vx, vy;
  };
  std::vector<Row> rows;
  int line_no = 1;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line == "\r") continue;
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    if (cells.size() < header.size())
      fail(key, path + " row " + std::to_string(line_no) + ": expected " + std::to_string(header.size()) + " columns");
    try {
      Row r{};
      r.id = std::stoi(cells[c_id]);
      r.frame = std::stod(cells[c_frame]);
      r.x = std::stod(cells[c_x]) + offset.x;
      r.y = std::stod(cells[c_y]) + offset.y;
      if (ped) {
        r.vx = std::stod(cells[c_vx]);
        r.vy = std::stod(cells[c_vy]);
      } else {
        const double psi = std::stod(cells[c_psi]), vel = std::stod(cells[c_vel]);
        r.vx = vel * std::cos(psi);
        r.vy = vel * std::sin(psi);
      }
      if (!std::isfinite(r.x) || !std::isfinite(r.y) || !std::isfinite(r.vx) || !std::isfinite(r.vy))
        throw std::invalid_argument("non-finite");
      rows.push_back(r);
    } catch (const std::exception&) {
      fail(key, path + " row " + std::to_string(line_no) + ": bad number");
    }
  }
  std::map<int, std::vector<TrajectorySample>> tracks;
  for (const Row& r : rows)
    tracks[r.id].push_back({(r.frame - 1.0) / fps + time_offset_s, {r.x, r.y}, {r.vx, r.vy}});
  for (auto& [id, samples] : tracks)
    std::sort(samples.begin(), samples.end(), [](const auto& a, const auto& b) { return a.t_s < b.t_s; });
  return tracks;
}

MovingObject parseObject(const YAML::Node& n, int index, const std::string& base_dir, const std::string& data_dir,
                         const std::string& ctx) {
  checkKeys(n, ctx, {"id", "kind", "path_m", "speed_mps", "speed_kmh", "start_s", "mode", "trajectory", "size_m",
                     "diameter_m", "height_m", "color_bgr"});
  MovingObject o;
  o.id = static_cast<int>(real(n, "id", index + 1, ctx));
  const std::string kind = text(n, "kind", "person", ctx);
  if (kind != "person" && kind != "cyclist" && kind != "car")
    fail(ctx + "kind", "unknown moving object kind '" + kind + "' (person, cyclist, car)");
  o.shape = parseShape(n, kind, ctx);
  o.start_s = real(n, "start_s", 0.0, ctx);
  if (n["speed_mps"] && n["speed_kmh"]) fail(ctx + "speed_kmh", "give speed_mps or speed_kmh, not both");
  o.speed_mps = n["speed_kmh"] ? real(n, "speed_kmh", 0, ctx) / 3.6 : real(n, "speed_mps", 0, ctx);
  if (o.speed_mps < 0) fail(ctx + "speed_mps", "must be >= 0");
  const std::string mode = text(n, "mode", "once", ctx);
  if (mode == "once") o.mode = PathMode::kOnce;
  else if (mode == "loop") o.mode = PathMode::kLoop;
  else if (mode == "pingpong") o.mode = PathMode::kPingPong;
  else fail(ctx + "mode", "expected once, loop or pingpong");
  if (const YAML::Node t = n["trajectory"]) {
    const std::string tctx = ctx + "trajectory.";
    checkKeys(t, tctx, {"file", "track_id", "fps", "offset_m", "time_offset_s"});
    const std::string file = resolvePath(text(t, "file", "", tctx), base_dir, data_dir, tctx + "file");
    const double fps = real(t, "fps", 23.98, tctx);
    if (fps <= 0) fail(tctx + "fps", "must be > 0");
    auto tracks = readDutCsv(file, fps, vec2(t, "offset_m", {}, tctx), real(t, "time_offset_s", 0, tctx), tctx + "file");
    const int track_id = static_cast<int>(real(t, "track_id", 0, tctx));
    const auto it = tracks.find(track_id);
    if (it == tracks.end()) fail(tctx + "track_id", "no track " + std::to_string(track_id) + " in " + file);
    o.samples = it->second;
  } else {
    const YAML::Node p = n["path_m"];
    if (!p || !p.IsSequence() || p.size() < 1) fail(ctx + "path_m", "expected a list of [x, y] waypoints (or a trajectory)");
    for (size_t i = 0; i < p.size(); ++i) {
      const auto v = numbers(p[i], ctx + "path_m[" + std::to_string(i) + "]", 2);
      o.path_m.push_back({v[0], v[1]});
    }
  }
  return o;
}

Obstacle parseObstacle(const YAML::Node& n, const std::string& ctx) {
  checkKeys(n, ctx, {"kind", "center_m", "size_m", "diameter_m", "yaw_deg", "height_m", "color_bgr", "draw"});
  const std::string kind = text(n, "kind", "box", ctx);
  if (kind != "building" && kind != "tree" && kind != "car" && kind != "pole" && kind != "box" && kind != "person" &&
      kind != "cyclist")
    fail(ctx + "kind", "unknown obstacle kind '" + kind + "' (building, tree, car, pole, box)");
  Obstacle o;
  o.shape = parseShape(n, kind, ctx);
  if (!n["center_m"]) fail(ctx + "center_m", "required");
  o.center_m = vec2(n, "center_m", {}, ctx);
  o.yaw_rad = real(n, "yaw_deg", 0, ctx) * kDegToRad;
  o.draw_image = boolean(n, "draw", true, ctx);
  return o;
}

void parseGround(const YAML::Node& g, const std::string& base_dir, const std::string& data_dir, Scenario& s) {
  const std::string ctx = "ground.";
  checkKeys(g, ctx, {"texture", "extent_m", "m_per_px", "contrast", "orthophoto", "patches", "roads"});
  s.ground_material = material(text(g, "texture", "grass", ctx), ctx + "texture");
  if (g["extent_m"]) {
    const auto e = numbers(g["extent_m"], ctx + "extent_m", 4);
    if (!(e[2] > e[0] && e[3] > e[1])) fail(ctx + "extent_m", "expected [xmin, ymin, xmax, ymax] with max > min");
    for (int i = 0; i < 4; ++i) s.extent_m[i] = e[i];
  }
  s.ground_m_per_px = real(g, "m_per_px", s.ground_m_per_px, ctx);
  if (!(s.ground_m_per_px >= 1e-4 && s.ground_m_per_px <= 100)) fail(ctx + "m_per_px", "must be in 0.0001..100");
  s.contrast = real(g, "contrast", s.contrast, ctx);
  if (s.contrast < 0) fail(ctx + "contrast", "must be >= 0");
  if (const YAML::Node o = g["orthophoto"]) {
    const std::string octx = ctx + "orthophoto.";
    checkKeys(o, octx, {"path", "pixels_per_m", "pixels_per_m_file", "m_per_px", "origin_m"});
    s.orthophoto.path = resolvePath(text(o, "path", "", octx), base_dir, data_dir, octx + "path");
    if (!std::filesystem::exists(s.orthophoto.path)) fail(octx + "path", "file not found: " + s.orthophoto.path);
    double ppm = 0.0;
    if (o["pixels_per_m"]) ppm = real(o, "pixels_per_m", 0, octx);
    if (o["m_per_px"]) ppm = 1.0 / real(o, "m_per_px", 1, octx);
    if (o["pixels_per_m_file"]) {
      const std::string f = resolvePath(text(o, "pixels_per_m_file", "", octx), base_dir, data_dir, octx + "pixels_per_m_file");
      std::ifstream in(f);
      if (!(in >> ppm)) fail(octx + "pixels_per_m_file", "cannot read a number from " + f);
    }
    if (!(ppm > 0) || !std::isfinite(ppm)) fail(octx + "pixels_per_m", "give pixels_per_m, pixels_per_m_file or m_per_px (> 0)");
    s.orthophoto.m_per_px = 1.0 / ppm;
    s.orthophoto.origin_m = vec2(o, "origin_m", {}, octx);
  }
  if (const YAML::Node ps = g["patches"]) {
    for (size_t i = 0; i < ps.size(); ++i) {
      const std::string pctx = ctx + "patches[" + std::to_string(i) + "].";
      const YAML::Node p = ps[i];
      checkKeys(p, pctx, {"texture", "color_bgr", "center_m", "size_m", "diameter_m", "yaw_deg"});
      GroundPatch gp;
      if (p["color_bgr"]) {
        gp.material = Material::kFlat;
        gp.color_bgr = color(p, "color_bgr", {}, pctx);
      } else {
        gp.material = material(text(p, "texture", "soil", pctx), pctx + "texture");
      }
      gp.center_m = vec2(p, "center_m", {}, pctx);
      if (p["diameter_m"]) {
        gp.round = true;
        const double d = real(p, "diameter_m", 1, pctx);
        gp.size_m = {d, d};
      } else {
        gp.size_m = vec2(p, "size_m", {5, 5}, pctx);
      }
      if (gp.size_m.x <= 0 || gp.size_m.y <= 0) fail(pctx + "size_m", "must be > 0");
      gp.yaw_rad = real(p, "yaw_deg", 0, pctx) * kDegToRad;
      s.patches.push_back(gp);
    }
  }
  if (const YAML::Node rs = g["roads"]) {
    for (size_t i = 0; i < rs.size(); ++i) {
      const std::string rctx = ctx + "roads[" + std::to_string(i) + "].";
      const YAML::Node r = rs[i];
      checkKeys(r, rctx, {"points_m", "width_m", "markings"});
      Road road;
      const YAML::Node pts = r["points_m"];
      if (!pts || !pts.IsSequence() || pts.size() < 2) fail(rctx + "points_m", "expected at least 2 [x, y] points");
      for (size_t k = 0; k < pts.size(); ++k) {
        const auto v = numbers(pts[k], rctx + "points_m[" + std::to_string(k) + "]", 2);
        road.points_m.push_back({v[0], v[1]});
      }
      road.width_m = real(r, "width_m", road.width_m, rctx);
      if (road.width_m <= 0) fail(rctx + "width_m", "must be > 0");
      road.markings = boolean(r, "markings", true, rctx);
      s.roads.push_back(road);
    }
  }
}

void parseDrone(const YAML::Node& d, Scenario& s) {
  const std::string ctx = "drone.";
  checkKeys(d, ctx, {"start_m", "start_yaw_deg", "max_horizontal_speed_mps", "max_vertical_speed_mps",
                     "max_accel_mps2", "position_gain", "radius_m", "control", "script"});
  s.start_m = vec3(d, "start_m", s.start_m, ctx);
  if (s.start_m.z < 0) fail(ctx + "start_m", "height must be >= 0");
  s.start_yaw_rad = real(d, "start_yaw_deg", 0, ctx) * kDegToRad;
  s.max_horizontal_speed_mps = real(d, "max_horizontal_speed_mps", s.max_horizontal_speed_mps, ctx);
  s.max_vertical_speed_mps = real(d, "max_vertical_speed_mps", s.max_vertical_speed_mps, ctx);
  s.max_accel_mps2 = real(d, "max_accel_mps2", s.max_accel_mps2, ctx);
  s.position_gain = real(d, "position_gain", s.position_gain, ctx);
  s.drone_radius_m = real(d, "radius_m", s.drone_radius_m, ctx);
  if (s.max_horizontal_speed_mps <= 0 || s.max_vertical_speed_mps <= 0 || s.max_accel_mps2 <= 0 ||
      s.position_gain <= 0 || s.drone_radius_m <= 0)
    fail(ctx.substr(0, ctx.size() - 1), "speed, acceleration, gain and radius must be > 0");
  s.control = text(d, "control", s.control, ctx);
  if (s.control != "auto" && s.control != "feedback" && s.control != "script")
    fail(ctx + "control", "expected auto, feedback or script");
  if (const YAML::Node sc = d["script"]) {
    for (size_t i = 0; i < sc.size(); ++i) {
      const std::string sctx = ctx + "script[" + std::to_string(i) + "].";
      const YAML::Node st = sc[i];
      checkKeys(st, sctx, {"until_s", "mode", "position_m", "velocity_mps"});
      ScriptStep step;
      step.until_s = real(st, "until_s", 1e300, sctx);
      const std::string mode = text(st, "mode", "hover", sctx);
      if (mode == "hover") {
        step.mode = SetpointMode::kNone;
      } else if (mode == "position") {
        step.mode = SetpointMode::kPosition;
        if (!st["position_m"]) fail(sctx + "position_m", "required for mode position");
        step.value = vec3(st, "position_m", {}, sctx);
      } else if (mode == "velocity") {
        step.mode = SetpointMode::kVelocity;
        if (!st["velocity_mps"]) fail(sctx + "velocity_mps", "required for mode velocity");
        step.value = vec3(st, "velocity_mps", {}, sctx);
      } else {
        fail(sctx + "mode", "expected hover, position or velocity");
      }
      s.script.push_back(step);
    }
  }
}

void parseSensors(const YAML::Node& se, Scenario& s) {
  checkKeys(se, "sensors.", {"depth", "rangefinder", "image"});
  if (const YAML::Node d = se["depth"]) {
    const std::string ctx = "sensors.depth.";
    checkKeys(d, ctx, {"enabled", "noise_k", "invalid_fraction", "max_range_m"});
    s.depth_enabled = boolean(d, "enabled", s.depth_enabled, ctx);
    s.depth_noise_k = real(d, "noise_k", s.depth_noise_k, ctx);
    s.depth_invalid_fraction = real(d, "invalid_fraction", s.depth_invalid_fraction, ctx);
    s.depth_max_range_m = real(d, "max_range_m", s.depth_max_range_m, ctx);
    if (s.depth_noise_k < 0) fail(ctx + "noise_k", "must be >= 0");
    if (s.depth_invalid_fraction < 0 || s.depth_invalid_fraction > 1) fail(ctx + "invalid_fraction", "must be in 0..1");
    if (s.depth_max_range_m <= 0) fail(ctx + "max_range_m", "must be > 0");
  }
  if (const YAML::Node r = se["rangefinder"]) {
    const std::string ctx = "sensors.rangefinder.";
    checkKeys(r, ctx, {"noise_m", "dropout_probability", "max_range_m", "min_range_m"});
    s.rangefinder_noise_m = real(r, "noise_m", s.rangefinder_noise_m, ctx);
    s.rangefinder_dropout_probability = real(r, "dropout_probability", s.rangefinder_dropout_probability, ctx);
    s.rangefinder_max_range_m = real(r, "max_range_m", s.rangefinder_max_range_m, ctx);
    s.rangefinder_min_range_m = real(r, "min_range_m", s.rangefinder_min_range_m, ctx);
    if (s.rangefinder_noise_m < 0) fail(ctx + "noise_m", "must be >= 0");
    if (s.rangefinder_dropout_probability < 0 || s.rangefinder_dropout_probability > 1)
      fail(ctx + "dropout_probability", "must be in 0..1");
  }
  if (const YAML::Node im = se["image"]) {
    const std::string ctx = "sensors.image.";
    checkKeys(im, ctx, {"noise_sigma", "motion_blur", "exposure_s"});
    s.image_noise_sigma = real(im, "noise_sigma", s.image_noise_sigma, ctx);
    s.motion_blur = boolean(im, "motion_blur", s.motion_blur, ctx);
    s.exposure_s = real(im, "exposure_s", s.exposure_s, ctx);
    if (s.image_noise_sigma < 0) fail(ctx + "noise_sigma", "must be >= 0");
    if (s.exposure_s < 0) fail(ctx + "exposure_s", "must be >= 0");
  }
}

}  // namespace

PrismShape defaultShape(const std::string& kind) {
  PrismShape s;
  s.kind = kind;
  if (kind == "person") {
    s.round = true;
    s.size_m = {0.5, 0.5};
    s.height_m = 1.7;
    s.top_bgr = cv::Scalar(60, 50, 170);
  } else if (kind == "cyclist") {
    s.size_m = {1.8, 0.6};
    s.height_m = 1.7;
    s.top_bgr = cv::Scalar(170, 90, 40);
  } else if (kind == "car") {
    s.size_m = {4.5, 1.8};
    s.height_m = 1.5;
    s.top_bgr = cv::Scalar(150, 150, 165);
  } else if (kind == "tree") {
    s.round = true;
    s.size_m = {5.0, 5.0};
    s.height_m = 7.0;
    s.top_bgr = cv::Scalar(30, 85, 40);
  } else if (kind == "pole") {
    s.round = true;
    s.size_m = {0.3, 0.3};
    s.height_m = 8.0;
    s.top_bgr = cv::Scalar(120, 120, 120);
  } else if (kind == "building") {
    s.size_m = {10.0, 8.0};
    s.height_m = 8.0;
    s.top_bgr = cv::Scalar(95, 100, 150);
  } else {  // box
    s.size_m = {2.0, 2.0};
    s.height_m = 1.0;
    s.top_bgr = cv::Scalar(110, 110, 110);
  }
  s.wall_bgr = s.top_bgr * 0.7;
  return s;
}

ObjectPose objectPoseAt(const MovingObject& o, double t) {
  ObjectPose pose;
  if (!o.samples.empty()) {
    const auto& s = o.samples;
    if (t < s.front().t_s || t > s.back().t_s) return pose;
    pose.present = true;
    auto it = std::upper_bound(s.begin(), s.end(), t, [](double v, const TrajectorySample& a) { return v < a.t_s; });
    if (it == s.end()) --it;
    const auto& b = *it;
    const auto& a = it == s.begin() ? *it : *(it - 1);
    const double span = b.t_s - a.t_s;
    const double w = span > 0 ? std::clamp((t - a.t_s) / span, 0.0, 1.0) : 0.0;
    pose.position_m = {a.position_m.x + w * (b.position_m.x - a.position_m.x),
                       a.position_m.y + w * (b.position_m.y - a.position_m.y)};
    pose.velocity_mps = {a.velocity_mps.x + w * (b.velocity_mps.x - a.velocity_mps.x),
                         a.velocity_mps.y + w * (b.velocity_mps.y - a.velocity_mps.y)};
    const double sp = std::hypot(pose.velocity_mps.x, pose.velocity_mps.y);
    pose.heading_rad = sp > 1e-3 ? std::atan2(pose.velocity_mps.y, pose.velocity_mps.x)
                                 : std::atan2(b.position_m.y - a.position_m.y, b.position_m.x - a.position_m.x);
    return pose;
  }
  pose.present = true;
  const auto& p = o.path_m;
  pose.position_m = p.front();
  if (p.size() >= 2) pose.heading_rad = std::atan2(p[1].y - p[0].y, p[1].x - p[0].x);
  if (p.size() < 2 || o.speed_mps <= 0 || t < o.start_s) return pose;
  // Cumulative lengths of the polyline (closed for loop mode).
  std::vector<Vec2> pts = p;
  if (o.mode == PathMode::kLoop) pts.push_back(p.front());
  std::vector<double> cum(1, 0.0);
  for (size_t i = 1; i < pts.size(); ++i)
    cum.push_back(cum.back() + std::hypot(pts[i].x - pts[i - 1].x, pts[i].y - pts[i - 1].y));
  const double total = cum.back();
  if (total <= 0) return pose;
  double d = (t - o.start_s) * o.speed_mps;
  double dir = 1.0;
  bool stopped = false;
  if (o.mode == PathMode::kOnce) {
    if (d >= total) {
      d = total;
      stopped = true;
    }
  } else if (o.mode == PathMode::kLoop) {
    d = std::fmod(d, total);
  } else {
    d = std::fmod(d, 2 * total);
    if (d > total) {
      d = 2 * total - d;
      dir = -1.0;
    }
  }
  size_t seg = std::upper_bound(cum.begin(), cum.end(), d) - cum.begin();
  seg = std::clamp<size_t>(seg, 1, pts.size() - 1);
  while (seg > 1 && cum[seg] - cum[seg - 1] <= 0) --seg;
  const Vec2 a = pts[seg - 1], b = pts[seg];
  const double len = cum[seg] - cum[seg - 1];
  const double w = len > 0 ? (d - cum[seg - 1]) / len : 0.0;
  pose.position_m = {a.x + w * (b.x - a.x), a.y + w * (b.y - a.y)};
  const Vec2 u = len > 0 ? Vec2{(b.x - a.x) / len, (b.y - a.y) / len} : Vec2{};
  pose.heading_rad = std::atan2(dir * u.y, dir * u.x);
  if (!stopped) pose.velocity_mps = {dir * u.x * o.speed_mps, dir * u.y * o.speed_mps};
  return pose;
}


Status applyOverrides(YAML::Node& root, const std::string& overrides) {
  std::stringstream ss(overrides);
  std::string item;
  while (std::getline(ss, item, ';')) {
    const auto first = item.find_first_not_of(" \t");
    if (first == std::string::npos) continue;
    item = item.substr(first);
    const size_t eq = item.find('=');
    if (eq == std::string::npos || eq == 0)
      return Status::invalidInput("sim_scene set: '" + item + "' is not key.path=value");
    std::string key = item.substr(0, eq);
    while (!key.empty() && key.back() == ' ') key.pop_back();
    YAML::Node value;
    try {
      value = YAML::Load(item.substr(eq + 1));
    } catch (const YAML::Exception& e) {
      return Status::invalidInput("sim_scene set: bad YAML value in '" + item + "': " + e.what());
    }
    std::vector<std::string> parts;
    std::stringstream ks(key);
    std::string part;
    while (std::getline(ks, part, '.')) parts.push_back(part);
    // Walk with fresh handles: yaml-cpp Node assignment rebinds, so keep a chain of nodes.
    std::vector<YAML::Node> chain{root};
    for (size_t i = 0; i + 1 < parts.size(); ++i) {
      YAML::Node cur = chain.back();
      const std::string& k = parts[i];
      const bool index = !k.empty() && std::all_of(k.begin(), k.end(), ::isdigit);
      if (index && cur.IsSequence()) {
        const size_t idx = k.size() > 9 ? cur.size() : std::stoul(k);  // (a longer index is out of range, not a std::stoul throw)
        if (idx >= cur.size())
          return Status::invalidInput("sim_scene set: '" + key + "': index " + k + " out of range (" +
                                      std::to_string(cur.size()) + " entries)");
        chain.push_back(cur[idx]);
      } else {
        if (!cur[k] || !(cur[k].IsMap() || cur[k].IsSequence())) cur[k] = YAML::Node(YAML::NodeType::Map);
        chain.push_back(cur[k]);
      }
    }
    YAML::Node parent = chain.back();
    const std::string& last = parts.back();
    const bool index = !last.empty() && std::all_of(last.begin(), last.end(), ::isdigit);
    if (index && parent.IsSequence()) {
      const size_t idx = last.size() > 9 ? parent.size() : std::stoul(last);
      if (idx >= parent.size()) return Status::invalidInput("sim_scene set: '" + key + "': index out of range");
      parent[idx] = value;
    } else {
      parent[last] = value;
    }
  }
  return Status::ok();
}

Status parseScenario(const YAML::Node& root, const std::string& base_dir, const std::string& data_dir, Scenario& s) {
  try {
    s = Scenario{};
    if (!root || root.IsNull()) return Status::ok();
    checkKeys(root, "", {"name", "seed", "camera", "run", "ground", "sun", "render", "obstacles", "objects", "trajectory_sets",
                         "drone", "sensors", "random", "description", "schema_version"});
    s.name = text(root, "name", s.name, "");
    const double seed = root["seed"] && !root["seed"].IsNull() ? getReal(root["seed"], "seed") : 0.0;  // up to 2^32-1
    if (!(seed >= 0 && seed <= 4294967295.0)) fail("seed", "must be in 0..2^32-1");
    s.seed = static_cast<std::uint32_t>(seed);
    if (const YAML::Node c = root["camera"]) {
      checkKeys(c, "camera.", {"width_px", "height_px", "fx_px", "fps"});
      s.width_px = static_cast<int>(real(c, "width_px", s.width_px, "camera."));
      s.height_px = static_cast<int>(real(c, "height_px", s.height_px, "camera."));
      s.fx_px = real(c, "fx_px", s.fx_px, "camera.");
      s.fps = real(c, "fps", s.fps, "camera.");
      if (s.width_px < 16 || s.height_px < 16 || s.width_px > 8192 || s.height_px > 8192)
        fail("camera.width_px", "image size must be within 16..8192");
      if (s.fx_px <= 0) fail("camera.fx_px", "must be > 0");
      if (s.fps <= 0 || s.fps > 1000) fail("camera.fps", "must be in (0, 1000]");
    }
    if (const YAML::Node r = root["run"]) {
      checkKeys(r, "run.", {"max_duration_s", "stop_after_landed_s"});
      s.max_duration_s = real(r, "max_duration_s", s.max_duration_s, "run.");
      s.stop_after_landed_s = real(r, "stop_after_landed_s", s.stop_after_landed_s, "run.");
      if (s.max_duration_s <= 0) fail("run.max_duration_s", "must be > 0");
      if (s.stop_after_landed_s < 0) fail("run.stop_after_landed_s", "must be >= 0");
    }
    if (const YAML::Node g = root["ground"]) parseGround(g, base_dir, data_dir, s);
    if (const YAML::Node sun = root["sun"]) {
      checkKeys(sun, "sun.", {"azimuth_deg", "elevation_deg", "shadow_strength"});
      s.sun_azimuth_rad = real(sun, "azimuth_deg", 135, "sun.") * kDegToRad;
      s.sun_elevation_rad = real(sun, "elevation_deg", 50, "sun.") * kDegToRad;
      s.shadow_strength = real(sun, "shadow_strength", s.shadow_strength, "sun.");
      if (s.sun_elevation_rad <= 0.05 || s.sun_elevation_rad > kPi / 2) fail("sun.elevation_deg", "must be in (3, 90]");
      if (s.shadow_strength < 0 || s.shadow_strength > 1) fail("sun.shadow_strength", "must be in 0..1");
    }
    if (const YAML::Node r = root["render"]) {
      checkKeys(r, "render.", {"roof_texture_per_m2"});
      s.roof_texture_per_m2 = real(r, "roof_texture_per_m2", s.roof_texture_per_m2, "render.");
      if (s.roof_texture_per_m2 < 0 || s.roof_texture_per_m2 > 20) fail("render.roof_texture_per_m2", "must be in 0..20");
    }
    if (const YAML::Node obs = root["obstacles"]) {
      if (!obs.IsSequence()) fail("obstacles", "expected a list");
      for (size_t i = 0; i < obs.size(); ++i)
        s.obstacles.push_back(parseObstacle(obs[i], "obstacles[" + std::to_string(i) + "]."));
    }
    if (const YAML::Node objs = root["objects"]) {
      if (!objs.IsSequence()) fail("objects", "expected a list");
      for (size_t i = 0; i < objs.size(); ++i)
        s.objects.push_back(parseObject(objs[i], static_cast<int>(i), base_dir, data_dir,
                                        "objects[" + std::to_string(i) + "]."));
    }
    if (const YAML::Node sets = root["trajectory_sets"]) {
      int next_id = 1;
      for (const auto& o : s.objects) next_id = std::max(next_id, o.id + 1);
      for (size_t i = 0; i < sets.size(); ++i) {
        const std::string ctx = "trajectory_sets[" + std::to_string(i) + "].";
        const YAML::Node t = sets[i];
        checkKeys(t, ctx, {"file", "kind", "fps", "offset_m", "time_offset_s", "max_tracks", "loop_s"});
        const std::string file = resolvePath(text(t, "file", "", ctx), base_dir, data_dir, ctx + "file");
        const std::string kind = text(t, "kind", "person", ctx);
        if (kind != "person" && kind != "cyclist" && kind != "car") fail(ctx + "kind", "expected person, cyclist or car");
        const double fps = real(t, "fps", 23.98, ctx);
        if (fps <= 0) fail(ctx + "fps", "must be > 0");
        const auto tracks = readDutCsv(file, fps, vec2(t, "offset_m", {}, ctx), real(t, "time_offset_s", 0, ctx), ctx + "file");
        const int max_tracks = static_cast<int>(real(t, "max_tracks", -1, ctx));
        // loop_s > 0 repeats the whole set with that period (the clips are ~10 s long).
        const double loop_s = real(t, "loop_s", 0, ctx);
        const int repeats = loop_s > 0 ? static_cast<int>(std::ceil(s.max_duration_s / loop_s)) + 1 : 1;
        for (int rep = 0; rep < repeats; ++rep) {
          int count = 0;
          for (const auto& [id, samples] : tracks) {
            if (max_tracks >= 0 && count >= max_tracks) break;
            ++count;
            MovingObject o;
            o.id = next_id++;
            o.shape = defaultShape(kind);
            o.samples = samples;
            for (auto& smp : o.samples) smp.t_s += rep * loop_s;
            s.objects.push_back(std::move(o));
          }
        }
      }
    }
    if (const YAML::Node d = root["drone"]) parseDrone(d, s);
    if (const YAML::Node se = root["sensors"]) parseSensors(se, s);
  } catch (const ParseError& e) {
    return Status::invalidInput(std::string("scenario: ") + e.what());
  } catch (const YAML::Exception& e) {
    return Status::invalidInput(std::string("scenario: ") + e.what());
  }
  return Status::ok();
}

// ---------------------------------------------------------------------------------------------
// Random scenes

namespace {

struct Rect2 {
  double x0, y0, x1, y1;
  bool overlaps(const Rect2& o, double margin) const {
    return !(x1 + margin < o.x0 || o.x1 + margin < x0 || y1 + margin < o.y0 || o.y1 + margin < y0);
  }
};

YAML::Node pt(double x, double y) {
  YAML::Node n(YAML::NodeType::Sequence);
  n.SetStyle(YAML::EmitterStyle::Flow);
  n.push_back(std::round(x * 100) / 100);
  n.push_back(std::round(y * 100) / 100);
  return n;
}

YAML::Node randomScenarioDocumentOrThrow(std::uint32_t seed, const YAML::Node& opts) {
  std::mt19937 rng(seed * 2654435761u + 12345u);
  auto uni = [&](double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); };
  // Counts are bounded: each object is placed by up to 60 tries against every one placed before.
  auto range = [&](const char* name, int lo, int hi) {
    if (opts && opts[name] && opts[name].IsSequence() && opts[name].size() == 2) {
      const auto v = numbers(opts[name], name, 2);
      if (!(v[0] >= 0 && v[1] <= kMaxRandomCount && v[0] == std::floor(v[0]) && v[1] == std::floor(v[1])))
        fail(name, "expected [min, max], whole numbers within 0.." + std::to_string(kMaxRandomCount));
      lo = static_cast<int>(v[0]);
      hi = static_cast<int>(v[1]);
    }
    return std::uniform_int_distribution<int>(lo, std::max(lo, hi))(rng);
  };
  const double half = opts && opts["extent_m"] ? real(opts, "extent_m", 45.0, "") : 45.0;
  if (!(half > 0 && half <= kMaxRandomHalfExtentM)) fail("extent_m", "must be in (0, " + std::to_string(static_cast<int>(kMaxRandomHalfExtentM)) + "]");
  YAML::Node doc;
  doc["name"] = "random_" + std::to_string(seed);
  doc["seed"] = seed;
  doc["run"]["max_duration_s"] = 240.0;
  doc["ground"]["texture"] = uni(0, 1) < 0.7 ? "grass" : "soil";
  YAML::Node ext(YAML::NodeType::Sequence);
  ext.SetStyle(YAML::EmitterStyle::Flow);
  for (double v : {-half - 15, -half - 15, half + 15, half + 15}) ext.push_back(v);
  doc["ground"]["extent_m"] = ext;
  doc["ground"]["m_per_px"] = 0.025;

  std::vector<Rect2> used;
  // The start area stays clear so that the drone does not start inside an obstacle's column.
  used.push_back({-2, -2, 2, 2});
  // A road across the scene, on one side of the start.
  const bool road_x = uni(0, 1) < 0.5;
  const double road_off = uni(8, 20) * (uni(0, 1) < 0.5 ? -1 : 1);
  const double road_w = uni(6, 8);
  {
    YAML::Node road;
    YAML::Node pts(YAML::NodeType::Sequence);
    if (road_x) {
      pts.push_back(pt(-half - 15, road_off));
      pts.push_back(pt(half + 15, road_off));
      used.push_back({-half - 15, road_off - road_w / 2, half + 15, road_off + road_w / 2});
    } else {
      pts.push_back(pt(road_off, -half - 15));
      pts.push_back(pt(road_off, half + 15));
      used.push_back({road_off - road_w / 2, -half - 15, road_off + road_w / 2, half + 15});
    }
    road["points_m"] = pts;
    road["width_m"] = std::round(road_w * 10) / 10;
    doc["ground"]["roads"].push_back(road);
  }
  for (int i = 0, n = range("soil_patches", 1, 4); i < n; ++i) {
    YAML::Node p;
    p["texture"] = uni(0, 1) < 0.5 ? "soil" : "gravel";
    p["center_m"] = pt(uni(-half, half), uni(-half, half));
    YAML::Node sz(YAML::NodeType::Sequence);
    sz.SetStyle(YAML::EmitterStyle::Flow);
    sz.push_back(std::round(uni(4, 15))), sz.push_back(std::round(uni(4, 15)));
    p["size_m"] = sz;
    p["yaw_deg"] = std::round(uni(0, 90));
    doc["ground"]["patches"].push_back(p);
  }
  doc["sun"]["azimuth_deg"] = std::round(uni(0, 360));
  doc["sun"]["elevation_deg"] = std::round(uni(35, 75));

  auto place = [&](const char* kind, double sx, double sy, double h, double yaw_deg, bool round, double margin) {
    for (int attempt = 0; attempt < 60; ++attempt) {
      const double cx = uni(-half, half), cy = uni(-half, half);
      const double r = 0.5 * std::hypot(sx, sy);
      const Rect2 box{cx - r, cy - r, cx + r, cy + r};
      bool clash = false;
      for (const auto& u : used) clash = clash || box.overlaps(u, margin);
      if (clash) continue;
      used.push_back(box);
      YAML::Node o;
      o["kind"] = kind;
      o["center_m"] = pt(cx, cy);
      if (round) {
        o["diameter_m"] = std::round(sx * 100) / 100;
      } else {
        YAML::Node sz(YAML::NodeType::Sequence);
        sz.SetStyle(YAML::EmitterStyle::Flow);
        sz.push_back(std::round(sx * 100) / 100), sz.push_back(std::round(sy * 100) / 100);
        o["size_m"] = sz;
        o["yaw_deg"] = std::round(yaw_deg);
      }
      o["height_m"] = std::round(h * 10) / 10;
      doc["obstacles"].push_back(o);
      return;
    }
  };
  for (int i = 0, n = range("buildings", 1, 4); i < n; ++i)
    place("building", uni(6, 16), uni(6, 14), uni(4, 15), uni(0, 1) < 0.6 ? 0 : uni(0, 90), false, 3.0);
  for (int i = 0, n = range("trees", 3, 12); i < n; ++i) {
    const double d = uni(2.5, 7);
    place("tree", d, d, uni(4, 12), 0, true, 0.5);
  }
  for (int i = 0, n = range("cars", 1, 5); i < n; ++i)
    place("car", 4.5, 1.8, 1.5, uni(0, 1) < 0.5 ? 0 : 90, false, 0.8);
  for (int i = 0, n = range("poles", 0, 4); i < n; ++i) place("pole", 0.3, 0.3, uni(5, 10), 0, true, 1.0);

  // Moving objects on straight paths crossing the open area around the start (where the candidate
  // zones are), at the paper's speeds (5, 10.2, 16 km/h) and at walking speed.
  int id = 1;
  // Each mover crosses a point within 15 m of the start at a random time in 5-35 s (while the
  // mission is choosing, approaching or descending), then goes on and comes back (pingpong).
  auto mover = [&](const char* kind, double speed_kmh) {
    const double ang = uni(0, 2 * 3.14159265358979323846);
    const double cx = uni(-15, 15), cy = uni(-12, 12);  // the point the path passes through
    const double t_cross = uni(5, 35);
    const double before = speed_kmh / 3.6 * t_cross, after = uni(30, 60);
    const double ux = std::cos(ang), uy = std::sin(ang);
    YAML::Node o;
    o["id"] = id++;
    o["kind"] = kind;
    YAML::Node path(YAML::NodeType::Sequence);
    path.push_back(pt(cx - ux * before, cy - uy * before));
    path.push_back(pt(cx + ux * after, cy + uy * after));
    o["path_m"] = path;
    o["speed_kmh"] = speed_kmh;
    o["mode"] = "pingpong";
    doc["objects"].push_back(o);
  };
  static const double kSpeeds[] = {5.0, 10.2, 16.0};
  for (int i = 0, n = range("people", 2, 8); i < n; ++i)
    mover("person", uni(0, 1) < 0.5 ? kSpeeds[0] : std::round(uni(3.5, 6.5) * 10) / 10);
  for (int i = 0, n = range("cyclists", 0, 2); i < n; ++i) mover("cyclist", kSpeeds[1]);
  for (int i = 0, n = range("moving_cars", 0, 3); i < n; ++i) mover("car", kSpeeds[2]);

  doc["drone"]["start_m"] = YAML::Node(YAML::NodeType::Sequence);
  doc["drone"]["start_m"].SetStyle(YAML::EmitterStyle::Flow);
  doc["drone"]["start_m"].push_back(0.0);
  doc["drone"]["start_m"].push_back(0.0);
  doc["drone"]["start_m"].push_back(std::round(uni(20, 30) * 10) / 10);
  doc["sensors"]["depth"]["invalid_fraction"] = 0.01;
  return doc;
}

}  // namespace

Status randomScenarioDocument(std::uint32_t seed, const YAML::Node& opts, YAML::Node& out) {
  if (opts && !opts.IsNull() && !opts.IsMap()) return Status::invalidInput("sim_scene: random: expected a map");
  try {
    out = randomScenarioDocumentOrThrow(seed, opts);
  } catch (const ParseError& e) {
    return Status::invalidInput(std::string("sim_scene: random.") + e.what());
  }
  return Status::ok();
}

Status scenarioDocumentFromText(const std::string& text, const std::string& name, YAML::Node& doc) {
  try {
    doc = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return Status::invalidInput("sim_scene: cannot parse scenario " + name + ": " + e.what());
  }
  auto at = [&](const YAML::Node& node) {
    return name + ":" + std::to_string(node.Mark().line + 1) + ":" + std::to_string(node.Mark().column + 1) + ": ";
  };
  std::string structure;
  safeland::checkYamlStructure(doc, [&](const YAML::Node& node, const std::string& message) {
    if (structure.empty()) structure = at(node) + message;
  });
  if (!structure.empty()) return Status::invalidInput("sim_scene: " + structure);
  if (!doc || doc.IsNull()) return Status::ok();
  if (!doc.IsMap()) return Status::invalidInput("sim_scene: scenario " + name + " is not a YAML map");
  const YAML::Node random = doc["random"];
  if (!random) return Status::ok();
  if (!random.IsMap()) return Status::invalidInput("sim_scene: " + at(random) + "random: expected a map of options (generate, buildings, ...)");
  if (!random["generate"] || !random["generate"].as<bool>(false)) return Status::ok();
  const auto seed = static_cast<std::uint32_t>(doc["seed"] ? doc["seed"].as<long long>(0) : 0);
  YAML::Node generated;
  if (Status st = randomScenarioDocument(seed, random, generated); !st.isOk()) return Status::invalidInput(st.message() + " (in " + name + ")");
  doc = generated;
  return Status::ok();
}

}  // namespace safeland::sim
