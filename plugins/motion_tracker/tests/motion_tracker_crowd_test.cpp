// Issue 18 step 4: people walking together. Two walkers side by side about 1 m apart touch in the
// change mask (their bodies lean away from the image centre and the sun throws each one's shadow
// towards the other) and form one blob: one track for two people. With split_people each upper
// body (depth) becomes its own measurement: two tracks, each with the walker's speed. A car, whose
// roof is one upper body, stays one track. Simulator (safeland.source.sim_scene) and the real plugin.
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <safeland/testing/stage_harness.hpp>

namespace {

using safeland::ParamValue;
using safeland::testing::StageHarness;
using Params = std::map<std::string, ParamValue>;

constexpr int kSettleFrames = 15;  // as eval-tracker: a track's first 15 matched frames are not scored

struct ObjectScore {
  int in_view = 0;           ///< frames fully in view
  int scored = 0;            ///< frames matched to a settled confirmed track
  double sum_speed_mps = 0.0;
  double true_speed_mps = 0.0;
  std::set<int> ids;         ///< confirmed track ids matched
  double meanSpeed() const { return scored > 0 ? sum_speed_mps / scored : NAN; }
};

struct RunResult {
  std::map<int, ObjectScore> objects;  ///< by ground-truth id
  std::set<int> confirmed_ids;         ///< every confirmed track id published
  int split_frames = 0;
};

// Runs the scene; per frame, confirmed tracks are matched one-to-one to the moving objects in view
// (greedy on ground distance, gated at 0.6 m: closer than the walkers' spacing, so one track
// cannot stand for both).
RunResult run(const std::string& objects, double duration_s, bool split, double sun_azimuth_deg, bool touching = false,
              double gate_m = 0.6) {
  const std::string set = "ground.texture=grass;ground.extent_m=[-40,-30,40,30];ground.m_per_px=0.02;obstacles=[]"
                          ";sun={azimuth_deg: " + std::to_string(sun_azimuth_deg) + ", elevation_deg: 55, shadow_strength: 0.4}"
                          ";sensors.depth.invalid_fraction=0.01;objects=" + objects;
  auto src = StageHarness::create<safeland::SourceStage>(
      "safeland.source.sim_scene", Params{{"width_px", 1280LL}, {"height_px", 720LL}, {"start_height_m", 20.0},
                                          {"max_duration_s", duration_s}, {"control", std::string("script")},
                                          {"set", set}});
  auto tracker = StageHarness::create<safeland::TrackerStage>("safeland.tracker.motion", Params{{"split_people", split}, {"split_touching", touching}});
  RunResult res;
  std::map<int, int> first_seen;
  safeland::Frame frame;
  safeland::GroundTruth truth;
  for (int i = 0;; ++i) {
    const safeland::Status st = src->read(frame, truth);
    if (st.isEndOfStream()) break;
    EXPECT_TRUE(st.isOk()) << st.message();
    if (!st.isOk()) break;
    safeland::TrackList tracks;
    const safeland::Status ts = tracker->track(frame, tracks);
    EXPECT_TRUE(ts.isOk()) << ts.message();
    std::vector<bool> used(tracks.size(), false);
    for (const safeland::Track& t : tracks)
      if (t.confirmed) res.confirmed_ids.insert(t.id);
    for (const safeland::GroundTruthObject& o : truth.objects) {
      const bool inside = o.box_px.width_px > 0 && o.box_px.x_px > 2 && o.box_px.y_px > 2 &&
                          o.box_px.x_px + o.box_px.width_px < 1278 && o.box_px.y_px + o.box_px.height_px < 718;
      if (!o.moving || !inside) continue;
      ObjectScore& s = res.objects[o.id];
      ++s.in_view;
      s.true_speed_mps = std::hypot(o.velocity_mps.x, o.velocity_mps.y);
      int best = -1;
      double best_d = o.kind == "car" ? 1.5 + o.radius_m : gate_m;
      for (size_t j = 0; j < tracks.size(); ++j) {
        const double d = std::hypot(tracks[j].center_ground_m.x - o.position_m.x, tracks[j].center_ground_m.y - o.position_m.y);
        if (tracks[j].confirmed && !used[j] && d < best_d) best_d = d, best = static_cast<int>(j);
      }
      if (best < 0) continue;
      used[best] = true;
      const safeland::Track& t = tracks[best];
      s.ids.insert(t.id);
      if (!first_seen.count(t.id)) first_seen[t.id] = i;
      if (i - first_seen[t.id] < kSettleFrames) continue;
      ++s.scored;
      s.sum_speed_mps += t.speed_mps;
    }
  }
  return res;
}

// Two walkers 1.0 m apart across their walk (y = 4 and 5 m: the sun at azimuth 270 deg throws each
// shadow about 1.2 m towards +y, and both lean away from the image centre along +y), walking +x at
// 1.4 m/s through the view.
const char* const kPair =
    "[{id: 1, kind: person, path_m: [[-12, 4.0], [12, 4.0]], speed_mps: 1.4, mode: once},"
    " {id: 2, kind: person, path_m: [[-12, 5.0], [12, 5.0]], speed_mps: 1.4, mode: once}]";

TEST(MotionTrackerCrowd, TwoWalkersSideBySideGetATrackEachWithSplitting) {
  const RunResult off = run(kPair, 12.0, false, 270.0);
  const RunResult on = run(kPair, 12.0, true, 270.0);
  for (const auto* r : {&off, &on}) {
    for (const auto& [id, s] : r->objects)
      std::printf("%s walker %d: %d frames in view, %d scored, mean speed %.3f m/s (true %.3f), %zu id(s)\n",
                  r == &off ? "split off" : "split on", id, s.in_view, s.scored, s.meanSpeed(), s.true_speed_mps, s.ids.size());
    std::printf("%s: %zu confirmed track id(s)\n", r == &off ? "split off" : "split on", r->confirmed_ids.size());
  }
  ASSERT_EQ(off.objects.size(), 2u);
  ASSERT_EQ(on.objects.size(), 2u);
  // Today (no splitting) the pair is one blob: at most one of the two walkers has its own track
  // for a fifth of the time it is in view.
  int tracked_off = 0;
  for (const auto& [id, s] : off.objects) tracked_off += s.scored >= 0.2 * s.in_view ? 1 : 0;
  EXPECT_LE(tracked_off, 1);
  // With splitting each walker has its own track for most of its time in view (the first
  // confirm + settle frames excepted), and that track measures its speed within 3 % (Table II's
  // person error is 0.7 %; a part's centre moves less cleanly than a whole blob's).
  for (const auto& [id, s] : on.objects) {
    EXPECT_GE(s.scored, 0.6 * s.in_view) << "walker " << id;
    EXPECT_NEAR(s.meanSpeed(), s.true_speed_mps, 0.03 * s.true_speed_mps) << "walker " << id;
  }
  // One track each, none left over.
  EXPECT_LE(on.confirmed_ids.size(), 3u);
}

TEST(MotionTrackerCrowd, CarStaysOneTrackWithSplitting) {
  // A car at 16 km/h (the simulator's 4.5 x 1.8 x 1.5 m prism) through the view, sun on its side.
  const char* const car = "[{id: 1, kind: car, path_m: [[-25, 2.0], [25, 2.0]], speed_kmh: 16, mode: once}]";
  const RunResult r = run(car, 9.0, true, 135.0);
  ASSERT_EQ(r.objects.size(), 1u);
  const ObjectScore& s = r.objects.at(1);
  std::printf("car: %d frames in view, %d scored, mean speed %.3f m/s (true %.3f), %zu id(s), %zu confirmed track id(s)\n",
              s.in_view, s.scored, s.meanSpeed(), s.true_speed_mps, s.ids.size(), r.confirmed_ids.size());
  EXPECT_EQ(s.ids.size(), 1u);
  EXPECT_EQ(r.confirmed_ids.size(), 1u);  // no part of it became a track of its own
  EXPECT_GE(s.scored, 0.5 * s.in_view);
  EXPECT_NEAR(s.meanSpeed(), s.true_speed_mps, 0.015 * s.true_speed_mps);  // Table II's 1.5 % target
}

}  // namespace

