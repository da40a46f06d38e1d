// Cost per frame of safeland.sink.overlay_video at 1280 x 720: drawing alone, and drawing plus
// encoding (mp4v, MJPG), with 10 zones, 5 tracks, a 2 x 2 grid and a decision.
#include <unistd.h>

#include <filesystem>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/testing/stage_harness.hpp>

namespace {

struct Scene {
  safeland::Frame frame;
  safeland::ZoneList zones;
  safeland::TrackList tracks;
  safeland::OccupancyResult occupancy;
  safeland::Decision decision;
  safeland::FrameRecord record;

  Scene(int width, int height) {
    frame.image_bgr = cv::Mat(height, width, CV_8UC3);
    cv::randu(frame.image_bgr, cv::Scalar::all(40), cv::Scalar::all(200));
    frame.intrinsics = safeland::makeIntrinsics(width, height, 1000.0);
    frame.rangefinder_altitude_m = 25.0;
    for (int i = 0; i < 10; ++i) {
      safeland::LandingZone z;
      z.id = i;
      z.center_px = {100.0 + 110 * i, 200.0 + 30 * (i % 3)};
      z.radius_px = 40 + 5 * i;
      z.diameter_m = 2 * z.radius_px * 0.025;
      z.area_m2 = 3.14159 * z.diameter_m * z.diameter_m / 4;
      zones.push_back(z);
    }
    for (int i = 0; i < 5; ++i) {
      safeland::Track t;
      t.id = i;
      t.confirmed = true;
      t.box_px = {150.0 + 200 * i, 500, 40, 60};
      t.center_px = {170.0 + 200 * i, 530};
      t.velocity_px_per_s = {30, -10};
      t.speed_mps = 1.4;
      tracks.push_back(t);
    }
    occupancy.valid = true;
    occupancy.rows = occupancy.cols = 2;
    for (int k = 0; k < 4; ++k) {
      safeland::OccupancyCell c;
      c.row = k / 2;
      c.col = k % 2;
      c.state = safeland::CellState::kFree;
      c.mean_depth_m = 25;
      occupancy.cells.push_back(c);
    }
    occupancy.freest_cell = 1;
    occupancy.steer_direction_ground = {0.7, -0.7};
    occupancy.steer_magnitude = 0.6;
    decision.state = safeland::MissionState::kApproach;
    decision.reason = "approaching zone 3: no object reaches it within 20 s of the drone's arrival";
    decision.has_target = true;
    decision.target = zones[3];
    using safeland::StreamType;
    record.streams = {{"camera.frame", StreamType::kFrame, true, "", &frame},
                      {"zones.zones", StreamType::kZones, true, "", &zones},
                      {"tracks.tracks", StreamType::kTracks, true, "", &tracks},
                      {"below.occupancy", StreamType::kOccupancy, true, "", &occupancy},
                      {"mission.decision", StreamType::kDecision, true, "", &decision}};
  }
};

void run(benchmark::State& state, const std::map<std::string, safeland::ParamValue>& params) {
  const auto dir = std::filesystem::temp_directory_path() / ("safeland_overlay_bench_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  auto sink = safeland::testing::StageHarness::create<safeland::SinkStage>("safeland.sink.overlay_video", params);
  if (!sink->open({"bench.yaml", dir.string()}).isOk()) state.SkipWithError("open failed");
  Scene scene(1280, 720);
  std::int64_t n = 0;
  for (auto _ : state) {
    scene.record.sequence = n;
    scene.record.time_s = n / 30.0;
    ++n;
    if (!sink->write(scene.record).isOk()) state.SkipWithError("write failed");
  }
  sink->close({});
  std::filesystem::remove_all(dir);
}

void BM_DrawOnly(benchmark::State& state) {
  run(state, {{"video", false}, {"snapshot_every", 1000000000LL}});  // one snapshot at the first frame, then drawing only
}
void BM_DrawAndEncodeMp4v(benchmark::State& state) { run(state, {{"file", std::string("bench.mp4")}, {"fps", 30.0}}); }
void BM_DrawAndEncodeMjpg(benchmark::State& state) { run(state, {{"file", std::string("bench.avi")}, {"fps", 30.0}}); }
void BM_DrawAndEncodeMp4vHalfScale(benchmark::State& state) {
  run(state, {{"file", std::string("bench.mp4")}, {"fps", 30.0}, {"scale", 0.5}});
}

}  // namespace

BENCHMARK(BM_DrawOnly)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DrawAndEncodeMp4v)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DrawAndEncodeMjpg)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DrawAndEncodeMp4vHalfScale)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
