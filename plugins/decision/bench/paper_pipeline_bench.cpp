// The whole paper pipeline (configs/paper.yaml: canny_plz -> motion tracker -> quadrant grid ->
// eta_gap) at 1280x720 on one core, fed by the simulator in closed loop.
//
// The pipeline's stages are loaded and configured by safeland::Pipeline from the YAML, then called
// directly in the order and wiring of the YAML (source -> detector, tracker -> occupancy(zones) ->
// decision -> feedback to the source; a zone filter after the detector is timed with it), so that each perception/decision stage can be timed with
// the thread's CPU clock: on the shared team machine wall-clock per-stage times (what
// FrameRecord::timings holds) mostly measure the other processes. The iteration time is the CPU
// time of the four measured stages (the simulator's rendering is not part of the pipeline being
// measured); each stage's share and the wall-clock rate are reported as counters.
//
//   build/bin/decision_pipeline_bench                       # 600 frames = 20 s of mission
//   SAFELAND_BENCH_FRAMES=100 build/bin/decision_pipeline_bench
//   SAFELAND_BENCH_CONFIG=configs/reactive.yaml build/bin/decision_pipeline_bench
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <yaml-cpp/yaml.h>

#include <safeland/framework/pipeline.hpp>

namespace {

using namespace safeland;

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

long long benchFrames() {
  if (const char* env = std::getenv("SAFELAND_BENCH_FRAMES")) return std::max(1LL, std::atoll(env));
  return 600;
}

double threadCpuS() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

void BM_PaperPipeline1280x720(benchmark::State& state) {
  cv::setNumThreads(1);
  const std::string path = configPath();
  LoadOptions options;
  options.overrides = {"camera.width_px=1280", "camera.height_px=720", "camera.render_scale=1",
                       "camera.max_duration_s=600"};
  std::vector<ConfigError> errors;
  auto pipeline = Pipeline::loadFromString(withoutSinks(path), path, options, errors);
  if (!pipeline) {
    state.SkipWithError((errors.empty() ? std::string("load failed") : errors.front().format()).c_str());
    return;
  }
  SourceStage* source = nullptr;
  DetectorStage* detector = nullptr;
  TrackerStage* tracker = nullptr;
  OccupancyStage* occupancy = nullptr;
  DecisionStage* decision_stage = nullptr;
  ZoneFilterStage* zone_filter = nullptr;  // optional: timed as part of the zones share
  std::string names[4];
  for (const auto& name : pipeline->stageNames()) {
    Stage* stage = pipeline->stage(name);
    switch (pipeline->stageKind(name)) {
      case StageKind::kSource: source = static_cast<SourceStage*>(stage); break;
      case StageKind::kDetector: detector = static_cast<DetectorStage*>(stage), names[0] = name; break;
      case StageKind::kTracker: tracker = static_cast<TrackerStage*>(stage), names[1] = name; break;
      case StageKind::kOccupancy: occupancy = static_cast<OccupancyStage*>(stage), names[2] = name; break;
      case StageKind::kDecision: decision_stage = static_cast<DecisionStage*>(stage), names[3] = name; break;
      case StageKind::kZoneFilter:
        if (zone_filter) {
          state.SkipWithError("this benchmark chains at most one zone filter after the detector");
          return;
        }
        zone_filter = static_cast<ZoneFilterStage*>(stage);
        break;
      case StageKind::kFrameFilter:
        state.SkipWithError("this benchmark has no frame filter step");
        return;
      case StageKind::kSink: break;
    }
  }
  if (!source || !detector || !tracker || !occupancy || !decision_stage) {
    state.SkipWithError("the pipeline needs a source, a detector, a tracker, an occupancy and a decision stage");
    return;
  }
  Frame frame;
  GroundTruth truth;
  ZoneList zones, detected, vetoed;
  TrackList tracks;
  OccupancyResult occ;
  Decision decision;
  double cpu_s[4] = {0, 0, 0, 0};
  long long frames = 0;
  long long landings = 0;
  const auto wall_start = std::chrono::steady_clock::now();
  double wall_stages_s = 0.0;
  for (auto _ : state) {
    Status status = source->read(frame, truth);
    if (status.isEndOfStream()) {  // mission over: fly it again
      ++landings;
      pipeline->reset();
      status = source->read(frame, truth);
    }
    if (!status.isOk()) {
      state.SkipWithError(status.message().c_str());
      return;
    }
    const auto w0 = std::chrono::steady_clock::now();
    std::string fault;
    const double t0 = threadCpuS();
    zones.clear();
    bool zones_ok;
    if (zone_filter) {
      detected.clear();
      vetoed.clear();
      zones_ok = detector->detect(frame, detected).isOk() && zone_filter->filter(frame, detected, zones, vetoed).isOk();
    } else {
      zones_ok = detector->detect(frame, zones).isOk();
    }
    const double t1 = threadCpuS();
    tracks.clear();
    const bool tracks_ok = tracker->track(frame, tracks).isOk();
    const double t2 = threadCpuS();
    occ = OccupancyResult{};
    const bool occ_ok = occupancy->evaluate(frame, zones_ok ? &zones : nullptr, occ).isOk();
    const double t3 = threadCpuS();
    if (!zones_ok) fault += "zones failed; ";
    if (!tracks_ok) fault += "tracks failed; ";
    if (!occ_ok) fault += "occupancy failed; ";
    DecisionInputs in{&frame, zones_ok ? &zones : nullptr, tracks_ok ? &tracks : nullptr, occ_ok ? &occ : nullptr, fault};
    decision_stage->decide(in, decision);
    const double t4 = threadCpuS();
    wall_stages_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
    source->applyFeedback(decision);
    cpu_s[0] += t1 - t0;
    cpu_s[1] += t2 - t1;
    cpu_s[2] += t3 - t2;
    cpu_s[3] += t4 - t3;
    ++frames;
    state.SetIterationTime(t4 - t0);
  }
  const double total_s = cpu_s[0] + cpu_s[1] + cpu_s[2] + cpu_s[3];
  state.counters["fps_cpu"] = total_s > 0 ? frames / total_s : 0.0;
  state.counters["fps_wall"] = wall_stages_s > 0 ? frames / wall_stages_s : 0.0;
  state.counters["missions_completed"] = static_cast<double>(landings);
  (void)wall_start;
  for (int i = 0; i < 4; ++i) {
    state.counters[names[i] + "_ms"] = frames > 0 ? 1000.0 * cpu_s[i] / frames : 0.0;
    state.counters[names[i] + "_share_pct"] = total_s > 0 ? 100.0 * cpu_s[i] / total_s : 0.0;
  }
  state.SetLabel("last state " + std::string(toString(decision.state)));
}
BENCHMARK(BM_PaperPipeline1280x720)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(benchFrames());

}  // namespace

BENCHMARK_MAIN();
