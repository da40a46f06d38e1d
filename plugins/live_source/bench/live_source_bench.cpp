// Capture-to-send latency of a live pipeline on fixed inputs, and the live source's per-frame
// telemetry work (plugins/live_source/README.md, "Latency").
//
// BM_CaptureToSend: safeland.source.live playing a fixed 640x480 MJPEG file at 1000 frames/s (so
// a frame is always waiting: the figure is the pipeline's own part of the latency) with telemetry
// history from a second Link, the canny_plz detector, the reactive decision, and the MAVLink sink
// sending to a third Link on UDP loopback. The iteration time is manual: from the frame's capture
// stamp (Frame::capture_steady_s) to the return of the sinks (the MAVLink sink sends LANDING_TARGET
// inside write), i.e. what RunSummary::capture_to_send_* report in a run.
// BM_TelemetryAtFrameTime: telemetryAt over full histories (512 samples of each message).
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include <benchmark/benchmark.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <safeland/framework/pipeline.hpp>
#include <safeland/mavlink/link.hpp>

#include <safeland/telemetry/at_time.hpp>

namespace {

namespace fs = std::filesystem;
namespace ml = safeland::mavlink;
using namespace safeland;
using namespace safeland::telemetry;

std::string writeVideo(const fs::path& dir, int frames) {
  const std::string path = (dir / "bench.avi").string();
  cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30.0, cv::Size(640, 480));
  cv::RNG rng(11);
  for (int i = 0; i < frames; ++i) {
    cv::Mat image(480, 640, CV_8UC3);
    rng.fill(image, cv::RNG::UNIFORM, 40, 200);
    cv::GaussianBlur(image, image, cv::Size(5, 5), 0);
    cv::rectangle(image, cv::Rect(200, 120, 240, 240), cv::Scalar(80, 150, 80), cv::FILLED);
    writer.write(image);
  }
  return path;
}

void BM_CaptureToSend(benchmark::State& state) {
  const fs::path dir = fs::temp_directory_path() / ("live_source_bench_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string video = writeVideo(dir, 60);
  auto source_link = ml::Link::open("udpin:127.0.0.1:0");
  auto ground_station = ml::Link::open("udpin:0.0.0.0:0");
  auto autopilot = ml::Link::open("udpout:127.0.0.1:" + std::to_string(source_link->localPort()));
  std::atomic<bool> stop{false};
  std::thread telemetry([&] {
    for (int i = 0; !stop; ++i) {
      ml::LocalPositionNed p;
      p.z = -10.0f;
      autopilot->send(p);
      autopilot->send(ml::Attitude{});
      ml::DistanceSensor d;
      d.current_distance = 1000, d.min_distance = 20, d.max_distance = 4000, d.orientation = 25;
      autopilot->send(d);
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const std::string yaml = R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.live
    params: {video_file: ")" + video + R"(", file_fps: 1000, fx_px: 600, endpoint: "udpin:127.0.0.1:0", telemetry_max_age_s: 0.2}
  zones:
    plugin: safeland.detector.canny_plz
    inputs: {frame: camera.frame}
  mission:
    plugin: safeland.decision.reactive
    params: {require_tracks: false}
    inputs: {frame: camera.frame, zones: zones.zones}
  autopilot:
    plugin: safeland.sink.mavlink
    params: {endpoint: "udpout:127.0.0.1:)" + std::to_string(ground_station->localPort()) + R"(", guided: true, landing_target_hz: 100}
)";
  std::vector<ConfigError> errors;
  auto pipeline = Pipeline::loadFromString(yaml, (dir / "bench.yaml").string(), LoadOptions{}, errors);
  if (!pipeline) {
    state.SkipWithError(errors.empty() ? "pipeline did not load" : errors[0].format().c_str());
    stop = true;
    telemetry.join();
    return;
  }
  pipeline->openSinks((dir / "out").string());
  double sum_processing_ms = 0;
  long long frames = 0;
  for (auto _ : state) {
    Status s;
    do {
      s = pipeline->processFrame();
    } while (s.isNotReady());
    if (s.isEndOfStream()) {  // the file ended: play it again
      pipeline->reset();
      do {
        s = pipeline->processFrame();
      } while (s.isNotReady());
    }
    const auto sent = std::chrono::steady_clock::now();
    const FrameRecord& r = pipeline->lastRecord();
    state.SetIterationTime(seconds(sent) - r.capture_steady_s);
    for (const auto& t : r.timings) sum_processing_ms += t.duration_ms;
    ++frames;
  }
  state.counters["processing_ms"] = frames > 0 ? sum_processing_ms / frames : 0.0;
  pipeline->closeSinks(RunSummary{});
  pipeline.reset();
  stop = true;
  telemetry.join();
  fs::remove_all(dir);
}
BENCHMARK(BM_CaptureToSend)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(300);

void BM_TelemetryAtFrameTime(benchmark::State& state) {
  TelemetryInput in;
  const double t0 = 1000.0;
  for (int i = 0; i < 512; ++i) {
    auto stamp = [&](auto m) { return Timed<decltype(m)>{t0 + 0.02 * i, m}; };
    ml::LocalPositionNed p;
    p.x = 0.01f * i, p.z = -10.0f;
    in.position.push_back(stamp(p));
    ml::Attitude a;
    a.yaw = 0.001f * i;
    in.attitude.push_back(stamp(a));
    ml::DistanceSensor d;
    d.current_distance = 1000, d.min_distance = 20, d.max_distance = 4000, d.orientation = 25;
    in.distance.push_back(stamp(d));
  }
  TelemetryOptions o;
  double t = t0 + 0.02 * 511 - 0.005;
  for (auto _ : state) {
    TelemetryResult r = telemetryAt(in, t, o);
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_TelemetryAtFrameTime)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
