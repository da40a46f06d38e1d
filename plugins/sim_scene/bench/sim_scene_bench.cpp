/// Rendering speed of safeland.source.sim_scene on one core (cv::setNumThreads(1)).
/// Target (issue 3): 1280x720 with depth at >= 200 frames per second.
#include <benchmark/benchmark.h>

#include <opencv2/core.hpp>

#include <safeland/testing/stage_harness.hpp>

namespace {

/// Frames of the random dynamic scene (obstacles, moving objects, noise, depth) while the drone
/// flies a scripted path (2 m/s forward, descending 0.3 m/s), so that the view and the pyramid
/// level change. CPU time per frame; fps = frames / CPU second.
void renderScene(benchmark::State& state, std::map<std::string, safeland::ParamValue> params) {
  cv::setNumThreads(1);
  params["max_duration_s"] = 1e6;
  params["control"] = std::string("script");
  params["set"] = std::string("drone.script=[{mode: velocity, velocity_mps: [2, 1, -0.3]}]");
  auto source = safeland::testing::StageHarness::create<safeland::SourceStage>("safeland.source.sim_scene", params);
  safeland::Frame frame;
  safeland::GroundTruth truth;
  long long frames = 0;
  for (auto _ : state) {
    if (!source->read(frame, truth).isOk()) {
      // Touched down (the script descends): start the flight again; the scene is kept.
      source->reset();
      if (!source->read(frame, truth).isOk()) {
        state.SkipWithError("source stopped");
        break;
      }
    }
    benchmark::DoNotOptimize(frame.image_bgr.data);
    ++frames;
  }
  state.counters["fps"] = benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsRate);
}

void BM_SimScene720pDepth(benchmark::State& state) {
  renderScene(state, {{"random_seed", 7LL}, {"width_px", 1280LL}, {"height_px", 720LL}, {"depth", 1LL},
                      {"depth_invalid_fraction", 0.01}});
}
void BM_SimScene720pNoDepth(benchmark::State& state) {
  renderScene(state, {{"random_seed", 7LL}, {"width_px", 1280LL}, {"height_px", 720LL}, {"depth", 0LL}});
}
void BM_SimScene720pDepthNoNoise(benchmark::State& state) {
  renderScene(state, {{"random_seed", 7LL}, {"width_px", 1280LL}, {"height_px", 720LL}, {"depth", 1LL},
                      {"image_noise_sigma", 0.0}, {"depth_noise_k", 0.0}});
}
void BM_SimSceneHalfScale(benchmark::State& state) {
  renderScene(state, {{"random_seed", 7LL}, {"render_scale", 0.5}, {"depth", 1LL}});
}

}  // namespace

BENCHMARK(BM_SimScene720pDepth)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_SimScene720pNoDepth)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_SimScene720pDepthNoNoise)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_SimSceneHalfScale)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK_MAIN();
