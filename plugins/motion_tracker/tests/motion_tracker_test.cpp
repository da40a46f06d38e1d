// Tests of safeland.tracker.motion on synthetic planar scenes with exact ground truth (small images,
// a few seconds of video each), plus the assignment solver against brute force.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <numeric>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>

#include <safeland/testing/stage_harness.hpp>

#include "hungarian.hpp"
#include "pixel_kernels.hpp"
#include "synthetic_scene.hpp"

namespace {

using safeland::Frame;
using safeland::GroundTruth;
using safeland::Track;
using safeland::TrackList;
using safeland::TrackerStage;
using safeland::motion::synth::MovingObject;
using safeland::motion::synth::Scene;
using safeland::motion::synth::SceneConfig;
using safeland::testing::StageHarness;

constexpr double kPi = 3.14159265358979323846;

std::shared_ptr<TrackerStage> makeTracker(std::map<std::string, safeland::ParamValue> overrides = {}) {
  return StageHarness::create<TrackerStage>("safeland.tracker.motion", overrides);
}

// 320x240, fx 250, 10 m up: 0.04 m/px, a 12.8 x 9.6 m footprint.
SceneConfig smallScene() {
  SceneConfig c;
  c.width_px = 320;
  c.height_px = 240;
  c.fx_px = 250.0;
  c.altitude_m = 10.0;
  c.fps = 30.0;
  c.texture_m_per_px = 0.04;
  c.ground_min_m = {-30.0, -25.0};
  c.ground_max_m = {30.0, 25.0};
  return c;
}

MovingObject person(int id, safeland::Vec2 start, safeland::Vec2 vel) {
  MovingObject o;
  o.id = id;
  o.start_m = start;
  o.velocity_mps = vel;
  o.length_m = 0.7;
  o.width_m = 0.7;
  o.disc = true;
  o.color_bgr = cv::Scalar(40, 40, 230);
  return o;
}

struct RunStats {
  int frames = 0;
  int confirmed_frames = 0;  ///< frames with at least one confirmed track
  std::map<int, int> confirmed_ids;  ///< id -> frames seen confirmed (after `settle`)
  Track last;  ///< last confirmed track seen (for single-object scenes)
  std::vector<double> speed_samples;
  std::vector<double> heading_err_deg;
};

// Runs `frames` frames; for single-object scenes collects speed and heading of the confirmed track
// closest to the truth object (after `settle` frames).
RunStats run(TrackerStage& tracker, Scene& scene, int frames, int settle = 30) {
  RunStats s;
  for (int i = 0; i < frames; ++i) {
    Frame f;
    GroundTruth gt;
    scene.render(i, f, gt);
    TrackList tracks;
    const safeland::Status st = tracker.track(f, tracks);
    EXPECT_TRUE(st.isOk()) << st.message();
    ++s.frames;
    bool any = false;
    for (const Track& t : tracks) {
      if (!t.confirmed) continue;
      any = true;
      if (i >= settle) ++s.confirmed_ids[t.id];
      s.last = t;
      if (i >= settle && !gt.objects.empty()) {
        const auto& o = gt.objects.front();
        if (std::hypot(t.center_ground_m.x - o.position_m.x, t.center_ground_m.y - o.position_m.y) < 1.0) {
          s.speed_samples.push_back(t.speed_mps);
          const double h_est = std::atan2(t.velocity_mps.y, t.velocity_mps.x);
          const double h_true = std::atan2(o.velocity_mps.y, o.velocity_mps.x);
          double d = std::remainder(h_est - h_true, 2 * kPi);
          s.heading_err_deg.push_back(std::abs(d) * 180.0 / kPi);
        }
      }
    }
    if (any) ++s.confirmed_frames;
  }
  return s;
}

double mean(const std::vector<double>& v) {
  return v.empty() ? std::numeric_limits<double>::quiet_NaN() : std::accumulate(v.begin(), v.end(), 0.0) / v.size();
}

TEST(Hungarian, MatchesBruteForceOnRandomMatrices) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 10.0);
  for (int trial = 0; trial < 200; ++trial) {
    const int rows = 1 + trial % 5, cols = 1 + (trial / 5) % 5;
    std::vector<double> cost(rows * cols);
    for (double& c : cost) c = u(rng);
    const std::vector<int> a = safeland::motion::solveAssignment(cost, rows, cols);
    ASSERT_EQ(static_cast<int>(a.size()), rows);
    double got = 0.0;
    int assigned = 0;
    std::vector<int> used(cols, 0);
    for (int r = 0; r < rows; ++r) {
      if (a[r] < 0) continue;
      ASSERT_LT(a[r], cols);
      ASSERT_EQ(used[a[r]], 0) << "column assigned twice";
      used[a[r]] = 1;
      got += cost[r * cols + a[r]];
      ++assigned;
    }
    ASSERT_EQ(assigned, std::min(rows, cols));
    // Brute force: every injective map of the smaller side into the larger one.
    const int n = std::min(rows, cols), m = std::max(rows, cols);
    std::vector<int> perm(m);
    std::iota(perm.begin(), perm.end(), 0);
    double best = std::numeric_limits<double>::infinity();
    do {
      double c = 0.0;
      for (int k = 0; k < n; ++k) c += rows <= cols ? cost[k * cols + perm[k]] : cost[perm[k] * cols + k];
      best = std::min(best, c);
    } while (std::next_permutation(perm.begin(), perm.end()));
    EXPECT_NEAR(got, best, 1e-9) << rows << "x" << cols;
  }
}

