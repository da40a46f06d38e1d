// The mission state machine on constructed inputs: a point-mass drone that follows the setpoints,
// zones and tracks given in ground metres, an occupancy result scripted per frame.
#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <stdexcept>

#include <gtest/gtest.h>

#include "mission.hpp"

namespace safeland::decision {
namespace {

constexpr double kDt = 0.1;  // 10 Hz

LandingZone makeZone(int id, Vec2 centre_m, double diameter_m) {
  LandingZone z;
  z.id = id;
  z.center_ground_m = centre_m;
  z.diameter_m = diameter_m;
  z.radius_px = 100;
  z.area_m2 = M_PI * diameter_m * diameter_m / 4.0;
  return z;
}

Track person(int id, Vec2 position_m, Vec2 velocity_mps) {
  Track t;
  t.id = id;
  t.center_ground_m = position_m;
  t.velocity_mps = velocity_mps;
  t.speed_mps = std::hypot(velocity_mps.x, velocity_mps.y);
  t.radius_m = 0.25;
  t.velocity_sigma_mps = 0.1;
  t.confirmed = true;
  t.age_frames = 20;
  return t;
}

/// Point mass that follows setpoints like the simulator (position: gain 1/s; velocity: as given).
struct MiniSim {
  Vec3 position_m{0.0, 0.0, 20.0};
  Vec3 velocity_mps;
  double time_s = 0.0;

  void step(const Setpoint& sp) {
    Vec3 v;
    if (sp.mode == SetpointMode::kPosition) {
      v = {sp.position_m.x - position_m.x, sp.position_m.y - position_m.y, sp.position_m.z - position_m.z};
    } else if (sp.mode == SetpointMode::kVelocity) {
      v = sp.velocity_mps;
    }
    const double h = std::hypot(v.x, v.y);
    if (h > 5.0) v = {v.x * 5.0 / h, v.y * 5.0 / h, v.z};
    v.z = std::clamp(v.z, -2.0, 2.0);
    velocity_mps = v;
    position_m.x += v.x * kDt;
    position_m.y += v.y * kDt;
    position_m.z = std::max(0.0, position_m.z + v.z * kDt);
    time_s += kDt;
  }

  Frame frame() const {
    Frame f;
    f.time_s = time_s;
    f.sequence = static_cast<std::int64_t>(std::lround(time_s / kDt));
    f.vehicle.valid = true;
    f.vehicle.position_m = position_m;
    f.vehicle.velocity_mps = velocity_mps;
    f.rangefinder_altitude_m = position_m.z;
    f.intrinsics.fx_px = f.intrinsics.fy_px = 500;
    f.intrinsics.width_px = 320;
    f.intrinsics.height_px = 180;
    return f;
  }
};

/// What the test feeds the mission on one frame.
struct World {
  ZoneList zones;
  TrackList tracks;
  OccupancyResult occupancy;
  std::string fault;
  bool null_zones = false;
  World() {
    occupancy.valid = true;
    occupancy.below = CellState::kFree;
    occupancy.reason = "test";
  }
};

struct Step {
  MissionState state;
  Vec3 position_m;
  std::string reason;
  Setpoint setpoint;
};

class MissionRun {
 public:
  MissionRun(std::unique_ptr<ClearanceRule> rule, MissionParams params = MissionParams{})
      : mission_(params, std::move(rule)) {}

  /// Run until landed/abort or `max_s`; `script` edits the world before each frame.
  void run(double max_s, const std::function<void(World&, const MiniSim&, int)>& script) {
    for (int i = 0; sim.time_s < max_s; ++i) {
      script(world, sim, i);
      stepOnce();
      if (steps.back().state == MissionState::kLanded || steps.back().state == MissionState::kAbort) break;
    }
  }

  void stepOnce() {
    Frame frame = sim.frame();
    if (edit_frame) edit_frame(frame);
    DecisionInputs in;
    in.frame = &frame;
    in.zones = world.null_zones ? nullptr : &world.zones;
    in.tracks = &world.tracks;
    in.occupancy = &world.occupancy;
    in.input_fault = world.fault;
    Decision d;
    mission_.decide(in, d);
    EXPECT_FALSE(d.reason.empty()) << "every decision has a reason";
    steps.push_back({d.state, sim.position_m, d.reason, d.setpoint});
    sim.step(d.setpoint);
  }

