// Random dynamic scenes for the mission evaluation: a seeded generator that writes a scenario
// document (buildings, trees, cars, roads, walkers and vehicles going back and forth), which
// parseScenario() then reads like any other.
#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "scenario.hpp"
#include "scenario_yaml.hpp"

namespace safeland::sim {
using namespace detail;  // the checked YAML readers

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

}  // namespace safeland::sim
