// safeland-eval-tracker (`safeland eval-tracker`): accuracy of safeland.tracker.motion.
//
//   safeland eval-tracker table2 [--set name=value ...] [--csv FILE]
//       The paper's Table II with the simulator (safeland.source.sim_scene): a person at 5 km/h, a
//       cyclist at 10.2 km/h and a car at 16 km/h, each crossing the view in three directions, with
//       the drone hovering and flying at 2 m/s (20 m up, 1280x720, fx 1000, 30 fps). The 18
//       crossings are the units of a study: --cases 0-5,9, --shard K/N, --resume with --csv
//       (safeland::study; merged by `safeland eval merge`, docs/tracker-accuracy.md).
//   safeland eval-tracker dut [--clip intersection_01] [--seconds 11]
//       The DUT composite (real background, people and cars moved along the real trajectories, sim
//       scenario configs/scenarios/dut_composite.yaml): velocity RMSE against vx_est, vy_est, and recall;
//       people within 1.5 m of another scored apart from isolated ones. --fly-mps 2: the drone
//       flies across the scene. --scenario configs/scenarios/dut_roundabout.yaml: the crowded clip.
//   safeland eval-tracker pets [--frames 795]
//       PETS 2009 S2.L1 (fixed oblique camera, no altitude: pixel mode): detection recall and
//       precision at IoU 0.3 against the ground-truth boxes, identity switches.
//   safeland eval-tracker reach [--heights 10,20,40,60] [--cameras default,radtan,fisheye150] [--undistort-hfov 0]
//       How far from the image centre a walking person stays tracked (simulator, hovering drone):
//       walkers every 5 degrees off axis, the limit in degrees and ground metres per camera and height.
//
// Every command prints a markdown table; --set passes tracker parameters (tracker.<name>=value).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/framework/pipeline.hpp>
#include <safeland/study.hpp>
#include <safeland/testing/stage_harness.hpp>

#include "hungarian.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kKmh = 1.0 / 3.6;

std::string repoRoot() {
#ifdef SAFELAND_TRACKER_REPO_DIR
  return SAFELAND_TRACKER_REPO_DIR;
#else
  return ".";
#endif
}

std::string tempDir() {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "safeland-eval-tracker";
  std::filesystem::create_directories(dir);
  return dir.string();
}

std::string trackerParamsYaml(const std::vector<std::string>& sets, const std::map<std::string, std::string>& base) {
  std::map<std::string, std::string> all = base;
  for (const std::string& s : sets) {
    const auto eq = s.find('=');
    if (eq == std::string::npos) continue;
    all[s.substr(0, eq)] = s.substr(eq + 1);
  }
  std::ostringstream os;
  os << "{";
  bool first = true;
  for (const auto& [k, v] : all) {
    os << (first ? "" : ", ") << k << ": " << v;
    first = false;
  }
  os << "}";
  return os.str();
}

std::unique_ptr<safeland::Pipeline> loadPipeline(const std::string& yaml, const std::string& name) {
  std::vector<safeland::ConfigError> errors;
  safeland::LoadOptions options;
  auto pipeline = safeland::Pipeline::loadFromString(yaml, name, options, errors);
  if (!pipeline) {
    for (const auto& e : errors) std::fprintf(stderr, "%s\n", e.format().c_str());
    std::fprintf(stderr, "pipeline:\n%s\n", yaml.c_str());
  }
  return pipeline;
}

double wrapDeg(double a_rad) { return std::abs(std::remainder(a_rad, 2 * kPi)) * 180.0 / kPi; }

// ---------------------------------------------------------------------------------------------
// Table II
struct Table2Case {
  std::string kind;
  double speed_kmh = 0.0;
  double heading_deg = 0.0;
  bool flying = false;
};

struct Table2Result {
  Table2Case c;
  int frames = 0;       ///< frames evaluated (object fully in view, track settled)
  int visible = 0;      ///< frames with the object fully in view
  double mean_speed_mps = NAN;
  double heading_err_deg = NAN;
  double rms_speed_err_mps = NAN;
  int ids = 0;
};

bool g_verbose = false;

