// Speed of safeland.occupancy.octomap on one core. Target (issue 6): inserting a 160x90
// down-sampled cloud at 0.25 m resolution in at most 20 ms.
//   cmake --build <build> --target octomap_occupancy_bench safeland_plugin_octomap_occupancy
//   taskset -c 1 <build>/bin/octomap_occupancy_bench
// BM_OctomapInsertAndQuery inserts every frame (insert_every_n_frames = 1): down-sampling,
// projection, PCL voxel filter, OctoMap ray casting, plus the per-frame queries.
// BM_OctomapQueryOnly runs the same frames without insertion (the map is built first), so
// insertion alone is the difference of the two. Arg = height above ground in metres.
#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>

#include <safeland/testing/stage_harness.hpp>

#include <safeland/test_scenes/box_depth.hpp>

namespace {

// 1280x720, fx 1000 (the simulator's default camera): stride 8 gives exactly 160x90 samples.
// Flat ground with two boxes and stereo-like noise sigma = 0.001 z^2.
cv::Mat benchDepth(const safeland::CameraIntrinsics& k, double height_m) {
  cv::Mat depth = safeland::testing::renderDepth(
      k, height_m, {{-0.3 * height_m, -0.2 * height_m, -0.1 * height_m, -0.05 * height_m, 2.0},
                    {0.2 * height_m, 0.1 * height_m, 0.35 * height_m, 0.25 * height_m, 4.0}});
  cv::Mat noise(depth.size(), CV_32FC1);
  cv::RNG rng(1);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 0.001 * height_m * height_m);
  depth += noise;
  return depth;
}

void run(benchmark::State& state, bool insert, double voxel_leaf_m = 0.0) {
  cv::setNumThreads(1);
  const double height_m = static_cast<double>(state.range(0));
  const auto k = safeland::makeIntrinsics(1280, 720, 1000.0);
  auto stage = safeland::testing::StageHarness::create<safeland::OccupancyStage>(
      "safeland.occupancy.octomap",
      {{"insert_every_n_frames", insert ? 1LL : 100000LL}, {"voxel_leaf_m", voxel_leaf_m},
       {"max_insert_height_m", 0.0}});
  safeland::Frame frame = safeland::testing::makeFrame(k, benchDepth(k, height_m), height_m, height_m, 0.2);
  safeland::OccupancyResult result;
  if (!insert) {
    // Build the map over the poses the loop visits, then query only.
    if (!stage->evaluate(frame, nullptr, result).isOk()) state.SkipWithError("evaluate failed");
  }
  long long i = 0;
  for (auto _ : state) {
    // The drone drifts 5 cm per frame along a 2 m loop, as in a hover or a slow descent.
    frame.vehicle.position_m.x = 0.05 * static_cast<double>(i % 40);
    frame.time_s = static_cast<double>(i) / 30.0;
    if (!stage->evaluate(frame, nullptr, result).isOk()) state.SkipWithError("evaluate failed");
    benchmark::DoNotOptimize(result.below);
    ++i;
  }
  state.SetItemsProcessed(state.iterations());
  state.SetLabel(result.reason.substr(0, result.reason.find(';', result.reason.find(';') + 1)));
}

void BM_OctomapInsertAndQuery(benchmark::State& state) { run(state, true); }
void BM_OctomapQueryOnly(benchmark::State& state) { run(state, false); }
// A coarser PCL leaf (0.5 m: a quarter of the rays) with the same 0.25 m map.
void BM_OctomapInsertLeaf050(benchmark::State& state) { run(state, true, 0.5); }

BENCHMARK(BM_OctomapInsertAndQuery)->Arg(5)->Arg(10)->Arg(12)->Arg(15)->Arg(20)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OctomapQueryOnly)->Arg(5)->Arg(10)->Arg(20)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OctomapInsertLeaf050)->Arg(10)->Arg(20)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
