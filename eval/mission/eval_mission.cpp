// safeland-eval-mission (`safeland eval-mission`): fly N seeded random dynamic scenarios with one or
// more pipelines and score every landing against the simulator's ground truth.
//
//   safeland eval-mission configs/paper.yaml configs/occupancy_interval.yaml configs/reactive.yaml
//       --scenarios 200 --markdown docs/mission-evaluation-table.md
//
// A landing is safe when (1) the drone's footprint at touchdown overlaps no obstacle footprint
// (GroundTruth::obstacles), the simulator's own footprint check (touchdown_footprint_free) agrees,
// and the last ground-truth free mask in which the footprint fits shows free ground under it, and (2) no moving object's rim came within the safety radius of the drone's
// centre during the final descent (height <= --final-descent-m) and touchdown. The decision stage
// never sees the truth; this tool reads it from the source's `truth` stream.
//
// Runs at reduced cost by default: --render-scale 0.5 (640x360, same field of view) and --fps 15.
// Scenarios run in parallel, one Pipeline per worker thread (--jobs, default 2). A study can be flown
// in shards (--shard K/N, merged by `safeland eval merge`) and resumed (--resume); see
// docs/mission-evaluation.md.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <yaml-cpp/yaml.h>

#include <safeland/framework/pipeline.hpp>
#include <safeland/input_files.hpp>
#include <safeland/output_paths.hpp>
#include <safeland/study.hpp>

#include "mission_rows.hpp"

