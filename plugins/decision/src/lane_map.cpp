#include "lane_map.hpp"

#include <algorithm>
#include <cmath>

#include "clearance_rules.hpp"
#include "ground_math.hpp"

namespace safeland::decision {
namespace {

constexpr double kLaneMinSpeedMps = 0.5;  // slower tracks give no reliable direction for a lane

}  // namespace

double laneClearanceM(Vec2 p, const std::vector<Lane>& lanes) {
  double best = kInf;
  for (const Lane& lane : lanes) {
    const double dx = p.x - lane.point_m.x, dy = p.y - lane.point_m.y;
    best = std::min(best, std::fabs(dx * lane.direction.y - dy * lane.direction.x) - lane.radius_m);
  }
  return best;
}

Vec2 laneClearOffset(Vec2 centre_m, double max_offset_m, const std::vector<Lane>& lanes, Vec2 current_offset_m,
                     double enough_m, double hysteresis_m) {
  if (lanes.empty() || !(max_offset_m > 0.0)) return {};
  auto value = [&](Vec2 offset) {
    return std::min(enough_m, laneClearanceM({centre_m.x + offset.x, centre_m.y + offset.y}, lanes));
  };
  // Grid search over the disc (at most 21 x 21 points).
  const double step_m = std::max(0.25, max_offset_m / 10.0);
  const int n = static_cast<int>(std::floor(max_offset_m / step_m));
  Vec2 best{};
  double best_value = value(best), best_norm = 0.0;
  for (int j = -n; j <= n; ++j) {
    for (int i = -n; i <= n; ++i) {
      const Vec2 offset{i * step_m, j * step_m};
      const double norm = std::hypot(offset.x, offset.y);
      if (norm > max_offset_m + 1e-9) continue;
      const double v = value(offset);
      if (v > best_value + 1e-9 || (v > best_value - 1e-9 && norm < best_norm)) {
        best = offset;
        best_value = v;
        best_norm = norm;
      }
    }
  }
  const bool current_valid = std::hypot(current_offset_m.x, current_offset_m.y) <= max_offset_m + 1e-9;
  if (current_valid && value(current_offset_m) >= best_value - hysteresis_m) return current_offset_m;
  return best;
}

void LaneMap::update(const TrackList* tracks, double now_s, const MissionParams& params) {
  if (params.lane_offset_max_m <= 0.0) return;
  for (auto it = lanes_.begin(); it != lanes_.end();)
    it = now_s - it->seen_s > params.lane_memory_s || now_s < it->seen_s ? lanes_.erase(it) : it + 1;
  if (!tracks) return;
  for (const Track& track : *tracks) {
    const double speed_mps = std::hypot(track.velocity_mps.x, track.velocity_mps.y);
    // Only confirmed tracks with a direction worth the name.
    if (!track.confirmed || !finite2(track.center_ground_m) || !(speed_mps >= kLaneMinSpeedMps)) continue;
    Lane lane{track.id, track.center_ground_m, {track.velocity_mps.x / speed_mps, track.velocity_mps.y / speed_mps},
              std::isfinite(track.radius_m) ? std::max(0.0, track.radius_m) : 0.0, now_s};
    auto it = std::find_if(lanes_.begin(), lanes_.end(), [&](const Lane& l) { return l.track_id == track.id; });
    if (it == lanes_.end())
      lanes_.push_back(lane);
    else
      *it = lane;
  }
}

}  // namespace safeland::decision