Table2Result runTable2Case(const Table2Case& c, int index, const std::vector<std::string>& sets, int settle_frames) {
  Table2Result r;
  r.c = c;
  const double height = 20.0, fx = 1000.0;
  const double half_w = 0.5 * 1280 * height / fx, half_h = 0.5 * 720 * height / fx;
  const double v = c.speed_kmh * kKmh;
  const double hd = c.heading_deg * kPi / 180.0;
  const double vx = v * std::cos(hd), vy = v * std::sin(hd);
  // The drone flies at 2 m/s at 90 degrees to the first object's heading (so the relative motion
  // differs from both), starting at rest (the simulator accelerates it at 3 m/s^2).
  const double dpsi = hd + 0.5 * kPi;
  const double dvx = c.flying ? 2.0 * std::cos(dpsi) : 0.0, dvy = c.flying ? 2.0 * std::sin(dpsi) : 0.0;
  const double wx = vx - dvx, wy = vy - dvy, w = std::hypot(wx, wy);
  const double ux = wx / w, uy = wy / w;
  // Longest chord through the image centre along the relative motion, less a margin for the body.
  const double chord = std::min(std::abs(ux) > 1e-9 ? half_w / std::abs(ux) : 1e9, std::abs(uy) > 1e-9 ? half_h / std::abs(uy) : 1e9);
  const double start = chord + 3.0;  // start outside the view: objects walk in
  const double duration = std::min(2.0 * start / w, 20.0);
  // Object start such that, relative to the drone, it crosses the image centre at t_mid (the
  // drone's acceleration phase of 0.7 s is neglected for the layout only).
  const double t_mid = 0.5 * duration;
  const double drone_mid_x = dvx * t_mid, drone_mid_y = dvy * t_mid;
  const double p0x = drone_mid_x - vx * t_mid;
  const double p0y = drone_mid_y - vy * t_mid;
  const double p1x = p0x + vx * (duration + 5.0), p1y = p0y + vy * (duration + 5.0);

  std::ostringstream sc;
  sc << "name: table2_" << index << "\nseed: " << (100 + index) << "\n"
     << "camera: {width_px: 1280, height_px: 720, fx_px: 1000, fps: 30}\n"
     << "run: {max_duration_s: " << duration << "}\n"
     << "ground: {texture: grass, extent_m: [-80, -80, 80, 80], m_per_px: 0.02}\n"
     << "obstacles:\n"
     // Two parked cars beside the path (6 m off it), in view while the object passes: static
     // things that must not become tracks, also from the flying drone.
     << "  - {kind: car, center_m: [" << (drone_mid_x - 6.0 * std::sin(hd) + 3.0 * std::cos(hd)) << ", "
     << (drone_mid_y + 6.0 * std::cos(hd) + 3.0 * std::sin(hd)) << "], yaw_deg: " << (c.heading_deg + 30.0) << "}\n"
     << "  - {kind: car, center_m: [" << (drone_mid_x + 6.0 * std::sin(hd) - 4.0 * std::cos(hd)) << ", "
     << (drone_mid_y - 6.0 * std::cos(hd) - 4.0 * std::sin(hd)) << "], yaw_deg: " << (c.heading_deg + 100.0) << "}\n"
     << "objects:\n"
     << "  - {id: 1, kind: " << c.kind << ", path_m: [[" << p0x << ", " << p0y << "], [" << p1x << ", " << p1y
     << "]], speed_kmh: " << c.speed_kmh << ", mode: once}\n"
     << "drone:\n  start_m: [0, 0, " << height << "]\n  control: script\n  script:\n";
  if (c.flying)
    sc << "    - {mode: velocity, velocity_mps: [" << dvx << ", " << dvy << ", 0]}\n";
  else
    sc << "    - {mode: hover}\n";
  const std::string scenario_path = tempDir() + "/table2_" + std::to_string(index) + ".yaml";
  std::ofstream(scenario_path) << sc.str();

  std::ostringstream py;
  py << "schema_version: 1\nstages:\n  camera:\n    plugin: safeland.source.sim_scene\n    params: {scenario: "
     << scenario_path << ", control: script}\n  tracker:\n    plugin: safeland.tracker.motion\n    params: "
     << trackerParamsYaml(sets, {}) << "\n    inputs: {frame: camera.frame}\n";
  auto pipeline = loadPipeline(py.str(), tempDir() + "/table2_pipeline.yaml");
  if (!pipeline) return r;
  std::map<int, int> first_seen;  // track id -> frame it was first matched
  std::set<int> ids;
  double sum_speed = 0.0, sum_head = 0.0, sum_sq = 0.0;
  for (int frame = 0;; ++frame) {
    const safeland::Status st = pipeline->processFrame();
    if (st.isEndOfStream()) break;
    const auto* truth = pipeline->stream<safeland::GroundTruth>("camera.truth");
    const auto* tracks = pipeline->stream<safeland::TrackList>("tracker.tracks");
    if (!truth || truth->objects.empty()) continue;
    const auto& o = truth->objects.front();
    const bool inside = o.box_px.width_px > 0 && o.box_px.x_px > 2 && o.box_px.y_px > 2 &&
                        o.box_px.x_px + o.box_px.width_px < 1278 && o.box_px.y_px + o.box_px.height_px < 718;
    if (!inside || !o.moving) continue;
    ++r.visible;
    if (!tracks) continue;
    const safeland::Track* best = nullptr;
    double best_d = 1.5 + o.radius_m;
    for (const auto& t : *tracks) {
      if (!t.confirmed) continue;
      const double d = std::hypot(t.center_ground_m.x - o.position_m.x, t.center_ground_m.y - o.position_m.y);
      if (d < best_d) {
        best_d = d;
        best = &t;
      }
    }
    if (!best) continue;
    if (!first_seen.count(best->id)) first_seen[best->id] = frame;
    ids.insert(best->id);
    const double true_speed = std::hypot(o.velocity_mps.x, o.velocity_mps.y);
    if (g_verbose)
      std::fprintf(stderr, "    frame %d track %d speed %.3f (true %.3f) heading err %.2f sigma %.3f dist %.2f m%s\n", frame, best->id,
                   best->speed_mps, true_speed,
                   wrapDeg(std::atan2(best->velocity_mps.y, best->velocity_mps.x) - std::atan2(o.velocity_mps.y, o.velocity_mps.x)),
                   best->velocity_sigma_mps, best_d, frame - first_seen[best->id] < settle_frames ? " (settling)" : "");
    if (frame - first_seen[best->id] < settle_frames) continue;
    ++r.frames;
    sum_speed += best->speed_mps;
    sum_sq += (best->speed_mps - true_speed) * (best->speed_mps - true_speed);
    sum_head += wrapDeg(std::atan2(best->velocity_mps.y, best->velocity_mps.x) - std::atan2(o.velocity_mps.y, o.velocity_mps.x));
  }
  r.ids = static_cast<int>(ids.size());
  if (r.frames > 0) {
    r.mean_speed_mps = sum_speed / r.frames;
    r.heading_err_deg = sum_head / r.frames;
    r.rms_speed_err_mps = std::sqrt(sum_sq / r.frames);
  }
  return r;
}

using nlohmann::json;

/// The 18 crossings in the table's order: hovering then flying, person / cyclist / car, 3 headings.
std::vector<Table2Case> table2Cases() {
  const struct {
    const char* kind;
    double kmh;
  } objects[] = {{"person", 5.0}, {"cyclist", 10.2}, {"car", 16.0}};
  const double headings[] = {20.0, 135.0, 250.0};
  std::vector<Table2Case> cases;
  for (bool flying : {false, true})
    for (const auto& ob : objects)
      for (double h : headings) cases.push_back({ob.kind, ob.kmh, h, flying});
  return cases;
}

/// What decides Table II's rows (the settings file of a --csv output); the units are the crossings.
struct Table2Study {
  std::vector<std::string> sets;
  int settle_frames = 15;
  std::vector<int> cases;  ///< crossings of the study, ascending
  int shard_index = 1, shard_count = 1;

