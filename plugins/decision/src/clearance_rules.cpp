#include "clearance_rules.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

namespace safeland::decision {
namespace {

constexpr double kEps = 1e-9;

std::string fmt(const char* format, double a, double b = 0.0, double c = 0.0, double d = 0.0, double e = 0.0) {
  char buffer[256];
  std::snprintf(buffer, sizeof(buffer), format, a, b, c, d, e);
  return buffer;
}

std::string seconds(double t_s) {
  if (!std::isfinite(t_s)) return "never";
  return fmt("%.1f s", t_s);
}

/// {t in [lo, hi] : a t^2 + 2 b t + c <= 0}, appended to `out`.
void solveQuadraticLeq(double a, double b, double c, double lo, double hi, std::vector<Interval>& out) {
  if (hi < lo) return;
  auto push = [&](double from, double to) {
    from = std::max(from, lo);
    to = std::min(to, hi);
    if (to >= from) out.push_back({from, to});
  };
  if (std::fabs(a) < kEps) {
    if (std::fabs(b) < kEps) {
      if (c <= 0.0) push(lo, hi);
      return;
    }
    const double root = -c / (2.0 * b);
    if (b > 0.0)
      push(lo, root);
    else
      push(root, hi);
    return;
  }
  const double disc = b * b - a * c;
  if (a > 0.0) {
    if (disc < 0.0) return;
    const double s = std::sqrt(disc);
    push((-b - s) / a, (-b + s) / a);
    return;
  }
  // a < 0: the predicted disc grows faster than the object moves; f <= 0 outside the roots.
  if (disc < 0.0) {
    push(lo, hi);
    return;
  }
  const double s = std::sqrt(disc);
  double r1 = (-b - s) / a;
  double r2 = (-b + s) / a;
  if (r1 > r2) std::swap(r1, r2);
  push(lo, r1);
  push(r2, hi);
}

}  // namespace

double distanceM(Vec2 a, Vec2 b) { return std::hypot(a.x - b.x, a.y - b.y); }

double droneArrivalTimeS(const ClearanceQuery& query, const DroneModel& model) {
  const double horizontal_m = distanceM(query.drone_m, query.landing_point_m);
  return horizontal_m / model.cruise_speed_mps + std::max(0.0, query.altitude_m) / model.descent_speed_mps;
}

// ---------------------------------------------------------------------------------------------

double etaGapObjectTimeS(const Track& track, Vec2 zone_centre_m, double zone_radius_m, bool distance_to_edge) {
  const double dx = zone_centre_m.x - track.center_ground_m.x;
  const double dy = zone_centre_m.y - track.center_ground_m.y;
  const double centre_distance_m = std::hypot(dx, dy);
  const double s_m = distance_to_edge ? std::max(0.0, centre_distance_m - zone_radius_m - track.radius_m)
                                      : centre_distance_m;
  if (s_m <= 0.0) return 0.0;  // already there
  // V: speed component along the line from the object to the zone centre.
  const double v_mps = (track.velocity_mps.x * dx + track.velocity_mps.y * dy) / centre_distance_m;
  if (!(v_mps > kEps)) return kInf;  // not approaching (or NaN): never arrives
  return s_m / v_mps;
}

ClearanceVerdict EtaGapRule::check(const ClearanceQuery& query) {
  ClearanceVerdict verdict;
  const double t_d = droneArrivalTimeS(query, model_);
  double worst_gap = kInf;
  double worst_tx = kInf;
  int approaching = 0;
  if (query.tracks) {
    for (const Track& track : *query.tracks) {
      const double t_x =
          etaGapObjectTimeS(track, query.landing_point_m, query.zone_radius_m, params_.distance_to_edge);
      if (!std::isfinite(t_x)) continue;
      ++approaching;
      const double gap = std::fabs(t_x - t_d);
      if (gap < worst_gap) {
        worst_gap = gap;
        worst_tx = t_x;
        verdict.blocking_track = track.id;
      }
    }
  }
  if (worst_gap > params_.clearance_s) {
    verdict.clear = true;
    verdict.blocking_track = -1;
    verdict.reason = "eta_gap clear: T_d " + seconds(t_d) + ", " + std::to_string(approaching) +
                     " approaching object(s)" +
                     (approaching ? ", smallest |T_x - T_d| " + seconds(worst_gap) : std::string()) +
                     fmt(" > %.1f s", params_.clearance_s);
    return verdict;
  }
  verdict.clear = false;
  verdict.reason = "eta_gap wait: track " + std::to_string(verdict.blocking_track) + " T_x " + seconds(worst_tx) +
                   ", T_d " + seconds(t_d) + ", |T_x - T_d| " + seconds(worst_gap) +
                   fmt(" <= %.1f s", params_.clearance_s);
  return verdict;
}

// ---------------------------------------------------------------------------------------------

std::vector<Interval> objectOccupancyIntervals(Vec2 object_m, Vec2 velocity_mps, double base_radius_m,
                                               double velocity_sigma_mps, Vec2 point_m,
                                               const OccupancyIntervalParams& params) {
  std::vector<Interval> raw;
  const double dx = object_m.x - point_m.x;
  const double dy = object_m.y - point_m.y;
  const double vx = velocity_mps.x;
  const double vy = velocity_mps.y;
  const double dd = dx * dx + dy * dy;
  const double dv = dx * vx + dy * vy;
  const double vv = vx * vx + vy * vy;
  const double k = params.sigma_k;
  const double sigma_v = std::max(velocity_sigma_mps, params.min_velocity_sigma_mps);
  const double u0 = std::min(k * params.position_sigma_m, params.max_uncertainty_m);
  const double g = k * sigma_v;  // growth of the disc radius, m/s
  double t_cap = 0.0;            // when the uncertainty reaches its cap
  if (g > kEps && params.max_uncertainty_m > u0) t_cap = std::min((params.max_uncertainty_m - u0) / g, params.horizon_s);
  // Phase 1: R(t) = ra + g t, both sides of |d + v t| <= R(t) are non-negative, so square them.
  const double ra = base_radius_m + u0;
  if (t_cap > 0.0) solveQuadraticLeq(vv - g * g, dv - ra * g, dd - ra * ra, 0.0, t_cap, raw);
  // Phase 2: constant radius.
  const double rc = base_radius_m + (t_cap > 0.0 ? params.max_uncertainty_m : u0);
  solveQuadraticLeq(vv, dv, dd - rc * rc, t_cap, params.horizon_s, raw);
  // Merge touching pieces (the phases meet at t_cap).
  std::sort(raw.begin(), raw.end(), [](const Interval& a, const Interval& b) { return a.begin_s < b.begin_s; });
  std::vector<Interval> merged;
  for (const Interval& piece : raw) {
    if (!merged.empty() && piece.begin_s <= merged.back().end_s + 1e-6)
      merged.back().end_s = std::max(merged.back().end_s, piece.end_s);
    else
      merged.push_back(piece);
  }
  return merged;
}

Interval droneOccupancyInterval(const ClearanceQuery& query, const DroneModel& model,
                                const OccupancyIntervalParams& params) {
  const double t_h = distanceM(query.drone_m, query.landing_point_m) / model.cruise_speed_mps;
  const double altitude_m = std::max(0.0, query.altitude_m);
  const double t_danger = t_h + std::max(0.0, altitude_m - params.danger_altitude_m) / model.descent_speed_mps;
  const double t_touchdown = t_h + altitude_m / model.descent_speed_mps;
  return {std::max(0.0, t_danger - params.margin_s), t_touchdown + params.touchdown_dwell_s + params.margin_s};
}

bool overlaps(const Interval& a, const Interval& b) { return a.begin_s <= b.end_s && b.begin_s <= a.end_s; }

namespace {

/// The track whose rim is nearest the landing point now, and that distance (+inf, -1 without tracks).
std::pair<double, int> closestRimNow(const ClearanceQuery& query) {
  std::pair<double, int> closest{kInf, -1};
  if (!query.tracks) return closest;
  for (const Track& track : *query.tracks) {
    const double rim_m = distanceM(track.center_ground_m, query.landing_point_m) - track.radius_m;
    if (rim_m < closest.first) closest = {rim_m, track.id};
  }
  return closest;
}

}  // namespace

ClearanceVerdict OccupancyIntervalRule::check(const ClearanceQuery& query) {
  ClearanceVerdict verdict;
  if (params_.require_free_now) {
    const double limit_m = query.zone_radius_m + params_.safety_radius_m;
    const auto [rim_m, id] = closestRimNow(query);
    if (rim_m <= limit_m) {
      verdict.clear = false;
      verdict.climb = query.descending && query.altitude_m < params_.danger_altitude_m + 1.0;
      verdict.blocking_track = id;
      verdict.reason = "occupancy_interval not free now: track " + std::to_string(id) +
                       fmt(" at %.1f m <= %.1f m (landing disc + safety radius)", rim_m, limit_m);
      return verdict;
    }
  }
  const Interval drone = droneOccupancyInterval(query, model_, params_);
  double first_conflict_s = kInf;
  Interval conflict{};
  int considered = 0;
  if (query.tracks) {
    for (const Track& track : *query.tracks) {
      ++considered;
      const auto occupied = objectOccupancyIntervals(track.center_ground_m, track.velocity_mps,
                                                     track.radius_m + params_.safety_radius_m,
                                                     track.velocity_sigma_mps, query.landing_point_m, params_);
      for (const Interval& piece : occupied) {
        if (!overlaps(piece, drone)) continue;
        const double start_s = std::max(piece.begin_s, drone.begin_s);
        if (start_s < first_conflict_s) {
          first_conflict_s = start_s;
          conflict = piece;
          verdict.blocking_track = track.id;
        }
      }
    }
  }
  const std::string drone_text = fmt("drone needs [%.1f, %.1f] s", drone.begin_s, drone.end_s);
  if (!std::isfinite(first_conflict_s)) {
    verdict.reason = "occupancy_interval clear: " + drone_text + ", no overlap with " + std::to_string(considered) +
                     " object(s)";
    return verdict;
  }
  verdict.clear = false;
  verdict.climb = query.descending && (query.altitude_m < params_.danger_altitude_m + 1.0 ||
                                       first_conflict_s < params_.climb_within_s);
  verdict.reason = "occupancy_interval conflict: track " + std::to_string(verdict.blocking_track) +
                   fmt(" occupies the landing point [%.1f, %.1f] s, ", conflict.begin_s, conflict.end_s) + drone_text;
  return verdict;
}

// ---------------------------------------------------------------------------------------------

ClearanceVerdict ReactiveRule::check(const ClearanceQuery& query) {
  ClearanceVerdict verdict;
  const double limit_m = query.zone_radius_m + params_.safety_radius_m;
  const auto [closest_m, closest_id] = closestRimNow(query);
  verdict.blocking_track = closest_id;
  const double dt_s = std::isfinite(last_time_s_) ? std::max(0.0, query.time_s - last_time_s_) : 0.0;
  last_time_s_ = query.time_s;
  if (closest_m > limit_m) {
    verdict.blocking_track = -1;
    verdict.reason = "reactive free: closest object " + (std::isfinite(closest_m) ? fmt("%.1f m", closest_m) : "none") +
                     fmt(" > %.1f m (zone radius + safety radius)", limit_m);
    return verdict;
  }
  paused_s_ += dt_s;
  verdict.clear = false;
  verdict.give_up = paused_s_ > params_.timeout_s;
  verdict.reason = "reactive " + std::string(verdict.give_up ? "timeout" : "pause") + ": track " +
                   std::to_string(verdict.blocking_track) +
                   fmt(" at %.1f m <= %.1f m, paused %.1f s of %.1f s", closest_m, limit_m, paused_s_, params_.timeout_s);
  return verdict;
}

}  // namespace safeland::decision
