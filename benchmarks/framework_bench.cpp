// Framework overhead: a pipeline of trivial stages against calling the same stages directly.
// Dispatch per stage = (pipeline time - direct time) / processing stages. Target: < 2 us.
#include <stdexcept>

#include <benchmark/benchmark.h>

#include <safeland/framework/pipeline.hpp>
#include <safeland/framework/plugin_loader.hpp>

using namespace safeland;

namespace {

const char* kYaml = R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_counter
    params: {frames: 1000000000}
    inputs: {feedback: decide.decision}
  a: {plugin: safeland.detector.test_constant, inputs: {frame: camera.frame}}
  b: {plugin: safeland.detector.test_constant, inputs: {frame: camera.frame}}
  c: {plugin: safeland.detector.test_constant, inputs: {frame: camera.frame}}
  movers: {plugin: safeland.tracker.test_empty, inputs: {frame: camera.frame}}
  decide:
    plugin: safeland.decision.test_eager
    inputs: {frame: camera.frame, zones: a.zones, tracks: movers.tracks}
)";
constexpr int kStages = 6;

std::unique_ptr<Pipeline> makePipeline(int threads = 1, bool watchdog = false) {
  LoadOptions options;
  options.plugin_paths = {SAFELAND_TEST_PLUGIN_DIR};
  options.threads = threads;
  options.watchdog = watchdog;
  std::vector<ConfigError> errors;
  auto pipeline = Pipeline::loadFromString(kYaml, "bench.yaml", options, errors);
  if (!pipeline) throw std::runtime_error(errors.empty() ? "load failed" : errors[0].format());
  return pipeline;
}

// threads = 1: the serial path; 2: the same trivial stages handed to the pool (its hand-off cost,
// wall time, since the calling thread waits for the worker).
void BM_PipelineDispatch(benchmark::State& state) {
  auto pipeline = makePipeline(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(pipeline->processFrame());
  state.counters["stages"] = kStages;
}
BENCHMARK(BM_PipelineDispatch)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime();

// The stage watchdog on (default deadlines, never reached): each of the five processing stages is
// handed to its own thread and waited for, so this is the watchdog's hand-over cost per frame
// (wall time: the caller waits for the stage's thread to be scheduled).
void BM_PipelineDispatchWatchdog(benchmark::State& state) {
  auto pipeline = makePipeline(static_cast<int>(state.range(0)), true);
  for (auto _ : state) benchmark::DoNotOptimize(pipeline->processFrame());
  state.counters["stages"] = kStages;
}
BENCHMARK(BM_PipelineDispatchWatchdog)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime();

void BM_DirectCalls(benchmark::State& state) {
  auto pipeline = makePipeline();  // the same stage objects, called by hand
  auto& source = static_cast<SourceStage&>(*pipeline->stage("camera"));
  DetectorStage* detectors[] = {static_cast<DetectorStage*>(pipeline->stage("a")),
                                static_cast<DetectorStage*>(pipeline->stage("b")),
                                static_cast<DetectorStage*>(pipeline->stage("c"))};
  auto& tracker = static_cast<TrackerStage&>(*pipeline->stage("movers"));
  auto& decision_stage = static_cast<DecisionStage&>(*pipeline->stage("decide"));
  Frame frame;
  GroundTruth truth;
  ZoneList zones[3];
  TrackList tracks;
  Decision decision;
  for (auto _ : state) {
    source.applyFeedback(decision);
    benchmark::DoNotOptimize(source.read(frame, truth));
    for (int i = 0; i < 3; ++i) {
      zones[i].clear();
      benchmark::DoNotOptimize(detectors[i]->detect(frame, zones[i]));
    }
    tracks.clear();
    benchmark::DoNotOptimize(tracker.track(frame, tracks));
    DecisionInputs inputs;
    inputs.frame = &frame;
    inputs.zones = &zones[0];
    inputs.tracks = &tracks;
    decision = Decision{};
    benchmark::DoNotOptimize(decision_stage.decide(inputs, decision));
  }
  state.counters["stages"] = kStages;
}
BENCHMARK(BM_DirectCalls);

}  // namespace

// Start-up (issue 17, part 3): reading every manifest of the built-in plugin folder, as each
// `validate`, `run` and `detect` does before opening anything (manifests carry whole descriptors).
// A process parses each manifest once and reuses it while its text is unchanged, so these repeated
// scans are what the evaluation tools (a load per mission) and the fuzz targets (a load per input)
// pay: 0.37 ms against 1.81 ms when every scan parsed (0.8, the old and new framework library under
// the same binary). A one-shot command pays one first scan.
void BM_ScanManifests(benchmark::State& state) {
  std::size_t types = 0;
  for (auto _ : state) {
    PluginLoader loader;
    loader.scanDirectories({SAFELAND_BUILTIN_PLUGIN_DIR});
    if (!loader.problems().empty()) throw std::runtime_error(loader.problems().front().message);
    types = loader.offeredTypeIds().size();
    benchmark::DoNotOptimize(types);
  }
  state.counters["types"] = static_cast<double>(types);
}
BENCHMARK(BM_ScanManifests)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