  json toJson() const {
    return {{"tool", "eval-tracker table2"}, {"merge_command", {"safeland-eval-tracker", "table2", "--merge-shards"}},
            {"sets", sets}, {"settle_frames", settle_frames}, {"cases", safeland::study::unitListText(cases)},
            {"shard", fmt::format("{}/{}", shard_index, shard_count)}};
  }
  static Table2Study fromJson(const json& j) {
    Table2Study s;
    j.at("sets").get_to(s.sets);
    j.at("settle_frames").get_to(s.settle_frames);
    s.cases = safeland::study::parseUnitList(j.at("cases").get<std::string>(), "cases");
    std::tie(s.shard_index, s.shard_count) = safeland::study::parseShard(j.at("shard").get<std::string>());
    return s;
  }
  static std::string unitName(int index) { return "case:" + std::to_string(index); }
  std::vector<std::string> units() const {
    std::vector<std::string> out;
    for (int i : cases) out.push_back(unitName(i));
    return out;
  }
  std::vector<std::string> shardUnits() const { return safeland::study::shardOf(units(), shard_index, shard_count); }
};

// JSON has no NaN (a crossing never tracked has no mean): null stands for it.
json number(double v) { return safeland::study::finiteOrNull(v); }
double number(const json& j) { return safeland::study::numberOrNaN(j); }

json toRecord(const Table2Result& r) {
  return {{"frames", r.frames}, {"visible", r.visible}, {"ids", r.ids}, {"mean_speed_mps", number(r.mean_speed_mps)},
          {"heading_err_deg", number(r.heading_err_deg)}, {"rms_speed_err_mps", number(r.rms_speed_err_mps)}};
}

Table2Result fromRecord(const Table2Case& c, const json& j) {
  Table2Result r;
  r.c = c;
  j.at("frames").get_to(r.frames);
  j.at("visible").get_to(r.visible);
  j.at("ids").get_to(r.ids);
  r.mean_speed_mps = number(j.at("mean_speed_mps"));
  r.heading_err_deg = number(j.at("heading_err_deg"));
  r.rms_speed_err_mps = number(j.at("rms_speed_err_mps"));
  return r;
}