namespace {

using namespace safeland;

constexpr double kInf = std::numeric_limits<double>::infinity();

std::atomic<bool> g_stop{false};
void onSignal(int) { g_stop = true; }

struct Options {
  std::vector<std::string> pipelines;
  int scenarios = 200;
  int first_seed = 1;
  int jobs = 2;
  int threads = 1;  // graph threads per mission pipeline: the missions already use the cores (--jobs)
  double render_scale = 0.5;
  double fps = 15.0;
  double max_sim_s = 240.0;
  double safety_radius_m = 2.0;
  double final_descent_m = 3.0;
  double drone_radius_m = 0.5;
  std::string seed_param = "random_seed";
  std::vector<std::string> sets;
  std::vector<std::string> plugin_paths;
  std::vector<std::string> allowed_plugin_paths;
  std::string seed_list;  ///< --seeds, instead of first_seed and scenarios
  std::string shard = "1/1";
  bool resume = false;
  std::string csv_path;
  std::string markdown_path;
  bool quiet = false;
};

/// One mission's result: its CSV row (outcome safe, unsafe, abort, not_landed or error) and what
/// only this run knows. The threat fields say why a moving object came close (diagnosis, truth):
/// the object nearest in the final descent, and how many frames it was in the image and tracked.
struct ScenarioResult {
  eval::MissionRow row = [] {
    eval::MissionRow r;
    r.outcome = "error";
    r.time_to_land_s = std::numeric_limits<double>::quiet_NaN();
    r.closest_final_m = r.closest_descent_m = kInf;  // truth: nearest moving object rim, final / whole descent
    return r;
  }();
  bool interrupted = false;
  double wall_s = 0.0;
};

/// Distance from point p to an obstacle footprint (0 inside).
double distanceToObstacle(const GroundTruthObstacle& o, Vec2 p) {
  const double dx = p.x - o.center_m.x;
  const double dy = p.y - o.center_m.y;
  const bool round = (o.kind == "tree" || o.kind == "pole") && std::fabs(o.size_m.x - o.size_m.y) < 1e-9;
  if (round) return std::max(0.0, std::hypot(dx, dy) - 0.5 * o.size_m.x);
  // Into the box frame.
  const double c = std::cos(o.yaw_rad), s = std::sin(o.yaw_rad);
  const double lx = c * dx + s * dy;
  const double ly = -s * dx + c * dy;
  const double ex = std::max(0.0, std::fabs(lx) - 0.5 * o.size_m.x);
  const double ey = std::max(0.0, std::fabs(ly) - 0.5 * o.size_m.y);
  return std::hypot(ex, ey);
}

/// Pipeline YAML without its sinks (the evaluation reads the streams itself).
std::string withoutSinks(const std::string& path) {
  std::string text;  // checked before it is read: /dev/zero as a pipeline must not be read for ever
  if (const Status read = readRegularFile(path, kMaxPipelineFileBytes, "", text); !read.isOk())
    throw std::runtime_error(read.message());
  YAML::Node root = YAML::Load(text);
  YAML::Node stages = root["stages"];
  std::vector<std::string> sinks;
  if (stages && stages.IsMap()) {
    for (auto it = stages.begin(); it != stages.end(); ++it) {
      const YAML::Node plugin = it->second["plugin"];
      if (plugin && plugin.IsScalar() && plugin.Scalar().rfind("safeland.sink.", 0) == 0)
        sinks.push_back(it->first.Scalar());
    }
    for (const auto& name : sinks) stages.remove(name);
  }
  YAML::Emitter out;
  out << root;
  return out.c_str();
}

struct PipelineText {
  std::string path;
  std::string label;
  std::string yaml;
};

ScenarioResult runScenario(const PipelineText& pipeline_text, int seed, const Options& opt) {
  ScenarioResult r;
  r.row.seed = seed;
  const auto wall_start = std::chrono::steady_clock::now();
  LoadOptions load;
  load.plugin_paths = opt.plugin_paths;
  load.allowed_plugin_paths = opt.allowed_plugin_paths;
  load.threads = opt.threads;
  std::vector<ConfigError> errors;
  // First find the source stage's name with a validation-only load.
  {
    LoadOptions probe = load;
    probe.construct_stages = false;
    auto p = Pipeline::loadFromString(pipeline_text.yaml, pipeline_text.path, probe, errors);
    if (!p) {
      r.row.result = errors.empty() ? "load failed" : errors.front().format();
      return r;
    }
    std::string source;
    for (const auto& name : p->stageNames())
      if (p->stageKind(name) == StageKind::kSource) source = name;
    load.overrides.push_back(fmt::format("{}.{}={}", source, opt.seed_param, seed));
    load.overrides.push_back(fmt::format("{}.seed={}", source, seed));
    if (opt.render_scale > 0) load.overrides.push_back(fmt::format("{}.render_scale={}", source, opt.render_scale));
    if (opt.fps > 0) load.overrides.push_back(fmt::format("{}.fps={}", source, opt.fps));
    if (opt.max_sim_s > 0) load.overrides.push_back(fmt::format("{}.max_duration_s={}", source, opt.max_sim_s));
    for (const auto& s : opt.sets) load.overrides.push_back(s);
  }
  errors.clear();
  auto pipeline = Pipeline::loadFromString(pipeline_text.yaml, pipeline_text.path, load, errors);
  if (!pipeline) {
    r.row.result = errors.empty() ? "load failed" : errors.front().format();
    return r;
  }
  std::string frame_stream, truth_stream, decision_stream, tracks_stream;
  for (const auto& name : pipeline->stageNames()) {
    if (pipeline->stageKind(name) == StageKind::kTracker) tracks_stream = name + ".tracks";
    if (pipeline->stageKind(name) == StageKind::kSource) {
      frame_stream = name + ".frame";
      truth_stream = name + ".truth";
    }
    if (pipeline->stageKind(name) == StageKind::kDecision) decision_stream = name + ".decision";
  }
  if (frame_stream.empty() || decision_stream.empty()) {
    r.row.result = "pipeline needs a source and a decision stage";
    return r;
  }
  bool started = false, touched = false, in_final = false, descending = false;
  double start_s = 0.0, touch_s = 0.0;
  MissionState last_state = MissionState::kHold;
  double segment_min_m = kInf;   // current low segment (below final_descent_m)
  double descent_min_m = kInf;   // since the last entry into kDescend
  double final_min_m = kInf;
  double mask_bad_fraction = 0.0;
  double mask_height_m = kInf;
  Vec2 drone{};
  struct Sighting {
    int in_view = 0, tracked = 0;
  };
  std::map<int, Sighting> sightings;  // per truth object id, over the last descent
  std::map<int, Sighting> sightings_all;  // and over the whole mission
  int threat_id = -1;
  double threat_m = kInf;
  std::string threat_kind;
  while (true) {
    if (g_stop) {
      r.interrupted = true;
      return r;
    }
    const Status status = pipeline->processFrame();
    if (status.isEndOfStream()) break;
    if (!status.isOk()) {
      r.row.result = "runtime error: " + status.message();
      return r;
    }
    ++r.row.frames;
    // The source's frame even when the runner flagged it as an input fault (a camera on the ground
    // sees a constant patch after touchdown): the evaluation needs the vehicle state and the truth.
    const StreamView* frame_view = pipeline->findStream(frame_stream);
    const Frame* frame = frame_view ? &frame_view->as<Frame>() : nullptr;
    const GroundTruth* truth = pipeline->stream<GroundTruth>(truth_stream);
    const Decision* decision = pipeline->stream<Decision>(decision_stream);
    if (!frame || !truth || !truth->valid) continue;
    if (!started) {
      started = true;
      start_s = frame->time_s;
    }
    drone = {frame->vehicle.position_m.x, frame->vehicle.position_m.y};
    const double height_m = truth->height_m;
    if (decision) {
      if (decision->state == MissionState::kDescend && last_state != MissionState::kDescend && !descending) {
        descending = true;
        descent_min_m = kInf;
        sightings.clear();
        r.row.descent_frames = 0;
      }
      if (decision->state != MissionState::kDescend && decision->state != MissionState::kLanded &&
          decision->state != MissionState::kHold && decision->state != MissionState::kWait)
        descending = false;
      last_state = decision->state;
      if (decision->state == MissionState::kLanded || decision->state == MissionState::kAbort)
        r.row.result = decision->reason;
    }
    // Per moving object: its disc distance (the nearest one is the diagnosis' threat), and whether it
    // was inside the image and matched by a track (the threat_* columns).
    const TrackList* tracks = tracks_stream.empty() ? nullptr : pipeline->stream<TrackList>(tracks_stream);
    if (descending) ++r.row.descent_frames;
    const GroundTruthObject* nearest_object = nullptr;
    double nearest_disc_m = kInf;
    for (const auto& o : truth->objects) {
      if (!o.moving) continue;
      const double d = std::hypot(o.position_m.x - drone.x, o.position_m.y - drone.y) - o.radius_m;
      if (d < nearest_disc_m) nearest_disc_m = d, nearest_object = &o;
      const bool in_view = o.center_px.x >= 0 && o.center_px.y >= 0 && o.center_px.x < frame->image_bgr.cols &&
                           o.center_px.y < frame->image_bgr.rows;
      const bool matched = tracks && std::any_of(tracks->begin(), tracks->end(), [&](const Track& t) {
        return std::hypot(t.center_ground_m.x - o.position_m.x, t.center_ground_m.y - o.position_m.y) <
               std::max(2.0, 1.5 * o.radius_m);
      });
      sightings_all[o.id].in_view += in_view;
      sightings_all[o.id].tracked += matched;
      if (!descending) continue;
      sightings[o.id].in_view += in_view;
      sightings[o.id].tracked += matched;
    }
    // The simulator's own footprint distance when it reports one (exact for cars' boxes), else the
    // distance to the nearest moving object's disc.
    const double nearest_m = std::isfinite(truth->nearest_object_m) ? truth->nearest_object_m : nearest_disc_m;
    if (descending) descent_min_m = std::min(descent_min_m, nearest_m);
    if (height_m <= opt.final_descent_m) {
      if (!in_final) segment_min_m = kInf;
      in_final = true;
      segment_min_m = std::min(segment_min_m, nearest_m);
      if (nearest_object && nearest_disc_m < threat_m)
        threat_m = nearest_disc_m, threat_id = nearest_object->id, threat_kind = nearest_object->kind;
    } else if (height_m > opt.final_descent_m + 0.5) {
      in_final = false;
    }
    // Free-mask look at the footprint while it still fits in the image.
    if (!truth->free_mask.empty() && height_m > 0.2 && frame->intrinsics.isValid() && height_m <= opt.final_descent_m) {
      const double r_px = opt.drone_radius_m * frame->intrinsics.fx_px / height_m;
      const double cx = frame->intrinsics.cx_px, cy = frame->intrinsics.cy_px;
      if (cx - r_px >= 0 && cy - r_px >= 0 && cx + r_px < truth->free_mask.cols && cy + r_px < truth->free_mask.rows) {
        int total = 0, bad = 0;
        const int r_int = static_cast<int>(std::ceil(r_px));
        for (int dv = -r_int; dv <= r_int; ++dv) {
          const int v = static_cast<int>(std::lround(cy)) + dv;
          if (v < 0 || v >= truth->free_mask.rows) continue;
          const unsigned char* row = truth->free_mask.ptr<unsigned char>(v);
          for (int du = -r_int; du <= r_int; ++du) {
            if (du * du + dv * dv > r_px * r_px) continue;
            const int u = static_cast<int>(std::lround(cx)) + du;
            if (u < 0 || u >= truth->free_mask.cols) continue;
            ++total;
            bad += row[u] == 0;
          }
        }
        if (total > 0 && height_m < mask_height_m) {
          mask_height_m = height_m;
          mask_bad_fraction = static_cast<double>(bad) / total;
        }
      }
    }
    // Touchdown is the simulator's physical report; the decision's claim is not trusted for it.
    if (!touched && truth->touched_down) {
      touched = true;
      touch_s = frame->time_s;
      r.row.touchdown_x_m = drone.x;
      r.row.touchdown_y_m = drone.y;
      final_min_m = segment_min_m;
      double obstacle_m = kInf;
      std::string obstacle_kind;
      for (const auto& o : truth->obstacles) {
        const double d = distanceToObstacle(o, drone) - opt.drone_radius_m;
        if (d < obstacle_m) {
          obstacle_m = d;
          obstacle_kind = o.kind;
        }
      }
      if (obstacle_m < 0.0) r.row.unsafe_why = fmt::format("footprint overlaps a {} by {:.2f} m", obstacle_kind, -obstacle_m);
      else if (!truth->touchdown_footprint_free) r.row.unsafe_why = "simulator: touchdown footprint not free";
    }
    if (touched) final_min_m = std::min(final_min_m, nearest_m);  // touchdown and the time after it
    if (decision && decision->state == MissionState::kAbort) break;
    if (frame->time_s - start_s > opt.max_sim_s + 5.0) break;
  }
  r.row.closest_final_m = touched ? final_min_m : segment_min_m;
  r.row.closest_descent_m = descent_min_m;
  if (threat_id >= 0) {
    r.row.threat_kind = threat_kind;
    r.row.threat_in_view_frames = sightings[threat_id].in_view;
    r.row.threat_tracked_frames = sightings[threat_id].tracked;
    r.row.threat_in_view_frames_mission = sightings_all[threat_id].in_view;
    r.row.threat_tracked_frames_mission = sightings_all[threat_id].tracked;
  }
  if (touched) {
    r.row.time_to_land_s = touch_s - start_s;
    if (r.row.unsafe_why.empty() && mask_bad_fraction > 0.02)
      r.row.unsafe_why = fmt::format("free mask: {:.0f} % of the footprint not free at {:.1f} m", 100 * mask_bad_fraction, mask_height_m);
    if (r.row.unsafe_why.empty() && final_min_m < opt.safety_radius_m)
      r.row.unsafe_why = fmt::format("moving object {:.2f} m from the drone during final descent", final_min_m);
    r.row.outcome = r.row.unsafe_why.empty() ? "safe" : "unsafe";
  } else {
    r.row.outcome = last_state == MissionState::kAbort ? "abort" : "not_landed";
  }
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  return r;
}

/// The result as its CSV row, read back from the CSV text: what the table and `eval merge` see.
eval::MissionRow toRow(const std::string& label, const ScenarioResult& r) {
  eval::MissionRow row = r.row;
  row.pipeline = label;
  std::replace(row.result.begin(), row.result.end(), '"', '\'');  // the CSV quotes the field
  std::string error;
  auto parsed = eval::parseCsvLine(eval::toCsvLine(row), error);
  if (!parsed) throw std::logic_error("eval-mission wrote a CSV row it cannot read: " + error);
  return *parsed;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Fly seeded random dynamic scenarios with each pipeline and score the landings against ground truth"};
  Options opt;
  app.add_option("pipelines", opt.pipelines, "pipeline YAML files (each is evaluated on the same scenarios)")->required();
  app.add_option("-n,--scenarios", opt.scenarios, "number of scenarios")->check(CLI::PositiveNumber);
  app.add_option("--first-seed", opt.first_seed, "seed of the first scenario (seeds first..first+n-1)");
  app.add_option("-j,--jobs", opt.jobs, "worker threads (one Pipeline each)")->check(CLI::Range(1, 64));
  app.add_option("--threads", opt.threads, "graph threads of each mission's Pipeline (1 = serial; the missions already run in parallel, --jobs)")
      ->check(CLI::Range(1, kMaxGraphThreads))->capture_default_str();
  app.add_option("--render-scale", opt.render_scale, "source render_scale override (0 = keep the pipeline's)");
  app.add_option("--fps", opt.fps, "source fps override (0 = keep the pipeline's)");
  app.add_option("--max-sim-s", opt.max_sim_s, "simulated seconds per mission before it counts as not landed");
  app.add_option("--safety-radius", opt.safety_radius_m, "m, from the drone's centre to a moving object's rim");
  app.add_option("--final-descent-m", opt.final_descent_m, "m, height below which the final descent is checked");
  app.add_option("--drone-radius", opt.drone_radius_m, "m, touchdown footprint radius");
  app.add_option("--seed-param", opt.seed_param, "source parameter that selects the random scenario");
  app.add_option("--set", opt.sets, "extra override stage.param=value (repeatable)");
  app.add_option("--plugin-path", opt.plugin_paths, "extra plugin directory (repeatable)");
  app.add_option("--allow-plugin-path", opt.allowed_plugin_paths,
                 "let a pipeline file's plugin_paths name this folder although it lies outside the file's folder tree (repeatable)");
  app.add_option("--seeds", opt.seed_list, "seeds to fly, e.g. 1-50,77 (instead of --first-seed and -n)");
  app.add_option("--shard", opt.shard, "K/N: fly every N-th seed of the study starting at the K-th (merge the shards with `safeland eval merge`)");
  app.add_flag("--resume", opt.resume, "continue the --csv file of an interrupted run of the same study: fly only the missions it lacks");
  app.add_option("--csv", opt.csv_path, "write one row per pipeline and scenario (and the study's settings in <csv>.settings.json)");
  app.add_option("--markdown", opt.markdown_path, "write the summary table as Markdown");
  app.add_flag("-q,--quiet", opt.quiet, "no per-scenario progress lines");
  CLI11_PARSE(app, argc, argv);

  cv::setNumThreads(1);  // parallel over scenarios, not inside OpenCV
  std::vector<PipelineText> texts;
  for (const auto& path : opt.pipelines) {
    PipelineText t;
    t.path = path;
    t.label = std::filesystem::path(path).stem().string();
    try {
      t.yaml = withoutSinks(path);
    } catch (const std::exception& e) {
      std::cerr << path << ": " << e.what() << "\n";
      return 2;
    }
    // Fail early on a configuration error, with every message.
    std::vector<ConfigError> errors;
    LoadOptions probe;
    probe.plugin_paths = opt.plugin_paths;
    probe.allowed_plugin_paths = opt.allowed_plugin_paths;
    probe.construct_stages = false;
    probe.overrides = opt.sets;
    if (!Pipeline::loadFromString(t.yaml, path, probe, errors)) {
      for (const auto& e : errors) std::cerr << e.format() << "\n";
      return 2;
    }
    texts.push_back(std::move(t));
  }

  eval::StudySettings study;
  try {
    study.seeds = opt.seed_list.empty()
                      ? eval::parseSeedList(fmt::format("{}-{}", opt.first_seed, opt.first_seed + opt.scenarios - 1))
                      : eval::parseSeedList(opt.seed_list);
    std::tie(study.shard_index, study.shard_count) = eval::parseShard(opt.shard);
  } catch (const std::invalid_argument& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  }
  for (const auto& t : texts) study.pipelines.push_back(t.label);
  study.render_scale = opt.render_scale;
  study.fps = opt.fps;
  study.max_sim_s = opt.max_sim_s;
  study.safety_radius_m = opt.safety_radius_m;
  study.final_descent_m = opt.final_descent_m;
  study.drone_radius_m = opt.drone_radius_m;
  study.seed_param = opt.seed_param;
  study.sets = opt.sets;
  const std::vector<int> seeds = study.shardSeeds();

  // Rows already in the CSV of an interrupted run of this study (--resume): those missions are not
  // flown again. Without --resume an existing CSV is never overwritten.
  std::vector<eval::MissionRow> rows;
  std::ofstream csv;
  if (!opt.csv_path.empty()) {
    const std::string settings_path = eval::settingsPathFor(opt.csv_path);
    bool exists = false;
    try {
      // Shared with the other evaluation tools: refused unless --resume names the same study and shard.
      exists = safeland::study::mayContinue(opt.csv_path, study.toJson(), opt.resume);
      if (exists) rows = eval::readMissionCsv(opt.csv_path);
    } catch (const std::exception& e) {
      std::cerr << "error: " << e.what() << "\n";
      return 2;
    }
    if (std::string problem = writeFileWhole(settings_path, study.toJson().dump(2) + "\n"); !problem.empty()) {
      std::cerr << "error: " << problem << "\n";
      return 1;
    }
    if (std::string problem = writeFileWhole(opt.csv_path, eval::toCsvText(rows)); !problem.empty()) {
      std::cerr << "error: " << problem << "\n";
      return 1;
    }
    csv.open(opt.csv_path, std::ios::app);
  }
  std::set<std::pair<std::string, int>> done_units;
  for (const auto& r : rows) done_units.emplace(r.pipeline, r.seed);
  struct Unit {
    std::size_t pipeline;
    int seed;
  };
  std::vector<Unit> units;  // pipelines interleaved, so partial results compare the same seeds
  for (int seed : seeds)
    for (std::size_t p = 0; p < texts.size(); ++p)
      if (!done_units.count({texts[p].label, seed})) units.push_back({p, seed});
  if (opt.resume && !rows.empty())
    std::cerr << fmt::format("resuming {}: {} missions done, {} to fly\n", opt.csv_path, rows.size(), units.size());

  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  const int total = static_cast<int>(units.size());
  std::atomic<int> next{0};
  std::atomic<int> done{0};
  std::mutex print_mutex;
  const auto start = std::chrono::steady_clock::now();
  auto worker = [&]() {
    for (int job = next++; job < total && !g_stop; job = next++) {
      const std::size_t p = units[job].pipeline;
      ScenarioResult r;
      try {
        r = runScenario(texts[p], units[job].seed, opt);
      } catch (const std::exception& e) {
        r.row.seed = units[job].seed;
        r.row.result = std::string("exception: ") + e.what();
      }
      if (r.interrupted) break;
      const eval::MissionRow row = toRow(texts[p].label, r);
      const int finished = ++done;
      std::lock_guard<std::mutex> lock(print_mutex);
      rows.push_back(row);
      if (csv.is_open()) csv << eval::toCsvLine(row) << std::endl;  // at once, so an interrupted run keeps its results
      if (!opt.quiet) {
        const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::cerr << fmt::format("[{}/{} {:.0f} s] {} seed {}: {}{}{} ({} frames, {:.1f} s) {}\n", finished, total, elapsed,
                                 texts[p].label, r.row.seed, r.row.outcome,
                                 std::isfinite(r.row.time_to_land_s) ? fmt::format(" after {:.1f} s", r.row.time_to_land_s) : "",
                                 r.row.unsafe_why.empty() ? "" : " [" + r.row.unsafe_why + "]", r.row.frames, r.wall_s,
                                 r.row.result);
      }
    }
  };
  std::vector<std::thread> threads;
  for (int j = 0; j < opt.jobs; ++j) threads.emplace_back(worker);
  for (auto& t : threads) t.join();


  eval::sortRows(rows, study);
  if (csv.is_open() && !g_stop) {  // the finished study in its fixed order (rows as they were appended until now)
    csv.close();
    if (std::string problem = writeFileWhole(opt.csv_path, eval::toCsvText(rows)); !problem.empty()) {
      std::cerr << "error: " << problem << "\n";
      return 1;
    }
  }
  const std::string table = eval::markdownTable(rows, study, g_stop);
  std::cout << table;
  if (!opt.markdown_path.empty()) {
    if (std::string problem = writeFileWhole(opt.markdown_path, table); !problem.empty()) {
      std::cerr << "error: " << problem << "\n";
      return 1;
    }
  }
  const bool any_error = std::any_of(rows.begin(), rows.end(), [](const eval::MissionRow& r) { return r.outcome == "error"; });
  return any_error ? 1 : 0;
}
