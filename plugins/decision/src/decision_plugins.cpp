/// The three decision plugins: the same mission state machine with three clearance rules.
///   safeland.decision.eta_gap             the paper's |T_x - T_d| > clearance_s rule
///   safeland.decision.occupancy_interval  predicted occupancy intervals must be disjoint
///   safeland.decision.reactive            descend while free, pause, give up after a timeout
#include <memory>
#include <vector>

#include <safeland/plugin.hpp>

#include "clearance_rules.hpp"
#include "mission.hpp"

namespace safeland::decision {
namespace {

using P = ParamSpec;

/// Parameters every decision plugin shares (the mission and the drone model).
std::vector<ParamSpec> missionParamSpecs() {
  const MissionParams d;
  return {
      P::real("cruise_speed_mps", d.drone.cruise_speed_mps, "m/s", "horizontal speed of the approach").range(0.1, 20),
      P::real("descent_speed_mps", d.drone.descent_speed_mps, "m/s", "vertical speed of the final descent").range(0.1, 5),
      P::real("slow_speed_mps", d.slow_speed_mps, "m/s", "approach speed while waiting for a zone to clear").range(0, 20),
      P::real("climb_speed_mps", d.climb_speed_mps, "m/s", "climb speed (fail-safe, conflict, relocation)").range(0.1, 10),
      P::real("search_speed_mps", d.search_speed_mps, "m/s", "speed along the search spiral").range(0.1, 20),
      P::real("search_leg_m", d.search_leg_m, "m", "first leg of the square search spiral").range(1, 500),
      P::real("position_gain_per_s", d.position_gain_per_s, "1/s", "position error to velocity setpoint gain").range(0.05, 10),
      P::real("arrive_tolerance_m", d.arrive_tolerance_m, "m", "horizontal error to count as above the zone").range(0.05, 10),
      P::real("arrive_speed_mps", d.arrive_speed_mps, "m/s", "horizontal speed below which the drone counts as arrived").range(0.01, 10),
      P::real("touchdown_altitude_m", d.touchdown_altitude_m, "m", "height at which the drone has landed").range(0.01, 2),
      P::real("flare_altitude_m", d.flare_altitude_m, "m", "below this the descent slows to touchdown_speed_mps").range(0, 50),
      P::real("touchdown_speed_mps", d.touchdown_speed_mps, "m/s", "descent speed of the last part").range(0.05, 5),
      P::real("approach_altitude_m", d.approach_altitude_m, "m", "approach height; 0 keeps the height at which the zone was chosen").range(0, 500),
      P::real("min_zone_area_m2", d.min_zone_area_m2, "m^2", "smallest zone to land in").range(0, 1e6),
      P::real("vehicle_radius_m", d.vehicle_radius_m, "m", "footprint radius of the drone").range(0.05, 5),
      P::real("landing_radius_max_m", d.landing_radius_max_m, "m", "cap on the landing disc radius the rules protect").range(0.1, 100),
      P::integer("confirm_frames", d.confirm_frames, "frames", "hits to confirm a zone (a miss takes one back)").range(1, 1000),
      P::integer("select_max_misses", d.select_max_misses, "frames", "consecutive misses that drop a candidate").range(0, 1000),
      P::real("match_radius_m", d.match_radius_m, "m", "zone matching across frames by ground position").range(0.1, 100),
      P::real("zone_lost_s", d.zone_lost_s, "s", "this long without a detected zone covering the spot fails it").range(0, 600),
      P::real("zone_check_min_altitude_m", d.zone_check_min_altitude_m, "m", "below this the detector is not asked about the zone").range(0, 500),
      P::real("cover_tolerance_m", d.cover_tolerance_m, "m", "slack when checking that a zone covers the footprint").range(0, 10),
      P::integer("clear_confirm_frames", d.clear_confirm_frames, "frames", "consecutive clear verdicts to leave wait").range(1, 1000),
      P::real("max_wait_s", d.max_wait_s, "s", "waiting on one zone longer than this relocates").range(1, 3600),
      P::integer("relocate_confirm_frames", d.relocate_confirm_frames, "frames", "consecutive 'below occupied' frames that fail the spot").range(1, 1000),
      P::real("look_altitude_m", d.look_altitude_m, "m", "once per descent, hover at this height to look for moving objects").range(0, 500),
      P::real("look_hold_s", d.look_hold_s, "s", "how long the look lasts (0 = no look)").range(0, 60),
      P::real("below_check_max_altitude_m", d.below_check_max_altitude_m, "m", "use occupancy.below and its steering from this height down (depth noise grows with z^2)").range(0, 500),
      P::integer("max_relocations", d.max_relocations, "", "relocations before abort").range(0, 100),
      P::real("blacklist_radius_m", d.blacklist_radius_m, "m", "a failed spot excludes zones centred this close").range(0, 100),
      P::real("mission_timeout_s", d.mission_timeout_s, "s", "abort after this long without landing").range(1, 36000),
      P::real("max_frame_gap_s", d.max_frame_gap_s, "s", "a larger gap between frames is a stale input (hold)").range(0.001, 60),
      P::integer("fault_abort_frames", d.fault_abort_frames, "frames", "consecutive faulty frames before abort").range(1, 1000000),
      P::real("safe_altitude_m", d.safe_altitude_m, "m", "fault while low or descending: climb to at least this").range(0, 500),
      P::real("rangefinder_min_range_m", d.rangefinder_min_range_m, "m",
              "a frame without a range-finder reading is a fault from this height up to the highest one the range finder answered at in the run")
          .range(0, 100),
      P::real("conflict_climb_altitude_m", d.conflict_climb_altitude_m, "m", "climb back to this on a conflict low in the descent").range(0, 500),
      P::real("relocate_altitude_m", d.relocate_altitude_m, "m", "relocation height; 0 = height of the first frame").range(0, 500),
      P::real("steer_gain_mps", d.steer_gain_mps, "m/s", "occupancy steering speed at magnitude 1").range(0, 10),
      P::real("steer_max_offset_m", d.steer_max_offset_m, "m", "how far steering may move the touchdown point").range(0, 50),
      P::real("score_size_weight", d.score_size_weight, "", "zone score: weight of the size term").range(0, 100),
      P::real("score_size_ref_m", d.score_size_ref_m, "m", "zone score: diameter at which the size term saturates").range(0.1, 1000),
      P::real("score_distance_weight", d.score_distance_weight, "", "zone score: weight of the distance penalty").range(0, 100),
      P::real("score_distance_ref_m", d.score_distance_ref_m, "m", "zone score: distance that costs one unit").range(0.1, 10000),
      P::real("score_clearance_weight", d.score_clearance_weight, "", "zone score: weight of the clearance term").range(0, 100),
      P::real("score_clearance_ref_m", d.score_clearance_ref_m, "m", "zone score: object gap at which the clearance term saturates").range(0.1, 1000),
      P::integer("track_min_age_frames", d.track_min_age_frames, "frames", "unconfirmed tracks younger than this are ignored").range(0, 1000),
      P::real("track_memory_s", d.track_memory_s, "s", "keep a lost track this long, moved on with its last velocity").range(0, 60),
      P::real("track_memory_sigma_growth_mps", d.track_memory_sigma_growth_mps, "m/s per s", "velocity sigma added per second of coasting").range(0, 10),
      P::real("lane_offset_max_m", d.lane_offset_max_m, "m", "move the landing point up to this far from the zone centre, away from the lanes moving objects were seen on (0 = off)").range(0, 20),
      P::real("lane_memory_s", d.lane_memory_s, "s", "remember a traffic lane this long after its track was seen").range(0, 3600),
      P::boolean("require_tracks", d.require_tracks, "a missing tracks input is a fault (hold)"),
      P::boolean("require_occupancy", d.require_occupancy, "the descent needs a valid occupancy result every frame"),
  };
}

MissionParams readMissionParams(const Params& p) {
  MissionParams m;
  m.drone.cruise_speed_mps = p.getDouble("cruise_speed_mps");
  m.drone.descent_speed_mps = p.getDouble("descent_speed_mps");
  m.slow_speed_mps = p.getDouble("slow_speed_mps");
  m.climb_speed_mps = p.getDouble("climb_speed_mps");
  m.search_speed_mps = p.getDouble("search_speed_mps");
  m.search_leg_m = p.getDouble("search_leg_m");
  m.position_gain_per_s = p.getDouble("position_gain_per_s");
  m.arrive_tolerance_m = p.getDouble("arrive_tolerance_m");
  m.arrive_speed_mps = p.getDouble("arrive_speed_mps");
  m.touchdown_altitude_m = p.getDouble("touchdown_altitude_m");
  m.flare_altitude_m = p.getDouble("flare_altitude_m");
  m.touchdown_speed_mps = p.getDouble("touchdown_speed_mps");
  m.approach_altitude_m = p.getDouble("approach_altitude_m");
  m.min_zone_area_m2 = p.getDouble("min_zone_area_m2");
  m.vehicle_radius_m = p.getDouble("vehicle_radius_m");
  m.landing_radius_max_m = p.getDouble("landing_radius_max_m");
  m.confirm_frames = static_cast<int>(p.getInt("confirm_frames"));
  m.select_max_misses = static_cast<int>(p.getInt("select_max_misses"));
  m.match_radius_m = p.getDouble("match_radius_m");
  m.zone_lost_s = p.getDouble("zone_lost_s");
  m.zone_check_min_altitude_m = p.getDouble("zone_check_min_altitude_m");
  m.cover_tolerance_m = p.getDouble("cover_tolerance_m");
  m.clear_confirm_frames = static_cast<int>(p.getInt("clear_confirm_frames"));
  m.max_wait_s = p.getDouble("max_wait_s");
  m.relocate_confirm_frames = static_cast<int>(p.getInt("relocate_confirm_frames"));
  m.below_check_max_altitude_m = p.getDouble("below_check_max_altitude_m");
  m.look_altitude_m = p.getDouble("look_altitude_m");
  m.look_hold_s = p.getDouble("look_hold_s");
  m.max_relocations = static_cast<int>(p.getInt("max_relocations"));
  m.blacklist_radius_m = p.getDouble("blacklist_radius_m");
  m.mission_timeout_s = p.getDouble("mission_timeout_s");
  m.max_frame_gap_s = p.getDouble("max_frame_gap_s");
  m.fault_abort_frames = static_cast<int>(p.getInt("fault_abort_frames"));
  m.safe_altitude_m = p.getDouble("safe_altitude_m");
  m.rangefinder_min_range_m = p.getDouble("rangefinder_min_range_m");
  m.conflict_climb_altitude_m = p.getDouble("conflict_climb_altitude_m");
  m.relocate_altitude_m = p.getDouble("relocate_altitude_m");
  m.steer_gain_mps = p.getDouble("steer_gain_mps");
  m.steer_max_offset_m = p.getDouble("steer_max_offset_m");
  m.score_size_weight = p.getDouble("score_size_weight");
  m.score_size_ref_m = p.getDouble("score_size_ref_m");
  m.score_distance_weight = p.getDouble("score_distance_weight");
  m.score_distance_ref_m = p.getDouble("score_distance_ref_m");
  m.score_clearance_weight = p.getDouble("score_clearance_weight");
  m.score_clearance_ref_m = p.getDouble("score_clearance_ref_m");
  m.track_min_age_frames = static_cast<int>(p.getInt("track_min_age_frames"));
  m.track_memory_s = p.getDouble("track_memory_s");
  m.track_memory_sigma_growth_mps = p.getDouble("track_memory_sigma_growth_mps");
  m.lane_offset_max_m = p.getDouble("lane_offset_max_m");
  m.lane_memory_s = p.getDouble("lane_memory_s");
  m.require_tracks = p.getBool("require_tracks");
  m.require_occupancy = p.getBool("require_occupancy");
  return m;
}

std::vector<ParamSpec> withMission(std::vector<ParamSpec> own) {
  std::vector<ParamSpec> all = missionParamSpecs();
  all.insert(all.end(), own.begin(), own.end());
  return all;
}

/// Common part of the three stages: a MissionController built at configure().
class MissionDecision : public DecisionStage {
 public:
  Status decide(const DecisionInputs& inputs, Decision& decision) override {
    if (!mission_) return Status::error("decision stage used before configure()");
    mission_->decide(inputs, decision);
    return Status::ok();
  }
  void reset() override {
    if (mission_) mission_->reset();
  }

