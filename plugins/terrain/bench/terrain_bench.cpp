// Speed of safeland.filter.terrain on one core: one 1280x720 true-colour frame (lawn with groves,
// tests/terrain_scene.hpp) and 64 zones per iteration, seen from 40 m (0.05 m/px) and from 240 m
// (0.3 m/px, as the LoveDA tiles). Target (issue 14): at most 2 ms per 1280x720 frame.
//   <build>/bin/terrain_bench
#include <benchmark/benchmark.h>

#include <safeland/camera_model.hpp>
#include <safeland/testing/stage_harness.hpp>

#include "terrain_scene.hpp"

namespace {

using namespace safeland;

// range(0): image width; range(1): height above ground in metres with fx 800 px (40 m: 0.05 m/px,
// resampled to the 0.25 m working resolution; 240 m: 0.3 m/px, coarser than it, measured as it is).
void BM_TerrainFilter(benchmark::State& state) {
  cv::setNumThreads(1);
  const int width = static_cast<int>(state.range(0)), height = width * 9 / 16;
  cv::Mat image = terrain_test::lawn(width, height);
  for (int i = 0; i < 4; ++i) terrain_test::grove(image, 6 + 14 * i, 6 + 6 * (i % 2), 2, 2);
  Frame frame;
  frame.image_bgr = image;
  frame.intrinsics = makeIntrinsics(width, height, terrain_test::kFxPx);
  frame.rangefinder_altitude_m = static_cast<double>(state.range(1));
  ZoneList zones;
  for (int i = 0; i < 64; ++i) {
    LandingZone z;
    z.id = i + 1;
    z.center_px = {(40.0 + 150 * (i % 8)) * width / 1280, (40.0 + 85 * (i / 8)) * width / 1280};
    z.radius_px = 30;
    z.area_m2 = M_PI * 1.5 * 1.5;
    z.score = z.area_m2;
    zones.push_back(z);
  }
  auto filter = testing::StageHarness::create<ZoneFilterStage>("safeland.filter.terrain");
  ZoneList kept, vetoed;
  for (auto _ : state) {
    kept.clear();
    vetoed.clear();
    if (!filter->filter(frame, zones, kept, vetoed).isOk()) state.SkipWithError("filter failed");
    benchmark::DoNotOptimize(kept.data());
  }
  state.counters["vetoed"] = static_cast<double>(vetoed.size());
}
BENCHMARK(BM_TerrainFilter)->Args({1280, 40})->Args({1280, 240})->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
