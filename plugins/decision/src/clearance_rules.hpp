#pragma once
/// Clearance rules: given the landing disc, the drone and the tracked moving objects, decide whether
/// the drone may go on towards touchdown. One rule per decision plugin; the mission state machine
/// (mission.hpp) is shared. No framework calls in here (plain value types), so the rules are unit
/// tested on constructed inputs.
#include <limits>
#include <string>
#include <vector>

#include <safeland/types.hpp>

namespace safeland::decision {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

/// Drone kinematics the rules use to predict when the drone reaches the ground.
struct DroneModel {
  double cruise_speed_mps = 3.0;   ///< horizontal speed of the approach
  double descent_speed_mps = 1.5;  ///< vertical speed of the descent (short exposure near the ground)
};

/// What a rule looks at on one frame.
struct ClearanceQuery {
  double time_s = 0.0;
  Vec2 drone_m;              ///< drone position, ground frame
  double altitude_m = 0.0;   ///< height above ground
  Vec2 landing_point_m;      ///< where the drone will touch down, ground frame
  double zone_radius_m = 0.0;  ///< radius of the landing disc (the zone circle, capped)
  bool descending = false;   ///< the final descent has started
  const TrackList* tracks = nullptr;  ///< moving objects to consider (already filtered)
};

/// A rule's answer. `reason` names the object and the numbers that decided.
struct ClearanceVerdict {
  bool clear = true;
  /// Only meaningful when !clear during the descent: the conflict is close in time or the drone is
  /// low, so climbing away is better than holding altitude.
  bool climb = false;
  /// The rule gives up on this zone (reactive timeout).
  bool give_up = false;
  int blocking_track = -1;  ///< id of the track that decided, -1 when none
  std::string reason;
};

/// Time interval [begin, end] in seconds from now.
struct Interval {
  double begin_s = 0.0;
  double end_s = 0.0;
};

/// Horizontal distance between two ground points.
double distanceM(Vec2 a, Vec2 b);

/// Time the drone needs to reach the ground at the landing point: horizontal distance / cruise
/// speed + height / descent speed (the paper's T_d, with the vehicle's speed limits).
double droneArrivalTimeS(const ClearanceQuery& query, const DroneModel& model);

/// Base of the three rules.
class ClearanceRule {
 public:
  virtual ~ClearanceRule() = default;
  virtual ClearanceVerdict check(const ClearanceQuery& query) = 0;
  /// Forget per-zone state (the reactive timer); called when the target zone changes.
  virtual void resetZone() {}
};

// ---------------------------------------------------------------------------------------------
/// The paper's rule (Eq. 4 and Sec. III-C): T_x = S / V per approaching object, clear when
/// |T_x - T_d| > clearance_s for every object.
struct EtaGapParams {
  double clearance_s = 20.0;
  /// "edge": S is from the object's rim to the edge of the landing disc (arrival = entering the
  /// zone). "centre": S is from the object's centre to the zone centre.
  bool distance_to_edge = true;
};

/// Time for one object to reach the zone: S / V, 0 when it is already in it, +inf when it is not
/// approaching (V <= 0: it never arrives; no division by zero).
double etaGapObjectTimeS(const Track& track, Vec2 zone_centre_m, double zone_radius_m, bool distance_to_edge);

class EtaGapRule final : public ClearanceRule {
 public:
  EtaGapRule(EtaGapParams params, DroneModel model) : params_(params), model_(model) {}
  ClearanceVerdict check(const ClearanceQuery& query) override;

 private:
  EtaGapParams params_;
  DroneModel model_;
};

// ---------------------------------------------------------------------------------------------
/// Interval rule: each object occupies the landing point while its predicted disc (its radius +
/// safety radius + a growing uncertainty) covers it; the drone occupies it from when it descends
/// below danger_altitude_m until touchdown + dwell. Clear when every object's intervals are
/// disjoint from the drone's (each padded by margin_s).
struct OccupancyIntervalParams {
  double safety_radius_m = 2.5;      ///< from the drone's centre to the object's rim
  double position_sigma_m = 0.3;     ///< one-sigma position error of a track at t = 0
  double min_velocity_sigma_mps = 0.3;  ///< floor on the tracker's velocity sigma (turns, stops)
  double sigma_k = 2.0;              ///< how many sigmas the predicted disc covers
  double max_uncertainty_m = 6.0;    ///< cap on k * sigma(t) (the disc stops growing)
  double horizon_s = 120.0;          ///< prediction horizon
  double margin_s = 3.0;             ///< padding on both ends of the drone's interval
  double danger_altitude_m = 3.0;    ///< below this height an object can hit the drone
  double touchdown_dwell_s = 2.0;    ///< the drone stays on the spot after touchdown
  double climb_within_s = 4.0;       ///< during descent: climb (not hold) when the conflict starts this soon
  /// Also require what the reactive rule requires: no object's rim within the landing disc +
  /// safety radius now. A correct prediction of the objects in view does not protect against the
  /// ones out of view, which in traffic tend to come in bursts with the visible ones.
  bool require_free_now = true;
};

/// Times (from now, within [0, horizon_s]) at which the object's predicted disc covers the point.
/// Disc radius R(t) = base_radius_m + min(k * (position_sigma + velocity_sigma * t), max_uncertainty).
std::vector<Interval> objectOccupancyIntervals(Vec2 object_m, Vec2 velocity_mps, double base_radius_m,
                                               double velocity_sigma_mps, Vec2 point_m,
                                               const OccupancyIntervalParams& params);

/// The drone's own interval at the landing point.
Interval droneOccupancyInterval(const ClearanceQuery& query, const DroneModel& model,
                                const OccupancyIntervalParams& params);

bool overlaps(const Interval& a, const Interval& b);

class OccupancyIntervalRule final : public ClearanceRule {
 public:
  OccupancyIntervalRule(OccupancyIntervalParams params, DroneModel model) : params_(params), model_(model) {}
  ClearanceVerdict check(const ClearanceQuery& query) override;

 private:
  OccupancyIntervalParams params_;
  DroneModel model_;
};

// ---------------------------------------------------------------------------------------------
/// Reactive baseline: the zone is free when no object's rim is within zone radius + safety radius
/// of the landing point. Pause while it is not; give up after timeout_s of pausing on one zone.
struct ReactiveParams {
  double safety_radius_m = 2.5;
  double timeout_s = 30.0;
};

class ReactiveRule final : public ClearanceRule {
 public:
  explicit ReactiveRule(ReactiveParams params) : params_(params) {}
  ClearanceVerdict check(const ClearanceQuery& query) override;
  void resetZone() override {
    paused_s_ = 0.0;
    last_time_s_ = kNoTime;
  }

 private:
  static constexpr double kNoTime = -kInf;
  ReactiveParams params_;
  double paused_s_ = 0.0;
  double last_time_s_ = kNoTime;
};

}  // namespace safeland::decision