  bool visited(MissionState s) const {
    return std::any_of(steps.begin(), steps.end(), [s](const Step& x) { return x.state == s; });
  }
  const Step& last() const { return steps.back(); }

  MiniSim sim;
  World world;
  std::function<void(Frame&)> edit_frame;  ///< changes the sensors' report before each frame
  std::vector<Step> steps;
  MissionController mission_;
};

std::unique_ptr<ClearanceRule> interval() {
  return std::make_unique<OccupancyIntervalRule>(OccupancyIntervalParams{}, DroneModel{});
}
std::unique_ptr<ClearanceRule> reactive(double timeout_s = 30.0) {
  return std::make_unique<ReactiveRule>(ReactiveParams{2.5, timeout_s});
}
std::unique_ptr<ClearanceRule> etaGap() { return std::make_unique<EtaGapRule>(EtaGapParams{}, DroneModel{}); }

double horizontal(const Vec3& p, Vec2 q) { return std::hypot(p.x - q.x, p.y - q.y); }

// ------------------------------------------------------------------------------------------ score

TEST(ZoneScore, DocumentedFormula) {
  MissionParams p;  // weights 1, size_ref 10 m, distance_ref 30 m, clearance_ref 10 m
  const LandingZone big = makeZone(1, {10, 0}, 10.0);
  const LandingZone small = makeZone(2, {5, 0}, 4.0);
  EXPECT_NEAR(zoneScore(big, {0, 0}, nullptr, p), 1.0 - 10.0 / 30.0 + 1.0, 1e-12);
  EXPECT_NEAR(zoneScore(small, {0, 0}, nullptr, p), 0.4 - 5.0 / 30.0 + 1.0, 1e-12);
  // A person whose rim is 1 m from the big zone's edge: clearance term 0.1.
  TrackList tracks{person(1, {10.0 + 5.0 + 1.25, 0.0}, {0, 0})};
  EXPECT_NEAR(zoneScore(big, {0, 0}, &tracks, p), 1.0 - 10.0 / 30.0 + 0.1, 1e-12);
}

// ------------------------------------------------------------------------------------------ missions

TEST(Mission, LandsOnTheZone) {
  MissionRun run(interval());
  run.world.zones = {makeZone(3, {10, 5}, 8.0)};
  double first_descend_offset_m = -1.0;
  run.run(200.0, [&](World&, const MiniSim&, int) {});
  for (const Step& s : run.steps)
    if (s.state == MissionState::kDescend && first_descend_offset_m < 0) first_descend_offset_m = horizontal(s.position_m, {10, 5});
  ASSERT_EQ(run.last().state, MissionState::kLanded) << run.last().reason;
  EXPECT_TRUE(run.visited(MissionState::kSelect));
  EXPECT_TRUE(run.visited(MissionState::kApproach));
  // The descent starts above the zone (arrive tolerance 0.5 m) and ends on it.
  EXPECT_GE(first_descend_offset_m, 0.0);
  EXPECT_LE(first_descend_offset_m, 0.5);
  EXPECT_LE(horizontal(run.sim.position_m, {10, 5}), 0.5);
  EXPECT_EQ(run.last().reason.rfind("LANDED at", 0), 0u) << run.last().reason;
  EXPECT_NE(run.last().reason.find("zone 50.3 m^2"), std::string::npos) << run.last().reason;
  EXPECT_NE(run.last().reason.find("no moving object seen during descent"), std::string::npos);
  // Approach 11.2 m at <= 3 m/s, 20 m at 1.5 m/s, the 1.5 s look and the confirmation: about 25 s.
  EXPECT_GT(run.sim.time_s, 20.0 / 1.5 + 1.5);
  EXPECT_LT(run.sim.time_s, 60.0);
}

TEST(Mission, ChoosesTheBetterScoredZone) {
  MissionRun run(interval());
  run.world.zones = {makeZone(1, {4, 0}, 3.0), makeZone(2, {-12, 0}, 10.0)};
  run.run(200.0, [&](World&, const MiniSim&, int) {});
  ASSERT_EQ(run.last().state, MissionState::kLanded) << run.last().reason;
  // Scores: zone 1: 0.3 - 4/30 + 1 = 1.167; zone 2: 1 - 12/30 + 1 = 1.6.
  EXPECT_LE(horizontal(run.sim.position_m, {-12, 0}), 0.5);
}

TEST(Mission, SkipsZonesBelowTheMinimumArea) {
  MissionRun run(interval());
  run.world.zones = {makeZone(1, {4, 0}, 1.9)};  // 2.84 m^2 < 3 m^2
  run.run(20.0, [&](World&, const MiniSim&, int) {});
  EXPECT_FALSE(run.visited(MissionState::kSelect));
  EXPECT_EQ(run.last().state, MissionState::kSearch);
}

TEST(FailSafe, InputFaultNeverLands) {
  MissionRun run(interval());
  run.world.zones = {makeZone(3, {0, 0}, 8.0)};
  run.world.fault = "tracker: stage failed";
  run.run(30.0, [&](World&, const MiniSim&, int) {});
  for (const Step& s : run.steps) {
    ASSERT_FALSE(isLandingState(s.state)) << s.reason;
    ASSERT_TRUE(s.state == MissionState::kHold || s.state == MissionState::kClimb || s.state == MissionState::kAbort)
        << toString(s.state);
    ASSERT_NE(s.reason.find("tracker: stage failed"), std::string::npos) << s.reason;
  }
  EXPECT_GE(run.sim.position_m.z, 20.0 - 1e-9);  // never went down
}

TEST(FailSafe, FaultDuringDescentClimbsAndReconfirms) {
  MissionRun run(interval());
  run.world.zones = {makeZone(3, {0, 0}, 8.0)};
  int fault_from = -1;
  run.run(200.0, [&](World& w, const MiniSim& sim, int i) {
    if (fault_from < 0 && !run.steps.empty() && run.last().state == MissionState::kDescend && sim.position_m.z < 4.0)
      fault_from = i;
    w.fault = (fault_from >= 0 && i < fault_from + 5) ? "occupancy: depth image empty" : "";
  });
  ASSERT_GE(fault_from, 0);
  for (int i = fault_from; i < fault_from + 5; ++i) {
    EXPECT_EQ(run.steps[i].state, MissionState::kClimb) << run.steps[i].reason;
    EXPECT_GT(run.steps[i].setpoint.velocity_mps.z, 0.0);
    EXPECT_NE(run.steps[i].reason.find("depth image empty"), std::string::npos);
  }
  // After the fault clears, the clearance is confirmed again (3 frames) before descending.
  for (int i = fault_from + 5; i < fault_from + 7; ++i) EXPECT_NE(run.steps[i].state, MissionState::kDescend);
  EXPECT_EQ(run.last().state, MissionState::kLanded) << run.last().reason;
}

TEST(FailSafe, NanAltitudeHolds) {
  MissionRun run(interval());
  run.world.zones = {makeZone(3, {0, 0}, 8.0)};
  for (int i = 0; i < 20; ++i) run.stepOnce();
  // Range finder NaN.
  Frame f = run.sim.frame();
  f.rangefinder_altitude_m = std::numeric_limits<double>::quiet_NaN();
  DecisionInputs in{&f, &run.world.zones, &run.world.tracks, &run.world.occupancy, ""};
  Decision d;
  run.mission_.decide(in, d);
  EXPECT_FALSE(isLandingState(d.state));
  EXPECT_TRUE(d.state == MissionState::kHold || d.state == MissionState::kClimb);
  EXPECT_NE(d.reason.find("NaN"), std::string::npos) << d.reason;
  // No range finder and NaN vehicle height.
  f.time_s += kDt;
  f.rangefinder_altitude_m.reset();
  f.vehicle.position_m.z = std::numeric_limits<double>::quiet_NaN();
  run.mission_.decide(in, d);
  EXPECT_FALSE(isLandingState(d.state));
  EXPECT_NE(d.reason.find("not finite"), std::string::npos) << d.reason;
  // Invalid vehicle state.
  f.time_s += kDt;
  f.vehicle.position_m.z = 10.0;
  f.vehicle.valid = false;
  run.mission_.decide(in, d);
  EXPECT_FALSE(isLandingState(d.state));
  EXPECT_NE(d.reason.find("vehicle state invalid"), std::string::npos) << d.reason;
}

TEST(FailSafe, MissingInputsHold) {
  MissionRun run(interval());
  const Frame f = run.sim.frame();
  ZoneList zones{makeZone(1, {0, 0}, 8)};
  TrackList tracks;
  Decision d;
  run.mission_.decide(DecisionInputs{nullptr, &zones, &tracks, nullptr, ""}, d);
  EXPECT_EQ(d.state, MissionState::kHold);
  EXPECT_NE(d.reason.find("no frame input"), std::string::npos) << d.reason;
  run.mission_.decide(DecisionInputs{&f, nullptr, &tracks, nullptr, ""}, d);
  EXPECT_NE(d.reason.find("no zones input"), std::string::npos) << d.reason;
  run.mission_.decide(DecisionInputs{&f, &zones, nullptr, nullptr, ""}, d);
  EXPECT_NE(d.reason.find("no tracks input"), std::string::npos) << d.reason;
  EXPECT_FALSE(isLandingState(d.state));
}

TEST(FailSafe, TimeBackwardsAndGapsHold) {
  MissionRun run(interval());
  run.world.zones = {makeZone(3, {0, 0}, 8.0)};
  for (int i = 0; i < 10; ++i) run.stepOnce();
  Frame f = run.sim.frame();
  DecisionInputs in{&f, &run.world.zones, &run.world.tracks, &run.world.occupancy, ""};
  Decision d;
  f.time_s = run.sim.time_s - 0.5;
  run.mission_.decide(in, d);
  EXPECT_EQ(d.state, MissionState::kHold);
  EXPECT_NE(d.reason.find("time went backwards"), std::string::npos) << d.reason;
  f.time_s = run.sim.time_s - kDt;  // a repeat of the previous frame's time
  run.mission_.decide(in, d);
  EXPECT_EQ(d.state, MissionState::kHold);
  EXPECT_NE(d.reason.find("did not advance"), std::string::npos) << d.reason;
  f.time_s = run.sim.time_s + 2.0;
  run.mission_.decide(in, d);
  EXPECT_EQ(d.state, MissionState::kHold);
  EXPECT_NE(d.reason.find("gap in time of 2.10 s"), std::string::npos) << d.reason;
  f.time_s += kDt;  // and the next frame is normal again
  run.mission_.decide(in, d);
  EXPECT_NE(d.state, MissionState::kHold) << d.reason;
}

TEST(Descent, RangeFinderDisagreementRelocates) {
  MissionRun run(interval());
  const Vec2 a{0, 0}, b{-15, 0};
  run.world.zones = {makeZone(1, a, 10.0), makeZone(2, b, 6.0)};
  int relocate_step = -1;
  run.run(300.0, [&](World& w, const MiniSim& sim, int i) {
    // Something under the drone over zone 1 below 8 m: camera depth and range finder disagree.
    const bool over_a = horizontal(sim.position_m, a) < 2.0 && sim.position_m.z < 7.0;  // below the look
    w.occupancy.below = over_a ? CellState::kOccupied : CellState::kFree;
    w.occupancy.rangefinder_disagreement_m = over_a ? 1.2 : 0.0;
    if (relocate_step < 0 && !run.steps.empty() && run.last().state == MissionState::kRelocate) relocate_step = i - 1;
  });
  ASSERT_GE(relocate_step, 0);
  EXPECT_NE(run.steps[relocate_step].reason.find("something below"), std::string::npos) << run.steps[relocate_step].reason;
  EXPECT_NE(run.steps[relocate_step].reason.find("1.20 m"), std::string::npos) << run.steps[relocate_step].reason;
  // Two frames of "occupied" are tolerated, the third fails the spot.
  EXPECT_EQ(run.steps[relocate_step - 1].state, MissionState::kDescend);
  ASSERT_EQ(run.last().state, MissionState::kLanded) << run.last().reason;
  EXPECT_LE(horizontal(run.sim.position_m, b), 0.5);
  EXPECT_NE(run.last().reason.find("relocations 1"), std::string::npos) << run.last().reason;
}

TEST(Descent, UnknownBelowPausesTheDescentUntilKnownAgain) {
  MissionRun run(interval());
  run.world.zones = {makeZone(1, {0, 0}, 10.0)};
  double dropout_start_s = -1.0, altitude_at_dropout_m = -1.0, lowest_while_unknown_m = 1e9;
  run.run(300.0, [&](World& w, const MiniSim& sim, int) {
    // The range finder drops out for 5 s once the drone is below 6 m: "below" is unknown then.
    if (dropout_start_s < 0.0 && sim.position_m.z < 6.0) {
      dropout_start_s = sim.time_s;
      altitude_at_dropout_m = sim.position_m.z;
    }
    const bool dropout = dropout_start_s >= 0.0 && sim.time_s < dropout_start_s + 5.0;
    w.occupancy.below = dropout ? CellState::kUnknown : CellState::kFree;
    if (dropout) lowest_while_unknown_m = std::min(lowest_while_unknown_m, sim.position_m.z);
  });
  ASSERT_GT(altitude_at_dropout_m, 0.0) << "the drop-out never started";
  // While unknown the drone holds: it sinks at most what one frame's setpoint already commanded.
  EXPECT_GT(lowest_while_unknown_m, altitude_at_dropout_m - 0.2);
  const bool held = std::any_of(run.steps.begin(), run.steps.end(), [](const Step& s) {
    return s.state == MissionState::kHold && s.reason.find("below the drone is unknown") != std::string::npos;
  });
  EXPECT_TRUE(held);
  ASSERT_EQ(run.last().state, MissionState::kLanded) << "lands once the cross-check is back: " << run.last().reason;
}

TEST(Hysteresis, FlickeringZoneDoesNotFailTheApproach) {
  MissionRun run(interval());
  const LandingZone zone = makeZone(1, {20, 0}, 8.0);
  run.run(200.0, [&](World& w, const MiniSim&, int i) {
    const bool approaching = !run.steps.empty() && run.last().state != MissionState::kSearch &&
                             run.last().state != MissionState::kSelect;
    // Once the zone is chosen, the detector reports it on every other frame only.
    w.zones.clear();
    if (!approaching || i % 2 == 0) w.zones.push_back(zone);
  });
  EXPECT_FALSE(run.visited(MissionState::kRelocate));
  ASSERT_EQ(run.last().state, MissionState::kLanded) << run.last().reason;
  EXPECT_LE(horizontal(run.sim.position_m, {20, 0}), 0.5);
}

TEST(Hysteresis, ZoneLostForZoneLostSRelocates) {
  MissionRun run(interval());
  const LandingZone a = makeZone(1, {20, 0}, 8.0), b = makeZone(2, {-20, 0}, 6.0);
  int vanished_at = -1, relocated_at = -1;
  run.run(300.0, [&](World& w, const MiniSim&, int i) {
    if (vanished_at < 0 && !run.steps.empty() && run.last().state == MissionState::kApproach) vanished_at = i;
    if (relocated_at < 0 && !run.steps.empty() && run.last().state == MissionState::kRelocate) relocated_at = i - 1;
    w.zones = {b};
    if (vanished_at < 0) w.zones.push_back(a);  // zone 1 (better) disappears once the approach starts
  });
  ASSERT_GE(vanished_at, 0);
  ASSERT_GE(relocated_at, 0);
  // zone_lost_s = 3 s at 10 Hz after the last frame that saw it (vanished_at - 1): 30 frames later,
  // give or take one for the rounding of 30 x 0.1 s.
  EXPECT_GE(relocated_at - (vanished_at - 1), 29);
  EXPECT_LE(relocated_at - (vanished_at - 1), 31);
  ASSERT_EQ(run.last().state, MissionState::kLanded) << run.last().reason;
  EXPECT_LE(horizontal(run.sim.position_m, {-20, 0}), 0.5);
}

TEST(Hysteresis, FlickeringZoneIsNotConfirmed) {
  MissionRun run(interval());
  run.run(30.0, [&](World& w, const MiniSim&, int i) {
    w.zones.clear();
    if (i % 2 == 0) w.zones.push_back(makeZone(1, {5, 0}, 8.0));
  });
  EXPECT_FALSE(run.visited(MissionState::kApproach));
}

TEST(Hysteresis, FlickeringObjectDoesNotToggleTheDescent) {
  MissionRun run(reactive(1000.0));
  run.world.zones = {makeZone(1, {0, 0}, 8.0)};
  int flicker_from = -1;
  int flicker_to = -1;
  run.run(300.0, [&](World& w, const MiniSim& sim, int i) {
    if (flicker_from < 0 && !run.steps.empty() && run.last().state == MissionState::kDescend && sim.position_m.z < 15.0) {
      flicker_from = i;
      flicker_to = i + 100;
    }
    w.tracks.clear();
    // For 10 s a person is seen inside the zone on every other frame only.
    if (flicker_from >= 0 && i < flicker_to && i % 2 == 0) w.tracks.push_back(person(5, {1.0, 0.0}, {0, 0}));
  });
  ASSERT_GE(flicker_from, 0);
  int descend_during = 0;
  for (int i = flicker_from + 1; i < flicker_to; ++i) descend_during += run.steps[i].state == MissionState::kDescend;
  EXPECT_EQ(descend_during, 0);
  EXPECT_EQ(run.last().state, MissionState::kLanded) << run.last().reason;
}

TEST(Tracks, ALostTrackIsRememberedForTrackMemoryS) {
  // A person is seen inside the zone on one frame of the descent, then the tracker loses it.
  MissionParams p;
  p.track_memory_s = 3.0;
  MissionRun run(reactive(1000.0), p);
  run.world.zones = {makeZone(1, {0, 0}, 8.0)};
  int seen_at = -1;
  run.run(300.0, [&](World& w, const MiniSim& sim, int i) {
    if (seen_at < 0 && !run.steps.empty() && run.last().state == MissionState::kDescend && sim.position_m.z < 15.0) seen_at = i;
    w.tracks.clear();
    if (i == seen_at) w.tracks.push_back(person(5, {1.0, 0.0}, {0, 0}));
  });
  ASSERT_GE(seen_at, 0);
  // Remembered for 3 s (30 frames at 10 Hz): no descent during them.
  for (int i = seen_at; i < seen_at + 30; ++i) EXPECT_NE(run.steps[i].state, MissionState::kDescend) << i - seen_at;
  // Forgotten after 3 s, then 3 clear frames: descending again within 3.5 s.
  bool resumed = false;
  for (int i = seen_at + 30; i < seen_at + 35; ++i) resumed |= run.steps[i].state == MissionState::kDescend;
  EXPECT_TRUE(resumed);
  EXPECT_EQ(run.last().state, MissionState::kLanded) << run.last().reason;
}

TEST(Descent, IntervalRuleKeepsAWalkerOutOfTheSafetyRadius) {
  // A person walks at 1.4 m/s straight across the landing point while the drone comes down.
  MissionRun run(interval());
  const Vec2 zone{10, 0};
  run.world.zones = {makeZone(1, zone, 8.0)};
  Vec2 walker{-25.0, 0.0};
  const Vec2 v{1.4, 0.0};
  double closest_low_m = kInf;
  run.run(300.0, [&](World& w, const MiniSim& sim, int) {
    walker = {-25.0 + v.x * sim.time_s, 0.0};
    w.tracks = {person(8, walker, v)};
    if (sim.position_m.z < 3.0) closest_low_m = std::min(closest_low_m, horizontal(sim.position_m, walker) - 0.25);
  });
  ASSERT_EQ(run.last().state, MissionState::kLanded) << run.last().reason;
  EXPECT_TRUE(run.visited(MissionState::kWait));
  EXPECT_GE(closest_low_m, 2.5);  // safety radius
  EXPECT_NE(run.last().reason.find("closest moving object during descent"), std::string::npos);
}

// ------------------------------------------------------------------------------------------ lanes

Lane lane(Vec2 point_m, Vec2 direction, double radius_m = 0.25) { return {1, point_m, direction, radius_m, 0.0}; }

TEST(Lanes, ClearanceIsTheDistanceToTheLineMinusTheRadius) {
  const std::vector<Lane> lanes{lane({0, 0}, {1, 0}), lane({0, 5}, {0, 1}, 1.0)};
  // Behind the object's position counts too: it can come back along the line.
  EXPECT_NEAR(laneClearanceM({-20, 3}, lanes), 3.0 - 0.25, 1e-12);
  EXPECT_NEAR(laneClearanceM({1.5, 4}, lanes), 1.5 - 1.0, 1e-12);  // nearer the second lane (radius 1)
  EXPECT_EQ(laneClearanceM({1.5, 4}, {}), kInf);
}

TEST(Lanes, LandingPointMovesAwayFromALaneThroughTheZone) {
  const Vec2 centre{10, 0};
  // A walker's lane through the centre, along x: the best point is straight off the lane, as far
  // as allowed (4 m), and no further from the centre than needed.
  const Vec2 off = laneClearOffset(centre, 4.0, {lane({-3, 0}, {1, 0})}, {});
  EXPECT_NEAR(std::fabs(off.y), 4.0, 1e-9);
  EXPECT_NEAR(off.x, 0.0, 1e-9);
  // No lane, or no room: the centre.
  EXPECT_EQ(laneClearOffset(centre, 4.0, {}, {}).x, 0.0);
  EXPECT_EQ(laneClearOffset(centre, 0.0, {lane({-3, 0}, {1, 0})}, {}).y, 0.0);
  // Far enough already (6 m clearance counts as enough): stay at the centre.
  const Vec2 stay = laneClearOffset(centre, 4.0, {lane({0, 7}, {1, 0})}, {});
  EXPECT_EQ(stay.x, 0.0);
  EXPECT_EQ(stay.y, 0.0);
  // Two crossing lanes through the centre: the best point lies on a diagonal, 4 m out.
  const Vec2 both = laneClearOffset(centre, 4.0, {lane({0, 0}, {1, 0}), lane({10, -8}, {0, 1})}, {});
  EXPECT_NEAR(std::fabs(both.x), std::fabs(both.y), 0.5);
  EXPECT_NEAR(std::hypot(both.x, both.y), 4.0, 0.3);
  // Hysteresis: a current offset within 0.5 m of the best clearance is kept.
  const Vec2 kept = laneClearOffset(centre, 4.0, {lane({-3, 0}, {1, 0})}, {0.0, -3.6});
  EXPECT_EQ(kept.y, -3.6);
}

TEST(Lanes, MissionLandsBesideTheLaneAWalkerWasSeenOn) {
  // A walker crosses the zone centre along x and leaves; it will come back along the same line.
  MissionParams p;
  p.lane_offset_max_m = 4.0;
  MissionRun run(interval(), p);
  const Vec2 zone{10, 0};
  run.world.zones = {makeZone(1, zone, 16.0)};  // radius 8 m, landing disc 3 m: 5 m of room
  run.run(300.0, [&](World& w, const MiniSim& sim, int) {
    w.tracks.clear();
    if (sim.time_s < 3.0) w.tracks.push_back(person(4, {30.0 + 1.4 * sim.time_s, 0.0}, {1.4, 0.0}));
  });
  ASSERT_EQ(run.last().state, MissionState::kLanded) << run.last().reason;
  EXPECT_NEAR(std::fabs(run.sim.position_m.y), 4.0, 0.5);  // beside the lane, 4 m off it
  EXPECT_NEAR(run.sim.position_m.x, zone.x, 0.5);
  // Without it (lane_offset_max_m 0) it lands on the centre, on the lane.
  MissionParams off;
  off.lane_offset_max_m = 0.0;
  MissionRun plain(interval(), off);
  plain.world.zones = run.world.zones;
  plain.run(300.0, [&](World& w, const MiniSim& sim, int) {
    w.tracks.clear();
    if (sim.time_s < 3.0) w.tracks.push_back(person(4, {30.0 + 1.4 * sim.time_s, 0.0}, {1.4, 0.0}));
  });
  ASSERT_EQ(plain.last().state, MissionState::kLanded);
  EXPECT_LT(std::fabs(plain.sim.position_m.y), 0.5);
}

TEST(Descent, ReactiveTimeoutRelocates) {
  MissionRun run(reactive(10.0));
  // Zone 1 scores 1 - 0 + 0 (person inside) = 1.0, zone 2 0.6 - 25/30 + 1 = 0.77: zone 1 first.
  run.world.zones = {makeZone(1, {0, 0}, 10.0), makeZone(2, {-25, 0}, 6.0)};
  run.world.tracks = {person(4, {0.5, 0.5}, {0, 0})};  // stands in the better zone
  run.run(300.0, [&](World&, const MiniSim&, int) {});
  EXPECT_TRUE(run.visited(MissionState::kWait));
  EXPECT_TRUE(run.visited(MissionState::kRelocate));
  ASSERT_EQ(run.last().state, MissionState::kLanded) << run.last().reason;
  EXPECT_LE(horizontal(run.sim.position_m, {-25, 0}), 0.5);
}

TEST(Descent, EtaGapWaitsForAnObjectArrivingWithTheDrone) {
  // T_d from 20 m over the zone is 20 s; a car 60 m away at 3 m/s arrives at the edge in about 19 s.
  MissionRun run(etaGap());
  run.world.zones = {makeZone(1, {0, 0}, 8.0)};
  run.sim.position_m = {0, 0, 20};
  bool waited_while_coming = false;
  run.run(300.0, [&](World& w, const MiniSim& sim, int) {
    const Vec2 car{-60.0 + 3.0 * sim.time_s, 0.0};
    w.tracks = {person(2, car, {3.0, 0.0})};
    if (!run.steps.empty() && run.last().state == MissionState::kWait && car.x < 0.0) waited_while_coming = true;
  });
  EXPECT_TRUE(waited_while_coming);
  EXPECT_EQ(run.last().state, MissionState::kLanded) << run.last().reason;
}

TEST(Mission, AbortsAfterTheTimeout) {
  MissionParams p;
  p.mission_timeout_s = 15.0;
  MissionRun run(interval(), p);
  run.run(30.0, [&](World&, const MiniSim&, int) {});  // no zone at all
  ASSERT_EQ(run.last().state, MissionState::kAbort);
  EXPECT_EQ(run.last().reason.rfind("NOT LANDED (abort)", 0), 0u) << run.last().reason;
  EXPECT_NE(run.last().reason.find("mission timeout"), std::string::npos) << run.last().reason;
}

// A range finder that answered higher up and gives nothing now has failed: never a descent on such
// a frame. Above every height it answered at (out of range: 15 m here, the mission starts at 20 m)
// and below rangefinder_min_range_m (0.5 m; the sensor's minimum range, 0.4 m here) a missing
// reading is no fault, so a mission with such a sensor lands without a single fail-safe.
TEST(FailSafe, RangeFinderLostBelowAHeightItAnsweredAtIsAFaultOutOfItsRangeIsNot) {
  const std::string lost = "range finder gave no reading";
  for (bool drop_between_10_and_8_m : {false, true}) {
    SCOPED_TRACE(drop_between_10_and_8_m);
    MissionRun run(interval());
    run.world.zones = {makeZone(3, {6, 4}, 8.0)};
    int dropped = 0;
    run.edit_frame = [&](Frame& f) {
      const double z = f.vehicle.position_m.z;
      const bool in_range = z <= 15.0 && z >= 0.4;
      const bool drop = drop_between_10_and_8_m && z < 10.0 && z > 8.0 && dropped < 10;
      if (!in_range || drop) f.rangefinder_altitude_m.reset();
      if (in_range && drop) ++dropped;
    };
    run.run(300.0, [](World&, const MiniSim&, int) {});
    ASSERT_EQ(run.last().state, MissionState::kLanded) << run.last().reason;
    int faults = 0;
    for (const Step& s : run.steps) {
      if (s.reason.find(lost) == std::string::npos) continue;
      ++faults;
      EXPECT_FALSE(isLandingState(s.state)) << s.reason;
      EXPECT_LT(s.position_m.z, 10.0 + 1e-9) << s.reason;
    }
    EXPECT_EQ(faults, drop_between_10_and_8_m ? dropped : 0);
    if (drop_between_10_and_8_m) {
      EXPECT_GT(dropped, 0);
    }
  }
}

// The phase table: landed and abort are final, every other phase can abort, and a pair the table
// does not hold is a bug that throws rather than leaving the phase as it was.
TEST(MissionPhases, FinalPhasesHaveNoTransitionAndEveryActivePhaseCanAbort) {
  const Phase active[] = {Phase::kSearch,  Phase::kSelect,    Phase::kApproach, Phase::kWait,
                          Phase::kDescend, Phase::kClimbBack, Phase::kRelocate};
  for (Phase phase : active) EXPECT_EQ(nextPhase(phase, PhaseEvent::kAbort), Phase::kAbort);
  for (int e = 0; e <= static_cast<int>(PhaseEvent::kAbort); ++e) {
    EXPECT_FALSE(hasTransition(Phase::kLanded, static_cast<PhaseEvent>(e)));
    EXPECT_FALSE(hasTransition(Phase::kAbort, static_cast<PhaseEvent>(e)));
  }
  EXPECT_EQ(nextPhase(Phase::kDescend, PhaseEvent::kTouchdown), Phase::kLanded);
  EXPECT_FALSE(hasTransition(Phase::kSearch, PhaseEvent::kTouchdown));
  EXPECT_THROW(nextPhase(Phase::kSearch, PhaseEvent::kTouchdown), std::logic_error);
}

}  // namespace
}  // namespace safeland::decision
