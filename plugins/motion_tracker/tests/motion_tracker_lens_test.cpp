// Issue 18 step 3: a walker's speed far from the image centre, through a lens. The simulator
// (safeland.source.sim_scene) renders the radtan and fisheye lenses exactly and gives the walker's
// true position and velocity; the tracker runs on the real plugin, either behind
// safeland.filter.undistort or natively on the lens frame (tracks in plane pixels, see
// motion_tracker_core.hpp).
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <set>
#include <string>

#include <gtest/gtest.h>

#include <safeland/testing/stage_harness.hpp>

namespace {

using safeland::ParamValue;
using safeland::testing::StageHarness;
using Params = std::map<std::string, ParamValue>;

constexpr double kDeg = M_PI / 180.0;
constexpr double kHeightM = 20.0;
constexpr double kWalkMps = 1.4;
constexpr double kOffAxisDeg = 50.0;
constexpr int kSettleFrames = 15;  // as eval-tracker table2: a track's first 15 matched frames are not scored

// The lenses of docs/cameras.md: the radtan wide lens (about 122 degrees across 1280 px, the
// sim_scene lens test's coefficients) and the 150-degree fisheye.
const char* const kRadtan = "camera.model=radtan;camera.fx_px=400;camera.distortion=[-0.2,0.05,0.001,-0.001,0]";
const char* const kFisheye = "camera.model=fisheye;camera.hfov_deg=150;camera.distortion=[0.02,-0.005,0.001,-0.0002]";

struct WalkerCase {
  std::string name;
  std::string lens;         ///< sim_scene `set` overrides of the camera
  double undistort_hfov_deg;  ///< > 0: behind safeland.filter.undistort with this field of view; 0: native
  double walk_vs_radial_deg;  ///< walking direction against the radial direction (0 = away from the centre)
};

struct WalkerResult {
  int frames = 0;             ///< scored frames
  double mean_speed_mps = NAN;
  double mean_naive_mps = NAN;  ///< the track's image-pixel speed times H / fx: what the centre's scale gives
  double mean_heading_err_deg = NAN;
  double max_position_err_m = 0.0;
  std::set<int> ids;
};

// A person walks at 1.4 m/s through the point 50 degrees off the optical axis (23.8 m from the point
// below the hovering drone, azimuth 30 degrees: off both image axes). Scored while the person is
// within 2.5 m of that point (47-53 degrees off axis along a radial walk).
WalkerResult runWalker(const WalkerCase& c) {
  const double r = kHeightM * std::tan(kOffAxisDeg * kDeg), az = 30.0 * kDeg;
  const double px = r * std::cos(az), py = r * std::sin(az);
  const double dir = az + c.walk_vs_radial_deg * kDeg;
  const double dx = std::cos(dir), dy = std::sin(dir);
  const double before_m = 5.0, after_m = 3.0;  // 2.5 m (54 frames) to confirm and settle before scoring
  const std::string path = "[[" + std::to_string(px - before_m * dx) + "," + std::to_string(py - before_m * dy) + "],[" +
                           std::to_string(px + after_m * dx) + "," + std::to_string(py + after_m * dy) + "]]";
  const std::string set = c.lens + ";ground.texture=grass;ground.extent_m=[-70,-50,70,50];ground.m_per_px=0.02;obstacles=[]"
                          ";objects=[{id: 1, kind: person, path_m: " + path + ", speed_mps: " + std::to_string(kWalkMps) +
                          ", mode: once}]";
  const double duration_s = (before_m + after_m) / kWalkMps - 0.2;  // ends before the walker stops
  auto src = StageHarness::create<safeland::SourceStage>(
      "safeland.source.sim_scene", Params{{"width_px", 1280LL}, {"height_px", 720LL}, {"start_height_m", kHeightM},
                                          {"max_duration_s", duration_s}, {"control", std::string("script")},
                                          {"set", set}});
  std::shared_ptr<safeland::FrameFilterStage> undistort;
  if (c.undistort_hfov_deg > 0)
    undistort = StageHarness::create<safeland::FrameFilterStage>("safeland.filter.undistort",
                                                                 Params{{"hfov_deg", c.undistort_hfov_deg}});
  auto tracker = StageHarness::create<safeland::TrackerStage>("safeland.tracker.motion");
  WalkerResult res;
  std::map<int, int> first_seen;
  double sum_speed = 0.0, sum_naive = 0.0, sum_head = 0.0;
  safeland::Frame frame, rectified;
  safeland::GroundTruth truth;
  for (int i = 0;; ++i) {
    const safeland::Status st = src->read(frame, truth);
    if (st.isEndOfStream()) break;
    EXPECT_TRUE(st.isOk()) << st.message();
    if (!st.isOk()) break;
    const safeland::Frame* in = &frame;
    if (undistort) {
      const safeland::Status fs = undistort->filter(frame, rectified);
      EXPECT_TRUE(fs.isOk()) << fs.message();
      in = &rectified;
    }
    safeland::TrackList tracks;
    const safeland::Status ts = tracker->track(*in, tracks);
    EXPECT_TRUE(ts.isOk()) << ts.message();
    if (truth.objects.empty()) continue;
    const safeland::GroundTruthObject& o = truth.objects.front();
    if (!o.moving) continue;
    const safeland::Track* best = nullptr;
    double best_d = 1.5 + o.radius_m;
    for (const safeland::Track& t : tracks) {
      const double d = std::hypot(t.center_ground_m.x - o.position_m.x, t.center_ground_m.y - o.position_m.y);
      if (t.confirmed && d < best_d) {
        best_d = d;
        best = &t;
      }
    }
    if (!best) continue;
    if (!first_seen.count(best->id)) first_seen[best->id] = i;
    if (i - first_seen[best->id] < kSettleFrames) continue;
    if (std::hypot(o.position_m.x - px, o.position_m.y - py) > 2.5) continue;
    ++res.frames;
    res.ids.insert(best->id);
    res.max_position_err_m = std::max(res.max_position_err_m, best_d);
    sum_speed += best->speed_mps;
    sum_naive += std::hypot(best->velocity_px_per_s.x, best->velocity_px_per_s.y) * kHeightM / in->intrinsics.fx_px;
    sum_head += std::abs(std::remainder(std::atan2(best->velocity_mps.y, best->velocity_mps.x) -
                                            std::atan2(o.velocity_mps.y, o.velocity_mps.x),
                                        2 * M_PI)) / kDeg;
  }
  if (res.frames > 0) {
    res.mean_speed_mps = sum_speed / res.frames;
    res.mean_naive_mps = sum_naive / res.frames;
    res.mean_heading_err_deg = sum_head / res.frames;
  }
  return res;
}

class WalkerOffAxis : public ::testing::TestWithParam<WalkerCase> {};

TEST_P(WalkerOffAxis, SpeedWithinThreePercentFiftyDegreesOffAxis) {
  const WalkerResult r = runWalker(GetParam());
  std::printf("%s: %d frames scored, speed %.4f m/s (error %+.2f %%), image px * H / fx would say %.4f m/s (%+.1f %%), "
              "heading error %.2f deg, position error up to %.2f m, %zu track id(s)\n",
              GetParam().name.c_str(), r.frames, r.mean_speed_mps, 100.0 * (r.mean_speed_mps / kWalkMps - 1.0),
              r.mean_naive_mps, 100.0 * (r.mean_naive_mps / kWalkMps - 1.0), r.mean_heading_err_deg,
              r.max_position_err_m, r.ids.size());
  // The walker is tracked over most of the scored stretch (5 m at 30 fps = 107 frames) with one track.
  EXPECT_GE(r.frames, 80);
  EXPECT_EQ(r.ids.size(), 1u);
  // Issue 18: within 3 % of the true speed.
  EXPECT_NEAR(r.mean_speed_mps, kWalkMps, 0.03 * kWalkMps);
}

INSTANTIATE_TEST_SUITE_P(
    Lenses, WalkerOffAxis,
    ::testing::Values(WalkerCase{"radtan_undistorted_radial", kRadtan, 120.0, 0.0},
                      WalkerCase{"radtan_undistorted_tangential", kRadtan, 120.0, 90.0},
                      WalkerCase{"fisheye150_native_radial", kFisheye, 0.0, 0.0},
                      WalkerCase{"fisheye150_native_tangential", kFisheye, 0.0, 90.0},
                      WalkerCase{"fisheye150_undistorted_diagonal", kFisheye, 120.0, 135.0}),
    [](const ::testing::TestParamInfo<WalkerCase>& i) { return i.param.name; });

}  // namespace
