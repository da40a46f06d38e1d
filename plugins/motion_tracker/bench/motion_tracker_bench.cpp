// Per-frame cost of safeland.tracker.motion at 1280x720 on one core, ego-motion compensation
// included: a drone flying at 2 m/s over textured ground with three moving objects. The Depth
// benchmarks add a depth image, give the objects their heights and add two walkers side by side
// (one blob), with split_people off (0) and on (1): the cost of splitting; the Touching ones move
// the pair closer (one upper body) and switch split_touching off (0) and on (1).
#include <benchmark/benchmark.h>

#include <opencv2/core.hpp>

#include "motion_tracker_core.hpp"
#include "synthetic_scene.hpp"

namespace {

using namespace safeland::motion;

void runBench(benchmark::State& state, double drone_speed_mps, int work_width_px, bool depth = false, bool split = false,
              bool touching = false, double pair_spacing_m = 0.65) {
  cv::setNumThreads(1);
  synth::SceneConfig c;
  c.width_px = 1280;
  c.height_px = 720;
  c.fx_px = 1000.0;
  c.altitude_m = 20.0;
  c.texture_m_per_px = 0.02;
  c.ground_min_m = {-30.0, -20.0};
  c.ground_max_m = {40.0, 20.0};
  c.drone_velocity_mps = {drone_speed_mps, 0.0};
  c.render_depth = depth;
  synth::Scene scene(c);
  synth::MovingObject o;
  o.start_m = {-6.0, -3.0};
  o.velocity_mps = {1.39, 0.3};
  o.height_m = depth ? 1.7 : 0.0;
  scene.addObject(o);
  if (depth) {
    // Two walkers abreast, 0.65 m apart: their 0.6 m discs almost touch (Touching: 0.55 m, one
    // upper body that only split_touching cuts).
    o.start_m = {-4.0, 5.0};
    o.velocity_mps = {1.3, 0.0};
    scene.addObject(o);
    o.start_m = {-4.0, 5.0 + pair_spacing_m};
    scene.addObject(o);
  }
  o.height_m = depth ? 1.5 : 0.0;
  o.start_m = {8.0, 2.0};
  o.velocity_mps = {-2.83, 0.0};
  o.disc = false;
  o.length_m = 1.8;
  scene.addObject(o);
  o.start_m = {-10.0, 4.0};
  o.velocity_mps = {4.44, -0.5};
  o.length_m = 4.5;
  o.width_m = 1.8;
  scene.addObject(o);
  // Pre-render so that only the tracker is timed.
  constexpr int kFrames = 120;
  std::vector<safeland::Frame> frames(kFrames);
  safeland::GroundTruth gt;
  for (int i = 0; i < kFrames; ++i) scene.render(i, frames[i], gt);
  TrackerConfig cfg;
  cfg.work_width_px = work_width_px;
  cfg.split_people = split;
  cfg.split_touching = touching;
  MotionTrackerCore tracker;
  if (!tracker.configure(cfg).isOk()) {
    state.SkipWithError("configure failed");
    return;
  }
  safeland::TrackList tracks;
  double parts[6] = {0, 0, 0, 0, 0, 0};
  long long n = 0, splits = 0;
  int i = 0;
  double loop = 0.0;
  for (auto _ : state) {
    safeland::Frame& f = frames[i % kFrames];
    f.time_s = (i % kFrames) / c.fps + loop;
    if (!tracker.process(f, tracks).isOk()) {
      state.SkipWithError("process failed");
      return;
    }
    benchmark::DoNotOptimize(tracks.data());
    const FrameDiagnostics& d = tracker.diagnostics();
    parts[0] += d.prepare_ms;
    parts[1] += d.ego_motion_ms;
    parts[2] += d.change_ms;
    parts[3] += d.blobs_ms;
    parts[4] += d.background_ms;
    parts[5] += d.tracking_ms;
    splits += d.split_blobs;
    ++n;
    if (++i % kFrames == 0) {
      tracker.reset();  // the replay starts over: a new run
      loop += 100.0;
    }
  }
  state.counters["tracks"] = static_cast<double>(tracks.size());
  state.counters["split_blobs"] = n > 0 ? static_cast<double>(splits) / n : 0.0;  // per frame
  // Thread CPU time per part (ms per frame): where the time goes.
  const char* names[6] = {"prep_ms", "ego_ms", "change_ms", "blobs_ms", "bg_ms", "track_ms"};
  for (int k = 0; k < 6; ++k) state.counters[names[k]] = n > 0 ? parts[k] / n : 0.0;
}

void BM_Track1280x720_Flying(benchmark::State& s) { runBench(s, 2.0, static_cast<int>(s.range(0))); }
void BM_Track1280x720_Hover(benchmark::State& s) { runBench(s, 0.0, static_cast<int>(s.range(0))); }

BENCHMARK(BM_Track1280x720_Flying)->Arg(640)->Arg(480)->Unit(benchmark::kMillisecond);
void BM_Track1280x720_HoverDepth(benchmark::State& s) { runBench(s, 0.0, 640, true, s.range(0) != 0); }
void BM_Track1280x720_FlyingDepth(benchmark::State& s) { runBench(s, 2.0, 640, true, s.range(0) != 0); }

BENCHMARK(BM_Track1280x720_Hover)->Arg(640)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Track1280x720_HoverDepth)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Track1280x720_FlyingDepth)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// The pair 0.55 m apart (their discs overlap: one upper body), split_people on, split_touching off
// (0) and on (1): the cost of cutting one upper body.
void BM_Track1280x720_HoverTouching(benchmark::State& s) { runBench(s, 0.0, 640, true, true, s.range(0) != 0, 0.55); }
void BM_Track1280x720_FlyingTouching(benchmark::State& s) { runBench(s, 2.0, 640, true, true, s.range(0) != 0, 0.55); }
BENCHMARK(BM_Track1280x720_HoverTouching)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Track1280x720_FlyingTouching)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