/// Table II (stdout) and the CSV text from the crossings' results, in the table's order.
std::string renderTable2(const std::vector<Table2Result>& results, std::size_t missing_units) {
  const struct {
    const char* kind;
    double kmh;
  } objects[] = {{"person", 5.0}, {"cyclist", 10.2}, {"car", 16.0}};
  std::printf("\nTable II (simulated; 20 m, 1280x720, fx 1000 px, 30 fps; each row: 3 crossings at headings 20/135/250 deg)\n\n");
  std::printf("| drone | object | true speed (km/h) | estimated speed (km/h) | speed error (%%) | heading error (deg) | frames | track ids |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  std::ostringstream out;
  out << "drone,object,heading_deg,true_kmh,estimated_kmh,speed_error_pct,heading_error_deg,rms_speed_error_mps,frames,visible,ids\n";
  double all_err = 0.0, all_head = 0.0;
  int all_n = 0;
  bool complete = true;
  for (bool flying : {false, true}) {
    double mode_err = 0.0, mode_head = 0.0;
    int mode_n = 0;
    for (const auto& ob : objects) {
      double est = 0.0, head = 0.0, err = 0.0;
      int n = 0, frames = 0, ids = 0;
      for (const auto& r : results) {
        if (r.c.flying != flying || r.c.kind != ob.kind) continue;
        out << (flying ? "flying_2mps" : "hover") << "," << r.c.kind << "," << r.c.heading_deg << "," << r.c.speed_kmh << ","
            << r.mean_speed_mps / kKmh << "," << 100.0 * std::abs(r.mean_speed_mps / kKmh - r.c.speed_kmh) / r.c.speed_kmh << ","
            << r.heading_err_deg << "," << r.rms_speed_err_mps << "," << r.frames << "," << r.visible << "," << r.ids << "\n";
        if (r.frames == 0) {
          complete = false;
          continue;
        }
        est += r.mean_speed_mps / kKmh;
        err += 100.0 * std::abs(r.mean_speed_mps / kKmh - r.c.speed_kmh) / r.c.speed_kmh;
        head += r.heading_err_deg;
        frames += r.frames;
        ids += r.ids;
        ++n;
      }
      if (n == 0) {
        std::printf("| %s | %s | %.1f | - | - | - | 0 | - |\n", flying ? "flying 2 m/s" : "hovering", ob.kind, ob.kmh);
        continue;
      }
      std::printf("| %s | %s | %.1f | %.3f | %.2f | %.2f | %d | %d |\n", flying ? "flying 2 m/s" : "hovering", ob.kind, ob.kmh,
                  est / n, err / n, head / n, frames, ids);
      mode_err += err;
      mode_head += head;
      mode_n += n;
    }
    if (mode_n > 0)
      std::printf("| %s | **mean** | | | **%.2f** | **%.2f** | | |\n", flying ? "flying 2 m/s" : "hovering", mode_err / mode_n,
                  mode_head / mode_n);
    all_err += mode_err;
    all_head += mode_head;
    all_n += mode_n;
  }
  if (all_n > 0)
    std::printf("\nmean speed error %.2f %% (target <= 1.5 %%), mean heading error %.2f deg (target <= 3 deg)%s\n", all_err / all_n,
                all_head / all_n, complete ? "" : "; some crossings were never tracked (see the rows)");
  if (missing_units > 0) std::printf("\nIncomplete: %zu of the study's crossings are missing (an interrupted run or shard).\n", missing_units);
  return out.str();
}

std::vector<Table2Result> resultsInOrder(const Table2Study& study, const safeland::study::Records& records) {
  const std::vector<Table2Case> cases = table2Cases();
  std::vector<Table2Result> results;
  for (int i : study.cases)
    if (auto it = records.find(Table2Study::unitName(i)); it != records.end()) results.push_back(fromRecord(cases[i], it->second));
  return results;
}

int commandTable2(const Table2Study& study, const std::string& csv, bool resume) {
  std::optional<safeland::study::Journal> journal;
  if (!csv.empty()) journal.emplace(csv, study.toJson(), resume);  // throws (a message) on an output of another study
  safeland::study::Records records = journal ? journal->done() : safeland::study::Records{};
  if (resume && !records.empty()) std::fprintf(stderr, "resuming %s: %zu crossings done\n", csv.c_str(), records.size());
  const std::vector<Table2Case> cases = table2Cases();
  for (const auto& unit : study.shardUnits()) {
    if (records.count(unit)) continue;
    const int index = std::stoi(unit.substr(5));
    const Table2Result r = runTable2Case(cases[index], index, study.sets, study.settle_frames);
    std::fprintf(stderr, "  %s %s %.1f km/h heading %.0f: %d frames, %.3f km/h, heading err %.2f deg\n", r.c.flying ? "flying" : "hover",
                 r.c.kind.c_str(), r.c.speed_kmh, r.c.heading_deg, r.frames, r.mean_speed_mps / kKmh, r.heading_err_deg);
    if (journal) journal->append(unit, toRecord(r));  // at once: a killed run keeps every finished crossing
    records.emplace(unit, toRecord(r));
  }
  // A run without --csv renders the results as they round-trip through the journal too, so that its
  // table is the one a resumed or merged run prints.
  const std::string csv_text = renderTable2(resultsInOrder(study, records), 0);
  if (journal) safeland::study::writeFinished(csv, study.toJson(), records, study.units(), csv_text);
  return 0;
}

int mergeTable2(const std::vector<std::string>& inputs, const std::string& csv) {
  const auto merged =
      safeland::study::mergeShards(inputs, [](const json& settings) { return Table2Study::fromJson(settings).shardUnits(); });
  const Table2Study study = Table2Study::fromJson(merged.settings);
  const std::string csv_text = renderTable2(resultsInOrder(study, merged.records), merged.missing_units);
  if (!csv.empty()) safeland::study::writeFinished(csv, merged.settings, merged.records, study.units(), csv_text);
  return 0;
}

// ---------------------------------------------------------------------------------------------
// DUT composite
// Per-class tally of the DUT command: people within kCrowdDistanceM of another person are scored
// apart from isolated ones (groups walking together are where a change-detection tracker fails).
constexpr double kCrowdDistanceM = 1.5;
struct DutTally {
  int visible = 0;   ///< GT object-frames in view
  int matched = 0;   ///< of them matched to a confirmed track (any age)
  int scored = 0;    ///< matched and settled: the velocity error is counted
  double sq = 0.0;   ///< sum of squared vector velocity errors over `scored`
};

int commandDut(const std::vector<std::string>& sets, const std::string& scenario, double seconds, int settle_frames,
               const std::string& csv, double fly_mps, const std::vector<double>& fly_start) {
  std::ostringstream py;
  py << "schema_version: 1\nstages:\n  camera:\n    plugin: safeland.source.sim_scene\n    params: {scenario: " << scenario
     << ", control: script, max_duration_s: " << seconds;
  if (fly_mps > 0.0) {
    // Flying: the drone crosses the scene along +x at fly_mps (from rest, the simulator's 3 m/s^2),
    // starting at --fly-start so that it passes over the middle of the scene.
    py << ", set: \"drone.start_m=[" << fly_start.at(0) << "," << fly_start.at(1) << ",20];drone.script=[{mode: velocity, velocity_mps: ["
       << fly_mps << ",0,0]}]\"";
  }
  py << "}\n  tracker:\n    plugin: safeland.tracker.motion\n    params: "
     << trackerParamsYaml(sets, {}) << "\n    inputs: {frame: camera.frame}\n";
  auto pipeline = loadPipeline(py.str(), tempDir() + "/dut_pipeline.yaml");
  if (!pipeline) return 2;
  std::map<std::string, DutTally> tally;  // kind, and "person, within 1.5 m" / "person, isolated"
  std::map<int, int> first_seen;
  std::ofstream out;
  if (!csv.empty()) {
    out.open(csv);
    out << "frame,kind,gt_id,track_id,gt_vx,gt_vy,est_vx,est_vy,crowded\n";
  }
  int frame = 0;
  int unmatched_tracks = 0, total_tracks = 0;
  for (;; ++frame) {
    const safeland::Status st = pipeline->processFrame();
    if (st.isEndOfStream()) break;
    const auto* truth = pipeline->stream<safeland::GroundTruth>("camera.truth");
    const auto* tracks = pipeline->stream<safeland::TrackList>("tracker.tracks");
    if (!truth) continue;
    std::vector<const safeland::GroundTruthObject*> gts;
    std::vector<std::string> group;  // per gt: "person, within 1.5 m", "person, isolated" or ""
    for (const auto& o : truth->objects) {
      const bool inside = o.box_px.width_px > 0 && o.box_px.x_px > 2 && o.box_px.y_px > 2 &&
                          o.box_px.x_px + o.box_px.width_px < 1278 && o.box_px.y_px + o.box_px.height_px < 718;
      if (!(inside && o.moving)) continue;
      gts.push_back(&o);
      ++tally[o.kind].visible;
      std::string g;
      if (o.kind == "person") {
        // Crowded: another present person (in view or not, moving or standing) within 1.5 m.
        bool near = false;
        for (const auto& q : truth->objects)
          if (&q != &o && q.kind == "person" && std::hypot(q.position_m.x - o.position_m.x, q.position_m.y - o.position_m.y) <= kCrowdDistanceM)
            near = true;
        g = near ? "person, within 1.5 m" : "person, isolated";
        ++tally[g].visible;
      }
      group.push_back(g);
    }
    if (!tracks) continue;
    std::vector<const safeland::Track*> trs;
    for (const auto& t : *tracks)
      if (t.confirmed) trs.push_back(&t);
    total_tracks += static_cast<int>(trs.size());
    if (gts.empty() || trs.empty()) {
      unmatched_tracks += static_cast<int>(trs.size());
      continue;
    }
    // One-to-one matching on ground distance, gated at the object radius + 0.5 m.
    const int n = static_cast<int>(gts.size()), m = static_cast<int>(trs.size());
    std::vector<double> cost(static_cast<size_t>(n) * m, 1e6);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < m; ++j) {
        const double d = std::hypot(trs[j]->center_ground_m.x - gts[i]->position_m.x, trs[j]->center_ground_m.y - gts[i]->position_m.y);
        if (d <= gts[i]->radius_m + 0.5) cost[static_cast<size_t>(i) * m + j] = d;
      }
    const std::vector<int> a = safeland::motion::solveAssignment(cost, n, m);
    int matched = 0;
    for (int i = 0; i < n; ++i) {
      if (a[i] < 0 || cost[static_cast<size_t>(i) * m + a[i]] >= 1e6) continue;
      ++matched;
      ++tally[gts[i]->kind].matched;
      if (!group[i].empty()) ++tally[group[i]].matched;
      const safeland::Track& t = *trs[a[i]];
      if (!first_seen.count(t.id)) first_seen[t.id] = frame;
      if (frame - first_seen[t.id] < settle_frames) continue;
      const double ex = t.velocity_mps.x - gts[i]->velocity_mps.x, ey = t.velocity_mps.y - gts[i]->velocity_mps.y;
      for (const std::string& key : {gts[i]->kind, group[i]}) {
        if (key.empty()) continue;
        tally[key].sq += ex * ex + ey * ey;
        ++tally[key].scored;
      }
      if (out.is_open())
        out << frame << "," << gts[i]->kind << "," << gts[i]->id << "," << t.id << "," << gts[i]->velocity_mps.x << ","
            << gts[i]->velocity_mps.y << "," << t.velocity_mps.x << "," << t.velocity_mps.y << ","
            << (group[i] == "person, within 1.5 m" ? 1 : 0) << "\n";
    }
    unmatched_tracks += m - matched;
  }
  std::printf("\nDUT composite (%s, %d frames, drone %s; velocity error of confirmed tracks matched one-to-one within radius + 0.5 m, "
              "after %d frames of track age; recall = matched / in view, any track age)\n\n",
              scenario.c_str(), frame, fly_mps > 0.0 ? fmt::format("flying {:g} m/s", fly_mps).c_str() : "hovering", settle_frames);
  std::printf("| objects | GT object-frames in view | matched | recall | matched (settled) | velocity RMSE (m/s) | RMSE per axis (m/s) |\n"
              "|---|---|---|---|---|---|---|\n");
  for (const auto& [kind, acc] : tally) {
    const double rmse = std::sqrt(acc.sq / std::max(1, acc.scored));
    std::printf("| %s | %d | %d | %.3f | %d | %.3f | %.3f |\n", kind.c_str(), acc.visible, acc.matched,
                static_cast<double>(acc.matched) / std::max(1, acc.visible), acc.scored, rmse, rmse / std::sqrt(2.0));
  }
  std::printf("\nconfirmed track-frames: %d, not matched to any moving object: %d\n", total_tracks, unmatched_tracks);
  std::printf("target (issue 18): person velocity RMSE <= 0.12 m/s and recall >= 0.7, also within 1.5 m of another person\n");
  return 0;
}

