// Both occupancy stages run from the same pipeline YAML over the scene simulator, swapped by the
// `plugin:` line only, and agree with the simulator's ground truth and with each other.
#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <unistd.h>

#include <safeland/framework/pipeline.hpp>
#include <safeland/testing/stage_harness.hpp>

namespace {

using safeland::CellState;

bool simAvailable() {
  for (const std::string& t : safeland::testing::StageHarness::availableTypes())
    if (t == "safeland.source.sim_scene") return true;
  return false;
}

// 320x180 camera, hover at 11 m (below the OctoMap stage's 12 m insertion limit), one 3 m box
// under the top-left quadrant (camera offset -4, -2).
constexpr const char* kScenario = R"(name: occupancy_swap
seed: 2
camera: {width_px: 320, height_px: 180, fx_px: 250, fps: 30}
run: {max_duration_s: 10}
ground: {texture: grass, extent_m: [-30, -30, 30, 30]}
obstacles:
  - {kind: box, center_m: [-4, -2], size_m: [3, 2], height_m: 3}
drone:
  start_m: [0, 0, 11]
  script:
    - {mode: hover}
)";

std::string pipelineYaml(const std::string& plugin) {
  return "schema_version: 1\nstages:\n  camera:\n    plugin: safeland.source.sim_scene\n"
         "    params: {scenario: scenario.yaml}\n  below:\n    plugin: " +
         plugin + "\n    inputs: {frame: camera.frame}\n";
}

struct PipelineRun {
  std::vector<safeland::OccupancyResult> results;
  std::vector<safeland::Vec2> towards_box;  // ground-frame unit vector from the drone to the box
};

PipelineRun runPipeline(const std::filesystem::path& dir, const std::string& plugin, int frames) {
  const std::filesystem::path file = dir / (plugin + ".yaml");
  std::ofstream(file) << pipelineYaml(plugin);
  std::vector<safeland::ConfigError> errors;
  auto pipeline = safeland::Pipeline::load(file.string(), safeland::LoadOptions{}, errors);
  PipelineRun run;
  if (!pipeline) {
    for (const auto& e : errors) ADD_FAILURE() << e.message;
    return run;
  }
  for (int i = 0; i < frames; ++i) {
    const safeland::Status s = pipeline->processFrame();
    if (!s.isOk()) {
      ADD_FAILURE() << "frame " << i << ": " << s.message();
      break;
    }
    const auto* occupancy = pipeline->stream<safeland::OccupancyResult>("below.occupancy");
    const auto* frame = pipeline->stream<safeland::Frame>("camera.frame");
    const auto* truth = pipeline->stream<safeland::GroundTruth>("camera.truth");
    if (!occupancy || !frame || !truth || truth->obstacles.empty()) {
      ADD_FAILURE() << "frame " << i << ": missing stream";
      break;
    }
    run.results.push_back(*occupancy);
    const double dx = truth->obstacles[0].center_m.x - frame->vehicle.position_m.x;
    const double dy = truth->obstacles[0].center_m.y - frame->vehicle.position_m.y;
    run.towards_box.push_back({dx / std::hypot(dx, dy), dy / std::hypot(dx, dy)});
  }
  return run;
}

TEST(OccupancyPipeline, QuadrantGridAndOctomapSwapInYaml) {
  if (!simAvailable()) GTEST_SKIP() << "safeland.source.sim_scene is not built";
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("safeland_occupancy_swap_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "scenario.yaml") << kScenario;
  const PipelineRun quadrant = runPipeline(dir, "safeland.occupancy.quadrant_grid", 4);
  const PipelineRun octomap = runPipeline(dir, "safeland.occupancy.octomap", 4);
  std::filesystem::remove_all(dir);
  ASSERT_EQ(quadrant.results.size(), 4u);
  ASSERT_EQ(octomap.results.size(), 4u);
  for (size_t f = 0; f < 4; ++f) {
    for (const PipelineRun* run : {&quadrant, &octomap}) {
      const safeland::OccupancyResult& r = run->results[f];
      SCOPED_TRACE("frame " + std::to_string(f) + ": " + r.reason);
      ASSERT_TRUE(r.valid);
      ASSERT_EQ(r.cells.size(), 4u);
      EXPECT_EQ(r.cells[0].state, CellState::kOccupied);
      EXPECT_EQ(r.cells[1].state, CellState::kFree);
      EXPECT_EQ(r.cells[2].state, CellState::kFree);
      EXPECT_EQ(r.cells[3].state, CellState::kFree);
      EXPECT_EQ(r.below, CellState::kFree);
      const double cosine = r.steer_direction_ground.x * run->towards_box[f].x +
                            r.steer_direction_ground.y * run->towards_box[f].y;
      EXPECT_LT(cosine, -0.9);  // away from the box
      // The box is 3 m tall; each stage's estimate is within its resolution and noise.
      EXPECT_NEAR(r.highest_obstacle_m, 3.0, 0.5);
    }
  }
}

}  // namespace