 protected:
  std::unique_ptr<MissionController> mission_;
};

class EtaGapDecision final : public MissionDecision {
 public:
  static StageDescriptor describe() {
    const EtaGapParams d;
    return StageDescriptor::forKind(
        StageKind::kDecision, "safeland.decision.eta_gap",
        "the paper's rule: land when |T_x - T_d| > clearance_s for every approaching object",
        withMission({
            P::real("clearance_s", d.clearance_s, "s", "required gap between object and drone arrival times").range(0, 600),
            P::text("distance_to", "edge", "S measured to the zone edge (object rim to disc edge) or to its centre")
                .oneOf({"edge", "centre"}),
        }));
  }
  Status configure(const Params& p) override {
    const MissionParams mission = readMissionParams(p);
    EtaGapParams rule;
    rule.clearance_s = p.getDouble("clearance_s");
    rule.distance_to_edge = p.getString("distance_to") == "edge";
    mission_ = std::make_unique<MissionController>(mission, std::make_unique<EtaGapRule>(rule, mission.drone));
    return Status::ok();
  }
};

class OccupancyIntervalDecision final : public MissionDecision {
 public:
  static StageDescriptor describe() {
    const OccupancyIntervalParams d;
    return StageDescriptor::forKind(
        StageKind::kDecision, "safeland.decision.occupancy_interval",
        "land when every object's predicted occupancy interval is disjoint from the drone's descent",
        withMission({
            P::real("safety_radius_m", d.safety_radius_m, "m", "keep objects' rims this far from the drone's centre").range(0, 50),
            P::real("position_sigma_m", d.position_sigma_m, "m", "one-sigma track position error").range(0, 20),
            P::real("min_velocity_sigma_mps", d.min_velocity_sigma_mps, "m/s", "floor on the track velocity sigma").range(0, 20),
            P::real("sigma_k", d.sigma_k, "", "sigmas covered by the predicted disc").range(0, 10),
            P::real("max_uncertainty_m", d.max_uncertainty_m, "m", "cap on the uncertainty growth of the disc").range(0, 100),
            P::real("horizon_s", d.horizon_s, "s", "prediction horizon").range(1, 3600),
            P::real("margin_s", d.margin_s, "s", "padding on both ends of the drone's interval").range(0, 120),
            P::real("danger_altitude_m", d.danger_altitude_m, "m", "below this height an object can hit the drone").range(0, 100),
            P::real("touchdown_dwell_s", d.touchdown_dwell_s, "s", "time on the spot after touchdown that must be free").range(0, 600),
            P::real("climb_within_s", d.climb_within_s, "s", "during descent, climb when the conflict starts this soon").range(0, 120),
            P::boolean("require_free_now", d.require_free_now, "also require no object within the landing disc + safety radius now (the reactive condition)"),
        }));
  }
  Status configure(const Params& p) override {
    const MissionParams mission = readMissionParams(p);
    OccupancyIntervalParams rule;
    rule.safety_radius_m = p.getDouble("safety_radius_m");
    rule.position_sigma_m = p.getDouble("position_sigma_m");
    rule.min_velocity_sigma_mps = p.getDouble("min_velocity_sigma_mps");
    rule.sigma_k = p.getDouble("sigma_k");
    rule.max_uncertainty_m = p.getDouble("max_uncertainty_m");
    rule.horizon_s = p.getDouble("horizon_s");
    rule.margin_s = p.getDouble("margin_s");
    rule.danger_altitude_m = p.getDouble("danger_altitude_m");
    rule.touchdown_dwell_s = p.getDouble("touchdown_dwell_s");
    rule.climb_within_s = p.getDouble("climb_within_s");
    rule.require_free_now = p.getBool("require_free_now");
    mission_ =
        std::make_unique<MissionController>(mission, std::make_unique<OccupancyIntervalRule>(rule, mission.drone));
    return Status::ok();
  }
};

class ReactiveDecision final : public MissionDecision {
 public:
  static StageDescriptor describe() {
    const ReactiveParams d;
    return StageDescriptor::forKind(
        StageKind::kDecision, "safeland.decision.reactive",
        "baseline: descend while no object is within zone radius + safety radius, pause otherwise, give up after a timeout",
        withMission({
            P::real("safety_radius_m", d.safety_radius_m, "m", "added to the landing disc radius").range(0, 50),
            P::real("timeout_s", d.timeout_s, "s", "total pause on one zone before giving up").range(0, 3600),
            P::text("on_timeout", "relocate", "what giving up means").oneOf({"relocate", "abort"}),
        }));
  }
  Status configure(const Params& p) override {
    MissionParams mission = readMissionParams(p);
    mission.give_up_aborts = p.getString("on_timeout") == "abort";
    ReactiveParams rule;
    rule.safety_radius_m = p.getDouble("safety_radius_m");
    rule.timeout_s = p.getDouble("timeout_s");
    mission_ = std::make_unique<MissionController>(mission, std::make_unique<ReactiveRule>(rule));
    return Status::ok();
  }
};

}  // namespace
}  // namespace safeland::decision

SAFELAND_PLUGIN(safeland::decision::EtaGapDecision, safeland::decision::OccupancyIntervalDecision,
                safeland::decision::ReactiveDecision)