// ---------------------------------------------------------------------------------------------
// PETS 2009
struct GtBox {
  int id = 0;
  safeland::BoxPx box;
};

std::map<int, std::vector<GtBox>> readPetsGt(const std::string& path) {
  std::map<int, std::vector<GtBox>> frames;
  std::ifstream in(path);
  std::string line;
  int frame = -1, id = -1;
  auto attr = [](const std::string& l, const std::string& name) {
    const auto p = l.find(" " + name + "=\"");
    if (p == std::string::npos) return std::nan("");
    return std::atof(l.c_str() + p + name.size() + 3);
  };
  while (std::getline(in, line)) {
    if (line.find("<frame ") != std::string::npos) frame = static_cast<int>(attr(line, "number"));
    else if (line.find("<object ") != std::string::npos) id = static_cast<int>(attr(line, "id"));
    else if (line.find("<box ") != std::string::npos && frame >= 0) {
      const double h = attr(line, "h"), w = attr(line, "w"), xc = attr(line, "xc"), yc = attr(line, "yc");
      frames[frame].push_back({id, {xc - 0.5 * w, yc - 0.5 * h, w, h}});
    }
  }
  return frames;
}

double iou(const safeland::BoxPx& a, const safeland::BoxPx& b) {
  const double x0 = std::max(a.x_px, b.x_px), y0 = std::max(a.y_px, b.y_px);
  const double x1 = std::min(a.x_px + a.width_px, b.x_px + b.width_px), y1 = std::min(a.y_px + a.height_px, b.y_px + b.height_px);
  const double inter = std::max(0.0, x1 - x0) * std::max(0.0, y1 - y0);
  const double uni = a.width_px * a.height_px + b.width_px * b.height_px - inter;
  return uni > 0 ? inter / uni : 0.0;
}

