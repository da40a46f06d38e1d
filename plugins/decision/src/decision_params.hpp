#pragma once
/// The decision plugins' parameters, each declared once: name, type, default (from the structs'
/// initialisers), range, unit and doc, bound to the member it fills (safeland::ParamTable).
#include <safeland/params.hpp>

#include "clearance_rules.hpp"
#include "mission_params.hpp"

namespace safeland::decision {

/// A decision plugin's whole configuration: the mission every rule shares, and the rule's own.
template <class Rule>
struct DecisionConfig {
  MissionParams mission;
  Rule rule;
};
using EtaGapConfig = DecisionConfig<EtaGapParams>;
using OccupancyIntervalConfig = DecisionConfig<OccupancyIntervalParams>;
using ReactiveConfig = DecisionConfig<ReactiveParams>;

inline const ParamTable<DroneModel>& droneParamTable() {
  static const ParamTable<DroneModel> table = [] {
    ParamTable<DroneModel> t;
    t.add(&DroneModel::cruise_speed_mps, "cruise_speed_mps", "m/s", "horizontal speed of the approach").range(0.1, 20);
    t.add(&DroneModel::descent_speed_mps, "descent_speed_mps", "m/s", "vertical speed of the final descent").range(0.1, 5);
    return t;
  }();
  return table;
}

/// Parameters every decision plugin shares (the mission and the drone model).
inline const ParamTable<MissionParams>& missionParamTable() {
  static const ParamTable<MissionParams> table = [] {
    ParamTable<MissionParams> t;
    t.include(&MissionParams::drone, droneParamTable());
    t.add(&MissionParams::slow_speed_mps, "slow_speed_mps", "m/s", "approach speed while waiting for a zone to clear").range(0, 20);
    t.add(&MissionParams::climb_speed_mps, "climb_speed_mps", "m/s", "climb speed (fail-safe, conflict, relocation)").range(0.1, 10);
    t.add(&MissionParams::search_speed_mps, "search_speed_mps", "m/s", "speed along the search spiral").range(0.1, 20);
    t.add(&MissionParams::search_leg_m, "search_leg_m", "m", "first leg of the square search spiral").range(1, 500);
    t.add(&MissionParams::position_gain_per_s, "position_gain_per_s", "1/s", "position error to velocity setpoint gain").range(0.05, 10);
    t.add(&MissionParams::arrive_tolerance_m, "arrive_tolerance_m", "m", "horizontal error to count as above the zone").range(0.05, 10);
    t.add(&MissionParams::arrive_speed_mps, "arrive_speed_mps", "m/s", "horizontal speed below which the drone counts as arrived").range(0.01, 10);
    t.add(&MissionParams::touchdown_altitude_m, "touchdown_altitude_m", "m", "height at which the drone has landed").range(0.01, 2);
    t.add(&MissionParams::flare_altitude_m, "flare_altitude_m", "m", "below this the descent slows to touchdown_speed_mps").range(0, 50);
    t.add(&MissionParams::touchdown_speed_mps, "touchdown_speed_mps", "m/s", "descent speed of the last part").range(0.05, 5);
    t.add(&MissionParams::approach_altitude_m, "approach_altitude_m", "m", "approach height; 0 keeps the height at which the zone was chosen").range(0, 500);
    t.add(&MissionParams::min_zone_area_m2, "min_zone_area_m2", "m^2", "smallest zone to land in").range(0, 1e6);
    t.add(&MissionParams::vehicle_radius_m, "vehicle_radius_m", "m", "footprint radius of the drone").range(0.05, 5);
    t.add(&MissionParams::landing_radius_max_m, "landing_radius_max_m", "m", "cap on the landing disc radius the rules protect").range(0.1, 100);
    t.add(&MissionParams::confirm_frames, "confirm_frames", "frames", "hits to confirm a zone (a miss takes one back)").range(1, 1000);
    t.add(&MissionParams::select_max_misses, "select_max_misses", "frames", "consecutive misses that drop a candidate").range(0, 1000);
    t.add(&MissionParams::match_radius_m, "match_radius_m", "m", "zone matching across frames by ground position").range(0.1, 100);
    t.add(&MissionParams::zone_lost_s, "zone_lost_s", "s", "this long without a detected zone covering the spot fails it").range(0, 600);
    t.add(&MissionParams::zone_check_min_altitude_m, "zone_check_min_altitude_m", "m", "below this the detector is not asked about the zone").range(0, 500);
    t.add(&MissionParams::cover_tolerance_m, "cover_tolerance_m", "m", "slack when checking that a zone covers the footprint").range(0, 10);
    t.add(&MissionParams::clear_confirm_frames, "clear_confirm_frames", "frames", "consecutive clear verdicts to leave wait").range(1, 1000);
    t.add(&MissionParams::max_wait_s, "max_wait_s", "s", "waiting on one zone longer than this relocates").range(1, 3600);
    t.add(&MissionParams::relocate_confirm_frames, "relocate_confirm_frames", "frames", "consecutive 'below occupied' frames that fail the spot").range(1, 1000);
    t.add(&MissionParams::look_altitude_m, "look_altitude_m", "m", "once per descent, hover at this height to look for moving objects").range(0, 500);
    t.add(&MissionParams::look_hold_s, "look_hold_s", "s", "how long the look lasts (0 = no look)").range(0, 60);
    t.add(&MissionParams::below_check_max_altitude_m, "below_check_max_altitude_m", "m", "use occupancy.below and its steering from this height down (depth noise grows with z^2)").range(0, 500);
    t.add(&MissionParams::max_relocations, "max_relocations", "", "relocations before abort").range(0, 100);
    t.add(&MissionParams::blacklist_radius_m, "blacklist_radius_m", "m", "a failed spot excludes zones centred this close").range(0, 100);
    t.add(&MissionParams::mission_timeout_s, "mission_timeout_s", "s", "abort after this long without landing").range(1, 36000);
    t.add(&MissionParams::max_frame_gap_s, "max_frame_gap_s", "s", "a larger gap between frames is a stale input (hold)").range(0.001, 60);
    t.add(&MissionParams::fault_abort_frames, "fault_abort_frames", "frames", "consecutive faulty frames before abort").range(1, 1000000);
    t.add(&MissionParams::safe_altitude_m, "safe_altitude_m", "m", "fault while low or descending: climb to at least this").range(0, 500);
    t.add(&MissionParams::rangefinder_min_range_m, "rangefinder_min_range_m", "m", "a frame without a range-finder reading is a fault from this height up to the highest one the range finder answered at in the run").range(0, 100);
    t.add(&MissionParams::conflict_climb_altitude_m, "conflict_climb_altitude_m", "m", "climb back to this on a conflict low in the descent").range(0, 500);
    t.optional(&MissionParams::relocate_altitude_m, "relocate_altitude_m", 0, "m", "relocation height; unset = height of the first frame").range(0, 500);
    t.add(&MissionParams::steer_gain_mps, "steer_gain_mps", "m/s", "occupancy steering speed at magnitude 1").range(0, 10);
    t.add(&MissionParams::steer_max_offset_m, "steer_max_offset_m", "m", "how far steering may move the touchdown point").range(0, 50);
    t.add(&MissionParams::score_size_weight, "score_size_weight", "", "zone score: weight of the size term").range(0, 100);
    t.add(&MissionParams::score_size_ref_m, "score_size_ref_m", "m", "zone score: diameter at which the size term saturates").range(0.1, 1000);
    t.add(&MissionParams::score_distance_weight, "score_distance_weight", "", "zone score: weight of the distance penalty").range(0, 100);
    t.add(&MissionParams::score_distance_ref_m, "score_distance_ref_m", "m", "zone score: distance that costs one unit").range(0.1, 10000);
    t.add(&MissionParams::score_clearance_weight, "score_clearance_weight", "", "zone score: weight of the clearance term").range(0, 100);
    t.add(&MissionParams::score_clearance_ref_m, "score_clearance_ref_m", "m", "zone score: object gap at which the clearance term saturates").range(0.1, 1000);
    t.add(&MissionParams::track_min_age_frames, "track_min_age_frames", "frames", "unconfirmed tracks younger than this are ignored").range(0, 1000);
    t.add(&MissionParams::track_memory_s, "track_memory_s", "s", "keep a lost track this long, moved on with its last velocity").range(0, 60);
    t.add(&MissionParams::track_memory_sigma_growth_mps, "track_memory_sigma_growth_mps", "m/s per s", "velocity sigma added per second of coasting").range(0, 10);
    t.add(&MissionParams::lane_offset_max_m, "lane_offset_max_m", "m", "move the landing point up to this far from the zone centre, away from the lanes moving objects were seen on (0 = off)").range(0, 20);
    t.add(&MissionParams::lane_memory_s, "lane_memory_s", "s", "remember a traffic lane this long after its track was seen").range(0, 3600);
    t.add(&MissionParams::require_tracks, "require_tracks", "", "a missing tracks input is a fault (hold)");
    t.add(&MissionParams::require_occupancy, "require_occupancy", "", "the descent needs a valid occupancy result every frame");
    return t;
  }();
  return table;
}

inline const ParamTable<EtaGapConfig>& etaGapParamTable() {
  static const ParamTable<EtaGapConfig> table = [] {
    ParamTable<EtaGapConfig> t;
    t.include(&EtaGapConfig::mission, missionParamTable());
    t.add([](EtaGapConfig& c) -> double& { return c.rule.clearance_s; }, "clearance_s", "s", "required gap between object and drone arrival times").range(0, 600);
    t.choice([](EtaGapConfig& c) -> bool& { return c.rule.distance_to_edge; }, "distance_to", {{"edge", true}, {"centre", false}},
             "S measured to the zone edge (object rim to disc edge) or to its centre");
    return t;
  }();
  return table;
}

inline const ParamTable<OccupancyIntervalParams>& occupancyIntervalRuleTable() {
  using R = OccupancyIntervalParams;
  static const ParamTable<R> table = [] {
    ParamTable<R> t;
    t.add(&R::safety_radius_m, "safety_radius_m", "m", "keep objects' rims this far from the drone's centre").range(0, 50);
    t.add(&R::position_sigma_m, "position_sigma_m", "m", "one-sigma track position error").range(0, 20);
    t.add(&R::min_velocity_sigma_mps, "min_velocity_sigma_mps", "m/s", "floor on the track velocity sigma").range(0, 20);
    t.add(&R::sigma_k, "sigma_k", "", "sigmas covered by the predicted disc").range(0, 10);
    t.add(&R::max_uncertainty_m, "max_uncertainty_m", "m", "cap on the uncertainty growth of the disc").range(0, 100);
    t.add(&R::horizon_s, "horizon_s", "s", "prediction horizon").range(1, 3600);
    t.add(&R::margin_s, "margin_s", "s", "padding on both ends of the drone's interval").range(0, 120);
    t.add(&R::danger_altitude_m, "danger_altitude_m", "m", "below this height an object can hit the drone").range(0, 100);
    t.add(&R::touchdown_dwell_s, "touchdown_dwell_s", "s", "time on the spot after touchdown that must be free").range(0, 600);
    t.add(&R::climb_within_s, "climb_within_s", "s", "during descent, climb when the conflict starts this soon").range(0, 120);
    t.add(&R::require_free_now, "require_free_now", "", "also require no object within the landing disc + safety radius now (the reactive condition)");
    return t;
  }();
  return table;
}

inline const ParamTable<OccupancyIntervalConfig>& occupancyIntervalParamTable() {
  static const ParamTable<OccupancyIntervalConfig> table = [] {
    ParamTable<OccupancyIntervalConfig> t;
    t.include(&OccupancyIntervalConfig::mission, missionParamTable());
    t.include(&OccupancyIntervalConfig::rule, occupancyIntervalRuleTable());
    return t;
  }();
  return table;
}

inline const ParamTable<ReactiveConfig>& reactiveParamTable() {
  static const ParamTable<ReactiveConfig> table = [] {
    ParamTable<ReactiveConfig> t;
    t.include(&ReactiveConfig::mission, missionParamTable());
    t.add([](ReactiveConfig& c) -> double& { return c.rule.safety_radius_m; }, "safety_radius_m", "m", "added to the landing disc radius").range(0, 50);
    t.add([](ReactiveConfig& c) -> double& { return c.rule.timeout_s; }, "timeout_s", "s", "total pause on one zone before giving up").range(0, 3600);
    t.choice([](ReactiveConfig& c) -> bool& { return c.mission.give_up_aborts; }, "on_timeout", {{"relocate", false}, {"abort", true}},
             "what giving up means");
    return t;
  }();
  return table;
}

}  // namespace safeland::decision