namespace {

// split_touching: two walkers whose upper bodies touch (the simulator's 0.5 m people, 0.5 m apart
// centre to centre: their heads are one connected piece of the depth image, so split_people alone
// sees one upper body). Matching gate 0.2 m, less than half their spacing: a track standing for the
// pair (at their midpoint, 0.25 m from each) matches neither.
void printRun(const char* name, const RunResult& r) {
  for (const auto& [id, s] : r.objects)
    std::printf("%s object %d: %d frames in view, %d scored, mean speed %.3f m/s (true %.3f), %zu id(s)\n", name, id,
                s.in_view, s.scored, s.meanSpeed(), s.true_speed_mps, s.ids.size());
  std::printf("%s: %zu confirmed track id(s)\n", name, r.confirmed_ids.size());
}

TEST(MotionTrackerCrowd, TwoWalkersWithTouchingHeadsGetATrackEachWithSplitTouching) {
  // Abreast 0.5 m apart, walking +x at 1.4 m/s (sun at 270 deg: shadows towards +y).
  const char* const abreast =
      "[{id: 1, kind: person, path_m: [[-12, 4.0], [12, 4.0]], speed_mps: 1.4, mode: once},"
      " {id: 2, kind: person, path_m: [[-12, 4.5], [12, 4.5]], speed_mps: 1.4, mode: once}]";
  const RunResult before = run(abreast, 12.0, true, 270.0, false, 0.2);
  const RunResult after = run(abreast, 12.0, true, 270.0, true, 0.2);
  printRun("split_touching off", before);
  printRun("split_touching on", after);
  ASSERT_EQ(before.objects.size(), 2u);
  ASSERT_EQ(after.objects.size(), 2u);
  // Without the option the pair is one upper body most of the time: each walker has a track of
  // its own in less than 35 % of its frames in view (measured 23 % and 22 %, where depth noise
  // happens to part the heads).
  for (const auto& [id, s] : before.objects) EXPECT_LT(s.scored, 0.35 * s.in_view) << "walker " << id;
  // With it each walker has its own track in at least 75 % of its frames in view (measured 84 %;
  // the first 5 + 15 frames of confirmation and settling are 6 %), its speed within 2 % of the
  // truth (measured 0.4 and 0.7 %; Table II's person error is 0.7 %).
  for (const auto& [id, s] : after.objects) {
    EXPECT_GE(s.scored, 0.75 * s.in_view) << "walker " << id;
    EXPECT_NEAR(s.meanSpeed(), s.true_speed_mps, 0.02 * s.true_speed_mps) << "walker " << id;
  }
  EXPECT_LE(after.confirmed_ids.size(), 3u);
}

TEST(MotionTrackerCrowd, CarStaysOneTrackWithSplitTouching) {
  // As CarStaysOneTrackWithSplitting, with split_touching on: a car's roof is no row of people.
  const char* const car = "[{id: 1, kind: car, path_m: [[-25, 2.0], [25, 2.0]], speed_kmh: 16, mode: once}]";
  const RunResult r = run(car, 9.0, true, 135.0, true);
  printRun("car, split_touching on", r);
  ASSERT_EQ(r.objects.size(), 1u);
  const ObjectScore& s = r.objects.at(1);
  EXPECT_EQ(s.ids.size(), 1u);
  EXPECT_EQ(r.confirmed_ids.size(), 1u);
  EXPECT_GE(s.scored, 0.5 * s.in_view);
  EXPECT_NEAR(s.meanSpeed(), s.true_speed_mps, 0.015 * s.true_speed_mps);
}

}  // namespace
