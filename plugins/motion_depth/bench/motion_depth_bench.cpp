// Speed of safeland.filter.motion_depth on one core at 1280x720 (issue 14 targets: at most 8 ms per
// keyframe pair, at most 3 ms per frame on average). Fixed inputs: exact views of the textured box
// scene (tests/box_scene.hpp) at 30 m. Arguments: flow_preset 0 ultrafast, 1 fast, 2 medium (default);
// working_width_px 640 (default) or 320; ground_residual_degree 2 (default), 0 in the cost comparison.
//   <build>/bin/motion_depth_bench
//   - KeyframePair: every call measures a pair (the two views alternate, baseline / height 0.07);
//   - Frame: a pass of 18 frames 0.1 m apart, the pair measured once (baseline_ratio 0.06), the
//     other 17 rendered from the height map: the mean per frame of a drone flying at 3 m/s, 30 fps.
#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>

#include <safeland/testing/stage_harness.hpp>

#include "box_scene.hpp"

namespace {

using namespace safeland;

constexpr double kHeightM = 30.0, kFxPx = 800.0;
const cv::Size kSize(1280, 720);
const char* const kPresets[] = {"ultrafast", "fast", "medium"};  // the benchmark argument

// Arguments: preset, working width, and optionally the ground residual's degree (default 2).
std::shared_ptr<FrameFilterStage> motionDepth(const benchmark::State& state) {
  const long long degree = state.range(2);
  return testing::StageHarness::create<FrameFilterStage>(
      "safeland.filter.motion_depth", {{"mode", std::string("replace")}, {"flow_preset", std::string(kPresets[state.range(0)])},
                                       {"working_width_px", static_cast<long long>(state.range(1))}, {"ground_residual_degree", degree}});
}

void BM_MotionDepthKeyframePair(benchmark::State& state) {
  cv::setNumThreads(1);
  const motion_depth_test::BoxScene scene;
  cv::Mat truth;
  const Frame a = scene.view(0, 0, kHeightM, kFxPx, truth, kSize), b = scene.view(0.07 * kHeightM, 0, kHeightM, kFxPx, truth, kSize);
  auto filter = motionDepth(state);
  state.SetLabel(kPresets[state.range(0)]);
  Frame out;
  filter->filter(a, out);
  bool next_b = true;
  for (auto _ : state) {
    if (!filter->filter(next_b ? b : a, out).isOk()) state.SkipWithError("filter failed");
    next_b = !next_b;
    benchmark::DoNotOptimize(out.depth_m.data);
  }
}
BENCHMARK(BM_MotionDepthKeyframePair)->ArgsProduct({{0, 1, 2}, {640, 320}, {2}})->Unit(benchmark::kMillisecond);
// What the ground residual costs: medium at 640 px, degree 0 (off) against 2 (the default), in one run.
BENCHMARK(BM_MotionDepthKeyframePair)->Args({2, 640, 0})->Args({2, 640, 2})->Name("BM_MotionDepthKeyframePair/ground_residual")->Unit(benchmark::kMillisecond);

void BM_MotionDepthFrame(benchmark::State& state) {
  cv::setNumThreads(1);
  const motion_depth_test::BoxScene scene;
  cv::Mat truth;
  std::vector<Frame> pass;
  for (int i = 0; i <= 18; ++i) pass.push_back(scene.view(0.1 * i, 0, kHeightM, kFxPx, truth, kSize));
  auto filter = motionDepth(state);
  state.SetLabel(kPresets[state.range(0)]);
  Frame out;
  for (auto _ : state) {
    state.PauseTiming();
    filter->reset();
    filter->filter(pass[0], out);  // first keyframe
    state.ResumeTiming();
    for (std::size_t i = 1; i < pass.size(); ++i)
      if (!filter->filter(pass[i], out).isOk()) state.SkipWithError("filter failed");
    benchmark::DoNotOptimize(out.depth_m.data);
  }
  state.SetItemsProcessed(state.iterations() * (pass.size() - 1));
  state.counters["ms_per_frame"] = benchmark::Counter(static_cast<double>(pass.size() - 1) * state.iterations() / 1000.0,
                                                      benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_MotionDepthFrame)->ArgsProduct({{0, 1, 2}, {640, 320}, {2}})->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
