#include "scenario.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <sstream>
#include <stdexcept>

#include <safeland/input_files.hpp>
#include <safeland/yaml_checks.hpp>

#include "scenario_yaml.hpp"
#include "trajectories.hpp"

namespace safeland::sim {
using namespace detail;  // the checked YAML readers and the DUT reader
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;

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
      std::string number;
      if (const Status read = readRegularFile(f, kMaxSmallFileBytes, "file", number); !read.isOk())
        fail(octx + "pixels_per_m_file", read.message());
      std::istringstream in(number);
      if (!(in >> ppm)) fail(octx + "pixels_per_m_file", "cannot read a number from " + f);
    }
    if (!(ppm > 0) || !std::isfinite(ppm)) fail(octx + "pixels_per_m", "give pixels_per_m, pixels_per_m_file or m_per_px (> 0)");
    s.orthophoto.m_per_px = 1.0 / ppm;
    s.orthophoto.origin_m = vec2(o, "origin_m", {}, octx);
  }
  if (const YAML::Node ps = g["patches"]) {
    expectList(ps, "ground.patches");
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
    expectList(rs, "ground.roads");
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
    expectList(sc, "drone.script");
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

std::string joinPath(const std::vector<std::string>& parts, std::size_t count) {
  std::string out;
  for (std::size_t i = 0; i < count && i < parts.size(); ++i) out += (i ? "." : "") + parts[i];
  return out;
}

namespace {
// parts[i] as an entry of `list` (parts[0..i) led to it): a whole number below the list's size.
Status listEntry(const YAML::Node& list, const std::vector<std::string>& parts, std::size_t i, std::size_t& index) {
  const std::string& k = parts[i];
  if (k.empty() || !std::all_of(k.begin(), k.end(), [](unsigned char c) { return std::isdigit(c); }))
    return Status::invalidInput("'" + joinPath(parts, i) + "' is a list: expected an entry number, got '" + k + "'");
  index = k.size() > 9 ? list.size() : std::stoul(k);  // (a longer index is out of range, not a std::stoul throw)
  if (index >= list.size())
    return Status::invalidInput("index " + k + " out of range (" + std::to_string(list.size()) + " entries)");
  return Status::ok();
}
}  // namespace

Status walkKeyPath(YAML::Node& root, const std::vector<std::string>& path, KeySteps steps, YAML::Node& out) {
  const bool lists = steps == KeySteps::kMapsAndListEntries;
  // A chain of handles: yaml-cpp's Node assignment writes through to the node, it does not rebind.
  std::vector<YAML::Node> chain{root};
  for (std::size_t i = 0; i < path.size(); ++i) {
    YAML::Node cur = chain.back();
    if (cur.IsSequence()) {  // only with list entries: kMapsOnly refuses a list before stepping into it
      std::size_t index = 0;
      if (Status st = listEntry(cur, path, i, index); !st.isOk()) return st;
      if (!(cur[index].IsMap() || cur[index].IsSequence()))  // a value has no members to walk into
        return Status::invalidInput("entry " + path[i] + " is a value, not a list or map");
      chain.push_back(cur[index]);
      continue;
    }
    const YAML::Node next = cur[path[i]];
    if (!next || next.IsNull()) {
      cur[path[i]] = YAML::Node(YAML::NodeType::Map);
    } else if (!(next.IsMap() || (lists && next.IsSequence()))) {  // replacing it would hide a malformed section
      return Status::invalidInput("'" + joinPath(path, i + 1) + "'" + (lists ? "" : " in the scenario") + " is a " +
                                  (next.IsSequence() ? "list" : "value") + ", not a " + (lists ? "list or map" : "map"));
    }
    chain.push_back(cur[path[i]]);
  }
  out.reset(chain.back());
  return Status::ok();
}

Status applyOverrides(YAML::Node& root, const std::string& overrides) try {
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
    const auto refused = [&](const Status& st) { return Status::invalidInput("sim_scene set: '" + key + "': " + st.message()); };
    YAML::Node parent;
    if (Status st = walkKeyPath(root, {parts.begin(), parts.end() - 1}, KeySteps::kMapsAndListEntries, parent); !st.isOk())
      return refused(st);
    if (parent.IsSequence()) {
      std::size_t index = 0;
      if (Status st = listEntry(parent, parts, parts.size() - 1, index); !st.isOk()) return refused(st);
      parent[index] = value;
    } else {
      parent[parts.back()] = value;
    }
  }
  return Status::ok();
} catch (const YAML::Exception& e) {  // the walk above checks every node kind; this keeps the Status promise if one was missed
  return Status::invalidInput("sim_scene set: '" + overrides + "': " + e.what());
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
      checkKeys(c, "camera.", {"width_px", "height_px", "fx_px", "fps", "model", "distortion", "calibration_file", "hfov_deg",
                               "max_render_angle_deg", "max_render_mpx"});
      s.camera_model = text(c, "model", s.camera_model, "camera.");
      if (s.camera_model != "pinhole" && s.camera_model != "radtan" && s.camera_model != "fisheye")
        fail("camera.model", "expected pinhole, radtan or fisheye, got '" + s.camera_model + "'");
      if (const YAML::Node d = c["distortion"]; d && !d.IsNull()) {
        if (!d.IsSequence() || d.size() < 4 || d.size() > 5) fail("camera.distortion", "expected a list of 4 or 5 numbers");
        s.camera_distortion = numbers(d, "camera.distortion", d.size());
        if (s.camera_model == "pinhole") fail("camera.distortion", "is set but camera.model is pinhole");
        if (s.camera_model == "fisheye" && d.size() != 4) fail("camera.distortion", "the fisheye model takes 4 numbers (k1..k4)");
      }
      if (const std::string f = text(c, "calibration_file", "", "camera."); !f.empty()) {
        s.camera_calibration_file = resolvePath(f, base_dir, data_dir, "camera.calibration_file");
        if (c["model"] || c["distortion"]) fail("camera.calibration_file", "give either calibration_file or model/distortion");
      }
      s.camera_hfov_deg = real(c, "hfov_deg", s.camera_hfov_deg, "camera.");
      if (c["hfov_deg"] && !(s.camera_hfov_deg > 0 && s.camera_hfov_deg < 360)) fail("camera.hfov_deg", "must be in (0, 360)");
      s.max_render_angle_deg = real(c, "max_render_angle_deg", s.max_render_angle_deg, "camera.");
      if (!(s.max_render_angle_deg > 1 && s.max_render_angle_deg < 89)) fail("camera.max_render_angle_deg", "must be in (1, 89)");
      s.max_render_mpx = real(c, "max_render_mpx", s.max_render_mpx, "camera.");
      if (!(s.max_render_mpx >= 1 && s.max_render_mpx <= 200)) fail("camera.max_render_mpx", "must be in 1..200");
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
      expectList(sets, "trajectory_sets");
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
  // The seed rule of parseScenario, which reads the generated document, not this one: as<long long>(0)
  // read -5 as 4294967291 and 1e20 or [1] as 0, in silence.
  double seed_value = 0.0;
  if (const YAML::Node seed = doc["seed"]; seed && !seed.IsNull()) {
    seed_value = -1.0;
    if (seed.IsScalar()) seed_value = seed.as<double>(-1.0);
    if (!(seed_value >= 0 && seed_value <= 4294967295.0))
      return Status::invalidInput("sim_scene: " + at(seed) + "seed: must be a number in 0..2^32-1");
  }
  const auto seed = static_cast<std::uint32_t>(seed_value);
  YAML::Node generated;
  if (Status st = randomScenarioDocument(seed, random, generated); !st.isOk()) return Status::invalidInput(st.message() + " (in " + name + ")");
  doc = generated;
  return Status::ok();
}

}  // namespace safeland::sim
