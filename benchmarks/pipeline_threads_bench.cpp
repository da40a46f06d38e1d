// The paper's pipelines (configs/paper.yaml, and the paper's method alone, paper_as_published.yaml)
// and the camera-only pipeline (camera_only.yaml: motion depth and the terrain filter, no depth camera)
// on simulator frames at 1280x720, run by safeland::Pipeline with 1 and with 2 graph threads in one
// process, so that the 2-thread / 1-thread ratio is measured under the same machine load.
//
// The frames are rendered once per pipeline, before timing, by the pipeline itself in closed loop
// (the simulator follows its decisions), and deep-copied; each iteration then runs one frame through
// every processing stage (processGivenFrame: the source's rendering and the sinks are not timed,
// as in decision_pipeline_bench). The recorded frames are replayed in order, the stages reset at
// each wrap. Time is wall time (UseRealTime): with two threads the CPU time of the calling
// thread is not the pipeline's time. Counters: fps, and the p50/p99 frame latency in ms.
//
// On the shared team machine other processes take cores, so beside the measured fps the benchmark
// reports what the stages' own CPU times say (load-independent, from FrameRecord::timings' cpu_ms):
// work_cpu_ms, their sum per frame (one core's frame time on an idle machine), and
// critical_path_cpu_ms, the longest chain of dependent stages (the frame time no number of idle
// cores can beat). They are bounds computed from measurements, not measured frame rates.
//
// Variants: threads=1 with OpenCV on one thread (the 1-core figure), threads=1 with OpenCV's own
// pool on every core (what `safeland run --threads 1` does), threads=2 (the pool sets OpenCV to one
// thread per graph thread).
//
//   cmake --build build --target pipeline_threads_bench
//   build/bin/pipeline_threads_bench --benchmark_min_time=3 --benchmark_repetitions=3
//   SAFELAND_BENCH_FRAMES=150 build/bin/pipeline_threads_bench     # frames recorded (default 300)
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core/utility.hpp>
#include <yaml-cpp/yaml.h>

#include <safeland/framework/pipeline.hpp>
#include <safeland/framework/plugin_loader.hpp>

namespace {

using namespace safeland;

const char* kConfigs[] = {"paper.yaml", "paper_as_published.yaml", "camera_only.yaml"};

std::string configPath(int config) { return std::string(SAFELAND_SOURCE_DIR) + "/configs/" + kConfigs[config]; }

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
  return 300;
}

std::unique_ptr<Pipeline> loadPipeline(int config, int threads, std::string& error) {
  const std::string path = configPath(config);
  LoadOptions options;
  options.threads = threads;
  options.overrides = {"camera.width_px=1280", "camera.height_px=720", "camera.render_scale=1", "camera.max_duration_s=600"};
  std::vector<ConfigError> errors;
  auto pipeline = Pipeline::loadFromString(withoutSinks(path), path, options, errors);
  if (!pipeline) error = errors.empty() ? "load failed" : errors.front().format();
  return pipeline;
}

/// Simulator frames of `config`'s own closed-loop run, rendered once per process.
const std::vector<Frame>& simulatorFrames(int config, std::string& error) {
  static std::map<int, std::vector<Frame>> recorded;
  auto& frames = recorded[config];
  if (!frames.empty()) return frames;
  auto pipeline = loadPipeline(config, 1, error);
  if (!pipeline) return frames;
  const std::string frame_stream = pipeline->outputStream("camera", "frame");
  for (long long i = 0; i < benchFrames(); ++i) {
    const Status status = pipeline->processFrame();
    if (status.isEndOfStream()) break;
    const Frame* frame = pipeline->stream<Frame>(frame_stream);
    if (!status.isOk() || !frame) {
      error = "recording frame " + std::to_string(i) + ": " + status.message();
      frames.clear();
      return frames;
    }
    frames.push_back(keepCopy(*frame));
  }
  return frames;
}

