#pragma once
/// Zone choice: which detected zones may be landed on, which is best, confirming a candidate over
/// several frames, the blacklist of failed spots, and whether a zone still covers the spot.
#include <vector>

#include <safeland/types.hpp>

#include "mission_params.hpp"

namespace safeland::decision {

/// Score of a candidate zone (higher is better), documented in README.md:
///   w_size * min(1, D / size_ref) - w_dist * dist / dist_ref + w_clear * min(1, clearance / clear_ref)
/// with D the zone diameter, dist the horizontal distance from the drone, clearance the gap from the
/// zone's edge to the rim of the nearest tracked object (clear_ref when there is none).
double zoneScore(const LandingZone& zone, Vec2 drone_m, const TrackList* tracks, const MissionParams& params);

/// The first zone that covers the drone's footprint at spot_m (within cover_tolerance_m), or null.
const LandingZone* coveringZone(const ZoneList& zones, Vec2 spot_m, const MissionParams& params);

class ZoneSelector {
 public:
  enum class Confirmation { kConfirming, kConfirmed, kLost };

  /// Finite, large enough (min_zone_area_m2, room for the footprint) and not blacklisted.
  bool isCandidate(const LandingZone& zone, const MissionParams& params) const;
  /// The best-scoring candidate, or null.
  const LandingZone* best(const ZoneList& zones, Vec2 drone_m, const TrackList& tracks,
                          const MissionParams& params) const;

  /// Starts confirming `zone` (its first hit).
  void startCandidate(const LandingZone& zone);
  /// One frame of confirmation: the candidate matched within match_radius_m (its position
  /// smoothed) or missed (a miss takes a hit back); lost after select_max_misses consecutive
  /// misses, confirmed at confirm_frames hits.
  Confirmation confirm(const ZoneList& zones, const MissionParams& params);
  const LandingZone& candidate() const { return candidate_; }
  int confirmCount() const { return confirm_count_; }

  /// A failed spot: zones centred within blacklist_radius_m of it are no candidates any more.
  void blacklist(Vec2 centre_m) { blacklist_.push_back(centre_m); }
  void clear();

 private:
  LandingZone candidate_;
  int confirm_count_ = 0;
  int select_misses_ = 0;
  std::vector<Vec2> blacklist_;
};

}  // namespace safeland::decision