// The SIMD row kernels must give exactly what the scalar reference gives, including pixels outside
// the previous view and a row width that is not a multiple of the vector width.
TEST(PixelKernels, VectorizedRowsMatchTheScalarReferenceBitForBit) {
#if !CV_SIMD128
  GTEST_SKIP() << "OpenCV built without 128-bit SIMD: only the scalar path exists";
#endif
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> byte(0, 255);
  std::uniform_real_distribution<float> level(0.0f, 255.0f);
  const int width = 1013;
  std::vector<cv::Vec3b> current(width);
  std::vector<cv::Vec3f> background(width);
  std::vector<unsigned char> gradient(width), foreground(width);
  int outside = 0;
  for (int x = 0; x < width; ++x) {
    current[x] = cv::Vec3b(byte(rng), byte(rng), byte(rng));
    gradient[x] = static_cast<unsigned char>(byte(rng) / 4);
    // Some pixels near the current value (background), some far (foreground), some outside the view.
    const int kind = x % 7;
    if (kind == 0) {
      background[x] = cv::Vec3f(-1e7f, level(rng), level(rng));
      ++outside;
    } else if (kind < 4) {
      background[x] = cv::Vec3f(current[x][0] + 0.37f * kind, current[x][1] - 0.5f, current[x][2] + 0.1f);
    } else {
      background[x] = cv::Vec3f(level(rng), level(rng), level(rng));
    }
  }
  auto bg_simd = background, bg_scalar = background;
  std::vector<float> diff_simd(width), diff_scalar(width);
  std::vector<unsigned char> fg_simd(width), fg_scalar(width);
  safeland::motion::changeRow(current.data(), bg_simd.data(), gradient.data(), diff_simd.data(), fg_simd.data(), width,
                              18.0f, 0.6f, true);
  safeland::motion::changeRow(current.data(), bg_scalar.data(), gradient.data(), diff_scalar.data(), fg_scalar.data(),
                              width, 18.0f, 0.6f, false);
  EXPECT_EQ(0, std::memcmp(bg_simd.data(), bg_scalar.data(), width * sizeof(cv::Vec3f)));
  EXPECT_EQ(0, std::memcmp(diff_simd.data(), diff_scalar.data(), width * sizeof(float)));
  EXPECT_EQ(fg_simd, fg_scalar);
  // The inputs exercise every branch: outside pixels (filled), background and foreground pixels.
  const auto fg_count = std::count(fg_scalar.begin(), fg_scalar.end(), 255);
  EXPECT_GT(outside, 100);
  EXPECT_GT(fg_count, 200);
  EXPECT_LT(fg_count, width - outside - 200);
  for (int x = 0; x < width; x += 7) EXPECT_FLOAT_EQ(bg_scalar[x][0], current[x][0]);

  for (int x = 0; x < width; ++x) foreground[x] = x % 3 == 0 ? 255 : 0;
  auto up_simd = background, up_scalar = background;
  for (int x = 0; x < width; x += 7) up_simd[x] = up_scalar[x] = cv::Vec3f(10.f, 20.f, 30.f);
  safeland::motion::updateRow(current.data(), up_simd.data(), foreground.data(), width, 0.01f, 0.05f, true);
  safeland::motion::updateRow(current.data(), up_scalar.data(), foreground.data(), width, 0.01f, 0.05f, false);
  EXPECT_EQ(0, std::memcmp(up_simd.data(), up_scalar.data(), width * sizeof(cv::Vec3f)));
  // And the update is the running mean it claims to be.
  EXPECT_FLOAT_EQ(up_scalar[1][2], background[1][2] + 0.05f * (current[1][2] - background[1][2]));
  EXPECT_FLOAT_EQ(up_scalar[3][2], background[3][2] + 0.01f * (current[3][2] - background[3][2]));
}

