// Speed of the depth-based detectors (safeland.detector.depth_grid, safeland.detector.plane_fit)
// on one 1280x720 depth frame (10 m up, fx 1000 px: 12.8 x 7.2 m footprint, a 1 m box, a 30 deg
// slope, 2 cm depth noise, 5 % holes), one core.
#include <limits>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>

#include <safeland/depth_gaps.hpp>
#include <safeland/testing/stage_harness.hpp>

#include <safeland/test_scenes/depth_scene.hpp>

namespace {

const safeland::Frame& benchFrame() {
  static const safeland::Frame frame = [] {
    safeland::synth::DepthScene s;
    s.width_px = 1280;
    s.height_px = 720;
    s.fx_px = 1000.0;
    s.height_m = 10.0;
    s.boxes.push_back({1.0, -1.0, 3.0, 1.0, 1.0});
    s.slope_start_x_m = -4.0;
    s.slope_deg = 30.0;
    s.noise_m = 0.02;
    s.nan_fraction = 0.05;
    return s.frame();
  }();
  return frame;
}

void run(benchmark::State& state, const char* type) {
  cv::setNumThreads(1);
  std::shared_ptr<safeland::DetectorStage> det;
  try {
    det = safeland::testing::StageHarness::create<safeland::DetectorStage>(type);
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  const safeland::Frame& f = benchFrame();
  safeland::ZoneList zones;
  for (auto _ : state) {
    zones.clear();
    benchmark::DoNotOptimize(det->detect(f, zones));
  }
  state.SetLabel(std::to_string(zones.size()) + " zones");
}

void BM_DepthGrid(benchmark::State& state) { run(state, "safeland.detector.depth_grid"); }
void BM_PlaneFit(benchmark::State& state) { run(state, "safeland.detector.plane_fit"); }

}  // namespace

// safeland::depth_gaps on the paper pipeline's depth (1280x720, fx 1000 px, 25 m, limit 0.5 m):
// arg 0 = 1 % scattered missing pixels (the simulator's sensor noise: the quick exit), arg 1 = the
// same plus a 1.2 m hole (both distance transforms run). What canny_plz's depth check adds per frame.
void BM_DepthGapFinder(benchmark::State& state) {
  cv::Mat depth(720, 1280, CV_32FC1, cv::Scalar(25.0f));
  cv::RNG rng(1);
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u)
      if (rng.uniform(0.0, 1.0) < 0.01) depth.at<float>(v, u) = std::numeric_limits<float>::quiet_NaN();
  if (state.range(0) == 1) depth(cv::Rect(600, 340, 48, 48)).setTo(std::numeric_limits<float>::quiet_NaN());
  safeland::DepthGapFinder finder;
  int found = 0;
  for (auto _ : state) {
    found = finder.find(depth, 1000.0, 25.0, 0.5);
    benchmark::DoNotOptimize(found);
  }
  state.counters["wide_px"] = found;
}
BENCHMARK(BM_DepthGapFinder)->DenseRange(0, 1)->ArgName("hole")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DepthGrid)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PlaneFit)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
