// safeland-eval-zones (`safeland eval-zones`): accuracy and safety of a zone detector on synthetic
// nadir scenes with exact ground truth.
//
//   safeland eval-zones [--detector safeland.detector.canny_plz] [--min-area-m2 0.05]
//                       [--random 40] [--set name=value ...] [--csv FILE]
//                       [--shard K/N] [--random-scenes 0-9,17] [--resume]
//   safeland eval-zones --merge-shards a.csv b.csv ... --csv all.csv   (what `safeland eval merge` runs)
//
// Part 1 reproduces the paper's Table I: 14 circular clearings with the paper's true diameters
// (0.37 m to 5.3 m) seen from 5 m to 60 m. The clearing is the true inscribed free circle, known
// analytically. Part 2: random scenes (cars, buildings, trees, people) from 5 m to 60 m; every
// reported zone is compared with the true free circle at its centre (radius = exact clearance
// to the nearest obstacle or footprint edge), and checked for overlap with any obstacle.
//
// Parts 1 and 2 are a study of units (each Table I row, each random scene): with --csv every unit's
// result is a line of <csv>.units.jsonl as soon as it is done (safeland::study), and the tables and
// the CSV are rendered from those results in the study's order, so shards merged by `safeland eval
// merge` and a resumed run give what one run gives (docs/zone-accuracy.md).
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <optional>
#include <variant>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <CLI/CLI.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/framework/pipeline.hpp>
#include <safeland/study.hpp>
#include <safeland/testing/stage_harness.hpp>

#include <safeland/test_scenes/zone_scene.hpp>