// The tracker labels blobs with cv::CCL_GRANA for speed; blob order and statistics must be those
// of OpenCV's default algorithm, on masks like the tracker's (blobs and specks, odd sizes).
TEST(PixelKernels, GranaLabelsEqualTheDefaultConnectedComponents) {
  for (int seed = 0; seed < 60; ++seed) {
    cv::RNG rng(seed);
    cv::Mat mask = cv::Mat::zeros(360 + seed % 3, 640 + seed % 5, CV_8UC1);
    for (int i = 0, n = rng.uniform(0, 40); i < n; ++i)
      cv::ellipse(mask, {rng.uniform(0, mask.cols), rng.uniform(0, mask.rows)}, {rng.uniform(1, 40), rng.uniform(1, 25)},
                  rng.uniform(0, 180), 0, 360, 255, -1);
    for (int i = 0, n = rng.uniform(0, 2000); i < n; ++i) mask.at<uchar>(rng.uniform(0, mask.rows), rng.uniform(0, mask.cols)) = 255;
    cv::Mat labels_default, stats_default, centroids_default, labels_grana, stats_grana, centroids_grana;
    const int n_default = cv::connectedComponentsWithStats(mask, labels_default, stats_default, centroids_default, 8, CV_32S);
    const int n_grana =
        cv::connectedComponentsWithStats(mask, labels_grana, stats_grana, centroids_grana, 8, CV_32S, cv::CCL_GRANA);
    ASSERT_EQ(n_default, n_grana) << "seed " << seed;
    EXPECT_EQ(0, cv::countNonZero(labels_default != labels_grana)) << "seed " << seed;
    EXPECT_EQ(0, cv::countNonZero(stats_default != stats_grana)) << "seed " << seed;
    EXPECT_EQ(0.0, cv::norm(centroids_default, centroids_grana, cv::NORM_INF)) << "seed " << seed;
  }
}

TEST(MotionTracker, DescribesItself) {
  const auto d = StageHarness::describe("safeland.tracker.motion");
  EXPECT_EQ(d.kind, safeland::StageKind::kTracker);
  EXPECT_GE(d.params.size(), 20u);
}

// Hovering drone, one person walking at 1.5 m/s diagonally.
TEST(MotionTracker, HoveringDroneMeasuresWalkingSpeed) {
  SceneConfig c = smallScene();
  Scene scene(c);
  const double speed = 1.5, heading = 0.3;
  scene.addObject(person(1, {-7.0, -3.5}, {speed * std::cos(heading), speed * std::sin(heading)}));
  auto tracker = makeTracker();
  const RunStats s = run(*tracker, scene, 120);
  ASSERT_GE(s.speed_samples.size(), 60u);
  // 2 %: the centre of a 17 px disc is measured to about 0.1 px per frame; over 3 s the filter
  // averages it to well below that (the evaluation command reports the exact figure).
  EXPECT_NEAR(mean(s.speed_samples), speed, 0.02 * speed);
  EXPECT_LT(mean(s.heading_err_deg), 2.0);
  EXPECT_EQ(s.confirmed_ids.size(), 1u) << "one object must give one track id";
  EXPECT_GT(s.last.velocity_sigma_mps, 0.0);
  EXPECT_LT(s.last.velocity_sigma_mps, 0.3);
  EXPECT_NEAR(s.last.radius_m, 0.35, 0.15);
}

