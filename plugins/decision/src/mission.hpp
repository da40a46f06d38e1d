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
/// Every phase change goes through the one table in mission_phases.cpp. The controller's parts:
/// TrackMemory (track_memory.hpp), LaneMap (lane_map.hpp), ZoneSelector (zone_selection.hpp).
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <safeland/stage.hpp>
#include <safeland/types.hpp>

#include "clearance_rules.hpp"
#include "lane_map.hpp"
#include "mission_params.hpp"
#include "mission_phases.hpp"
#include "track_memory.hpp"
#include "zone_selection.hpp"

namespace safeland::decision {

class MissionController {
 public:
  MissionController(MissionParams params, std::unique_ptr<ClearanceRule> rule);
  /// Always fills `decision` (state, setpoint, reason). Never a landing state on a faulty input.
  void decide(const DecisionInputs& inputs, Decision& decision);
  void reset();

 private:
  std::string checkInputs(const DecisionInputs& inputs) const;
  void handleFault(const DecisionInputs& inputs, const std::string& fault, Decision& decision);
  double landingRadiusM() const;
  Vec2 landingSpotM() const;  ///< zone centre + lane offset + occupancy steering
  void chooseLaneOffset();
  ClearanceQuery makeQuery(bool descending) const;
  void go(PhaseEvent event) { phase_ = nextPhase(phase_, event); }
  void startRelocate(const std::string& why, Decision& decision);
  /// Ends the mission on kTouchdown (landed) or kAbort.
  void finish(PhaseEvent event, const std::string& why, Decision& decision);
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
  TrackMemory track_memory_;
  LaneMap lane_map_;
  ZoneSelector zone_selector_;
  int fault_frames_ = 0;
  bool have_hold_point_ = false;
  Vec3 hold_point_m_;

  // The chosen zone and how the mission stands on it. Waiting is the phase (wait, climb back).
  bool has_target_ = false;
  LandingZone target_;
  double target_area_m2_ = 0.0;
  Vec2 steer_offset_m_;
  Vec2 lane_offset_m_;  ///< landing point moved away from traffic lanes (chosen before the descent)
  double zone_seen_s_ = 0.0;  ///< last time a detected zone covered the spot
  int clear_count_ = 0;
  int below_count_ = 0;
  bool look_done_ = false;
  double look_start_s_ = -1.0;
  double wait_start_s_ = 0.0;
  std::string last_verdict_;
  int relocations_ = 0;
  double closest_track_m_ = kInf;
  int search_leg_ = 0;
  Vec2 search_origin_m_;
  bool search_origin_set_ = false;
  bool state_override_ = false;  ///< this frame's state is not the phase's (hold, landed, abort)
  std::string final_reason_;
  Vec2 final_position_m_;
};

}  // namespace safeland::decision
