// safeland-eval-zones (`safeland eval-zones`): accuracy and safety of a zone detector on synthetic
// nadir scenes with exact ground truth.
//
//   safeland eval-zones [--detector safeland.detector.canny_plz] [--min-area-m2 0.05]
//                       [--random 40] [--set name=value ...] [--csv FILE]
//
// Part 1 reproduces the paper's Table I: 14 circular clearings with the paper's true diameters
// (0.37 m to 5.3 m) seen from 5 m to 60 m. The clearing is the true inscribed free circle, known
// analytically. Part 2: random scenes (cars, buildings, trees, people) from 5 m to 60 m; every
// reported zone is compared with the true free circle at its centre (radius = exact clearance
// to the nearest obstacle or footprint edge), and checked for overlap with any obstacle.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <variant>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/framework/pipeline.hpp>
#include <safeland/testing/stage_harness.hpp>

#include "synthetic_scene.hpp"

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

void usage() {
  std::printf(
      "usage: safeland eval-zones [--detector TYPE] [--min-area-m2 A] [--random N] [--set name=value]... "
      "[--csv FILE] [--dump DIR] [--sim SCENARIO_DIR] [--photos ODM_DIR]\n"
      "  Accuracy (Table I format) and overlap safety of a zone detector on exact synthetic scenes.\n");
}

}  // namespace