// Drone flying at 2 m/s with a slow yaw: the ego-motion must be removed from the object velocity.
TEST(MotionTracker, FlyingDroneMeasuresGroundVelocity) {
  SceneConfig c = smallScene();
  c.drone_velocity_mps = {2.0 * std::cos(0.3), 2.0 * std::sin(0.3)};
  c.yaw_rad = 0.4;
  c.yaw_rate_rad_per_s = 0.05;
  c.drone_start_m = {-2.0, -1.0};
  Scene scene(c);
  const double speed = 2.8;  // 10.2 km/h
  scene.addObject(person(1, {-3.0, 2.0}, {speed * std::cos(-0.5), speed * std::sin(-0.5)}));
  auto tracker = makeTracker();
  const RunStats s = run(*tracker, scene, 90);
  ASSERT_GE(s.speed_samples.size(), 40u);
  EXPECT_NEAR(mean(s.speed_samples), speed, 0.02 * speed);
  EXPECT_LT(mean(s.heading_err_deg), 2.0);
  EXPECT_EQ(s.confirmed_ids.size(), 1u);
}

// Same without any vehicle state: the image registration alone must carry the ego-motion.
TEST(MotionTracker, FlyingDroneWithoutVehicleState) {
  SceneConfig c = smallScene();
  c.drone_velocity_mps = {-1.5, 1.0};
  c.report_vehicle_state = false;
  Scene scene(c);
  const double speed = 1.4;
  scene.addObject(person(1, {3.0, -2.0}, {-speed, 0.0}));
  auto tracker = makeTracker();
  RunStats s;
  std::vector<double> speeds;
  for (int i = 0; i < 90; ++i) {
    Frame f;
    GroundTruth gt;
    scene.render(i, f, gt);
    TrackList tracks;
    ASSERT_TRUE(tracker->track(f, tracks).isOk());
    for (const Track& t : tracks)
      if (t.confirmed && i >= 30) speeds.push_back(t.speed_mps);
  }
  ASSERT_GE(speeds.size(), 40u);
  EXPECT_NEAR(mean(speeds), speed, 0.03 * speed);
}

// A 1.6 m tall object seen from 10 m while flying: its top is 19 % nearer than the ground, so its
// image moves 19 % faster and shows parallax against the ground. With the depth image the tracker
// puts it back on the ground plane and measures its true ground velocity.
TEST(MotionTracker, TallObjectFromFlyingDroneWithDepth) {
  SceneConfig c = smallScene();
  c.render_depth = true;
  c.drone_velocity_mps = {0.0, 2.0};
  c.drone_start_m = {0.0, -2.0};
  Scene scene(c);
  MovingObject o = person(1, {-7.0, -1.0}, {1.6, 0.4});
  o.height_m = 1.6;
  scene.addObject(o);
  auto tracker = makeTracker();
  std::vector<double> vx, vy;
  for (int i = 0; i < 120; ++i) {
    Frame f;
    GroundTruth gt;
    scene.render(i, f, gt);
    TrackList tracks;
    ASSERT_TRUE(tracker->track(f, tracks).isOk());
    for (const Track& t : tracks)
      if (t.confirmed && i >= 40) {
        vx.push_back(t.velocity_mps.x);
        vy.push_back(t.velocity_mps.y);
      }
  }
  ASSERT_GE(vx.size(), 40u);
  // Without the correction vx would be 1.6 * 10 / 8.4 = 1.9 m/s and vy 0.4 * 1.19 - 2 * 0.19 = 0.1 m/s.
  EXPECT_NEAR(mean(vx), 1.6, 0.05);
  EXPECT_NEAR(mean(vy), 0.4, 0.05);
}

// A static scene (textured ground and parked cars) seen from a flying, yawing drone: no track may
// be confirmed.
TEST(MotionTracker, StaticSceneFromMovingDroneGivesNoConfirmedTrack) {
  for (unsigned seed : {3u, 4u}) {
    SceneConfig c = smallScene();
    c.seed = seed;
    c.parked_cars = 40;  // about 4 in view at any time
    c.drone_velocity_mps = {2.0, -0.7};
    c.yaw_rate_rad_per_s = 0.08;
    c.drone_start_m = {-6.0, 2.0};
    Scene scene(c);
    auto tracker = makeTracker();
    const RunStats s = run(*tracker, scene, 90);
    EXPECT_EQ(s.confirmed_frames, 0) << "seed " << seed << ": " << s.confirmed_ids.size() << " false tracks";
  }
}

