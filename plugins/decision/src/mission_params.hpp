#pragma once
/// Every tunable of the landing mission, in one struct that the mission's parts (track memory,
/// lane map, zone selection, the phases) read; decision_plugins.cpp fills it from the parameters.
#include <optional>

#include "clearance_rules.hpp"

namespace safeland::decision {

/// Every tunable of the mission; README.md lists each with default, range and unit.
struct MissionParams {
  DroneModel drone;
  double slow_speed_mps = 1.0;          ///< approach speed while waiting ("slow down and wait")
  double climb_speed_mps = 1.5;
  double search_speed_mps = 2.0;
  double search_leg_m = 8.0;            ///< first leg of the square search spiral
  double position_gain_per_s = 0.8;     ///< P gain from position error to velocity setpoint
  double arrive_tolerance_m = 0.5;      ///< horizontal error to count as above the zone
  double arrive_speed_mps = 0.5;        ///< and horizontal speed below this
  double touchdown_altitude_m = 0.2;    ///< height at which the drone has landed
  double flare_altitude_m = 1.0;        ///< below this the descent slows to touchdown_speed_mps
  double touchdown_speed_mps = 0.5;     ///< gentle last metre (and the landed state is seen on a frame)
  double approach_altitude_m = 0.0;     ///< 0: keep the altitude at which the zone was chosen
  double min_zone_area_m2 = 3.0;
  double vehicle_radius_m = 0.5;        ///< footprint radius of the drone
  double landing_radius_max_m = 3.0;    ///< cap on the landing disc radius the rules protect
  int confirm_frames = 5;               ///< hits needed to confirm a zone (a miss takes one back)
  int select_max_misses = 3;            ///< consecutive misses that drop a candidate
  double match_radius_m = 3.0;          ///< zone matching across frames by ground position
  double zone_lost_s = 3.0;             ///< this long without a zone covering the footprint fails the spot
  double zone_check_min_altitude_m = 5.0;  ///< below this the detector is not asked (zone fills the view)
  double cover_tolerance_m = 0.3;
  int clear_confirm_frames = 3;         ///< consecutive clear verdicts to leave wait
  double max_wait_s = 60.0;             ///< waiting on one zone longer than this: relocate
  int relocate_confirm_frames = 3;      ///< consecutive "below occupied" frames that fail the spot
  /// Once per descent, hover at this height for look_hold_s: change detection finds moving objects
  /// far more reliably from a still camera than while the view zooms in.
  double look_altitude_m = 8.0;
  double look_hold_s = 1.5;             ///< 0 disables the look
  /// The look below (occupancy.below, steering) is used from this height down: stereo-like depth
  /// noise grows with z^2 (0.6 m at 25 m in the simulator), so a fixed obstacle threshold raises
  /// false obstacles high up.
  double below_check_max_altitude_m = 12.0;
  int max_relocations = 4;
  double blacklist_radius_m = 3.0;      ///< a failed spot excludes zones whose centre is this close
  double mission_timeout_s = 300.0;
  double max_frame_gap_s = 1.0;         ///< a larger gap between frames is a stale input
  int fault_abort_frames = 300;         ///< consecutive faulty frames before giving up
  double safe_altitude_m = 5.0;         ///< fault during descent: climb to at least this
  /// Below this height a missing range-finder reading is no fault (inside the sensor's minimum
  /// range); above it, up to the highest height the range finder answered at, it is.
  double rangefinder_min_range_m = 0.5;
  double conflict_climb_altitude_m = 5.0;  ///< conflict low in the descent: climb back to this
  std::optional<double> relocate_altitude_m;  ///< unset: the altitude of the first frame
  double steer_gain_mps = 0.3;          ///< occupancy steering speed at magnitude 1
  double steer_max_offset_m = 1.0;      ///< how far steering may move the touchdown point
  double score_size_weight = 1.0;
  double score_size_ref_m = 10.0;       ///< diameter at which the size term saturates
  double score_distance_weight = 1.0;
  double score_distance_ref_m = 30.0;
  double score_clearance_weight = 1.0;
  double score_clearance_ref_m = 10.0;  ///< object distance at which the clearance term saturates
  int track_min_age_frames = 3;         ///< tracks younger than this and unconfirmed are ignored
  /// A track that disappears is not gone (the tracker loses objects, e.g. while the view zooms
  /// during the descent): it is kept this long, moved on with its last velocity.
  double track_memory_s = 8.0;
  double track_memory_sigma_growth_mps = 0.3;  ///< added velocity sigma per second of coasting
  /// Landing point inside the zone, away from traffic lanes (0 disables): people and vehicles come
  /// back along the lines they were seen moving on (paths, roads, walking back and forth). Before
  /// the descent the landing point moves, at most this far from the zone's centre (and never so far
  /// that the protected landing disc leaves the zone), to where the nearest remembered lane is
  /// farthest away. A lane is the line through a confirmed track's position along its velocity.
  double lane_offset_max_m = 5.0;
  double lane_memory_s = 120.0;         ///< a lane is remembered this long after its track was seen
  bool require_tracks = true;           ///< a missing tracks input is a fault
  bool require_occupancy = true;        ///< descent needs a valid occupancy result every frame
  bool give_up_aborts = false;          ///< rule give-up: abort (true) or relocate (false)
};

}  // namespace safeland::decision
