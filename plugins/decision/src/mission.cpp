#include "mission.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include "ground_math.hpp"

namespace safeland::decision {
namespace {

std::string fmt(const char* format, double a = 0.0, double b = 0.0, double c = 0.0, double d = 0.0) {
  char buffer[256];
  std::snprintf(buffer, sizeof(buffer), format, a, b, c, d);
  return buffer;
}

}  // namespace

MissionController::MissionController(MissionParams params, std::unique_ptr<ClearanceRule> rule)
    : params_(params), rule_(std::move(rule)) {
  reset();
}

void MissionController::reset() {
  const MissionParams params = params_;
  std::unique_ptr<ClearanceRule> rule = std::move(rule_);
  // Re-initialise every per-run member from the defaults in the class definition.
  phase_ = Phase::kSearch;
  started_ = false;
  start_time_s_ = last_time_s_ = dt_s_ = now_s_ = 0.0;
  have_last_time_ = false;
  rangefinder_high_m_ = -std::numeric_limits<double>::infinity();
  drone_m_ = {};
  drone_velocity_mps_ = {};
  altitude_m_ = cruise_altitude_m_ = relocate_altitude_m_ = 0.0;
  track_memory_.clear();
  lane_map_.clear();
  zone_selector_.clear();
  fault_frames_ = 0;
  have_hold_point_ = false;
  hold_point_m_ = {};
  has_target_ = false;
  target_ = {};
  target_area_m2_ = 0.0;
  steer_offset_m_ = lane_offset_m_ = {};
  zone_seen_s_ = 0.0;
  clear_count_ = below_count_ = 0;
  look_done_ = false;
  look_start_s_ = -1.0;
  wait_start_s_ = 0.0;
  last_verdict_.clear();
  relocations_ = 0;
  closest_track_m_ = kInf;
  search_leg_ = 0;
  search_origin_m_ = {};
  search_origin_set_ = false;
  final_reason_.clear();
  final_position_m_ = {};
  params_ = params;
  rule_ = std::move(rule);
  if (rule_) rule_->resetZone();
}

// ---------------------------------------------------------------------------------------------
// Inputs and fail-safes

std::string MissionController::checkInputs(const DecisionInputs& inputs) const {
  if (!inputs.input_fault.empty()) return "input fault: " + inputs.input_fault;
  if (!inputs.frame) return "no frame input";
  if (!inputs.zones) return "no zones input";
  if (params_.require_tracks && !inputs.tracks) return "no tracks input (tracker not wired or failed)";
  const Frame& frame = *inputs.frame;
  if (!std::isfinite(frame.time_s)) return "frame time is not finite";
  if (have_last_time_) {
    if (frame.time_s < last_time_s_)
      return fmt("time went backwards (%.3f s after %.3f s)", frame.time_s, last_time_s_);
    if (frame.time_s == last_time_s_) return fmt("time did not advance (duplicate frame at %.3f s)", frame.time_s);
    if (frame.time_s - last_time_s_ > params_.max_frame_gap_s)
      return fmt("gap in time of %.2f s (max_frame_gap_s %.2f s)", frame.time_s - last_time_s_, params_.max_frame_gap_s);
  }
  if (!frame.vehicle.valid) return "vehicle state invalid";
  if (!finite3(frame.vehicle.position_m) || !finite3(frame.vehicle.velocity_mps))
    return "vehicle state not finite (NaN position or velocity)";
  if (!std::isfinite(frame.altitudeM())) return "altitude unknown (NaN: no range finder reading and no vehicle height)";
  if (frame.rangefinder_altitude_m && !std::isfinite(*frame.rangefinder_altitude_m))
    return "range finder altitude is NaN";
  // A range finder that answered higher up and gives nothing now has failed (the final descent and
  // its cross-check rely on it): it was in range there, so it is here, down to its minimum range.
  const double vehicle_z_m = frame.vehicle.position_m.z;
  if (!frame.rangefinder_altitude_m && vehicle_z_m >= params_.rangefinder_min_range_m && vehicle_z_m <= rangefinder_high_m_)
    return fmt("range finder gave no reading at %.1f m (it answered at up to %.1f m in this mission; rangefinder_min_range_m %.2f m)",
               vehicle_z_m, rangefinder_high_m_, params_.rangefinder_min_range_m);
  return {};
}

void MissionController::handleFault(const DecisionInputs& inputs, const std::string& fault, Decision& decision) {
  ++fault_frames_;
  const Frame* frame = inputs.frame;
  // Keep the clock monotonic: only a forward step (a gap) is accepted as the new reference.
  if (frame && std::isfinite(frame->time_s) && (!have_last_time_ || frame->time_s > last_time_s_)) {
    last_time_s_ = frame->time_s;
    have_last_time_ = true;
  }
  const bool vehicle_ok = frame && frame->vehicle.valid && finite3(frame->vehicle.position_m);
  const double altitude_m = frame ? frame->altitudeM() : std::numeric_limits<double>::quiet_NaN();
  if (!have_hold_point_ && vehicle_ok) {
    hold_point_m_ = frame->vehicle.position_m;
    have_hold_point_ = true;
  }
  if (phase_ == Phase::kLanded) {
    decision.state = MissionState::kHold;
    decision.reason = "hold after touchdown: " + fault;
    decision.setpoint = {};
    fillTarget(decision);
    return;
  }
  if (phase_ == Phase::kAbort) {
    decision.state = MissionState::kAbort;
    decision.reason = final_reason_;
    setClimb(decision);
    return;
  }
  if (fault_frames_ > params_.fault_abort_frames) {
    finish(PhaseEvent::kAbort, "inputs faulty for " + std::to_string(fault_frames_) + " frames: " + fault, decision);
    return;
  }
  const bool low_or_descending = phase_ == Phase::kDescend || phase_ == Phase::kClimbBack ||
                                 (std::isfinite(altitude_m) && altitude_m < params_.safe_altitude_m);
  const bool climb = low_or_descending && !(std::isfinite(altitude_m) && altitude_m >= params_.safe_altitude_m);
  // Whatever happens next, the clearance must be confirmed again before any descent.
  if (phase_ == Phase::kDescend || phase_ == Phase::kClimbBack) {
    go(PhaseEvent::kInputFault);
    wait_start_s_ = now_s_;
  }
  clear_count_ = 0;
  if (climb) {
    decision.state = MissionState::kClimb;
    decision.reason = "fail-safe climb: " + fault;
    decision.setpoint = {};
    decision.setpoint.mode = SetpointMode::kVelocity;
    decision.setpoint.velocity_mps = {0.0, 0.0, params_.climb_speed_mps};
    if (have_hold_point_)
      decision.setpoint.position_m = {hold_point_m_.x, hold_point_m_.y, params_.safe_altitude_m};
  } else {
    decision.state = MissionState::kHold;
    decision.reason = "fail-safe hold: " + fault;
    decision.setpoint = {};
    if (have_hold_point_) {
      decision.setpoint.mode = SetpointMode::kPosition;
      decision.setpoint.position_m = hold_point_m_;
    } else {
      decision.setpoint.mode = SetpointMode::kVelocity;  // zero velocity: stop where we are
    }
  }
  fillTarget(decision);
}

// ---------------------------------------------------------------------------------------------
// The landing spot

double MissionController::landingRadiusM() const {
  return std::min(0.5 * target_.diameter_m, params_.landing_radius_max_m);
}

Vec2 MissionController::landingSpotM() const {
  return {target_.center_ground_m.x + lane_offset_m_.x + steer_offset_m_.x,
          target_.center_ground_m.y + lane_offset_m_.y + steer_offset_m_.y};
}

void MissionController::chooseLaneOffset() {
  if (params_.lane_offset_max_m <= 0.0) return;
  // The protected landing disc stays inside the zone.
  const double room_m = std::max(0.0, 0.5 * target_.diameter_m - landingRadiusM());
  lane_offset_m_ = laneClearOffset(target_.center_ground_m, std::min(params_.lane_offset_max_m, room_m),
                                   lane_map_.lanes(),
                                   lane_offset_m_);
}

ClearanceQuery MissionController::makeQuery(bool descending) const {
  ClearanceQuery query;
  query.time_s = now_s_;
  query.drone_m = drone_m_;
  query.altitude_m = altitude_m_;
  query.landing_point_m = landingSpotM();
  query.zone_radius_m = landingRadiusM();
  query.descending = descending;
  query.tracks = &track_memory_.tracks();
  return query;
}

// ---------------------------------------------------------------------------------------------
// Setpoints

void MissionController::setHover(Decision& decision, Vec2 xy, double z_m) const {
  decision.setpoint = {};
  decision.setpoint.mode = SetpointMode::kPosition;
  decision.setpoint.position_m = {xy.x, xy.y, z_m};
}

void MissionController::setMove(Decision& decision, Vec2 target_xy, double z_m, double speed_mps) const {
  decision.setpoint = {};
  decision.setpoint.mode = SetpointMode::kVelocity;
  decision.setpoint.position_m = {target_xy.x, target_xy.y, z_m};
  const Vec2 error{target_xy.x - drone_m_.x, target_xy.y - drone_m_.y};
  const Vec2 v = clampLength({error.x * params_.position_gain_per_s, error.y * params_.position_gain_per_s}, speed_mps);
  const double vz = std::clamp((z_m - altitude_m_) * params_.position_gain_per_s, -params_.drone.descent_speed_mps,
                               params_.climb_speed_mps);
  decision.setpoint.velocity_mps = {v.x, v.y, vz};
}

void MissionController::setDescend(Decision& decision, Vec2 target_xy) const {
  setMove(decision, target_xy, 0.0, params_.slow_speed_mps);
  decision.setpoint.velocity_mps.z = altitude_m_ < params_.flare_altitude_m ? -params_.touchdown_speed_mps
                                                                          : -params_.drone.descent_speed_mps;
}

void MissionController::setClimb(Decision& decision) const {
  decision.setpoint = {};
  decision.setpoint.mode = SetpointMode::kVelocity;
  const double goal_m = std::max(relocate_altitude_m_, params_.safe_altitude_m);
  decision.setpoint.position_m = {drone_m_.x, drone_m_.y, goal_m};
  decision.setpoint.velocity_mps = {0.0, 0.0, altitude_m_ < goal_m ? params_.climb_speed_mps : 0.0};
}

void MissionController::fillTarget(Decision& decision) const {
  decision.has_target = has_target_;
  if (has_target_) {
    decision.target = target_;
    decision.target.center_ground_m = landingSpotM();
  } else {
    decision.target = {};
  }
}

// ---------------------------------------------------------------------------------------------
// The state machine

void MissionController::decide(const DecisionInputs& inputs, Decision& decision) {
  decision = {};
  const std::string fault = checkInputs(inputs);
  if (!fault.empty()) {
    handleFault(inputs, fault, decision);
    return;
  }
  const Frame& frame = *inputs.frame;
  dt_s_ = have_last_time_ ? frame.time_s - last_time_s_ : 0.0;
  last_time_s_ = frame.time_s;
  have_last_time_ = true;
  now_s_ = frame.time_s;
  fault_frames_ = 0;
  if (frame.rangefinder_altitude_m) rangefinder_high_m_ = std::max(rangefinder_high_m_, frame.vehicle.position_m.z);
  have_hold_point_ = false;
  drone_m_ = {frame.vehicle.position_m.x, frame.vehicle.position_m.y};
  drone_velocity_mps_ = {frame.vehicle.velocity_mps.x, frame.vehicle.velocity_mps.y};
  altitude_m_ = frame.altitudeM();
  if (!started_) {
    started_ = true;
    start_time_s_ = frame.time_s;
    cruise_altitude_m_ = params_.approach_altitude_m > 0.0 ? params_.approach_altitude_m : altitude_m_;
    relocate_altitude_m_ = params_.relocate_altitude_m && *params_.relocate_altitude_m > 0.0 ? *params_.relocate_altitude_m : altitude_m_;
  }
  track_memory_.update(inputs.tracks, now_s_, params_);
  lane_map_.update(inputs.tracks, now_s_, params_);
  const ZoneList& zones = *inputs.zones;

  if (phase_ == Phase::kLanded || phase_ == Phase::kAbort) {
    decision.state = toMissionState(phase_);
    decision.reason = final_reason_;
    if (phase_ == Phase::kLanded) {
      setHover(decision, final_position_m_, 0.0);
    } else {
      setClimb(decision);
    }
    fillTarget(decision);
    return;
  }
  if (now_s_ - start_time_s_ > params_.mission_timeout_s) {
    finish(PhaseEvent::kAbort, fmt("mission timeout after %.0f s", params_.mission_timeout_s), decision);
    return;
  }

  state_override_ = false;
  switch (phase_) {
    case Phase::kSearch: stepSearch(zones, decision); break;
    case Phase::kSelect: stepSelect(zones, decision); break;
    case Phase::kApproach:
    case Phase::kWait: stepApproachOrWait(zones, decision); break;
    case Phase::kDescend: stepDescend(inputs, zones, decision); break;
    case Phase::kClimbBack: stepClimbBack(decision); break;
    case Phase::kRelocate: stepRelocate(decision); break;
    case Phase::kLanded:
    case Phase::kAbort: break;
  }
  if (!state_override_) decision.state = toMissionState(phase_);
  fillTarget(decision);
}

void MissionController::stepSearch(const ZoneList& zones, Decision& decision) {
  if (const LandingZone* best = zone_selector_.best(zones, drone_m_, track_memory_.tracks(), params_)) {
    zone_selector_.startCandidate(*best);
    go(PhaseEvent::kZoneFound);
    setHover(decision, drone_m_, cruise_altitude_m_);
    decision.reason = "select: zone " + std::to_string(best->id) +
                      fmt(" at (%.1f, %.1f) m, %.1f m^2, score %.2f", best->center_ground_m.x,
                          best->center_ground_m.y, best->area_m2, zoneScore(*best, drone_m_, &track_memory_.tracks(), params_)) +
                      ", confirming";
    search_origin_set_ = false;
    return;
  }
  // Square spiral around where the search started: legs L, L, 2L, 2L, 3L, ...
  if (!search_origin_set_) {
    search_origin_m_ = drone_m_;
    search_origin_set_ = true;
    search_leg_ = 0;
  }
  static constexpr double kDirX[] = {1.0, 0.0, -1.0, 0.0};
  static constexpr double kDirY[] = {0.0, 1.0, 0.0, -1.0};
  Vec2 waypoint = search_origin_m_;
  for (int leg = 0; leg <= search_leg_; ++leg) {
    const double length_m = params_.search_leg_m * (leg / 2 + 1);
    waypoint.x += kDirX[leg % 4] * length_m;
    waypoint.y += kDirY[leg % 4] * length_m;
  }
  if (distanceM(waypoint, drone_m_) < params_.arrive_tolerance_m * 2.0) ++search_leg_;
  setMove(decision, waypoint, cruise_altitude_m_, params_.search_speed_mps);
  decision.reason = "search: no zone of at least " + fmt("%.1f m^2", params_.min_zone_area_m2) +
                    " in view, spiral leg " + std::to_string(search_leg_);
}

void MissionController::stepSelect(const ZoneList& zones, Decision& decision) {
  const ZoneSelector::Confirmation confirmation = zone_selector_.confirm(zones, params_);
  setHover(decision, drone_m_, cruise_altitude_m_);
  if (confirmation == ZoneSelector::Confirmation::kLost) {
    go(PhaseEvent::kCandidateLost);
    decision.reason = "search: candidate zone lost while confirming";
    return;
  }
  const LandingZone& candidate = zone_selector_.candidate();
  if (confirmation == ZoneSelector::Confirmation::kConfirmed) {
    target_ = candidate;
    target_area_m2_ = candidate.area_m2;
    has_target_ = true;
    steer_offset_m_ = lane_offset_m_ = {};
    clear_count_ = below_count_ = 0;
    zone_seen_s_ = now_s_;
    look_done_ = false;
    look_start_s_ = -1.0;
    if (rule_) rule_->resetZone();
    go(PhaseEvent::kZoneConfirmed);
    decision.reason = "approach: zone " + std::to_string(target_.id) +
                      fmt(" confirmed at (%.1f, %.1f) m, %.1f m^2", target_.center_ground_m.x,
                          target_.center_ground_m.y, target_.area_m2);
    return;
  }
  decision.reason = "select: zone " + std::to_string(candidate.id) + " seen " +
                    std::to_string(zone_selector_.confirmCount()) + " of " + std::to_string(params_.confirm_frames) +
                    " frames";
}

void MissionController::stepApproachOrWait(const ZoneList& zones, Decision& decision) {
  // A moving object crossing the zone also breaks the detector's free circle: while the rule is
  // waiting for objects, a missing zone is expected and max_wait_s bounds the wait instead.
  if (altitude_m_ >= params_.zone_check_min_altitude_m && phase_ == Phase::kApproach) {
    if (coveringZone(zones, landingSpotM(), params_)) {
      zone_seen_s_ = now_s_;
    } else if (now_s_ - zone_seen_s_ > params_.zone_lost_s) {
      startRelocate(fmt("zone no longer valid (no detected zone covers the spot for %.1f s)", now_s_ - zone_seen_s_),
                    decision);
      return;
    }
  } else {
    zone_seen_s_ = now_s_;
  }
  const ClearanceVerdict verdict = rule_->check(makeQuery(false));
  last_verdict_ = verdict.reason;
  if (verdict.give_up) {
    if (params_.give_up_aborts)
      finish(PhaseEvent::kAbort, verdict.reason, decision);
    else
      startRelocate(verdict.reason, decision);
    return;
  }
  if (verdict.clear) {
    ++clear_count_;
  } else {
    clear_count_ = 0;
    if (phase_ != Phase::kWait) wait_start_s_ = now_s_;
    go(PhaseEvent::kNotClear);
  }
  if (phase_ == Phase::kWait && clear_count_ >= params_.clear_confirm_frames) go(PhaseEvent::kClearAgain);
  if (phase_ == Phase::kWait && now_s_ - wait_start_s_ > params_.max_wait_s) {
    startRelocate(fmt("waited %.0f s for the zone to clear: ", now_s_ - wait_start_s_) + verdict.reason, decision);
    return;
  }
  chooseLaneOffset();
  const Vec2 spot = landingSpotM();
  const double error_m = distanceM(spot, drone_m_);
  const double speed_mps = std::hypot(drone_velocity_mps_.x, drone_velocity_mps_.y);
  const bool above = error_m <= params_.arrive_tolerance_m && speed_mps <= params_.arrive_speed_mps;
  if (phase_ == Phase::kApproach && above && clear_count_ >= params_.clear_confirm_frames) {
    go(PhaseEvent::kArrivedClear);
    below_count_ = 0;
    setDescend(decision, spot);
    decision.reason = "descend: above zone " + std::to_string(target_.id) + ", " + verdict.reason;
    return;
  }
  if (phase_ == Phase::kWait) {
    if (above)
      setHover(decision, spot, altitude_m_ < cruise_altitude_m_ ? altitude_m_ : cruise_altitude_m_);
    else
      setMove(decision, spot, altitude_m_, params_.slow_speed_mps);
    decision.reason = fmt("wait %.1f s: ", now_s_ - wait_start_s_) + verdict.reason;
  } else {
    setMove(decision, spot, altitude_m_ < cruise_altitude_m_ ? altitude_m_ : cruise_altitude_m_,
            params_.drone.cruise_speed_mps);
    decision.reason = "approach: zone " + std::to_string(target_.id) + fmt(" %.1f m away, ", error_m) + verdict.reason;
  }
}

void MissionController::trackClosestApproach() {
  for (const Track& track : track_memory_.tracks()) {
    const double rim_m = distanceM(track.center_ground_m, drone_m_) - track.radius_m;
    closest_track_m_ = std::min(closest_track_m_, std::max(0.0, rim_m));
  }
}

void MissionController::stepDescend(const DecisionInputs& inputs, const ZoneList& zones, Decision& decision) {
  trackClosestApproach();
  const Vec2 spot = landingSpotM();
  if (altitude_m_ <= params_.touchdown_altitude_m) {
    final_position_m_ = drone_m_;
    finish(PhaseEvent::kTouchdown, "", decision);
    return;
  }
  if (altitude_m_ >= params_.zone_check_min_altitude_m) {
    if (coveringZone(zones, landingSpotM(), params_)) {
      zone_seen_s_ = now_s_;
    } else if (now_s_ - zone_seen_s_ > params_.zone_lost_s) {
      startRelocate(fmt("zone no longer valid during descent (no detected zone covers the spot for %.1f s)",
                        now_s_ - zone_seen_s_),
                    decision);
      return;
    }
  } else {
    zone_seen_s_ = now_s_;
  }
  const OccupancyResult* occupancy = inputs.occupancy;
  const bool occupancy_ok = occupancy && occupancy->valid;
  const bool look_below = altitude_m_ <= params_.below_check_max_altitude_m;
  if (occupancy_ok && look_below && occupancy->below == CellState::kOccupied) {
    if (++below_count_ >= params_.relocate_confirm_frames) {
      startRelocate(fmt("spot failed: something below the drone (range finder vs camera disagreement %.2f m) ",
                        occupancy->rangefinder_disagreement_m) + occupancy->reason,
                    decision);
      return;
    }
  } else if (occupancy_ok) {
    below_count_ = 0;
  }
  const ClearanceVerdict verdict = rule_->check(makeQuery(true));
  last_verdict_ = verdict.reason;
  if (verdict.give_up) {
    if (params_.give_up_aborts)
      finish(PhaseEvent::kAbort, verdict.reason, decision);
    else
      startRelocate(verdict.reason, decision);
    return;
  }
  if (!verdict.clear) {
    clear_count_ = 0;
    wait_start_s_ = now_s_;
    if (verdict.climb && altitude_m_ < params_.conflict_climb_altitude_m) {
      go(PhaseEvent::kConflictLow);
      setMove(decision, spot, std::max(params_.conflict_climb_altitude_m, altitude_m_), params_.slow_speed_mps);
      decision.setpoint.velocity_mps.z = params_.climb_speed_mps;
      decision.reason = "climb: conflict during descent, " + verdict.reason;
    } else {
      go(PhaseEvent::kDescentPaused);
      setHover(decision, spot, altitude_m_);
      decision.reason = "wait: descent paused, " + verdict.reason;
    }
    return;
  }
  // Pause the descent without the cross-check (never land blind): occupancy missing or invalid, or
  // "unknown" below (range finder dropped out, too few valid depth pixels, unmapped column), which
  // is never free.
  std::string hold_why;
  if (params_.require_occupancy && !occupancy_ok)
    hold_why = "occupancy " + std::string(occupancy ? "invalid: " + occupancy->reason : "missing");
  else if (occupancy_ok && look_below && occupancy->below == CellState::kUnknown)
    hold_why = "below the drone is unknown: " + occupancy->reason;
  if (!hold_why.empty()) {
    state_override_ = true;
    decision.state = MissionState::kHold;
    setHover(decision, spot, altitude_m_);
    decision.reason = "hold: descent paused, " + hold_why;
    return;
  }
  if (occupancy_ok && look_below && occupancy->steer_magnitude > 0.0 && finite2(occupancy->steer_direction_ground)) {
    const double step_m = std::clamp(occupancy->steer_magnitude, 0.0, 1.0) * params_.steer_gain_mps * dt_s_;
    Vec2 offset{steer_offset_m_.x + occupancy->steer_direction_ground.x * step_m,
                steer_offset_m_.y + occupancy->steer_direction_ground.y * step_m};
    const double room_m = std::max(0.0, 0.5 * target_.diameter_m - params_.vehicle_radius_m);
    steer_offset_m_ = clampLength(offset, std::min(params_.steer_max_offset_m, room_m));
  }
  if (!look_done_ && params_.look_hold_s > 0.0 && altitude_m_ <= params_.look_altitude_m) {
    if (look_start_s_ < 0.0) look_start_s_ = now_s_;
    if (now_s_ - look_start_s_ < params_.look_hold_s) {
      state_override_ = true;
      decision.state = MissionState::kWait;
      setHover(decision, spot, altitude_m_);
      decision.reason = fmt("descent paused: looking for moving objects at %.1f m for %.1f s, ", altitude_m_,
                            params_.look_hold_s) + verdict.reason;
      return;
    }
    look_done_ = true;
  }
  setDescend(decision, landingSpotM());
  decision.reason = fmt("descend: %.1f m above zone, ", altitude_m_) + verdict.reason +
                    (occupancy_ok && look_below ? std::string(", below ") + toString(occupancy->below) : std::string());
}

void MissionController::stepClimbBack(Decision& decision) {
  const Vec2 spot = landingSpotM();
  if (altitude_m_ >= params_.conflict_climb_altitude_m - 0.2) {
    go(PhaseEvent::kClimbedBack);
    setHover(decision, spot, altitude_m_);
    decision.reason = fmt("wait: climbed back to %.1f m, ", altitude_m_) + last_verdict_;
    return;
  }
  setMove(decision, spot, params_.conflict_climb_altitude_m, params_.slow_speed_mps);
  decision.setpoint.velocity_mps.z = params_.climb_speed_mps;
  decision.reason = fmt("climb: to %.1f m after a conflict, ", params_.conflict_climb_altitude_m) + last_verdict_;
}

void MissionController::startRelocate(const std::string& why, Decision& decision) {
  if (has_target_) zone_selector_.blacklist(target_.center_ground_m);
  has_target_ = false;
  steer_offset_m_ = lane_offset_m_ = {};
  if (++relocations_ > params_.max_relocations) {
    finish(PhaseEvent::kAbort, "too many relocations, last: " + why, decision);
    return;
  }
  go(PhaseEvent::kSpotFailed);
  setClimb(decision);
  decision.reason = "relocate " + std::to_string(relocations_) + ": " + why;
}

void MissionController::stepRelocate(Decision& decision) {
  const double goal_m = std::max(relocate_altitude_m_, params_.safe_altitude_m);
  if (altitude_m_ >= goal_m - 0.5) {
    go(PhaseEvent::kHighEnough);
    search_origin_set_ = false;
    cruise_altitude_m_ = altitude_m_;
    setHover(decision, drone_m_, altitude_m_);
    decision.reason = fmt("search: relocating at %.1f m", altitude_m_);
    return;
  }
  setClimb(decision);
  decision.reason = fmt("relocate: climbing to %.1f m to look for another zone", goal_m);
}

void MissionController::finish(PhaseEvent event, const std::string& why, Decision& decision) {
  go(event);
  state_override_ = true;
  if (phase_ == Phase::kLanded) {
    final_reason_ = resultLine(true, why);
    decision.state = MissionState::kLanded;
    setHover(decision, final_position_m_, 0.0);
  } else {
    final_position_m_ = drone_m_;
    final_reason_ = resultLine(false, why);
    decision.state = MissionState::kAbort;
    setClimb(decision);
  }
  decision.reason = final_reason_;
}

std::string MissionController::resultLine(bool landed, const std::string& why) const {
  const double elapsed_s = now_s_ - start_time_s_;
  std::string line;
  if (landed) {
    line = fmt("LANDED at (%.2f, %.2f) m after %.1f s", final_position_m_.x, final_position_m_.y, elapsed_s);
    line += fmt(", zone %.1f m^2", target_area_m2_);
  } else {
    line = fmt("NOT LANDED (abort) at (%.2f, %.2f, %.1f) m after %.1f s", drone_m_.x, drone_m_.y, altitude_m_, elapsed_s);
    line += has_target_ ? fmt(", zone %.1f m^2", target_area_m2_) : std::string(", no zone");
  }
  line += std::isfinite(closest_track_m_)
              ? fmt(", closest moving object during descent %.1f m (tracker)", closest_track_m_)
              : std::string(", no moving object seen during descent (tracker)");
  line += ", relocations " + std::to_string(relocations_);
  if (!why.empty()) line += ": " + why;
  return line;
}

}  // namespace safeland::decision