// A walker already in the first frame is also in the first background: until it has walked off
// its own ghost, its blob is the ghost and the walker together, growing and then shrinking back.
// The track's slowly smoothed area made the shrinking blob unreliable for about 13 more frames;
// with area_settle_frames the track takes the blob's settled size and confirms soon after.
// A confirmed track within 0.5 m of the object and within 0.3 m/s of its velocity on each axis.
bool confirmedTrackOn(const TrackList& tracks, const safeland::GroundTruthObject& o) {
  for (const Track& t : tracks)
    if (t.confirmed && std::hypot(t.center_ground_m.x - o.position_m.x, t.center_ground_m.y - o.position_m.y) < 0.5 &&
        std::abs(t.velocity_mps.x - o.velocity_mps.x) < 0.3 && std::abs(t.velocity_mps.y - o.velocity_mps.y) < 0.3)
      return true;
  return false;
}

int firstFrameConfirmedOnWalker(int area_settle_frames) {
  SceneConfig c = smallScene();
  Scene scene(c);
  scene.addObject(person(1, {-2.0, 0.0}, {1.4, 0.0}));
  auto tracker = makeTracker({{"area_settle_frames", area_settle_frames}});
  for (int i = 0; i < 90; ++i) {
    Frame f;
    GroundTruth gt;
    scene.render(i, f, gt);
    TrackList tracks;
    EXPECT_TRUE(tracker->track(f, tracks).isOk());
    if (confirmedTrackOn(tracks, gt.objects.front())) return i;
  }
  return -1;
}

TEST(MotionTracker, WalkerInTheFirstFrameIsConfirmedSoonAfterItLeavesItsGhost) {
  const int with_rule = firstFrameConfirmedOnWalker(3);
  const int without = firstFrameConfirmedOnWalker(0);
  std::printf("first frame confirmed on the walker: %d with area_settle_frames 3, %d without\n", with_rule, without);
  ASSERT_GE(with_rule, 0) << "never confirmed on the walker";
  ASSERT_GE(without, 0) << "never confirmed on the walker without the rule";
  // Smoothing at 0.1 per frame takes 13 frames to bring an area twice the walker's within the
  // 1.25 of max_area_change; the rule needs area_settle_frames (3) once the blob is steady. The
  // union peaks below twice the walker's area, so at least half of that lag is gained (8 measured).
  EXPECT_LE(with_rule + 5, without);
}

// A walker who walks into the view while the drone descends at 1.5 m/s from 7 m at 10 fps (the
// mission evaluation's last metres; seed 19 there): its blob is cut by the image border at first,
// then grows 4-9 % a frame with the descent. The track's smoothed area used to stay in the scale
// of the frames it was learnt in, so every blob read as a size jump (1.3-1.6 times the track's
// area: unreliable) and the walker was never confirmed; the area is now carried through the
// ego-motion like the box.
TEST(MotionTracker, WalkerEnteringTheViewIsTrackedWhileTheDroneDescends) {
  SceneConfig c = smallScene();
  c.fps = 10.0;
  c.altitude_m = 7.0;
  c.climb_mps = -1.5;
  Scene scene(c);
  // The view's half-width is 0.64 H: 4.5 m at 7 m, 1.0 m at 1.6 m (frame 35). The walker, 1.4 m/s
  // from x = -5 m, enters it after about 1 s and is at x = 0 at the end.
  scene.addObject(person(1, {-5.0, 0.3}, {1.4, 0.0}));
  auto tracker = makeTracker();
  int first_confirmed = -1, matched = 0;
  for (int i = 0; i < 36; ++i) {
    Frame f;
    GroundTruth gt;
    scene.render(i, f, gt);
    TrackList tracks;
    ASSERT_TRUE(tracker->track(f, tracks).isOk());
    const bool on_walker = confirmedTrackOn(tracks, gt.objects.front());
    if (on_walker && first_confirmed < 0) first_confirmed = i;
    matched += on_walker ? 1 : 0;
  }
  std::printf("descent: walker first confirmed at frame %d, on it in %d frames\n", first_confirmed, matched);
  ASSERT_GE(first_confirmed, 0) << "the walker was never confirmed during the descent";
  // Clear of the border from frame 15 (a blob cut by the left border measures y only, and the
  // walker moves along x); the area learnt
  // on the cut blobs then catches up with the whole one (the smoothing, about 6 frames), then
  // confirm_hits (5) clean hits and a velocity learnt afresh from them: 31 measured; none before.
  EXPECT_LE(first_confirmed, 33);
  EXPECT_EQ(matched, 36 - first_confirmed) << "lost again after it was confirmed";
}