int commandPets(const std::vector<std::string>& sets, int max_frames, double iou_threshold, const std::string& csv,
                const std::string& dump_dir) {
  const std::string dir = safeland::testing::dataDir() + "/pets2009_s2l1_vtest";
  cv::VideoCapture cap(dir + "/vtest.avi");
  if (!cap.isOpened()) {
    std::fprintf(stderr, "cannot open %s/vtest.avi\n", dir.c_str());
    return 2;
  }
  const auto gt = readPetsGt(dir + "/PETS2009-S2L1.xml");
  if (gt.empty()) {
    std::fprintf(stderr, "no ground truth in %s/PETS2009-S2L1.xml\n", dir.c_str());
    return 2;
  }
  // Fixed camera, no altitude: pixel mode, no ego-motion; PETS people are 20-40 px wide at 10 fps,
  // deform as they walk (blob area changes a lot from frame to frame: max_area_change 2.5), are
  // often hidden behind the lamp post and the sign (coast for 1.5 s: max_misses 15) and need a
  // quicker confirmation at 10 fps (confirm_hits 3). Chosen on this sequence (no held-out set).
  std::map<std::string, safeland::ParamValue> params = {
      {"altitude_mode", std::string("optional")}, {"ego_motion", std::string("off")}, {"work_width_px", 768LL},
      {"min_speed_px_per_s", 3.0}, {"min_blob_area_px", 150.0}, {"close_radius_px", 3LL},
      {"accel_sigma_px_per_s2", 60.0}, {"max_area_change", 2.5}, {"confirm_hits", 3LL}, {"max_misses", 15LL}};
  for (const std::string& s : sets) {
    const auto eq = s.find('=');
    if (eq == std::string::npos) continue;
    const std::string k = s.substr(0, eq), v = s.substr(eq + 1);
    char* end = nullptr;
    const long long i = std::strtoll(v.c_str(), &end, 10);
    if (end && *end == '\0') {
      params[k] = i;
      continue;
    }
    const double d = std::strtod(v.c_str(), &end);
    if (end && *end == '\0') params[k] = d;
    else if (v == "true" || v == "false") params[k] = (v == "true");
    else params[k] = v;
  }
  auto tracker = safeland::testing::StageHarness::create<safeland::TrackerStage>("safeland.tracker.motion", params);
  std::ofstream out;
  if (!csv.empty()) {
    out.open(csv);
    out << "frame,gt,tracks,tp\n";
  }
  long long n_gt = 0, n_tr = 0, tp = 0, switches = 0;
  std::map<int, int> last_track_of_gt;
  cv::Mat img;
  int frame = 0;
  for (; frame < max_frames && cap.read(img); ++frame) {
    safeland::Frame f;
    f.sequence = frame;
    f.time_s = frame / 10.0;
    f.image_bgr = img;
    f.intrinsics = safeland::makeIntrinsics(img.cols, img.rows, 800.0);
    safeland::TrackList tracks;
    const safeland::Status st = tracker->track(f, tracks);
    if (!st.isOk()) {
      std::fprintf(stderr, "frame %d: %s\n", frame, st.message().c_str());
      return 2;
    }
    const auto it = gt.find(frame);
    const std::vector<GtBox> empty;
    const std::vector<GtBox>& boxes = it == gt.end() ? empty : it->second;
    std::vector<const safeland::Track*> trs;
    for (const auto& t : tracks)
      if (t.confirmed) trs.push_back(&t);
    n_gt += static_cast<long long>(boxes.size());
    n_tr += static_cast<long long>(trs.size());
    int frame_tp = 0;
    if (!boxes.empty() && !trs.empty()) {
      const int n = static_cast<int>(boxes.size()), m = static_cast<int>(trs.size());
      std::vector<double> cost(static_cast<size_t>(n) * m, 1e6);
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < m; ++j) {
          const double v = iou(boxes[i].box, trs[j]->box_px);
          if (v >= iou_threshold) cost[static_cast<size_t>(i) * m + j] = 1.0 - v;
        }
      const std::vector<int> a = safeland::motion::solveAssignment(cost, n, m);
      for (int i = 0; i < n; ++i) {
        if (a[i] < 0 || cost[static_cast<size_t>(i) * m + a[i]] >= 1e6) continue;
        ++frame_tp;
        const int tid = trs[a[i]]->id;
        auto prev = last_track_of_gt.find(boxes[i].id);
        if (prev != last_track_of_gt.end() && prev->second != tid) ++switches;
        last_track_of_gt[boxes[i].id] = tid;
      }
    }
    tp += frame_tp;
    if (!dump_dir.empty() && frame % 50 == 0) {
      cv::Mat vis = img.clone();
      for (const auto& b : boxes)
        cv::rectangle(vis, cv::Rect2d(b.box.x_px, b.box.y_px, b.box.width_px, b.box.height_px), cv::Scalar(0, 255, 0), 1);
      for (const auto* t : trs)
        cv::rectangle(vis, cv::Rect2d(t->box_px.x_px, t->box_px.y_px, t->box_px.width_px, t->box_px.height_px), cv::Scalar(0, 0, 255), 2);
      std::filesystem::create_directories(dump_dir);
      cv::imwrite(dump_dir + "/pets_" + std::to_string(frame) + ".png", vis);
    }
    if (out.is_open()) out << frame << "," << boxes.size() << "," << trs.size() << "," << frame_tp << "\n";
  }
  std::printf("\nPETS 2009 S2.L1 View_001 (%d frames, 768x576, 10 fps; pixel mode: no altitude, metres NaN)\n\n", frame);
  std::printf("| GT boxes | confirmed track boxes | true positives (IoU >= %.2f) | recall | precision | identity switches | GT ids matched |\n",
              iou_threshold);
  std::printf("|---|---|---|---|---|---|---|\n");
  std::printf("| %lld | %lld | %lld | %.3f | %.3f | %lld | %zu |\n", n_gt, n_tr, tp, n_gt ? double(tp) / n_gt : 0.0,
              n_tr ? double(tp) / n_tr : 0.0, switches, last_track_of_gt.size());
  std::printf("\ntarget: recall >= 0.8 at IoU 0.3\n");
  return 0;
}


// ---------------------------------------------------------------------------------------------
// Reach: how far off axis a walking person stays detected and tracked (docs/cameras.md)
struct ReachCamera {
  std::string name;
  std::string set;  ///< sim_scene scenario overrides of the camera
};

const std::vector<ReachCamera>& reachCameras() {
  static const std::vector<ReachCamera> cams = {
      {"default", "camera.fx_px=1000"},
      {"radtan", "camera.model=radtan;camera.fx_px=400;camera.distortion=[-0.2,0.05,0.001,-0.001,0]"},
      {"fisheye150", "camera.model=fisheye;camera.hfov_deg=150;camera.distortion=[0.02,-0.005,0.001,-0.0002]"}};
  return cams;
}

