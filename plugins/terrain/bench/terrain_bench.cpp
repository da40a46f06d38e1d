// Speed of safeland.filter.terrain on one core: one 1280x720 true-colour frame (lawn with groves,
// tests/terrain_scene.hpp) and 64 zones per iteration, seen from 40 m (0.05 m/px: a 1/5 working
// image), 38 m (1/5.26, as most heights give: OpenCV's INTER_AREA takes its fast box-average path
// only for integer factors) and 240 m (0.3 m/px, as the LoveDA tiles). Target (issue 14): at most
// 2 ms per 1280x720 frame.
//   <build>/bin/terrain_bench
#include <map>
#include <string>

#include <benchmark/benchmark.h>

#include <safeland/camera_model.hpp>
#include <safeland/testing/stage_harness.hpp>

#include "terrain_scene.hpp"

namespace {

using namespace safeland;

// range(0): image width; range(1): height above ground in metres with fx 800 px (40 m: 0.05 m/px,
// resampled to the 0.25 m working resolution; 240 m: 0.3 m/px, coarser than it, measured as it is);
// range(2): the scene, 0 lawn with groves (no cast shadow on non-vegetation: the shadow-caster rule
// finds no direction), 1 the plaza with a roof and trees of tests/terrain_scene.hpp (a direction is
// found and every zone is walked from); range(3): the shadow-caster rule on (1) or off (0,
// cast_shadow_ratio 0), for its cost as a ratio of the same run.
void BM_TerrainFilter(benchmark::State& state) {
  cv::setNumThreads(1);
  const int width = static_cast<int>(state.range(0)), height = width * 9 / 16;
  const int scene = static_cast<int>(state.range(2));
  cv::Mat image = scene == 1 ? terrain_test::plazaWithRoof(true, width, height) : terrain_test::lawn(width, height);
  if (scene == 0)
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
  std::map<std::string, ParamValue> params;
  if (state.range(3) == 0) params["cast_shadow_ratio"] = 0.0;
  auto filter = testing::StageHarness::create<ZoneFilterStage>("safeland.filter.terrain", params);
  ZoneList kept, vetoed;
  for (auto _ : state) {
    kept.clear();
    vetoed.clear();
    if (!filter->filter(frame, zones, kept, vetoed).isOk()) state.SkipWithError("filter failed");
    benchmark::DoNotOptimize(kept.data());
  }
  state.counters["vetoed"] = static_cast<double>(vetoed.size());
}
BENCHMARK(BM_TerrainFilter)
    ->ArgsProduct({{1280}, {40, 38, 240}, {0, 1}, {1, 0}})
    ->ArgNames({"width", "height_m", "scene", "casters"})
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