// A walker along the image's bottom edge, half of it beyond the edge (at low height a person and
// its shadow often are): its blob is cut by the border in every frame, so its y is biased, but its
// x is measured as well as a clean blob's. The track learns x from it and is confirmed about as
// soon as the same walker across the middle of the image; before, it learnt from no cut blob and the
// walker was never tracked (mission seed 59: a person walked under a descending drone along the
// edge of its view for 3 s, untracked).
TEST(MotionTracker, WalkerCutByTheBottomEdgeIsTrackedAlongIt) {
  const SceneConfig c = smallScene();
  // Frames on a confirmed track, and the first of them, for a walker at y_m; how often it was cut.
  const auto walk = [&c](double y_m, int& first_confirmed, int& matched, int& cut_frames) {
    Scene scene(c);
    scene.addObject(person(1, {-4.0, y_m}, {1.4, 0.0}));
    auto tracker = makeTracker();
    first_confirmed = -1, matched = 0, cut_frames = 0;
    for (int i = 0; i < 90; ++i) {
      Frame f;
      GroundTruth gt;
      scene.render(i, f, gt);
      const double v_px = gt.objects.front().center_px.y;
      cut_frames += std::min(v_px, c.height_px - v_px) < 1.0 ? 1 : 0;
      TrackList tracks;
      ASSERT_TRUE(tracker->track(f, tracks).isOk());
      const bool on_walker = confirmedTrackOn(tracks, gt.objects.front());
      if (on_walker && first_confirmed < 0) first_confirmed = i;
      matched += on_walker ? 1 : 0;
    }
  };
  int edge_first = 0, edge_matched = 0, edge_cut = 0, middle_first = 0, middle_matched = 0, middle_cut = 0;
  // The view's half-height is 120 px / 250 px x 10 m = 4.8 m: the walker's centre is on the edge.
  walk(4.8, edge_first, edge_matched, edge_cut);
  walk(0.0, middle_first, middle_matched, middle_cut);
  std::printf("walker along the bottom edge: first confirmed at frame %d (%d across the middle), on it in %d of 90 frames\n",
              edge_first, middle_first, edge_matched);
  EXPECT_EQ(edge_cut, 90) << "the walker must straddle the edge in every frame";
  EXPECT_EQ(middle_cut, 0);
  ASSERT_GE(middle_first, 0);
  ASSERT_GE(edge_first, 0) << "a walker cut by the border was never confirmed";
  // Both wait for the walker to leave the ghost of the first frame (about 28 frames); the cut blob
  // then gives the same confirm_hits (5) views and x speed: measured 33 against 28.
  EXPECT_LE(edge_first, middle_first + 8);
  EXPECT_EQ(edge_matched, 90 - edge_first) << "lost again after it was confirmed";
}

// Two people walking towards each other on parallel lines: two tracks, right velocities, ids kept.
TEST(MotionTracker, TwoObjectsKeepTheirIds) {
  SceneConfig c = smallScene();
  Scene scene(c);
  scene.addObject(person(1, {-5.0, -1.0}, {1.6, 0.0}));
  scene.addObject(person(2, {5.0, 1.0}, {-1.2, 0.0}));
  auto tracker = makeTracker();
  std::map<int, std::vector<double>> vx_by_id;
  for (int i = 0; i < 150; ++i) {
    Frame f;
    GroundTruth gt;
    scene.render(i, f, gt);
    TrackList tracks;
    ASSERT_TRUE(tracker->track(f, tracks).isOk());
    if (i < 30) continue;
    for (const Track& t : tracks)
      if (t.confirmed) vx_by_id[t.id].push_back(t.velocity_mps.x);
  }
  ASSERT_EQ(vx_by_id.size(), 2u) << "an identity switch or a lost track creates a third id";
  std::vector<double> means;
  for (auto& [id, v] : vx_by_id) means.push_back(mean(v));
  std::sort(means.begin(), means.end());
  EXPECT_NEAR(means[0], -1.2, 0.05);
  EXPECT_NEAR(means[1], 1.6, 0.05);
}

