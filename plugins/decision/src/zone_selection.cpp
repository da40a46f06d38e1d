#include "zone_selection.hpp"

#include <algorithm>
#include <cmath>

#include "clearance_rules.hpp"
#include "ground_math.hpp"

namespace safeland::decision {

double zoneScore(const LandingZone& zone, Vec2 drone_m, const TrackList* tracks, const MissionParams& params) {
  const double size_term = std::min(1.0, zone.diameter_m / params.score_size_ref_m);
  const double distance_term = distanceM(zone.center_ground_m, drone_m) / params.score_distance_ref_m;
  double clearance_m = params.score_clearance_ref_m;
  if (tracks) {
    for (const Track& track : *tracks) {
      const double gap_m = distanceM(track.center_ground_m, zone.center_ground_m) - 0.5 * zone.diameter_m - track.radius_m;
      clearance_m = std::min(clearance_m, std::max(0.0, gap_m));
    }
  }
  const double clearance_term = std::min(1.0, clearance_m / params.score_clearance_ref_m);
  return params.score_size_weight * size_term - params.score_distance_weight * distance_term +
         params.score_clearance_weight * clearance_term;
}

const LandingZone* coveringZone(const ZoneList& zones, Vec2 spot_m, const MissionParams& params) {
  const double need_m = params.vehicle_radius_m;
  for (const LandingZone& zone : zones) {
    if (!finite2(zone.center_ground_m) || !std::isfinite(zone.diameter_m)) continue;
    if (distanceM(zone.center_ground_m, spot_m) + need_m <= 0.5 * zone.diameter_m + params.cover_tolerance_m)
      return &zone;
  }
  return nullptr;
}

bool ZoneSelector::isCandidate(const LandingZone& zone, const MissionParams& params) const {
  if (!finite2(zone.center_ground_m) || !std::isfinite(zone.diameter_m) || !std::isfinite(zone.area_m2)) return false;
  if (zone.area_m2 < params.min_zone_area_m2) return false;
  if (0.5 * zone.diameter_m < params.vehicle_radius_m + params.cover_tolerance_m) return false;
  for (const Vec2& bad : blacklist_)
    if (distanceM(bad, zone.center_ground_m) < params.blacklist_radius_m) return false;
  return true;
}

const LandingZone* ZoneSelector::best(const ZoneList& zones, Vec2 drone_m, const TrackList& tracks,
                                      const MissionParams& params) const {
  const LandingZone* best = nullptr;
  double best_score = -kInf;
  for (const LandingZone& zone : zones) {
    if (!isCandidate(zone, params)) continue;
    const double score = zoneScore(zone, drone_m, &tracks, params);
    if (score > best_score) {
      best_score = score;
      best = &zone;
    }
  }
  return best;
}

void ZoneSelector::startCandidate(const LandingZone& zone) {
  candidate_ = zone;
  confirm_count_ = 1;
  select_misses_ = 0;
}

ZoneSelector::Confirmation ZoneSelector::confirm(const ZoneList& zones, const MissionParams& params) {
  const LandingZone* match = nullptr;
  double best_m = params.match_radius_m;
  for (const LandingZone& zone : zones) {
    if (!isCandidate(zone, params)) continue;
    const double d = distanceM(zone.center_ground_m, candidate_.center_ground_m);
    if (d <= best_m) {
      best_m = d;
      match = &zone;
    }
  }
  if (match) {
    // Smooth the ground position so one noisy detection does not move the spot.
    constexpr double kAlpha = 0.3;
    LandingZone merged = *match;
    merged.center_ground_m = {candidate_.center_ground_m.x + kAlpha * (match->center_ground_m.x - candidate_.center_ground_m.x),
                              candidate_.center_ground_m.y + kAlpha * (match->center_ground_m.y - candidate_.center_ground_m.y)};
    candidate_ = merged;
    ++confirm_count_;
    select_misses_ = 0;
  } else {
    confirm_count_ = std::max(0, confirm_count_ - 1);
    if (++select_misses_ > params.select_max_misses) return Confirmation::kLost;
  }
  return confirm_count_ >= params.confirm_frames ? Confirmation::kConfirmed : Confirmation::kConfirming;
}

void ZoneSelector::clear() {
  candidate_ = {};
  confirm_count_ = select_misses_ = 0;
  blacklist_.clear();
}

}  // namespace safeland::decision