int main(int argc, char** argv) {
  std::string type = "safeland.detector.canny_plz";
  double min_area_m2 = 0.05;
  int random_scenes = 40;
  std::string csv_path, dump_dir, photos_dir, sim_dir;
  std::map<std::string, safeland::ParamValue> params;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "eval-zones: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--detector") {
      type = next();
    } else if (a == "--min-area-m2") {
      min_area_m2 = std::stod(next());
    } else if (a == "--random") {
      random_scenes = std::stoi(next());
    } else if (a == "--csv") {
      csv_path = next();
    } else if (a == "--sim") {
      sim_dir = next();
    } else if (a == "--photos") {
      photos_dir = next();
    } else if (a == "--dump") {
      dump_dir = next();
    } else if (a == "--set") {
      const std::string kv = next();
      const auto eq = kv.find('=');
      if (eq == std::string::npos) {
        std::fprintf(stderr, "eval-zones: --set expects name=value, got %s\n", kv.c_str());
        return 2;
      }
      params[kv.substr(0, eq)] = parseValue(kv.substr(eq + 1));
    } else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else {
      std::fprintf(stderr, "eval-zones: unknown argument %s\n", a.c_str());
      usage();
      return 2;
    }
  }
  params["min_area_m2"] = min_area_m2;
  std::shared_ptr<safeland::DetectorStage> det;
  try {
    det = safeland::testing::StageHarness::create<safeland::DetectorStage>(type, params);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "eval-zones: %s\n", e.what());
    return 2;
  }
  std::ofstream csv;
  if (!csv_path.empty()) {
    csv.open(csv_path);
    csv << "part,scene,height_m,est_diameter_m,true_diameter_m,est_area_m2,true_area_m2,diameter_err_pct,area_err_pct,"
           "penetration_m\n";
  }

  std::printf("detector %s, min_area_m2 %.3f (lowered from 3 so that the paper's sub-metre zones count)\n",
              type.c_str(), min_area_m2);
  std::printf("\nPart 1: the paper's Table I (circular clearings, true diameter known analytically; 1280x720, fx 1000 px)\n");
  std::printf("%-14s %6s %9s | %12s %12s | %12s %12s | %7s %7s\n", "scene", "H [m]", "d [px]", "est D [m]",
              "true D [m]", "est A [m^2]", "true A [m^2]", "D err%", "A err%");
  double sum_d = 0.0, sum_a = 0.0;
  int rows = 0, missed = 0;
  int index = 0;
  for (const TableRow& row : kRows) {
    Scene s;
    s.height_m = row.height_m;
    s.seed = 100 + index;
    // Off-centre and off the pixel grid.
    const double mpp = s.metresPerPixel();
    const double cx = (37.3 + 11.0 * index) * mpp * ((index % 2) ? 1 : -1), cy = (-21.7 + 5.0 * index) * mpp;
    s.obstacles.push_back(Shape::clearing(cx, cy, row.true_diameter_m));
    ++index;
    safeland::ZoneList zones;
    const safeland::Frame frame = s.frame();
    const auto st = det->detect(frame, zones);
    if (!dump_dir.empty()) dumpImage(dump_dir + "/table_" + std::to_string(index) + ".png", frame, zones);
    const double true_a = M_PI * 0.25 * row.true_diameter_m * row.true_diameter_m;
    const safeland::LandingZone* best = nullptr;
    for (const auto& z : zones)
      if (std::hypot(z.center_ground_m.x - cx, z.center_ground_m.y - cy) < 0.5 * row.true_diameter_m &&
          (!best || z.diameter_m > best->diameter_m))
        best = &z;
    if (!st.isOk() || !best) {
      std::printf("%-14s %6.1f %9.1f | %12s\n", row.name, row.height_m, row.true_diameter_m / mpp,
                  st.isOk() ? "no zone" : st.message().c_str());
      ++missed;
      continue;
    }
    const double ed = 100.0 * std::abs(best->diameter_m - row.true_diameter_m) / row.true_diameter_m;
    const double ea = 100.0 * std::abs(best->area_m2 - true_a) / true_a;
    sum_d += ed;
    sum_a += ea;
    ++rows;
    std::printf("%-14s %6.1f %9.1f | %12.4f %12.4f | %12.4f %12.4f | %7.3f %7.3f\n", row.name, row.height_m,
                row.true_diameter_m / mpp, best->diameter_m, row.true_diameter_m, best->area_m2, true_a, ed, ea);
    if (csv) {
      const double pen = 0.5 * best->diameter_m - s.clearance(best->center_ground_m.x, best->center_ground_m.y);
      csv << "table," << row.name << "," << row.height_m << "," << best->diameter_m << "," << row.true_diameter_m
          << "," << best->area_m2 << "," << true_a << "," << ed << "," << ea << "," << pen << "\n";
    }
  }
  const double table_d = rows ? sum_d / rows : NAN, table_a = rows ? sum_a / rows : NAN;
  std::printf("mean error over %d zones (%d missed): diameter %.3f %%, area %.3f %%   (paper: 0.97 %%, 1.94 %%)\n",
              rows, missed, table_d, table_a);

  std::printf("\nPart 2: %d random scenes (cars, buildings, trees, people), heights 5..60 m\n", random_scenes);
  int centre_in_obstacle = 0;
  int zones_total = 0, in_range = 0, gross_overlaps = 0, any_overlap = 0, failures = 0;
  double sum_d2 = 0.0, sum_a2 = 0.0, sum_d_in = 0.0, sum_a_in = 0.0, max_pen_px = 0.0, max_pen_m = 0.0;
  for (int k = 0; k < random_scenes; ++k) {
    const double h = random_scenes > 1 ? 5.0 + 55.0 * k / (random_scenes - 1) : 20.0;
    const Scene s = safeland::synth::randomScene(1000 + k, h);
    safeland::ZoneList zones;
    if (!det->detect(s.frame(), zones).isOk()) {
      ++failures;
      continue;
    }
    const double mpp = s.metresPerPixel();
    for (const auto& z : zones) {
      // The reported centre in camera-axes ground metres (vehicle at the origin, yaw 0).
      const cv::Point2d g = s.toGround(z.center_px.x, z.center_px.y);
      // The true free circle at the reported centre: its radius is the exact clearance there.
      const double true_r = s.clearance(g.x, g.y);
      const double true_d = 2.0 * true_r, true_a = M_PI * true_r * true_r;
      if (true_r <= 0.0) {
        ++centre_in_obstacle;
        continue;
      }
      const double ed = 100.0 * std::abs(z.diameter_m - true_d) / true_d;
      const double ea = 100.0 * std::abs(z.area_m2 - true_a) / true_a;
      const double pen = 0.5 * z.diameter_m - s.clearance(g.x, g.y);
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
      if (csv)
        csv << "random," << k << "," << h << "," << z.diameter_m << "," << true_d << "," << z.area_m2 << "," << true_a
            << "," << ed << "," << ea << "," << pen << "\n";
    }
  }
  std::printf("zones: %d (detector failures: %d, zone centres inside an obstacle: %d)\n", zones_total, failures,
              centre_in_obstacle);
  std::printf("mean error, all zones: diameter %.3f %%, area %.3f %%\n", zones_total ? sum_d2 / zones_total : NAN,
              zones_total ? sum_a2 / zones_total : NAN);
  std::printf("mean error, %d zones with true diameter 0.4..6 m: diameter %.3f %%, area %.3f %%\n", in_range,
              in_range ? sum_d_in / in_range : NAN, in_range ? sum_a_in / in_range : NAN);
  std::printf("overlap with ground-truth obstacles: %d zones overlap by more than one pixel, %d by any amount; "
              "deepest %.3f px (%.4f m)\n",
              gross_overlaps, any_overlap, std::max(0.0, max_pen_px), std::max(0.0, max_pen_m));
  const bool accuracy_met = rows > 0 && missed == 0 && table_d <= 0.5 && table_a <= 1.0;
  // The target is strict: no zone overlaps an obstacle at all (pen is measured against the
  // exact analytic clearance, so there is no rasterisation in the truth).
  const bool overlap_met = any_overlap == 0 && centre_in_obstacle == 0;
  std::printf("\ntarget Table I mean diameter error <= 0.5 %% and area error <= 1.0 %%: %s\n",
              accuracy_met ? "met" : "MISSED");
  std::printf("target no zone overlapping an obstacle (by any amount): %s\n", overlap_met ? "met" : "MISSED");
  if (!sim_dir.empty()) reportSimulator(sim_dir, type, params, dump_dir);
  if (!photos_dir.empty()) reportPhotos(photos_dir, type, params);
  const bool pass = accuracy_met && overlap_met;
  return pass ? 0 : 1;
}