// Without altitude, altitude_mode optional: pixel velocities are right and no metres are claimed.
TEST(MotionTracker, PixelModeWithoutAltitude) {
  SceneConfig c = smallScene();
  Scene scene(c);
  scene.addObject(person(1, {-4.0, 0.0}, {1.5, 0.0}));
  auto tracker = makeTracker({{"altitude_mode", std::string("optional")}});
  std::vector<double> vu;
  bool metres_nan = true;
  for (int i = 0; i < 90; ++i) {
    Frame f;
    GroundTruth gt;
    scene.render(i, f, gt);
    f.rangefinder_altitude_m.reset();
    f.vehicle.valid = false;
    TrackList tracks;
    ASSERT_TRUE(tracker->track(f, tracks).isOk());
    for (const Track& t : tracks) {
      if (!t.confirmed || i < 30) continue;
      vu.push_back(t.velocity_px_per_s.x);
      metres_nan = metres_nan && std::isnan(t.speed_mps) && std::isnan(t.velocity_mps.x);
    }
  }
  ASSERT_GE(vu.size(), 40u);
  EXPECT_NEAR(mean(vu), 1.5 * c.fx_px / c.altitude_m, 0.02 * 1.5 * c.fx_px / c.altitude_m);
  EXPECT_TRUE(metres_nan);
}

TEST(MotionTracker, RejectsInvalidInput) {
  SceneConfig c = smallScene();
  Scene scene(c);
  auto tracker = makeTracker();
  Frame good;
  GroundTruth gt;
  scene.render(0, good, gt);
  TrackList tracks;
  using Code = safeland::Status::Code;

  Frame empty = good;
  empty.image_bgr = cv::Mat();
  safeland::Status st = tracker->track(empty, tracks);
  EXPECT_EQ(st.code(), Code::kInvalidInput);
  EXPECT_NE(st.message().find("empty"), std::string::npos) << st.message();

  Frame bad_k = good;
  bad_k.intrinsics.fx_px = 0.0;
  st = tracker->track(bad_k, tracks);
  EXPECT_EQ(st.code(), Code::kInvalidInput);
  EXPECT_NE(st.message().find("intrinsics"), std::string::npos) << st.message();

  Frame no_alt = good;
  no_alt.rangefinder_altitude_m = std::numeric_limits<double>::quiet_NaN();
  no_alt.vehicle.position_m.z = std::numeric_limits<double>::quiet_NaN();
  st = tracker->track(no_alt, tracks);
  EXPECT_EQ(st.code(), Code::kInvalidInput);
  EXPECT_NE(st.message().find("altitude"), std::string::npos) << st.message();

  ASSERT_TRUE(tracker->track(good, tracks).isOk());
  st = tracker->track(good, tracks);  // same time again
  EXPECT_EQ(st.code(), Code::kInvalidInput);
  EXPECT_NE(st.message().find("time"), std::string::npos) << st.message();

  Frame next;
  scene.render(1, next, gt);
  cv::Mat bigger;
  cv::resize(next.image_bgr, bigger, cv::Size(400, 300));
  Frame resized = next;
  resized.image_bgr = bigger;
  resized.intrinsics = safeland::makeIntrinsics(400, 300, 250.0);
  st = tracker->track(resized, tracks);
  EXPECT_EQ(st.code(), Code::kInvalidInput);
  EXPECT_NE(st.message().find("size"), std::string::npos) << st.message();

  Frame mismatched = next;
  mismatched.intrinsics.width_px = 640;
  st = tracker->track(mismatched, tracks);
  EXPECT_EQ(st.code(), Code::kInvalidInput);
}

// Time going backwards resets the tracker: the tracks of the first run disappear and a replay
// confirms the object again under a new id.
TEST(MotionTracker, TimeGoingBackwardsResetsState) {
  SceneConfig c = smallScene();
  Scene scene(c);
  scene.addObject(person(1, {-4.0, 0.0}, {1.5, 0.0}));
  auto tracker = makeTracker();
  TrackList tracks;
  int first_id = -1;
  for (int i = 0; i < 40; ++i) {
    Frame f;
    GroundTruth gt;
    scene.render(i, f, gt);
    ASSERT_TRUE(tracker->track(f, tracks).isOk());
    if (!tracks.empty()) first_id = tracks.front().id;
  }
  ASSERT_GT(first_id, 0) << "the object was not confirmed in 40 frames";
  Frame back;
  GroundTruth gt;
  scene.render(5, back, gt);
  const safeland::Status st = tracker->track(back, tracks);
  EXPECT_EQ(st.code(), safeland::Status::Code::kInvalidInput);
  EXPECT_NE(st.message().find("backwards"), std::string::npos) << st.message();
  EXPECT_TRUE(tracks.empty());
  scene.render(6, back, gt);
  ASSERT_TRUE(tracker->track(back, tracks).isOk());
  EXPECT_TRUE(tracks.empty()) << "state must restart after the jump";
}

}  // namespace
