// Speed of safeland.occupancy.quadrant_grid on one core: one 1280x720 depth frame per iteration.
// Target (issue 6): at most 0.5 ms per frame.
//   cmake --build <build> --target quadrant_grid_bench safeland_plugin_quadrant_grid
//   <build>/bin/quadrant_grid_bench
#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>

#include <safeland/testing/stage_harness.hpp>

#include <safeland/test_scenes/box_depth.hpp>

namespace {

// Flat ground at 10 m with a 2 m box under one quadrant, stereo-like noise and 5 % NaN holes.
cv::Mat benchDepth(const safeland::CameraIntrinsics& k) {
  cv::Mat depth = safeland::testing::renderDepth(k, 10.0, {{-5.0, -3.0, -1.5, -0.8, 2.0}});
  cv::Mat noise(depth.size(), CV_32FC1);
  cv::RNG rng(1);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 0.1);
  depth += noise;
  cv::Mat holes(depth.size(), CV_32FC1);
  rng.fill(holes, cv::RNG::UNIFORM, 0.0, 1.0);
  depth.setTo(std::numeric_limits<float>::quiet_NaN(), holes < 0.05);
  return depth;
}

void runQuadrantGrid(benchmark::State& state, bool ray_length) {
  cv::setNumThreads(1);
  const auto k = safeland::makeIntrinsics(1280, 720, 1000.0);
  auto stage = safeland::testing::StageHarness::create<safeland::OccupancyStage>(
      "safeland.occupancy.quadrant_grid",
      {{"rows", static_cast<long long>(state.range(0))}, {"cols", static_cast<long long>(state.range(0))},
       {"depth_is_ray_length", ray_length}});
  const safeland::Frame frame = safeland::testing::makeFrame(k, benchDepth(k), 10.0, 10.0, 0.3);
  safeland::OccupancyResult result;
  for (auto _ : state) {
    if (!stage->evaluate(frame, nullptr, result).isOk()) state.SkipWithError("evaluate failed");
    benchmark::DoNotOptimize(result.steer_magnitude);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["Mpx_per_s"] = benchmark::Counter(1280.0 * 720.0 * state.iterations() / 1e6,
                                                   benchmark::Counter::kIsRate);
}

void BM_QuadrantGrid1280x720(benchmark::State& state) { runQuadrantGrid(state, false); }
void BM_QuadrantGrid1280x720RayLength(benchmark::State& state) { runQuadrantGrid(state, true); }

BENCHMARK(BM_QuadrantGrid1280x720)->Arg(2)->Arg(4)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_QuadrantGrid1280x720RayLength)->Arg(2)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