namespace {

using safeland::synth::Scene;
using safeland::synth::Shape;

struct TableRow {
  const char* name;
  double true_diameter_m;
  double height_m;
};

// The paper's Table I true diameters; heights chosen over 5..60 m so that every clearing fits the
// 1280x720 image (fx = 1000 px, the simulator's default camera).
const TableRow kRows[] = {
    {"rural R1", 3.9165, 30.0},    {"rural R2", 2.71, 20.0},      {"rural R3", 5.125, 60.0},
    {"rural R4", 1.045, 10.0},     {"rural R5", 0.907, 8.0},      {"urban R1", 3.078, 40.0},
    {"urban R2", 0.743, 6.0},      {"urban R3", 5.286, 25.0},     {"sub-urban R1", 0.753, 12.0},
    {"sub-urban R2", 0.3745, 5.0}, {"sub-urban R3", 0.522, 7.0},  {"sub-urban R4", 0.4112, 5.0},
    {"sub-urban R5", 0.7001, 9.0}, {"sub-urban R6", 2.1, 15.0},
};

safeland::ParamValue parseValue(const std::string& v) {
  if (v == "true") return true;
  if (v == "false") return false;
  char* end = nullptr;
  const long long i = std::strtoll(v.c_str(), &end, 10);
  if (end && *end == '\0') return i;
  const double d = std::strtod(v.c_str(), &end);
  if (end && *end == '\0') return d;
  return v;
}

void dumpImage(const std::string& path, const safeland::Frame& frame, const safeland::ZoneList& zones) {
  cv::imwrite(path + ".raw.png", frame.image_bgr);
  cv::Mat img = frame.image_bgr.clone();
  for (const auto& z : zones)
    cv::circle(img, cv::Point(static_cast<int>(std::lround(z.center_px.x)), static_cast<int>(std::lround(z.center_px.y))),
               static_cast<int>(std::lround(z.radius_px)), cv::Scalar(0, 0, 255), 1);
  cv::imwrite(path, img);
}

/// Real photos: every JPG of the ODM folder with its EXIF height and fx, run with the recommended
/// real-photo settings (README.md) on top of the command line's --set values.
void reportPhotos(const std::string& dir, const std::string& type, std::map<std::string, safeland::ParamValue> params) {
  params.erase("min_area_m2");  // back to the default 3 m^2
  params.emplace("ground_resolution_m", 0.35);
  params.emplace("blur_ksize_px", 5LL);
  params.emplace("margin_m", 1.5);
  auto det = safeland::testing::StageHarness::create<safeland::DetectorStage>(type, params);
  std::ifstream csv(dir + "/exif_metadata_all57.csv");
  std::string line;
  std::getline(csv, line);
  std::printf("\nReal photos (%s; ground_resolution_m 0.35, blur_ksize_px 5, margin_m 1.5, min_area_m2 3)\n", dir.c_str());
  std::printf("%-14s %7s %7s | %6s %10s %10s %s\n", "photo", "H [m]", "fx", "zones", "best D [m]", "best A", "best centre [px]");
  while (std::getline(csv, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::vector<std::string> c;
    std::string cell;
    std::stringstream ss(line);
    while (std::getline(ss, cell, ',')) c.push_back(cell);
    if (c.size() < 23 || c[22] != "True") continue;
    safeland::Frame f;
    f.image_bgr = cv::imread(dir + "/" + c[0], cv::IMREAD_COLOR);
    if (f.image_bgr.empty()) continue;
    f.intrinsics = safeland::makeIntrinsics(f.image_bgr.cols, f.image_bgr.rows, std::stod(c[21]));
    f.rangefinder_altitude_m = std::stod(c[6]);
    safeland::ZoneList zones;
    const auto st = det->detect(f, zones);
    if (!st.isOk() || zones.empty()) {
      std::printf("%-14s %7.1f %7.1f | %s\n", c[0].c_str(), *f.rangefinder_altitude_m, f.intrinsics.fx_px,
                  st.isOk() ? "no zone" : st.message().c_str());
      continue;
    }
    std::printf("%-14s %7.1f %7.1f | %6zu %10.1f %10.0f (%.0f, %.0f)\n", c[0].c_str(), *f.rangefinder_altitude_m,
                f.intrinsics.fx_px, zones.size(), zones.front().diameter_m, zones.front().area_m2,
                zones.front().center_px.x, zones.front().center_px.y);
  }
}

std::string yamlValue(const safeland::ParamValue& v) {
  if (const auto* b = std::get_if<bool>(&v)) return *b ? "true" : "false";
  if (const auto* i = std::get_if<long long>(&v)) return std::to_string(*i);
  if (const auto* d = std::get_if<double>(&v)) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.17g", *d);
    return buf;
  }
  return "\"" + std::get<std::string>(v) + "\"";
}

/// Part 3: the project's simulator (safeland.source.sim_scene) with its textured scenarios, seen
/// from several heights; truth is its pixel-exact free mask. Zones are compared with the free
/// circle at their centre (distance transform of the free mask, so the truth itself is only
/// pixel-exact: about +-0.5 px of radius) and checked for obstacle pixels inside them.
void reportSimulator(const std::string& scenario_dir, const std::string& type,
                     const std::map<std::string, safeland::ParamValue>& params, const std::string& dump_dir) {
  const char* scenarios[] = {"rural", "urban", "suburban"};
  const double heights[] = {10.0, 20.0, 40.0, 60.0};
  std::printf("\nPart 3: simulator scenarios (%s), 1 frame each, truth = pixel-exact free mask\n", scenario_dir.c_str());
  std::printf("%-10s %6s | %6s %12s %12s %12s\n", "scenario", "H [m]", "zones", "D err% mean", "overlap>1px",
              "max pen [px]");
  int all_zones = 0, all_over = 0;
  double all_err = 0.0, all_pen = 0.0;
  for (const char* name : scenarios) {
    for (double h : heights) {
      std::string yaml = "schema_version: 1\nstages:\n  camera:\n    plugin: safeland.source.sim_scene\n    params: {scenario: \"" +
                         scenario_dir + "/" + name + ".yaml\", start_height_m: " + std::to_string(h) +
                         ", control: script}\n  zones:\n    plugin: " + type + "\n    inputs: {frame: camera.frame}\n    params: {";
      bool first = true;
      for (const auto& [k, v] : params) {
        yaml += (first ? "" : ", ") + k + ": " + yamlValue(v);
        first = false;
      }
      yaml += "}\n";
      std::vector<safeland::ConfigError> errors;
      auto pipeline = safeland::Pipeline::loadFromString(yaml, "eval-zones-sim.yaml", {}, errors);
      if (!pipeline) {
        std::printf("%-10s %6.0f | pipeline failed: %s\n", name, h, errors.empty() ? "?" : errors[0].format().c_str());
        continue;
      }
      if (!pipeline->processFrame().isOk()) {
        std::printf("%-10s %6.0f | no frame\n", name, h);
        continue;
      }
      const auto* zones = pipeline->stream<safeland::ZoneList>("zones.zones");
      const auto* truth = pipeline->stream<safeland::GroundTruth>("camera.truth");
      if (!zones || !truth || truth->free_mask.empty()) {
        std::printf("%-10s %6.0f | missing zones or truth\n", name, h);
        continue;
      }
      const auto* frame = pipeline->stream<safeland::Frame>("camera.frame");
      if (frame && !dump_dir.empty())
        dumpImage(dump_dir + "/sim_" + name + "_" + std::to_string(static_cast<int>(h)) + ".png", *frame, *zones);
      cv::Mat padded, dist;
      cv::copyMakeBorder(truth->free_mask, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
      cv::distanceTransform(padded, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
      int over = 0;
      double err = 0.0, pen_max = 0.0;
      for (const auto& z : *zones) {
        const int u = static_cast<int>(std::lround(z.center_px.x)), v = static_cast<int>(std::lround(z.center_px.y));
        // Free-circle radius at the centre: distance to the nearest obstacle pixel centre - 0.5.
        const double r_true = std::max(0.0, dist.at<float>(v + 1, u + 1) - 0.5);
        err += r_true > 0 ? 100.0 * std::abs(z.radius_px - r_true) / r_true : 100.0;
        // Deepest obstacle pixel (centre) inside the circle.
        double pen = 0.0;
        const int r = static_cast<int>(std::ceil(z.radius_px));
        for (int y = std::max(0, v - r); y <= std::min(truth->free_mask.rows - 1, v + r); ++y)
          for (int x = std::max(0, u - r); x <= std::min(truth->free_mask.cols - 1, u + r); ++x)
            if (!truth->free_mask.at<std::uint8_t>(y, x))
              pen = std::max(pen, z.radius_px - std::hypot(x - z.center_px.x, y - z.center_px.y) - 0.5);
        if (pen > 1.0) ++over;
        pen_max = std::max(pen_max, pen);
      }
      const int n = static_cast<int>(zones->size());
      all_zones += n, all_over += over, all_err += err, all_pen = std::max(all_pen, pen_max);
      std::printf("%-10s %6.0f | %6d %12.3f %12d %12.2f\n", name, h, n, n ? err / n : 0.0, over, pen_max);
    }
  }
  std::printf("simulator, all: %d zones, mean radius error vs the free mask %.3f %%, %d overlap an obstacle by more "
              "than 1 px, deepest %.2f px\n",
              all_zones, all_zones ? all_err / all_zones : 0.0, all_over, all_pen);
}

// printf into a string: the tables are rendered from the units' results, with the formats they
// have always been printed with.
__attribute__((format(printf, 2, 3))) void appendf(std::string& out, const char* format, ...) {
  char buf[512];
  va_list args;
  va_start(args, format);
  const int n = std::vsnprintf(buf, sizeof buf, format, args);
  va_end(args);
  if (n > 0) out.append(buf, std::min<std::size_t>(static_cast<std::size_t>(n), sizeof buf - 1));
}

using nlohmann::json;
constexpr int kTableUnits = static_cast<int>(sizeof kRows / sizeof kRows[0]);

/// What decides the rows of Parts 1 and 2 (the settings file of a --csv output).
struct ZoneStudy {
  std::string detector;
  double min_area_m2 = 0.05;
  int random_scenes = 40;
  std::vector<int> random_list;  ///< the random scenes of the study, ascending (default 0..random_scenes-1)
  std::map<std::string, safeland::ParamValue> params;
  int shard_index = 1, shard_count = 1;

  json toJson() const {
    json sets = json::object();
    for (const auto& [k, v] : params) sets[k] = yamlValue(v);
    return {{"tool", "eval-zones"}, {"merge_command", {"safeland-eval-zones", "--merge-shards"}},
            {"detector", detector}, {"min_area_m2", min_area_m2}, {"random", random_scenes},
            {"random_scenes", random_list.empty() ? "" : safeland::study::unitListText(random_list)}, {"params", sets},
            {"shard", fmt::format("{}/{}", shard_index, shard_count)}};
  }
  static ZoneStudy fromJson(const json& j) {
    ZoneStudy s;
    j.at("detector").get_to(s.detector);
    j.at("min_area_m2").get_to(s.min_area_m2);
    j.at("random").get_to(s.random_scenes);
    const std::string list = j.at("random_scenes").get<std::string>();
    if (!list.empty()) s.random_list = safeland::study::parseUnitList(list, "random_scenes");
    // The parameters only tell studies apart (differingSetting); the tables do not need them.
    std::tie(s.shard_index, s.shard_count) = safeland::study::parseShard(j.at("shard").get<std::string>());
    return s;
  }
  /// Every unit of the study, in its order: the Table I rows, then the random scenes.
  std::vector<std::string> units() const {
    std::vector<std::string> out;
    for (int i = 0; i < kTableUnits; ++i) out.push_back("table:" + std::to_string(i));
    for (int k : random_list) out.push_back("random:" + std::to_string(k));
    return out;
  }
  std::vector<std::string> shardUnits() const { return safeland::study::shardOf(units(), shard_index, shard_count); }
};

double randomSceneHeight(int k, int random_scenes) { return random_scenes > 1 ? 5.0 + 55.0 * k / (random_scenes - 1) : 20.0; }

/// Part 1, one row of Table I.
json runTableUnit(safeland::DetectorStage& det, int index, const std::string& dump_dir) {
  const TableRow& row = kRows[index];
  Scene s;
  s.height_m = row.height_m;
  s.seed = 100 + index;
  // Off-centre and off the pixel grid.
  const double mpp = s.metresPerPixel();
  const double cx = (37.3 + 11.0 * index) * mpp * ((index % 2) ? 1 : -1), cy = (-21.7 + 5.0 * index) * mpp;
  s.obstacles.push_back(Shape::clearing(cx, cy, row.true_diameter_m));
  safeland::ZoneList zones;
  const safeland::Frame frame = s.frame();
  const auto st = det.detect(frame, zones);
  if (!dump_dir.empty()) dumpImage(dump_dir + "/table_" + std::to_string(index + 1) + ".png", frame, zones);
  const double true_a = M_PI * 0.25 * row.true_diameter_m * row.true_diameter_m;
  const safeland::LandingZone* best = nullptr;
  for (const auto& z : zones)
    if (std::hypot(z.center_ground_m.x - cx, z.center_ground_m.y - cy) < 0.5 * row.true_diameter_m &&
        (!best || z.diameter_m > best->diameter_m))
      best = &z;
  json r = {{"d_px", row.true_diameter_m / mpp}};
  if (!st.isOk() || !best) {
    r["missed"] = st.isOk() ? "no zone" : st.message();
    return r;
  }
  r["est_d"] = best->diameter_m;
  r["est_a"] = best->area_m2;
  r["true_a"] = true_a;
  r["d_err"] = 100.0 * std::abs(best->diameter_m - row.true_diameter_m) / row.true_diameter_m;
  r["a_err"] = 100.0 * std::abs(best->area_m2 - true_a) / true_a;
  r["pen"] = 0.5 * best->diameter_m - s.clearance(best->center_ground_m.x, best->center_ground_m.y);
  return r;
}

/// Part 2, one random scene: every zone against the true free circle at its centre.
json runRandomUnit(safeland::DetectorStage& det, int k, int random_scenes) {
  const double h = randomSceneHeight(k, random_scenes);
  const Scene s = safeland::synth::randomScene(1000 + k, h);
  safeland::ZoneList zones;
  if (!det.detect(s.frame(), zones).isOk()) return {{"failure", true}};
  json r = {{"failure", false}, {"mpp", s.metresPerPixel()}, {"centre_in_obstacle", 0}, {"zones", json::array()}};
  for (const auto& z : zones) {
    // The reported centre in camera-axes ground metres (vehicle at the origin, yaw 0).
    const cv::Point2d g = s.toGround(z.center_px.x, z.center_px.y);
    // The true free circle at the reported centre: its radius is the exact clearance there.
    const double true_r = s.clearance(g.x, g.y);
    const double true_d = 2.0 * true_r, true_a = M_PI * true_r * true_r;
    if (true_r <= 0.0) {
      r["centre_in_obstacle"] = r["centre_in_obstacle"].get<int>() + 1;
      continue;
    }
    const double ed = 100.0 * std::abs(z.diameter_m - true_d) / true_d;
    const double ea = 100.0 * std::abs(z.area_m2 - true_a) / true_a;
    const double pen = 0.5 * z.diameter_m - s.clearance(g.x, g.y);
    r["zones"].push_back({z.diameter_m, true_d, z.area_m2, true_a, ed, ea, pen});
  }
  return r;
}

struct Rendered {
  std::string text, csv;
  bool pass = false;
};

/// Parts 1 and 2 as one run prints them, from the units' results in the study's order.
Rendered render(const ZoneStudy& study, const safeland::study::Records& records, std::size_t missing_units) {
  Rendered out;
  std::ostringstream csv;
  csv << "part,scene,height_m,est_diameter_m,true_diameter_m,est_area_m2,true_area_m2,diameter_err_pct,area_err_pct,"
         "penetration_m\n";
  std::string& t = out.text;
  appendf(t, "detector %s, min_area_m2 %.3f (lowered from 3 so that the paper's sub-metre zones count)\n", study.detector.c_str(),
          study.min_area_m2);
  appendf(t, "\nPart 1: the paper's Table I (circular clearings, true diameter known analytically; 1280x720, fx 1000 px)\n");
  appendf(t, "%-14s %6s %9s | %12s %12s | %12s %12s | %7s %7s\n", "scene", "H [m]", "d [px]", "est D [m]", "true D [m]",
          "est A [m^2]", "true A [m^2]", "D err%", "A err%");
  double sum_d = 0.0, sum_a = 0.0;
  int rows = 0, missed = 0, random_units = 0;
  const std::vector<std::string> units = study.shardUnits();
  for (const auto& unit : units) {
    if (unit.rfind("random:", 0) == 0) ++random_units;
    if (unit.rfind("table:", 0) != 0 || !records.count(unit)) continue;
    const json& r = records.at(unit);
    const TableRow& row = kRows[std::stoi(unit.substr(6))];
    if (r.contains("missed")) {
      appendf(t, "%-14s %6.1f %9.1f | %12s\n", row.name, row.height_m, r.at("d_px").get<double>(), r.at("missed").get<std::string>().c_str());
      ++missed;
      continue;
    }
    const double est_d = r.at("est_d"), est_a = r.at("est_a"), true_a = r.at("true_a"), ed = r.at("d_err"), ea = r.at("a_err");
    sum_d += ed;
    sum_a += ea;
    ++rows;
    appendf(t, "%-14s %6.1f %9.1f | %12.4f %12.4f | %12.4f %12.4f | %7.3f %7.3f\n", row.name, row.height_m, r.at("d_px").get<double>(),
            est_d, row.true_diameter_m, est_a, true_a, ed, ea);
    csv << "table," << row.name << "," << row.height_m << "," << est_d << "," << row.true_diameter_m << "," << est_a << "," << true_a
        << "," << ed << "," << ea << "," << r.at("pen").get<double>() << "\n";
  }
  const double table_d = rows ? sum_d / rows : NAN, table_a = rows ? sum_a / rows : NAN;
  appendf(t, "mean error over %d zones (%d missed): diameter %.3f %%, area %.3f %%   (paper: 0.97 %%, 1.94 %%)\n", rows, missed,
          table_d, table_a);

  appendf(t, "\nPart 2: %d random scenes (cars, buildings, trees, people), heights 5..60 m\n", random_units);
  int centre_in_obstacle = 0;
  int zones_total = 0, in_range = 0, gross_overlaps = 0, any_overlap = 0, failures = 0;
  double sum_d2 = 0.0, sum_a2 = 0.0, sum_d_in = 0.0, sum_a_in = 0.0, max_pen_px = 0.0, max_pen_m = 0.0;
  for (const auto& unit : units) {
    if (unit.rfind("random:", 0) != 0 || !records.count(unit)) continue;
    const json& r = records.at(unit);
    const int k = std::stoi(unit.substr(7));
    if (r.at("failure").get<bool>()) {
      ++failures;
      continue;
    }
    const double h = randomSceneHeight(k, study.random_scenes), mpp = r.at("mpp");
    centre_in_obstacle += r.at("centre_in_obstacle").get<int>();
    for (const auto& z : r.at("zones")) {
      const double d = z[0], true_d = z[1], a = z[2], true_a = z[3], ed = z[4], ea = z[5], pen = z[6];
      ++zones_total;
      sum_d2 += ed;
      sum_a2 += ea;
      if (true_d >= 0.4 && true_d <= 6.0) {
        ++in_range;
        sum_d_in += ed;
        sum_a_in += ea;
      }
      if (pen > 0.0) ++any_overlap;
      if (pen > mpp) ++gross_overlaps;
      max_pen_m = std::max(max_pen_m, pen);
      max_pen_px = std::max(max_pen_px, pen / mpp);
      csv << "random," << k << "," << h << "," << d << "," << true_d << "," << a << "," << true_a << "," << ed << "," << ea << ","
          << pen << "\n";
    }
  }
  appendf(t, "zones: %d (detector failures: %d, zone centres inside an obstacle: %d)\n", zones_total, failures, centre_in_obstacle);
  appendf(t, "mean error, all zones: diameter %.3f %%, area %.3f %%\n", zones_total ? sum_d2 / zones_total : NAN,
          zones_total ? sum_a2 / zones_total : NAN);
  appendf(t, "mean error, %d zones with true diameter 0.4..6 m: diameter %.3f %%, area %.3f %%\n", in_range,
          in_range ? sum_d_in / in_range : NAN, in_range ? sum_a_in / in_range : NAN);
  appendf(t, "overlap with ground-truth obstacles: %d zones overlap by more than one pixel, %d by any amount; deepest %.3f px (%.4f m)\n",
          gross_overlaps, any_overlap, std::max(0.0, max_pen_px), std::max(0.0, max_pen_m));
  const bool accuracy_met = rows > 0 && missed == 0 && table_d <= 0.5 && table_a <= 1.0;
  // The target is strict: no zone overlaps an obstacle at all (pen is measured against the
  // exact analytic clearance, so there is no rasterisation in the truth).
  const bool overlap_met = any_overlap == 0 && centre_in_obstacle == 0;
  appendf(t, "\ntarget Table I mean diameter error <= 0.5 %% and area error <= 1.0 %%: %s\n", accuracy_met ? "met" : "MISSED");
  appendf(t, "target no zone overlapping an obstacle (by any amount): %s\n", overlap_met ? "met" : "MISSED");
  if (missing_units > 0) appendf(t, "\nIncomplete: %zu of the study's units are missing (an interrupted run or shard).\n", missing_units);
  out.csv = csv.str();
  out.pass = accuracy_met && overlap_met;
  return out;
}

int mergeShards(const std::vector<std::string>& inputs, const std::string& csv_path) {
  const auto merged = safeland::study::mergeShards(inputs, [](const json& settings) { return ZoneStudy::fromJson(settings).shardUnits(); });
  const ZoneStudy study = ZoneStudy::fromJson(merged.settings);
  const Rendered out = render(study, merged.records, merged.missing_units);
  std::fputs(out.text.c_str(), stdout);
  if (!csv_path.empty()) safeland::study::writeFinished(csv_path, merged.settings, merged.records, study.units(), out.csv);
  return out.pass ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  ZoneStudy study;
  study.detector = "safeland.detector.canny_plz";
  std::string csv_path, dump_dir, photos_dir, sim_dir, shard = "1/1", random_list;
  std::vector<std::string> sets, merge_inputs;
  bool resume = false;
  CLI::App app{"safeland eval-zones: accuracy (Table I format) and overlap safety of a zone detector on exact synthetic scenes"};
  app.add_option("--detector", study.detector, "detector plugin type")->capture_default_str();
  app.add_option("--min-area-m2", study.min_area_m2, "detector min_area_m2 [m^2] (lowered from 3 so the paper's sub-metre zones count)")
      ->capture_default_str();
  app.add_option("--random", study.random_scenes, "random scenes in Part 2 (heights 5..60 m spread over them)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--random-scenes", random_list, "only these random scenes of the --random N, e.g. 0-9,17 (0-based)");
  app.add_option("--set", sets, "detector parameter name=value (repeatable)")->allow_extra_args(false);
  app.add_option("--csv", csv_path, "write one row per zone (and <csv>.settings.json, <csv>.units.jsonl: one line per finished unit)");
  app.add_option("--dump", dump_dir, "write every scene with its zones as PNG into this folder");
  app.add_option("--sim", sim_dir, "Part 3: the simulator's scenarios in this folder (e.g. configs/scenarios)");
  app.add_option("--photos", photos_dir, "real photos: an ODM folder with exif_metadata_all57.csv");
  app.add_option("--shard", shard, "K/N: only every N-th unit (Table I row, random scene) starting at the K-th; merge with `safeland eval merge`");
  app.add_flag("--resume", resume, "continue the --csv output of an interrupted run of the same study: run only the units it lacks");
  app.add_option("--merge-shards", merge_inputs, "combine the --csv outputs of shards of one study (what `safeland eval merge` runs)")
      ->check(CLI::ExistingFile);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;  // exit 2 on a bad command line, as before CLI11
  }

  try {
    if (!merge_inputs.empty()) return mergeShards(merge_inputs, csv_path);
    for (const auto& kv : sets) {
      const auto eq = kv.find('=');
      if (eq == std::string::npos) throw std::invalid_argument("--set expects name=value, got " + kv);
      study.params[kv.substr(0, eq)] = parseValue(kv.substr(eq + 1));
    }
    study.params["min_area_m2"] = study.min_area_m2;
    std::tie(study.shard_index, study.shard_count) = safeland::study::parseShard(shard);
    if (!random_list.empty()) {
      study.random_list = safeland::study::parseUnitList(random_list, "--random-scenes");
      if (study.random_list.front() < 0 || study.random_list.back() >= study.random_scenes)
        throw std::invalid_argument(fmt::format("--random-scenes {}: scenes are 0..{} (--random {})", random_list, study.random_scenes - 1,
                                                study.random_scenes));
    }
    else
      for (int k = 0; k < study.random_scenes; ++k) study.random_list.push_back(k);
    if (study.shard_count > 1 && (!sim_dir.empty() || !photos_dir.empty()))
      throw std::invalid_argument("--sim and --photos are not units of a study: run them without --shard");
    if ((resume || study.shard_count > 1) && csv_path.empty()) throw std::invalid_argument("--shard and --resume need --csv");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "eval-zones: %s\n", e.what());
    return 2;
  }
  std::shared_ptr<safeland::DetectorStage> det;
  try {
    det = safeland::testing::StageHarness::create<safeland::DetectorStage>(study.detector, study.params);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "eval-zones: %s\n", e.what());
    return 2;
  }
  std::optional<safeland::study::Journal> journal;
  if (!csv_path.empty()) {
    try {
      journal.emplace(csv_path, study.toJson(), resume);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "eval-zones: %s\n", e.what());
      return 2;
    }
    if (resume && !journal->done().empty())
      std::fprintf(stderr, "eval-zones: resuming %s: %zu units done\n", csv_path.c_str(), journal->done().size());
  }
  safeland::study::Records records = journal ? journal->done() : safeland::study::Records{};
  for (const auto& unit : study.shardUnits()) {
    if (records.count(unit)) continue;
    const int index = std::stoi(unit.substr(unit.find(':') + 1));
    const json r = unit.rfind("table:", 0) == 0 ? runTableUnit(*det, index, dump_dir) : runRandomUnit(*det, index, study.random_scenes);
    if (journal) journal->append(unit, r);  // at once: a killed run keeps every finished unit
    records.emplace(unit, r);
  }
  const Rendered out = render(study, records, 0);
  std::fputs(out.text.c_str(), stdout);
  if (journal) safeland::study::writeFinished(csv_path, study.toJson(), records, study.units(), out.csv);
  if (!sim_dir.empty()) reportSimulator(sim_dir, study.detector, study.params, dump_dir);
  if (!photos_dir.empty()) reportPhotos(photos_dir, study.detector, study.params);
  return out.pass ? 0 : 1;
}