int commandReach(const std::vector<std::string>& sets, const std::string& heights_text, const std::string& cameras_text,
                 double undistort_hfov_deg, double min_tracked_fraction, const std::string& csv) {
  std::vector<double> heights;
  {
    std::stringstream ss(heights_text);
    std::string item;
    while (std::getline(ss, item, ',')) heights.push_back(std::stod(item));
  }
  std::vector<ReachCamera> cams;
  {
    std::stringstream ss(cameras_text);
    std::string item;
    while (std::getline(ss, item, ',')) {
      bool found = false;
      for (const ReachCamera& c : reachCameras())
        if (c.name == item) cams.push_back(c), found = true;
      if (!found) {
        std::fprintf(stderr, "reach: --cameras: unknown camera '%s' (default, radtan, fisheye150)\n", item.c_str());
        return 2;
      }
    }
  }
  std::ofstream out;
  if (!csv.empty()) {
    out.open(csv);
    out << "camera,height_m,off_axis_deg,ground_m,scored_frames,tracked_frames,mean_speed_mps\n";
  }
  constexpr double kWalk = 1.4, kSeconds = 3.0, kScoreFrom = 1.0;  // s: confirmation and 15 settle frames first
  std::printf("\nReach of the tracker (hovering, 1280x720, 30 fps, persons walking at %.1f m/s at right angles to the "
              "radial line; tracked = a confirmed track within 1.5 m + radius in >= %.0f %% of the frames after %.1f s)%s\n\n",
              kWalk, 100 * min_tracked_fraction, kScoreFrom,
              undistort_hfov_deg > 0 ? (" behind safeland.filter.undistort, hfov " + std::to_string(undistort_hfov_deg)).c_str() : "");
  std::printf("| camera | height (m) | tracked out to (deg off axis) | ground distance (m) | first walker not tracked (deg) | "
              "speed error at the limit (%%) | farthest walker tracked (deg, m) |\n|---|---|---|---|---|---|---|\n");
  for (const ReachCamera& cam : cams)
    for (double h : heights) {
      // Walkers every 5 degrees along the image's u axis, alternately right and left of the centre
      // (so that neighbours are 10 degrees apart), each crossing the axis at mid-run.
      std::vector<double> angles;
      for (double a = 5; a <= 80; a += 5) angles.push_back(a);
      std::ostringstream objs;
      objs << "[";
      double max_x = 0.0;
      for (size_t i = 0; i < angles.size(); ++i) {
        const double x = (i % 2 == 0 ? 1.0 : -1.0) * h * std::tan(angles[i] * kPi / 180.0);
        max_x = std::max(max_x, std::abs(x));
        const double y0 = -0.5 * kWalk * kSeconds - 0.5, y1 = 0.5 * kWalk * kSeconds + 2.0;
        objs << (i ? "," : "") << "{id: " << (i + 1) << ", kind: person, path_m: [[" << x << "," << y0 << "],[" << x << "," << y1
             << "]], speed_mps: " << kWalk << ", mode: once}";
      }
      objs << "]";
      std::ostringstream set;
      set << cam.set << ";obstacles=[];ground.texture=grass;ground.m_per_px=0.025;ground.extent_m=[" << -(max_x + 10) << ",-"
          << (h + 15) << "," << (max_x + 10) << "," << (h + 15) << "];objects=" << objs.str();
      std::ostringstream py;
      py << "schema_version: 1\nstages:\n  camera:\n    plugin: safeland.source.sim_scene\n    params: {control: script, "
            "start_height_m: "
         << h << ", max_duration_s: " << kSeconds << ", set: \"" << set.str() << "\"}\n";
      std::string tracker_input = "camera.frame";
      if (undistort_hfov_deg > 0) {
        py << "  rectify:\n    plugin: safeland.filter.undistort\n    params: {hfov_deg: " << undistort_hfov_deg
           << "}\n    inputs: {frame: camera.frame}\n";
        tracker_input = "rectify.frame";
      }
      py << "  tracker:\n    plugin: safeland.tracker.motion\n    params: " << trackerParamsYaml(sets, {})
         << "\n    inputs: {frame: " << tracker_input << "}\n";
      auto pipeline = loadPipeline(py.str(), tempDir() + "/reach_pipeline.yaml");
      if (!pipeline) return 2;
      std::map<int, int> scored, tracked;
      std::map<int, double> speed_sum;
      for (int frame = 0;; ++frame) {
        const safeland::Status st = pipeline->processFrame();
        if (st.isEndOfStream()) break;
        if (!st.isOk()) {
          std::fprintf(stderr, "reach: %s\n", st.message().c_str());
          return 1;
        }
        const auto* truth = pipeline->stream<safeland::GroundTruth>("camera.truth");
        const auto* tracks = pipeline->stream<safeland::TrackList>("tracker.tracks");
        if (!truth || frame < kScoreFrom * 30) continue;
        std::vector<const safeland::GroundTruthObject*> gts;
        for (const auto& o : truth->objects)
          if (o.moving) gts.push_back(&o);
        std::vector<const safeland::Track*> trs;
        if (tracks)
          for (const auto& t : *tracks)
            if (t.confirmed) trs.push_back(&t);
        const int n = static_cast<int>(gts.size()), m = static_cast<int>(trs.size());
        for (const auto* o : gts) ++scored[o->id];
        if (n == 0 || m == 0) continue;
        std::vector<double> cost(static_cast<size_t>(n) * m, 1e9);
        for (int i = 0; i < n; ++i)
          for (int j = 0; j < m; ++j) {
            const double d = std::hypot(trs[j]->center_ground_m.x - gts[i]->position_m.x, trs[j]->center_ground_m.y - gts[i]->position_m.y);
            if (d <= 1.5 + gts[i]->radius_m) cost[static_cast<size_t>(i) * m + j] = d;
          }
        const std::vector<int> a = safeland::motion::solveAssignment(cost, n, m);
        for (int i = 0; i < n; ++i) {
          if (a[i] < 0 || cost[static_cast<size_t>(i) * m + a[i]] >= 1e9) continue;
          ++tracked[gts[i]->id];
          speed_sum[gts[i]->id] += trs[a[i]]->speed_mps;
        }
      }
      double limit = 0.0, first_missed = NAN, limit_speed_err = NAN, farthest = 0.0;
      bool contiguous = true;
      for (size_t i = 0; i < angles.size(); ++i) {
        const int id = static_cast<int>(i + 1);
        const int sc = scored[id], tr = tracked[id];
        const double mean_speed = tr > 0 ? speed_sum[id] / tr : NAN;
        if (out.is_open())
          out << cam.name << "," << h << "," << angles[i] << "," << h * std::tan(angles[i] * kPi / 180.0) << "," << sc << "," << tr
              << "," << mean_speed << "\n";
        const bool ok = sc > 0 && tr >= min_tracked_fraction * sc;
        if (ok) farthest = angles[i];
        if (contiguous && ok) {
          limit = angles[i];
          limit_speed_err = 100.0 * (mean_speed / kWalk - 1.0);
        } else if (contiguous) {
          contiguous = false;
          first_missed = angles[i];
        }
        std::fprintf(stderr, "  %s %.0f m: walker at %.0f deg: tracked %d of %d frames, mean speed %.3f m/s\n", cam.name.c_str(), h,
                     angles[i], tr, sc, mean_speed);
      }
      const std::string far_text =
          farthest > 0 ? std::to_string(static_cast<int>(farthest)) + ", " + std::to_string(static_cast<int>(std::lround(h * std::tan(farthest * kPi / 180.0)))) : "-";
      if (limit > 0)
        std::printf("| %s | %.0f | %.0f | %.1f | %s | %+.1f | %s |\n", cam.name.c_str(), h, limit, h * std::tan(limit * kPi / 180.0),
                    std::isfinite(first_missed) ? std::to_string(static_cast<int>(first_missed)).c_str() : "none (to 80)",
                    limit_speed_err, far_text.c_str());
      else
        std::printf("| %s | %.0f | not tracked at 5 deg | - | 5 | - | %s |\n", cam.name.c_str(), h, far_text.c_str());
    }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"safeland eval-tracker: accuracy of safeland.tracker.motion (Table II, DUT composite, PETS 2009)"};
  app.require_subcommand(1);
  app.fallthrough();  // --set / --csv also after the subcommand
  std::vector<std::string> sets;
  std::string csv;
  int settle = 15;
  app.add_option("--set", sets, "tracker parameter override name=value (repeatable)");
  app.add_option("--csv", csv, "also write per-run / per-frame rows to this CSV file");
  app.add_option("--settle-frames", settle, "frames a track must have been matched before it is scored")->capture_default_str();
  auto* t2 = app.add_subcommand("table2", "speed and heading error, objects at 5 / 10.2 / 16 km/h, drone hovering and flying 2 m/s");
  int only_case = -1;
  std::string case_list = "0-17", shard = "1/1";
  bool resume = false;
  std::vector<std::string> merge_inputs;
  t2->add_option("--case", only_case, "run only this crossing (0..17) and print every frame");
  t2->add_option("--cases", case_list, "the crossings of the study, e.g. 0-5,9 (0..17: hovering then flying; person, cyclist, car; headings 20/135/250 deg)")
      ->capture_default_str();
  t2->add_option("--shard", shard, "K/N: only every N-th crossing of the study starting at the K-th (merge with `safeland eval merge`)");
  t2->add_flag("--resume", resume, "continue the --csv output of an interrupted run of the same study: run only the crossings it lacks");
  t2->add_option("--merge-shards", merge_inputs, "combine the --csv outputs of shards of one study (what `safeland eval merge` runs)")
      ->check(CLI::ExistingFile);
  auto* dut = app.add_subcommand("dut", "velocity RMSE on the DUT composite scene");
  std::string scenario = repoRoot() + "/configs/scenarios/dut_composite.yaml";
  double seconds = 11.0;
  dut->add_option("--scenario", scenario, "sim scenario")->capture_default_str();
  dut->add_option("--seconds", seconds, "simulated seconds (one DUT loop is 11 s)")->capture_default_str();
  double fly_mps = 0.0;
  std::vector<double> fly_start{2.5, 12.0};
  dut->add_option("--fly-mps", fly_mps, "> 0: the drone flies along +x at this speed (m/s) instead of hovering")->capture_default_str();
  dut->add_option("--fly-start", fly_start, "X Y: ground start of the flight (m); default: 11 m before the DUT composite's centre")
      ->expected(2)->capture_default_str();
  auto* pets = app.add_subcommand("pets", "recall / precision / identity switches on PETS 2009 S2.L1");
  int frames = 795;
  double iou_thr = 0.3;
  pets->add_option("--frames", frames, "frames to process")->capture_default_str();
  pets->add_option("--iou", iou_thr, "IoU threshold of a true positive")->capture_default_str();
  std::string dump_dir;
  pets->add_option("--dump-dir", dump_dir, "write every 50th frame with GT (green) and track (red) boxes here");
  auto* reach = app.add_subcommand("reach", "how far off axis a walking person stays tracked, per camera and height");
  std::string heights = "10,20,40,60", cameras = "default,radtan,fisheye150";
  double undistort_hfov = 0.0, min_fraction = 0.5;
  reach->add_option("--heights", heights, "comma-separated heights in m")->capture_default_str();
  reach->add_option("--cameras", cameras, "comma-separated cameras: default, radtan, fisheye150")->capture_default_str();
  reach->add_option("--undistort-hfov", undistort_hfov, "> 0: track behind safeland.filter.undistort with this field of view (deg)")->capture_default_str();
  reach->add_option("--min-tracked", min_fraction, "share of a walker's scored frames it must be tracked in")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  cv::setNumThreads(1);
  if (*t2) {
    try {
      if (!merge_inputs.empty()) return mergeTable2(merge_inputs, csv);
      Table2Study study;
      study.sets = sets;
      study.settle_frames = settle;
      study.cases = only_case >= 0 ? std::vector<int>{only_case} : safeland::study::parseUnitList(case_list, "--cases");
      if (study.cases.front() < 0 || study.cases.back() > 17) throw std::invalid_argument(fmt::format("--cases {}: crossings are 0..17", case_list));
      std::tie(study.shard_index, study.shard_count) = safeland::study::parseShard(shard);
      if ((resume || study.shard_count > 1) && csv.empty()) throw std::invalid_argument("--shard and --resume need --csv");
      g_verbose = only_case >= 0;
      return commandTable2(study, csv, resume);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "eval-tracker table2: %s\n", e.what());
      return 2;
    }
  }
  // The pipeline file is written to a temporary folder: a relative scenario is relative to here.
  if (*dut) return commandDut(sets, std::filesystem::absolute(scenario).string(), seconds, settle, csv, fly_mps, fly_start);
  if (*pets) return commandPets(sets, frames, iou_thr, csv, dump_dir);
  if (*reach) return commandReach(sets, heights, cameras, undistort_hfov, min_fraction, csv);
  return 1;
}
