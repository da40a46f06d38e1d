// Clearance rules on constructed scenes with answers worked out by hand.
#include <cmath>

#include <gtest/gtest.h>

#include "clearance_rules.hpp"

namespace safeland::decision {
namespace {

Track makeTrack(int id, Vec2 position_m, Vec2 velocity_mps, double radius_m = 0.0, double sigma_mps = 0.0) {
  Track t;
  t.id = id;
  t.center_ground_m = position_m;
  t.velocity_mps = velocity_mps;
  t.speed_mps = std::hypot(velocity_mps.x, velocity_mps.y);
  t.radius_m = radius_m;
  t.velocity_sigma_mps = sigma_mps;
  t.confirmed = true;
  t.age_frames = 10;
  return t;
}

/// Drone right above the landing point at the origin.
ClearanceQuery overZone(double altitude_m, double zone_radius_m, const TrackList* tracks, bool descending = false) {
  ClearanceQuery q;
  q.drone_m = {0.0, 0.0};
  q.altitude_m = altitude_m;
  q.landing_point_m = {0.0, 0.0};
  q.zone_radius_m = zone_radius_m;
  q.descending = descending;
  q.tracks = tracks;
  return q;
}

OccupancyIntervalParams exactIntervals() {
  OccupancyIntervalParams p;
  p.require_free_now = false;  // the predicted intervals alone
  p.safety_radius_m = 0.0;
  p.position_sigma_m = 0.0;
  p.min_velocity_sigma_mps = 0.0;
  p.sigma_k = 0.0;
  return p;
}

// ---------------------------------------------------------------------------------------- T_d

TEST(DroneArrival, HorizontalOverCruisePlusHeightOverDescent) {
  ClearanceQuery q = overZone(12.0, 2.0, nullptr);
  q.drone_m = {9.0, 12.0};  // 15 m away
  DroneModel model;
  model.cruise_speed_mps = 3.0;
  model.descent_speed_mps = 2.0;
  EXPECT_DOUBLE_EQ(droneArrivalTimeS(q, model), 15.0 / 3.0 + 12.0 / 2.0);
}

// ---------------------------------------------------------------------------------------- eta_gap

TEST(EtaGap, ObjectTimeEdgeAndCentre) {
  const Track t = makeTrack(1, {20.0, 0.0}, {-2.0, 0.0}, 0.5);
  // Edge: S = 20 - 2 (zone radius) - 0.5 (object radius) = 17.5 m at 2 m/s.
  EXPECT_DOUBLE_EQ(etaGapObjectTimeS(t, {0.0, 0.0}, 2.0, true), 8.75);
  // Centre: S = 20 m.
  EXPECT_DOUBLE_EQ(etaGapObjectTimeS(t, {0.0, 0.0}, 2.0, false), 10.0);
}

TEST(EtaGap, SpeedComponentTowardsTheZone) {
  // Moving diagonally: only the component along the line to the zone counts (-3 m/s of (-3, 4)).
  const Track t = makeTrack(1, {30.0, 0.0}, {-3.0, 4.0});
  EXPECT_DOUBLE_EQ(etaGapObjectTimeS(t, {0.0, 0.0}, 0.0, false), 10.0);
}

TEST(EtaGap, NotApproachingNeverArrives) {
  EXPECT_TRUE(std::isinf(etaGapObjectTimeS(makeTrack(1, {20, 0}, {2, 0}), {0, 0}, 2.0, true)));   // away
  EXPECT_TRUE(std::isinf(etaGapObjectTimeS(makeTrack(1, {20, 0}, {0, 0}), {0, 0}, 2.0, true)));   // still
  EXPECT_TRUE(std::isinf(etaGapObjectTimeS(makeTrack(1, {20, 0}, {0, 3}), {0, 0}, 2.0, true)));   // across
  EXPECT_TRUE(std::isinf(etaGapObjectTimeS(makeTrack(1, {20, 0}, {NAN, 0}), {0, 0}, 2.0, true))); // NaN
}

TEST(EtaGap, ObjectInsideTheZoneHasArrived) {
  EXPECT_DOUBLE_EQ(etaGapObjectTimeS(makeTrack(1, {1.0, 0.0}, {5.0, 0.0}), {0, 0}, 2.0, true), 0.0);
}

TEST(EtaGap, ArrivingWithTheDroneIsNotClear) {
  // T_d = 10 m / 1 m/s = 10 s; the object reaches the zone edge (2 m) from 22 m at 2 m/s: T_x = 10 s.
  TrackList tracks{makeTrack(7, {22.0, 0.0}, {-2.0, 0.0})};
  EtaGapRule rule({20.0, true}, DroneModel{3.0, 1.0});
  const ClearanceVerdict v = rule.check(overZone(10.0, 2.0, &tracks));
  EXPECT_FALSE(v.clear);
  EXPECT_EQ(v.blocking_track, 7);
  EXPECT_NE(v.reason.find("track 7"), std::string::npos) << v.reason;
}

TEST(EtaGap, MovingAwayIsClear) {
  TrackList tracks{makeTrack(7, {5.0, 0.0}, {2.0, 0.0})};
  EtaGapRule rule({20.0, true}, DroneModel{3.0, 1.0});
  EXPECT_TRUE(rule.check(overZone(10.0, 2.0, &tracks)).clear);
}

TEST(EtaGap, ClearanceThresholdIsStrict) {
  // T_d = 30 s, object arrives at 10 s: gap 20 s is not > 20 s; at 9 s the gap is 21 s.
  EtaGapRule rule({20.0, false}, DroneModel{3.0, 1.0});
  TrackList at10{makeTrack(1, {20.0, 0.0}, {-2.0, 0.0})};
  EXPECT_FALSE(rule.check(overZone(30.0, 2.0, &at10)).clear);
  TrackList at9{makeTrack(1, {18.0, 0.0}, {-2.0, 0.0})};
  EXPECT_TRUE(rule.check(overZone(30.0, 2.0, &at9)).clear);
}

TEST(EtaGap, AbsoluteValueQuirkClearsAnObjectThatIsStillThere) {
  // A slow object reaches the zone 25 s before the drone: |5 - 30| = 25 s > 20 s, so the paper's
  // rule clears the landing although the object is still crossing the zone when the drone lands.
  // S = 2.5 - 2 (zone) - 0.25 (object) = 0.25 m at 0.05 m/s: T_x = 5 s. T_d = 30 m / 1 m/s.
  TrackList tracks{makeTrack(3, {2.5, 0.0}, {-0.05, 0.0}, 0.25)};
  EtaGapRule eta({20.0, true}, DroneModel{3.0, 1.0});
  EXPECT_TRUE(eta.check(overZone(30.0, 2.0, &tracks)).clear);
  // Where it is at touchdown: 2.5 - 0.05 * 30 = 1.0 m from the centre, inside the 2 m zone.
  EXPECT_LT(std::fabs(2.5 - 0.05 * 30.0), 2.0);
  // The interval rule sees it: the object occupies the landing point over the whole horizon.
  OccupancyIntervalRule interval(OccupancyIntervalParams{}, DroneModel{3.0, 1.0});
  const ClearanceVerdict v = interval.check(overZone(30.0, 2.0, &tracks));
  EXPECT_FALSE(v.clear) << v.reason;
  EXPECT_EQ(v.blocking_track, 3);
}

// ---------------------------------------------------------------------------------------- intervals

TEST(OccupancyInterval, ExactPassThrough) {
  // From x = -10 at 1 m/s, disc radius 2 around the origin: inside for t in [8, 12].
  const auto iv = objectOccupancyIntervals({-10, 0}, {1, 0}, 2.0, 0.0, {0, 0}, exactIntervals());
  ASSERT_EQ(iv.size(), 1u);
  EXPECT_NEAR(iv[0].begin_s, 8.0, 1e-9);
  EXPECT_NEAR(iv[0].end_s, 12.0, 1e-9);
}

TEST(OccupancyInterval, MissesWhenPassingBeside) {
  // Straight line at y = 3 never comes within 2 m of the origin.
  EXPECT_TRUE(objectOccupancyIntervals({-10, 3}, {1, 0}, 2.0, 0.0, {0, 0}, exactIntervals()).empty());
  // Moving away from outside the disc.
  EXPECT_TRUE(objectOccupancyIntervals({5, 0}, {1, 0}, 2.0, 0.0, {0, 0}, exactIntervals()).empty());
}

TEST(OccupancyInterval, StillObjectInsideOccupiesTheWholeHorizon) {
  OccupancyIntervalParams p = exactIntervals();
  p.horizon_s = 50.0;
  const auto iv = objectOccupancyIntervals({1, 0}, {0, 0}, 2.0, 0.0, {0, 0}, p);
  ASSERT_EQ(iv.size(), 1u);
  EXPECT_DOUBLE_EQ(iv[0].begin_s, 0.0);
  EXPECT_DOUBLE_EQ(iv[0].end_s, 50.0);
}

TEST(OccupancyInterval, UncertaintyGrowsTheInterval) {
  // R(t) = 2 + 0.5 t: |t - 10| <= 2 + 0.5 t for t in [8 / 1.5, 24].
  OccupancyIntervalParams p = exactIntervals();
  p.sigma_k = 1.0;
  p.min_velocity_sigma_mps = 0.5;
  p.max_uncertainty_m = 100.0;
  auto iv = objectOccupancyIntervals({-10, 0}, {1, 0}, 2.0, 0.0, {0, 0}, p);
  ASSERT_EQ(iv.size(), 1u);
  EXPECT_NEAR(iv[0].begin_s, 8.0 / 1.5, 1e-9);
  EXPECT_NEAR(iv[0].end_s, 24.0, 1e-9);
  // Capped at 1 m (reached at t = 2 s): R = 3 from then on, inside for t in [7, 13].
  p.max_uncertainty_m = 1.0;
  iv = objectOccupancyIntervals({-10, 0}, {1, 0}, 2.0, 0.0, {0, 0}, p);
  ASSERT_EQ(iv.size(), 1u);
  EXPECT_NEAR(iv[0].begin_s, 7.0, 1e-9);
  EXPECT_NEAR(iv[0].end_s, 13.0, 1e-9);
  // The tracker's own sigma counts when it is larger than the floor.
  p.max_uncertainty_m = 100.0;
  p.min_velocity_sigma_mps = 0.0;
  iv = objectOccupancyIntervals({-10, 0}, {1, 0}, 2.0, 0.5, {0, 0}, p);
  ASSERT_EQ(iv.size(), 1u);
  EXPECT_NEAR(iv[0].begin_s, 8.0 / 1.5, 1e-9);
}

TEST(OccupancyInterval, DroneInterval) {
  // 10 m up over the point, 1 m/s: below 3 m from 7 s, touchdown at 10 s, dwell 2 s, margin 3 s.
  OccupancyIntervalParams p;
  const Interval d = droneOccupancyInterval(overZone(10.0, 2.0, nullptr), DroneModel{3.0, 1.0}, p);
  EXPECT_NEAR(d.begin_s, 4.0, 1e-12);
  EXPECT_NEAR(d.end_s, 15.0, 1e-12);
  // 6 m away adds 2 s of flight at 3 m/s.
  ClearanceQuery q = overZone(10.0, 2.0, nullptr);
  q.drone_m = {6.0, 0.0};
  const Interval d2 = droneOccupancyInterval(q, DroneModel{3.0, 1.0}, p);
  EXPECT_NEAR(d2.begin_s, 6.0, 1e-12);
  EXPECT_NEAR(d2.end_s, 17.0, 1e-12);
}

TEST(OccupancyInterval, ConflictDetection) {
  OccupancyIntervalParams p = exactIntervals();  // safety radius 0: the track radius is the disc
  OccupancyIntervalRule rule(p, DroneModel{3.0, 1.0});
  // Drone needs [4, 15] s. A 2 m object from x = -10 at 1 m/s occupies [8, 12]: conflict.
  TrackList same_time{makeTrack(4, {-10, 0}, {1, 0}, 2.0)};
  ClearanceVerdict v = rule.check(overZone(10.0, 2.0, &same_time));
  EXPECT_FALSE(v.clear);
  EXPECT_EQ(v.blocking_track, 4);
  // From x = -40 it occupies [38, 42]: disjoint, clear.
  TrackList later{makeTrack(4, {-40, 0}, {1, 0}, 2.0)};
  EXPECT_TRUE(rule.check(overZone(10.0, 2.0, &later)).clear);
  // From x = -4: occupies [2, 6]; overlaps [4, 15] by 2 s.
  TrackList early{makeTrack(4, {-4, 0}, {1, 0}, 2.0)};
  EXPECT_FALSE(rule.check(overZone(10.0, 2.0, &early)).clear);
  // From x = -3: occupies [1, 5]... still overlaps; from x = -1 (inside now): [0, 3], disjoint.
  TrackList leaving{makeTrack(4, {-1, 0}, {1, 0}, 2.0)};
  EXPECT_TRUE(rule.check(overZone(10.0, 2.0, &leaving)).clear);
  // An object moving away is clear.
  TrackList away{makeTrack(4, {5, 0}, {1, 0}, 2.0)};
  EXPECT_TRUE(rule.check(overZone(10.0, 2.0, &away)).clear);
}

TEST(OccupancyInterval, ConflictLowInTheDescentClimbs) {
  OccupancyIntervalParams p = exactIntervals();
  OccupancyIntervalRule rule(p, DroneModel{3.0, 1.0});
  // 2 m up and descending; an object 4 m away at 2 m/s arrives in about 1 s.
  TrackList tracks{makeTrack(9, {-4, 0}, {2, 0}, 0.5)};
  ClearanceVerdict v = rule.check(overZone(2.0, 2.0, &tracks, true));
  EXPECT_FALSE(v.clear);
  EXPECT_TRUE(v.climb);
  // The same object seen before the descent: wait, no climb.
  v = rule.check(overZone(2.0, 2.0, &tracks, false));
  EXPECT_FALSE(v.clear);
  EXPECT_FALSE(v.climb);
}

// ---------------------------------------------------------------------------------------- reactive

TEST(OccupancyInterval, RequireFreeNowBlocksAnObjectThatIsNearButLeaving) {
  // A walker 4 m from the landing point (inside 2 m disc + 2.5 m safety), walking away at 1.5 m/s:
  // its predicted interval ends long before the drone (20 m up) gets low, so the interval rule
  // clears it; with require_free_now it is blocked until it is out of the 4.5 m circle.
  OccupancyIntervalParams p;
  p.require_free_now = false;
  const TrackList near{makeTrack(3, {4.0, 0.0}, {1.5, 0.0}, 0.25, 0.1)};
  const TrackList gone{makeTrack(3, {4.8, 0.0}, {1.5, 0.0}, 0.25, 0.1)};
  OccupancyIntervalRule predict_only(p, DroneModel{});
  EXPECT_TRUE(predict_only.check(overZone(20.0, 2.0, &near)).clear);
  p.require_free_now = true;
  OccupancyIntervalRule both(p, DroneModel{});
  const ClearanceVerdict blocked = both.check(overZone(20.0, 2.0, &near));
  EXPECT_FALSE(blocked.clear);
  EXPECT_EQ(blocked.blocking_track, 3);
  EXPECT_NE(blocked.reason.find("not free now: track 3 at 3.8 m <= 4.5 m"), std::string::npos) << blocked.reason;
  EXPECT_FALSE(blocked.climb);  // high up: hold, not climb
  EXPECT_TRUE(both.check(overZone(1.0, 2.0, &near, true)).climb);  // low in the descent: climb
  EXPECT_TRUE(both.check(overZone(20.0, 2.0, &gone)).clear);  // rim 4.55 m > 4.5 m
}

TEST(Reactive, FreeWhenNoObjectWithinZonePlusSafety) {
  ReactiveRule rule({2.5, 30.0});
  // Zone radius 2 + safety 2.5 = 4.5 m; object rim at 5 - 0.3 = 4.7 m: free, whatever its speed.
  TrackList outside{makeTrack(1, {5.0, 0.0}, {-10.0, 0.0}, 0.3)};
  EXPECT_TRUE(rule.check(overZone(10.0, 2.0, &outside)).clear);
  // Rim at 4.6 - 0.3 = 4.3 m: not free.
  TrackList inside{makeTrack(1, {4.6, 0.0}, {10.0, 0.0}, 0.3)};
  const ClearanceVerdict v = rule.check(overZone(10.0, 2.0, &inside));
  EXPECT_FALSE(v.clear);
  EXPECT_FALSE(v.give_up);
}

TEST(Reactive, GivesUpAfterTheTimeout) {
  ReactiveRule rule({2.5, 30.0});
  TrackList inside{makeTrack(1, {0.0, 0.0}, {0.0, 0.0})};
  ClearanceQuery q = overZone(10.0, 2.0, &inside);
  bool gave_up = false;
  double gave_up_at_s = -1.0;
  for (int i = 0; i <= 40 && !gave_up; ++i) {
    q.time_s = i;
    gave_up = rule.check(q).give_up;
    if (gave_up) gave_up_at_s = q.time_s;
  }
  // Paused time counts from the first frame: 30 s reached at t = 30, exceeded at t = 31.
  EXPECT_DOUBLE_EQ(gave_up_at_s, 31.0);
  rule.resetZone();
  q.time_s = 50.0;
  EXPECT_FALSE(rule.check(q).give_up);
}

}  // namespace
}  // namespace safeland::decision
