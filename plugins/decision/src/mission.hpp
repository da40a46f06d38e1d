#pragma once
/// The landing mission state machine shared by the three decision plugins. The plugins differ only
/// in their ClearanceRule (clearance_rules.hpp); everything else (zone choice, hysteresis, approach,
/// descent with the occupancy cross-check, relocation, fail-safes, the one-line result) is here.
///
/// Phases (reported as MissionState):
///   search -> select (N frames to confirm a zone) -> approach <-> wait -> descend -> landed
///   descend -> wait (hold altitude) or climb (back above the danger height) when the rule objects
///   descend/approach -> relocate (below occupied, zone lost, waited too long) -> search
///   any -> hold / climb on a stale or invalid input (never a landing state), abort on timeouts.
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <safeland/stage.hpp>
#include <safeland/types.hpp>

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
  double relocate_altitude_m = 0.0;     ///< 0: the altitude of the first frame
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

/// Score of a candidate zone (higher is better), documented in README.md:
///   w_size * min(1, D / size_ref) - w_dist * dist / dist_ref + w_clear * min(1, clearance / clear_ref)
/// with D the zone diameter, dist the horizontal distance from the drone, clearance the gap from the
/// zone's edge to the rim of the nearest tracked object (clear_ref when there is none).
double zoneScore(const LandingZone& zone, Vec2 drone_m, const TrackList* tracks, const MissionParams& params);

class MissionController {
 public:
  MissionController(MissionParams params, std::unique_ptr<ClearanceRule> rule);
  /// Always fills `decision` (state, setpoint, reason). Never a landing state on a faulty input.
  void decide(const DecisionInputs& inputs, Decision& decision);
  void reset();

 private:
  enum class Phase { kSearch, kSelect, kApproach, kWait, kDescend, kClimbBack, kRelocate, kLanded, kAbort };

  std::string checkInputs(const DecisionInputs& inputs) const;
  void handleFault(const DecisionInputs& inputs, const std::string& fault, Decision& decision);
  void filterTracks(const TrackList* tracks);
  const LandingZone* bestCandidate(const ZoneList& zones, Vec2 drone_m) const;
  bool isCandidate(const LandingZone& zone) const;
  const LandingZone* coveringZone(const ZoneList& zones) const;
  double landingRadiusM() const;
  Vec2 landingSpotM() const;  ///< zone centre + lane offset + occupancy steering
  void updateLanes(const TrackList* tracks);
  void chooseLaneOffset();
  ClearanceQuery makeQuery(bool descending) const;
  void startRelocate(const std::string& why, Decision& decision);
  void finish(Phase phase, const std::string& why, Decision& decision);
  std::string resultLine(bool landed, const std::string& why) const;
  void trackClosestApproach();

  void stepSearch(const ZoneList& zones, Decision& decision);
  void stepSelect(const ZoneList& zones, Decision& decision);
  void stepApproachOrWait(const ZoneList& zones, Decision& decision);
  void stepDescend(const DecisionInputs& inputs, const ZoneList& zones, Decision& decision);
  void stepClimbBack(Decision& decision);
  void stepRelocate(Decision& decision);

  void setHover(Decision& decision, Vec2 xy, double z_m) const;
  void setMove(Decision& decision, Vec2 target_xy, double z_m, double speed_mps) const;
  void setDescend(Decision& decision, Vec2 target_xy) const;
  void setClimb(Decision& decision) const;
  void fillTarget(Decision& decision) const;

  MissionParams params_;
  std::unique_ptr<ClearanceRule> rule_;

  // Per-run state.
  Phase phase_ = Phase::kSearch;
  bool started_ = false;
  double start_time_s_ = 0.0;
  double last_time_s_ = 0.0;
  bool have_last_time_ = false;
  /// The highest vehicle-state height at which the range finder has answered in this run (-inf:
  /// never): below it (down to rangefinder_min_range_m) a frame without a reading is a lost range
  /// finder, not a height it cannot measure.
  double rangefinder_high_m_ = -std::numeric_limits<double>::infinity();
  double dt_s_ = 0.0;
  double now_s_ = 0.0;
  Vec2 drone_m_;
  Vec2 drone_velocity_mps_;
  double altitude_m_ = 0.0;
  double cruise_altitude_m_ = 0.0;
  double relocate_altitude_m_ = 0.0;
  TrackList tracks_;  ///< filtered tracks of this frame plus remembered ones (reused buffer)
  struct RememberedTrack {
    Track track;
    double seen_s = 0.0;
  };
  std::vector<RememberedTrack> memory_;
  int fault_frames_ = 0;
  bool have_hold_point_ = false;
  Vec3 hold_point_m_;

  // Candidate being confirmed, then target.
  LandingZone candidate_;
  int confirm_count_ = 0;
  int select_misses_ = 0;
  bool has_target_ = false;
  LandingZone target_;
  double target_area_m2_ = 0.0;
  Vec2 steer_offset_m_;
  Vec2 lane_offset_m_;  ///< landing point moved away from traffic lanes (chosen before the descent)
  std::vector<Lane> lanes_;
  int zone_misses_ = 0;
  double zone_seen_s_ = 0.0;  ///< last time a detected zone covered the spot
  int clear_count_ = 0;
  int below_count_ = 0;
  bool look_done_ = false;
  double look_start_s_ = -1.0;
  double wait_start_s_ = 0.0;
  bool waiting_ = false;
  std::string last_verdict_;
  int relocations_ = 0;
  std::vector<Vec2> blacklist_;
  double closest_track_m_ = kInf;
  int search_leg_ = 0;
  Vec2 search_origin_m_;
  bool search_origin_set_ = false;
  bool state_override_ = false;  ///< this frame's state is not the phase's (hold, landed, abort)
  std::string final_reason_;
  Vec2 final_position_m_;
};

}  // namespace safeland::decision
