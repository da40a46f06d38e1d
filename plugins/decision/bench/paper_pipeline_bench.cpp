// The whole paper pipeline (configs/paper.yaml: canny_plz -> motion tracker -> quadrant grid ->
// eta_gap) at 1280x720 on one core, fed by the simulator in closed loop. The simulator's rendering
// and the sinks are not part of the pipeline being measured: the iteration time is the sum of the
// per-stage timings the Pipeline records (FrameRecord::timings) for every non-source stage, and each
// stage's share of it is reported as a counter.
//
//   build/bin/decision_pipeline_bench                      # 900 frames = 30 s of mission
//   SAFELAND_BENCH_CONFIG=configs/reactive.yaml build/bin/decision_pipeline_bench
#include <cstdlib>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <yaml-cpp/yaml.h>

#include <safeland/framework/pipeline.hpp>

namespace {

std::string configPath() {
  if (const char* env = std::getenv("SAFELAND_BENCH_CONFIG")) return env;
  return std::string(SAFELAND_DECISION_CONFIG_DIR) + "/paper.yaml";
}

/// The pipeline without its sinks: logging and video are not the pipeline's work.
std::string withoutSinks(const std::string& path) {
  YAML::Node root = YAML::LoadFile(path);
  YAML::Node stages = root["stages"];
  std::vector<std::string> sinks;
  for (auto it = stages.begin(); it != stages.end(); ++it)
    if (it->second["plugin"].Scalar().rfind("safeland.sink.", 0) == 0) sinks.push_back(it->first.Scalar());
  for (const auto& name : sinks) stages.remove(name);
  YAML::Emitter out;
  out << root;
  return out.c_str();
}

void BM_PaperPipeline1280x720(benchmark::State& state) {
  cv::setNumThreads(1);
  const std::string path = configPath();
  safeland::LoadOptions options;
  // 1280x720 explicitly (the scenario's default too), and a long enough mission.
  options.overrides = {"camera.width_px=1280", "camera.height_px=720", "camera.max_duration_s=600"};
  std::vector<safeland::ConfigError> errors;
  auto pipeline = safeland::Pipeline::loadFromString(withoutSinks(path), path, options, errors);
  if (!pipeline) {
    state.SkipWithError((errors.empty() ? std::string("load failed") : errors.front().format()).c_str());
    return;
  }
  std::vector<std::string> measured;
  for (const auto& name : pipeline->stageNames())
    if (pipeline->stageKind(name) != safeland::StageKind::kSource) measured.push_back(name);
  std::map<std::string, double> total_ms;
  double all_ms = 0.0;
  long long frames = 0;
  for (auto _ : state) {
    safeland::Status status = pipeline->processFrame();
    if (status.isEndOfStream()) {  // mission over: fly it again
      pipeline->reset();
      status = pipeline->processFrame();
    }
    if (!status.isOk()) {
      state.SkipWithError(status.message().c_str());
      return;
    }
    double frame_ms = 0.0;
    for (const auto& t : pipeline->lastRecord().timings) {
      if (pipeline->stageKind(t.stage) == safeland::StageKind::kSource) continue;
      frame_ms += t.duration_ms;
      total_ms[t.stage] += t.duration_ms;
    }
    all_ms += frame_ms;
    ++frames;
    state.SetIterationTime(frame_ms / 1000.0);
  }
  state.counters["fps"] = frames > 0 && all_ms > 0 ? 1000.0 * frames / all_ms : 0.0;
  for (const auto& name : measured) {
    state.counters[name + "_ms"] = frames > 0 ? total_ms[name] / frames : 0.0;
    state.counters[name + "_share_pct"] = all_ms > 0 ? 100.0 * total_ms[name] / all_ms : 0.0;
  }
}
BENCHMARK(BM_PaperPipeline1280x720)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(900);

}  // namespace

BENCHMARK_MAIN();
