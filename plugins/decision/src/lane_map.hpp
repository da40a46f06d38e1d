#pragma once
/// Traffic lanes: people and vehicles come back along the lines they were seen moving on (paths,
/// roads, walking back and forth), often after they have left the view. The mission moves its
/// landing point inside the zone away from them (lane_offset_max_m, lane_memory_s).
#include <vector>

#include <safeland/types.hpp>

#include "mission_params.hpp"

namespace safeland::decision {

/// A line along which a moving object was seen travelling (it may come back along it).
struct Lane {
  int track_id = 0;
  Vec2 point_m;          ///< where the object was last seen, ground frame
  Vec2 direction;        ///< unit vector along its velocity
  double radius_m = 0.0;  ///< the object's radius
  double seen_s = 0.0;
};

/// Clearance of ground point p from the nearest lane: distance to the line minus the object's
/// radius (+inf without lanes).
double laneClearanceM(Vec2 p, const std::vector<Lane>& lanes);

/// Offset from the zone centre, within max_offset_m, whose lane clearance is largest (clearances
/// above enough_m count as enough_m; the smallest offset wins a tie). The current offset is kept
/// unless the best is better by more than hysteresis_m (no jitter from one frame to the next).
Vec2 laneClearOffset(Vec2 centre_m, double max_offset_m, const std::vector<Lane>& lanes, Vec2 current_offset_m,
                     double enough_m = 6.0, double hysteresis_m = 0.5);

/// The lanes of the confirmed tracks seen in the last lane_memory_s (one per track id, the latest).
class LaneMap {
 public:
  /// Forgets old lanes and adds this frame's tracks (null: none); does nothing while the lane-aware
  /// landing point is off (lane_offset_max_m <= 0).
  void update(const TrackList* tracks, double now_s, const MissionParams& params);
  const std::vector<Lane>& lanes() const { return lanes_; }
  void clear() { lanes_.clear(); }

 private:
  std::vector<Lane> lanes_;
};

}  // namespace safeland::decision
