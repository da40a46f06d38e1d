#include "trajectories.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <safeland/input_files.hpp>

#include "scenario_yaml.hpp"

namespace safeland::sim {
namespace detail {

std::map<int, std::vector<TrajectorySample>> readDutCsv(const std::string& path, double fps, Vec2 offset,
                                                        double time_offset_s, const std::string& key) {
  std::string text;
  if (const Status read = readRegularFile(path, kMaxTableFileBytes, "trajectory file", text); !read.isOk())
    fail(key, read.message());
  std::istringstream in(text);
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

}  // namespace detail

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

}  // namespace safeland::sim