/// Per timed stage (in record.timings order): the timed stages whose outputs it reads this frame.
std::vector<std::vector<std::size_t>> stageProducers(const Pipeline& pipeline) {
  std::vector<std::string> timed;
  for (const auto& name : pipeline.stageNames())
    if (pipeline.stageKind(name) != StageKind::kSink) timed.push_back(name);
  std::map<std::string, std::size_t> producer_of;  // stream -> timed stage index
  for (std::size_t i = 0; i < timed.size(); ++i)
    for (const auto& port : pipeline.loader().find(pipeline.stageType(timed[i]))->descriptor.outputs)
      producer_of[pipeline.outputStream(timed[i], port.name)] = i;
  std::vector<std::vector<std::size_t>> producers(timed.size());
  for (std::size_t i = 0; i < timed.size(); ++i)
    for (const auto& port : pipeline.loader().find(pipeline.stageType(timed[i]))->descriptor.inputs) {
      if (port.delayed) continue;  // the feedback: last frame's decision
      const auto it = producer_of.find(pipeline.inputStream(timed[i], port.name));
      if (it != producer_of.end()) producers[i].push_back(it->second);
    }
  return producers;
}

double percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0.0;
  const std::size_t index = std::min(values.size() - 1, static_cast<std::size_t>(p / 100.0 * static_cast<double>(values.size())));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(index), values.end());
  return values[index];
}

// args: config index, graph threads, OpenCV threads (0 = leave OpenCV's default pool).
void BM_PaperPipelineThreads(benchmark::State& state) {
  const int config = static_cast<int>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  const int opencv_threads = static_cast<int>(state.range(2));
  const int opencv_default = cv::getNumThreads();
  cv::setNumThreads(1);  // recording is not measured
  std::string error;
  const std::vector<Frame>& frames = simulatorFrames(config, error);
  auto pipeline = frames.empty() ? nullptr : loadPipeline(config, threads, error);
  if (!pipeline) {
    cv::setNumThreads(opencv_default);
    state.SkipWithError(error.c_str());
    return;
  }
  cv::setNumThreads(opencv_threads == 0 ? opencv_default : opencv_threads);
  std::vector<double> frame_ms;
  const auto producers = stageProducers(*pipeline);
  double work_cpu_ms = 0.0, critical_path_cpu_ms = 0.0;
  std::vector<double> finish_ms(producers.size());
  std::size_t next = 0;
  for (auto _ : state) {
    if (next == frames.size()) {
      state.PauseTiming();
      pipeline->reset();  // the tracker and the mission start again with the recording
      next = 0;
      state.ResumeTiming();
    }
    const auto start = std::chrono::steady_clock::now();
    const Status status = pipeline->processGivenFrame(frames[next++]);
    frame_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
    if (!status.isOk()) {
      state.SkipWithError(status.message().c_str());
      break;
    }
    // The source's entry is the given frame (0 ms): only the processing stages count.
    const auto& timings = pipeline->lastRecord().timings;
    double longest_ms = 0.0;
    for (std::size_t i = 0; i < timings.size() && i < finish_ms.size(); ++i) {
      double ready_ms = 0.0;
      for (std::size_t p : producers[i]) ready_ms = std::max(ready_ms, finish_ms[p]);
      finish_ms[i] = ready_ms + timings[i].cpu_ms;
      longest_ms = std::max(longest_ms, finish_ms[i]);
      work_cpu_ms += timings[i].cpu_ms;
    }
    critical_path_cpu_ms += longest_ms;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["p50_ms"] = percentile(frame_ms, 50);
  state.counters["p99_ms"] = percentile(frame_ms, 99);
  state.counters["graph_threads"] = pipeline->threads();
  const double frames_run = std::max<double>(1.0, static_cast<double>(frame_ms.size()));
  state.counters["work_cpu_ms"] = work_cpu_ms / frames_run;
  state.counters["critical_path_cpu_ms"] = critical_path_cpu_ms / frames_run;
  state.SetLabel(std::string(kConfigs[config]) + (opencv_threads == 0 ? ", OpenCV default pool" : ""));
  pipeline.reset();  // a parallel pool restores OpenCV's thread count when it goes
  cv::setNumThreads(opencv_default);
}

void threadVariants(benchmark::internal::Benchmark* b) {
  for (int config = 0; config < 3; ++config) {
    b->Args({config, 1, 1});
    b->Args({config, 2, 1});
    b->Args({config, 1, 0});
  }
  b->ArgNames({"config", "threads", "opencv_threads"});
}
BENCHMARK(BM_PaperPipelineThreads)->Apply(threadVariants)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
