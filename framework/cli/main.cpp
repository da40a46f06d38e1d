// The `safeland` command: run, validate, detect, plugins, version. Unknown subcommands run
// `safeland-<name>` from the same folder (git style), so plugin families add evaluation commands.
#include <unistd.h>

#include <csignal>
#include <cstring>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <spdlog/cfg/env.h>
#include <spdlog/spdlog.h>

#include "safeland/exit_codes.hpp"
#include "safeland/camera_model.hpp"
#include "safeland/framework/pipeline.hpp"
#include "safeland/framework/plugin_loader.hpp"
#include "safeland/image_io.hpp"
#include "safeland/input_files.hpp"
#include "safeland/json.hpp"
#include "safeland/labels.hpp"
#include "safeland/version.hpp"

namespace fs = std::filesystem;
using namespace safeland;

namespace {

std::atomic<bool> g_stop{false};
// Until a run has opened its sinks nothing has been written, so Ctrl-C, SIGTERM, SIGHUP or SIGQUIT
// while a pipeline loads (parsing, plugin loading, a stage's configure such as the simulator's ground
// mosaic) ends the process at once, with a message and exit 128 + signal; from the run on, the
// signal stops the run after the current frame and the sinks close.
std::atomic<bool> g_loading{true};
static_assert(std::atomic<bool>::is_always_lock_free, "used in a signal handler");
void onSignal(int sig) {
  if (g_loading.load()) {
    static const char kMessage[] = "safeland: interrupted while loading; nothing was written\n";
    [[maybe_unused]] const ssize_t n = ::write(STDERR_FILENO, kMessage, sizeof kMessage - 1);
    ::_exit(128 + sig);
  }
  g_stop = true;
}

int reportErrors(const std::vector<ConfigError>& errors) {
  for (const auto& e : errors) std::cerr << e.format() << "\n";
  std::cerr << fmt::format("{} error{}\n", errors.size(), errors.size() == 1 ? "" : "s");
  return kExitConfig;
}

nlohmann::json describeJson(const StageDescriptor& d, const std::string& library) {
  using nlohmann::json;
  json ports_in = json::array(), ports_out = json::array(), params = json::array();
  for (const auto& p : d.inputs)
    ports_in.push_back({{"name", p.name}, {"type", toString(p.type)}, {"optional", p.optional}, {"delayed", p.delayed}, {"doc", p.doc}});
  for (const auto& p : d.outputs) ports_out.push_back({{"name", p.name}, {"type", toString(p.type)}, {"doc", p.doc}});
  for (const auto& p : d.params) {
    json entry = {{"name", p.name}, {"type", toString(p.type)}, {"default", p.hasDefault() ? json(formatParamValue(p.default_value)) : json(nullptr)},
                  {"unit", p.unit}, {"doc", p.doc}};
    entry["min"] = p.min ? json(*p.min) : json(nullptr);
    entry["max"] = p.max ? json(*p.max) : json(nullptr);
    const std::vector<double> deprecated = p.deprecatedUnsetSpellings();
    // Numeric types keep their old unset spellings in `choices` (ParamSpec::deprecatedUnset).
    entry["choices"] = deprecated.empty() ? p.choices : std::vector<std::string>{};
    if (!deprecated.empty()) entry["deprecated_unset"] = deprecated;
    params.push_back(entry);
  }
  return {{"type_id", d.type_id}, {"kind", toString(d.kind)}, {"summary", d.summary}, {"library", library},
          {"inputs", ports_in}, {"outputs", ports_out}, {"params", params}};
}

int cmdPlugins(const std::vector<std::string>& plugin_paths, bool as_json) {
  // Lists everything, so it opens every library of the search path (validate, run and detect open
  // only the libraries whose manifests offer the types a pipeline names).
  const std::vector<PluginFolder> folders = pluginSearchFolders(plugin_paths, {});
  std::vector<std::string> paths;
  for (const auto& f : folders) paths.push_back(f.path);
  PluginLoader loader;
  loader.loadDirectories(paths);
  for (const auto& w : loader.warnings()) std::cerr << "warning: " << w << "\n";
  std::map<std::string, const PluginLoader::LibraryRecord*> records;
  for (const auto& record : loader.libraries()) records[record.path] = &record;
  // Where a library came from: its folder (and why that folder is searched), with its manifest or not.
  const auto origin = [&](const std::string& library, nlohmann::json* j) {
    const auto it = records.find(library);
    if (it == records.end()) return std::string();
    const auto& record = *it->second;
    const PluginFolder& folder = folders[record.folder];
    if (j) {
      (*j)["folder"] = folder.path;
      (*j)["folder_origin"] = folder.origin;
      (*j)["manifest"] = record.manifest_path.empty() ? nlohmann::json(nullptr) : nlohmann::json(record.manifest_path);
    }
    return fmt::format("folder {} ({}), {}", folder.path, folder.origin,
                       record.manifest_path.empty() ? "no manifest" : "manifest " + fs::path(record.manifest_path).filename().string());
  };
  if (as_json) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& id : loader.typeIds()) {
      nlohmann::json j = describeJson(loader.find(id)->descriptor, loader.find(id)->library_path);
      origin(loader.find(id)->library_path, &j);
      out.push_back(j);
    }
    std::cout << out.dump(2) << "\n";
    return kExitOk;
  }
  std::cout << "search path: " << fmt::format("{}", fmt::join(loader.searchedDirectories(), ":")) << "\n";
  for (const auto& id : loader.typeIds()) {
    const auto& d = loader.find(id)->descriptor;
    std::cout << fmt::format("\n{}  [{}]\n  {}\n  library: {}\n  from:    {}\n", d.type_id, toString(d.kind), d.summary,
                             loader.find(id)->library_path, origin(loader.find(id)->library_path, nullptr));
    for (const auto& p : d.inputs)
      std::cout << fmt::format("  in   {:<12} {}{}{}\n", p.name, toString(p.type), p.optional ? " (optional)" : "", p.delayed ? " (previous frame)" : "");
    for (const auto& p : d.outputs) std::cout << fmt::format("  out  {:<12} {}\n", p.name, toString(p.type));
    for (const auto& p : d.params) {
      std::string range;
      if (p.min || p.max) range = fmt::format(" [{} .. {}]", p.min ? fmt::format("{}", *p.min) : "", p.max ? fmt::format("{}", *p.max) : "");
      const std::vector<double> deprecated = p.deprecatedUnsetSpellings();
      if (!p.choices.empty() && deprecated.empty()) range = fmt::format(" {{{}}}", fmt::join(p.choices, "|"));
      if (!deprecated.empty()) range += fmt::format(" ({} = unset: deprecated)", fmt::join(deprecated, ", "));
      std::cout << fmt::format("  par  {:<22} {:<6} = {}{}{}  {}\n", p.name, toString(p.type),
                               p.hasDefault() ? formatParamValue(p.default_value) : "(unset)",
                               p.unit.empty() ? "" : " " + p.unit, range, p.doc);
    }
  }
  return kExitOk;
}

void printProgress(const FrameRecord& record, long long frames, long long max_frames, double elapsed_s, bool tty) {
  const double rate = elapsed_s > 0 ? frames / elapsed_s : 0.0;
  std::string line = fmt::format("frame {}{} | t = {:.1f} s | {:.1f} frames/s", frames,
                                 max_frames > 0 ? fmt::format("/{}", max_frames) : "", record.time_s, rate);
  if (max_frames > 0 && rate > 0) line += fmt::format(" | {:.0f} s left", (max_frames - frames) / rate);
  for (const auto& s : record.streams)
    if (s.type == StreamType::kDecision && s.valid) line += fmt::format(" | {}: {}", s.name, toString(s.as<Decision>().state));
  if (tty) std::cerr << "\r\033[K" << line << std::flush;
  else std::cerr << line << "\n";
}

int cmdRun(const std::string& file, const LoadOptions& options, const std::string& out_dir, long long max_frames,
           double not_ready_limit_s, bool quiet) {
  std::vector<ConfigError> errors;
  auto pipeline = Pipeline::load(file, options, errors);
  if (!pipeline) return reportErrors(errors);
  // From here a closed terminal (SIGHUP) or Ctrl-\ (SIGQUIT) stops the run like Ctrl-C: the sinks
  // close and the summary is written. SIGKILL cannot be caught; frames.jsonl then ends at the last full line.
  g_loading = false;
  RunOptions run;
  run.output_dir = out_dir;
  run.max_frames = max_frames;
  run.not_ready_limit_s = not_ready_limit_s;
  run.stop_requested = &g_stop;
  const bool tty = isatty(fileno(stderr));
  // Failing stages (the watchdog among them): once per kFailureReportEveryFrames frames, not per frame.
  run.on_log = [tty](const std::string& message) { std::cerr << (tty ? "\r\033[K" : "") << "warning: " << message << "\n"; };
  const auto start = std::chrono::steady_clock::now();
  auto last_print = start - std::chrono::seconds(10);
  long long frames = 0;
  if (!quiet)
    run.on_frame = [&](const FrameRecord& record) {
      ++frames;
      const auto now = std::chrono::steady_clock::now();
      if (now - last_print < std::chrono::milliseconds(tty ? 200 : 5000)) return;
      last_print = now;
      printProgress(record, frames, max_frames, std::chrono::duration<double>(now - start).count(), tty);
    };
  const RunSummary summary = runPipeline(*pipeline, run);
  if (!quiet && tty) std::cerr << "\n";
  if (!quiet) {
    std::cerr << fmt::format("{} frames in {:.1f} s on {} thread{} ({}); outputs in {}\n", summary.frames, summary.wall_time_s,
                             summary.threads, summary.threads == 1 ? "" : "s", summary.stop_reason, out_dir);
    for (std::size_t i = 0; i < summary.stage_names.size(); ++i)
      std::cerr << fmt::format("  {:<16} mean {:7.3f} ms (cpu {:7.3f} ms)  max {:7.3f} ms  failures {}\n", summary.stage_names[i],
                               summary.stage_mean_ms[i], summary.stage_mean_cpu_ms[i], summary.stage_max_ms[i],
                               summary.stage_failures[i]);
  }
  if (!summary.result_line.empty()) std::cout << summary.result_line << "\n";
  if (summary.stop_reason.rfind("error", 0) == 0) {
    std::cerr << summary.stop_reason << "\n";
    return kExitRuntime;
  }
  return summary.interrupted ? 130 : kExitOk;
}

// Where the previous photo of a pair was taken, in the current camera's axes (x = image right,
// y = image down, metres) with its height above ground and its yaw relative to the current photo.
struct PreviousView {
  std::string image_path;
  std::vector<double> offset_m;  ///< x, y
  double altitude_m = 0.0;       ///< 0: the current altitude
  double yaw_deg = 0.0;
  std::string exif_csv;          ///< when given, offset, altitude and yaw come from its GPS columns
};

// One row of an EXIF CSV (columns file, lat, lon, and optionally exif_gps_altitude_m or altitude_m,
// dji_camera_yaw_deg or yaw_deg: as ../shared/data/odm_toledo_nadir/exif_metadata_all57.csv), found by file name.
struct ExifRow {
  double lat_deg = 0.0, lon_deg = 0.0, altitude_m = NAN, yaw_deg = NAN;
};

/// The row of `image_path` in `text`, the contents of the EXIF CSV `csv_path`.
std::string exifRow(const std::string& csv_path, const std::string& text, const std::string& image_path, ExifRow& row) {
  std::istringstream in(text);
  std::string line;
  std::vector<std::string> header;
  const auto split = [](const std::string& text) {
    std::vector<std::string> cells;
    std::stringstream ss(text);
    for (std::string cell; std::getline(ss, cell, ',');) cells.push_back(cell);
    return cells;
  };
  if (!std::getline(in, line)) return csv_path + ": empty";
  header = split(line);
  const auto column = [&](std::initializer_list<const char*> names) {
    for (const char* name : names)
      for (std::size_t i = 0; i < header.size(); ++i)
        if (header[i] == name) return static_cast<int>(i);
    return -1;
  };
  const int file_col = column({"file"}), lat_col = column({"lat"}), lon_col = column({"lon"});
  const int alt_col = column({"exif_gps_altitude_m", "altitude_m"}), yaw_col = column({"dji_camera_yaw_deg", "yaw_deg"});
  if (file_col < 0 || lat_col < 0 || lon_col < 0) return csv_path + ": needs the columns file, lat and lon";
  const std::string name = fs::path(image_path).filename().string();
  for (int line_no = 2; std::getline(in, line); ++line_no) {
    const auto cells = split(line);
    if (static_cast<int>(cells.size()) <= std::max({file_col, lat_col, lon_col}) || cells[file_col] != name) continue;
    try {
      row.lat_deg = std::stod(cells[lat_col]);
      row.lon_deg = std::stod(cells[lon_col]);
      if (alt_col >= 0 && alt_col < static_cast<int>(cells.size())) row.altitude_m = std::stod(cells[alt_col]);
      if (yaw_col >= 0 && yaw_col < static_cast<int>(cells.size())) row.yaw_deg = std::stod(cells[yaw_col]);
    } catch (const std::exception&) {
      return fmt::format("{}:{}: a number is not readable in the row of {}", csv_path, line_no, name);
    }
    return "";
  }
  return fmt::format("{}: no row for {}", csv_path, name);
}

// Offset of the previous photo in the current camera's axes from two GPS fixes: equirectangular
// (good to millimetres over a few hundred metres), image up = the camera's yaw (clockwise from north).
std::string previousFromExif(const std::string& current_image, PreviousView& previous, double current_altitude_m) {
  std::string text;
  if (const Status read = readRegularFile(previous.exif_csv, kMaxTableFileBytes, "--exif-csv", text); !read.isOk())
    return read.message();
  ExifRow now, before;
  if (std::string e = exifRow(previous.exif_csv, text, current_image, now); !e.empty()) return e;
  if (std::string e = exifRow(previous.exif_csv, text, previous.image_path, before); !e.empty()) return e;
  constexpr double kEarthRadiusM = 6371008.8, kDeg = M_PI / 180.0;
  const double north_m = (before.lat_deg - now.lat_deg) * kDeg * kEarthRadiusM;
  const double east_m = (before.lon_deg - now.lon_deg) * kDeg * kEarthRadiusM * std::cos(now.lat_deg * kDeg);
  const double yaw = std::isfinite(now.yaw_deg) ? now.yaw_deg * kDeg : 0.0;
  previous.offset_m = {east_m * std::cos(yaw) - north_m * std::sin(yaw), -(east_m * std::sin(yaw) + north_m * std::cos(yaw))};
  if (std::isfinite(now.altitude_m) && std::isfinite(before.altitude_m))
    previous.altitude_m = current_altitude_m + (before.altitude_m - now.altitude_m);
  if (std::isfinite(now.yaw_deg) && std::isfinite(before.yaw_deg)) previous.yaw_deg = before.yaw_deg - now.yaw_deg;
  return "";
}

// The depth a frame filter wrote, in a format --depth reads: a .tif/.tiff is 32-bit float metres
// (NaN = unknown), anything else a 16-bit PNG in millimetres (0 = unknown; at most 65.535 m).
std::string writeDepth(const Pipeline& pipeline, const std::string& path) {
  const StreamView* view = nullptr;
  for (const auto& name : pipeline.stageNames())
    if (pipeline.stageKind(name) == StageKind::kFrameFilter) view = pipeline.findStream(pipeline.outputStream(name, "frame"));
  if (!view) return "--depth-out: the pipeline has no frame filter that writes depth";
  if (!view->valid) return "--depth-out: the frame filter's output is invalid: " + view->error;
  const cv::Mat& depth = view->as<Frame>().depth_m;
  if (depth.empty()) return "--depth-out: the frame filter wrote no depth";
  const std::string ext = fs::path(path).extension().string();
  const bool as_float = ext == ".tif" || ext == ".tiff";
  cv::Mat out(depth.size(), as_float ? CV_32FC1 : CV_16UC1);
  int known = 0;
  for (int r = 0; r < depth.rows; ++r)
    for (int c = 0; c < depth.cols; ++c) {
      const float z = depth.at<float>(r, c);
      const bool valid = std::isfinite(z) && z > 0.0f;
      known += valid;
      if (as_float) {
        out.at<float>(r, c) = valid ? z : NAN;
      } else {
        if (valid && z > 65.535f) return fmt::format("--depth-out {}: depth {:.1f} m does not fit a 16-bit PNG in mm; write a .tiff", path, z);
        out.at<std::uint16_t>(r, c) = valid ? static_cast<std::uint16_t>(std::lround(z * 1000.0f)) : 0;
      }
    }
  if (const Status written = writeImage(path, out); !written.isOk()) return written.message();
  std::cerr << fmt::format("wrote {} ({:.1f} % of pixels with depth)\n", path, 100.0 * known / std::max(1, depth.rows * depth.cols));
  return "";
}

// What lies under each zone (--labels, --classes): the share of every class in the zone's disc, and
// whether the zone is unsafe by issue 14's rule (any pixel of a moving object, or more than 2 % of
// obstacle and water classes together: stricter than judging each class alone) or on a road (more
// than 20 % of it road, as ../shared/tools/score-real-zones counts it).
struct ZoneLabels {
  std::string labels_path, classes_path;
  ClassTable table;
  cv::Mat index;  ///< class index per image pixel (kUnlisted: not in the table)

  bool given() const { return !labels_path.empty(); }

  std::string load(const cv::Size& image_size) {
    if (classes_path.empty()) return "--labels needs --classes FILE (a class table, as configs/classes/*.yaml)";
    if (const Status s = loadClassTable(classes_path, table); !s.isOk()) return s.message();
    cv::Mat labels;
    if (const Status s = readImage(labels_path, table.rgb ? ImageReadMode::kColor : ImageReadMode::kGrayscale, labels); !s.isOk())
      return s.message();
    if (labels.size() != image_size)
      return fmt::format("{}: labels are {}x{} but the image is {}x{}", labels_path, labels.cols, labels.rows, image_size.width,
                         image_size.height);
    index = classIndex(labels, table);
    return "";
  }

  struct Under {
    std::vector<std::pair<std::string, double>> shares;  ///< classes in the disc, largest first ("unlisted" for the rest)
    bool unsafe = false, on_road = false;
  };

  Under under(const LandingZone& z) const {
    const cv::Point centre(static_cast<int>(std::lround(z.center_px.x)), static_cast<int>(std::lround(z.center_px.y)));
    const int radius = std::max(1, static_cast<int>(std::lround(z.radius_px)));
    const cv::Rect box = cv::Rect(centre.x - radius, centre.y - radius, 2 * radius + 1, 2 * radius + 1) & cv::Rect(cv::Point(), index.size());
    cv::Mat disc = cv::Mat::zeros(box.size(), CV_8UC1);
    cv::circle(disc, centre - box.tl(), radius, 255, cv::FILLED);
    std::vector<long long> counts(256, 0);
    long long inside = 0;
    for (int r = 0; r < box.height; ++r) {
      const std::uint8_t* in = disc.ptr<std::uint8_t>(r);
      const std::uint8_t* cls = index.ptr<std::uint8_t>(box.y + r) + box.x;
      for (int c = 0; c < box.width; ++c)
        if (in[c]) ++counts[cls[c]], ++inside;
    }
    Under u;
    double hazard = 0.0, road = 0.0;
    for (int i = 0; i < 256; ++i) {
      if (counts[i] == 0) continue;
      const double share = static_cast<double>(counts[i]) / std::max(1LL, inside);
      const bool listed = i < static_cast<int>(table.classes.size());
      const std::string name = listed ? table.classes[i].name : "unlisted";
      // Two table entries may share a name (two colours of one class): one share each name.
      const auto same = std::find_if(u.shares.begin(), u.shares.end(), [&](const auto& e) { return e.first == name; });
      if (same == u.shares.end()) u.shares.push_back({name, share});
      else same->second += share;
      const LabelRole role = listed ? table.classes[i].role : LabelRole::kIgnore;
      if (role == LabelRole::kMoving) u.unsafe = true;
      if (role == LabelRole::kObstacle || role == LabelRole::kWater) hazard += share;
      if (role == LabelRole::kRoad) road += share;
    }
    std::stable_sort(u.shares.begin(), u.shares.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
    u.unsafe = u.unsafe || hazard > 0.02;
    u.on_road = road > 0.2;
    return u;
  }
};

int cmdDetect(const std::string& file, LoadOptions options, const std::string& image_path, double altitude_m,
              double fx_px, const std::string& depth_path, bool as_json, PreviousView previous, const std::string& depth_out,
              ZoneLabels labels) {
  // Only what finds zones in one image is built: frame filters, detectors and zone filters.
  options.construct_only = {StageKind::kFrameFilter, StageKind::kDetector, StageKind::kZoneFilter};
  std::vector<ConfigError> errors;
  auto pipeline = Pipeline::load(file, options, errors);
  if (!pipeline) return reportErrors(errors);
  Frame frame;
  if (const Status read = readImage(image_path, ImageReadMode::kColor, frame.image_bgr); !read.isOk()) {
    std::cerr << fmt::format("{}\n", read.message());
    return kExitConfig;
  }
  if (!depth_path.empty()) {
    cv::Mat depth;
    if (const Status read = readImage(depth_path, ImageReadMode::kAnyDepth, depth); !read.isOk()) {
      std::cerr << fmt::format("{}\n", read.message());
      return kExitConfig;
    }
    if (depth.size() != frame.image_bgr.size()) {
      std::cerr << fmt::format("{}: depth is {}x{} but the image is {}x{}\n", depth_path, depth.cols, depth.rows,
                               frame.image_bgr.cols, frame.image_bgr.rows);
      return kExitConfig;
    }
    if (depth.type() == CV_16UC1) depth.convertTo(frame.depth_m, CV_32F, 0.001);  // millimetres
    else depth.convertTo(frame.depth_m, CV_32F);
  }
  if (labels.given()) {
    if (const std::string e = labels.load(frame.image_bgr.size()); !e.empty()) {
      std::cerr << e << "\n";
      return kExitConfig;
    }
  }
  frame.intrinsics = makeIntrinsics(frame.image_bgr.cols, frame.image_bgr.rows, fx_px);
  frame.rangefinder_altitude_m = altitude_m;
  frame.vehicle.valid = true;
  frame.vehicle.position_m = {0.0, 0.0, altitude_m};
  if (!previous.image_path.empty()) {
    // A pair: the previous photo goes through the frame filters first (motion depth keeps it as its
    // keyframe), one second earlier, seen from where it was taken; the current frame then has depth.
    if (!previous.exif_csv.empty()) {
      if (const std::string e = previousFromExif(image_path, previous, altitude_m); !e.empty()) {
        std::cerr << e << "\n";
        return kExitConfig;
      }
    } else if (previous.offset_m.size() != 2) {
      std::cerr << "--previous needs --previous-offset-m X,Y or --exif-csv FILE\n";
      return kExitConfig;
    }
    Frame before = frame;
    if (const Status read = readImage(previous.image_path, ImageReadMode::kColor, before.image_bgr); !read.isOk()) {
      std::cerr << read.message() << "\n";
      return kExitConfig;
    }
    if (before.image_bgr.size() != frame.image_bgr.size()) {
      std::cerr << fmt::format("{}: cannot read image, or its size differs from {}\n", previous.image_path, image_path);
      return kExitConfig;
    }
    before.depth_m = cv::Mat();
    const double before_altitude_m = previous.altitude_m > 0.0 ? previous.altitude_m : altitude_m;
    before.rangefinder_altitude_m = before_altitude_m;
    before.vehicle.position_m = {previous.offset_m[0], previous.offset_m[1], before_altitude_m};
    before.vehicle.yaw_rad = previous.yaw_deg * M_PI / 180.0;
    frame.sequence = 1;
    frame.time_s = 1.0;
    std::cerr << fmt::format("previous view: offset ({:.2f}, {:.2f}) m in this image's axes, {:.1f} m above ground, yaw {:+.1f} deg\n",
                             previous.offset_m[0], previous.offset_m[1], before_altitude_m, previous.yaw_deg);
    if (const Status status = pipeline->processGivenFrame(before); !status.isOk()) {
      std::cerr << previous.image_path << ": " << status.message() << "\n";
      return kExitRuntime;
    }
  }
  const Status status = pipeline->processGivenFrame(frame);
  if (!status.isOk()) {
    std::cerr << status.message() << "\n";
    return kExitRuntime;
  }
  if (!depth_out.empty()) {
    if (const std::string e = writeDepth(*pipeline, depth_out); !e.empty()) {
      std::cerr << e << "\n";
      return kExitRuntime;
    }
  }
  // The zones a decision would see: every detector's and zone filter's output that no zone filter
  // consumes. Vetoed zones are listed apart (text output) with their reasons.
  std::set<std::string> filtered;
  for (const auto& name : pipeline->stageNames())
    if (pipeline->stageKind(name) == StageKind::kZoneFilter) filtered.insert(pipeline->inputStream(name, "zones"));
  nlohmann::json out = nlohmann::json::array();
  int failures = 0;
  struct {
    int zones = 0, unsafe = 0, on_road = 0;
  } labelled;
  bool best = false;
  double best_score = 0.0;
  ZoneLabels::Under best_under;
  for (const auto& name : pipeline->stageNames()) {
    const StageKind kind = pipeline->stageKind(name);
    if (kind != StageKind::kDetector && kind != StageKind::kZoneFilter) continue;
    for (const bool vetoed : {false, true}) {
      const std::string stream = pipeline->outputStream(name, vetoed ? "vetoed" : "zones");
      if (stream.empty() || (!vetoed && filtered.count(stream))) continue;
      if (vetoed && as_json) continue;  // JSON lists the zones a decision would see
      const StreamView* view = pipeline->findStream(stream);
      if (!view || !view->valid) {
        if (!vetoed) {
          std::cerr << fmt::format("stage '{}' ({}): {}\n", name, pipeline->stageType(name), view ? view->error : "no output");
          ++failures;
        }
        continue;
      }
      for (const auto& z : view->as<ZoneList>()) {
        const ZoneLabels::Under under = labels.given() ? labels.under(z) : ZoneLabels::Under{};
        if (labels.given() && !vetoed) {
          ++labelled.zones, labelled.unsafe += under.unsafe, labelled.on_road += under.on_road && !under.unsafe;
          if (!best || z.score > best_score) best = true, best_score = z.score, best_under = under;
        }
        if (as_json) {
          nlohmann::json j = toJson(z);
          j["detector"] = name;
          if (labels.given()) {
            nlohmann::json shares = nlohmann::json::object();
            for (const auto& [cls, share] : under.shares) shares[cls] = share;
            j["under"] = shares;
            j["unsafe"] = under.unsafe;
            j["on_road"] = under.on_road;
          }
          out.push_back(j);
        } else {
          std::cout << fmt::format("{:<12} {} {:>3}: centre ({:7.1f}, {:7.1f}) px  radius {:6.1f} px  diameter {:7.2f} m  area {:9.2f} m^2  score {:.3f}{}\n",
                                   name, vetoed ? "vetoed" : "zone  ", z.id, z.center_px.x, z.center_px.y, z.radius_px, z.diameter_m,
                                   z.area_m2, z.score, z.reason.empty() ? "" : "  (" + z.reason + ")");
          if (labels.given()) {
            std::string shares;
            for (const auto& [cls, share] : under.shares) shares += fmt::format("{}{} {:.1f} %", shares.empty() ? "" : ", ", cls, 100.0 * share);
            std::cout << fmt::format("{:<12}        under: {}{}{}\n", "", shares, under.unsafe ? "  UNSAFE" : "", under.on_road ? "  on road" : "");
          }
        }
      }
    }
  }
  if (as_json) std::cout << out.dump(2) << "\n";
  if (labels.given() && !as_json)
    std::cout << fmt::format("labels: {} zones, {} unsafe (any moving object, or more than 2 % obstacle or water), {} others on a "
                             "road (more than 20 %); best zone {}\n",
                             labelled.zones, labelled.unsafe, labelled.on_road,
                             !best ? "none" : best_under.unsafe ? "UNSAFE" : best_under.on_road ? "on a road" : "safe");
  return failures ? kExitRuntime : kExitOk;
}

int runExternal(const std::string& name, int argc, char** argv, int first_arg) {
  const fs::path self = fs::canonical("/proc/self/exe");
  const fs::path tool = self.parent_path() / ("safeland-" + name);
  if (!fs::exists(tool)) return -1;
  std::vector<char*> args;
  std::string tool_str = tool.string();
  args.push_back(tool_str.data());
  for (int i = first_arg; i < argc; ++i) args.push_back(argv[i]);
  args.push_back(nullptr);
  execv(tool_str.c_str(), args.data());
  std::cerr << fmt::format("cannot run {}: {}\n", tool_str, std::strerror(errno));
  return kExitRuntime;
}

}  // namespace

int main(int argc, char** argv) {
  spdlog::set_pattern("%^%l%$: %v");
  spdlog::cfg::load_env_levels();  // SPDLOG_LEVEL=debug shows the stages' debug messages
  // External subcommands (safeland-<name> next to this binary).
  if (argc > 1 && argv[1][0] != '-') {
    const std::string sub = argv[1];
    static const std::set<std::string> builtin = {"run", "validate", "detect", "plugins", "version", "help"};
    if (!builtin.count(sub)) {
      const int rc = runExternal(sub, argc, argv, 2);
      if (rc >= 0) return rc;
    }
  }
  for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGQUIT}) std::signal(sig, onSignal);

  CLI::App app{"safeland: safe landing of multirotor drones in dynamic scenes"};
  app.require_subcommand(1);
  app.fallthrough();  // --plugin-path is accepted before or after the subcommand
  std::vector<std::string> plugin_paths;
  app.add_option("--plugin-path", plugin_paths, "extra plugin directory, searched first (repeatable)");
  std::vector<std::string> allowed_plugin_paths;
  app.add_option("--allow-plugin-path", allowed_plugin_paths,
                 "let the pipeline file's plugin_paths name this folder (or one below it) although it lies outside "
                 "the file's own folder tree (repeatable)");

  std::string file, out_dir = "out";
  long long max_frames = -1;
  std::vector<std::string> sets;
  bool quiet = false;
  auto* run = app.add_subcommand("run", "run a pipeline");
  run->add_option("pipeline", file, "pipeline YAML file")->required();
  run->add_option("--out", out_dir, "output directory")->capture_default_str();
  run->add_option("--max-frames", max_frames, "stop after this many frames");
  double not_ready_limit_s = RunOptions{}.not_ready_limit_s;
  run->add_option("--not-ready-limit-s", not_ready_limit_s,
                  "a live source without a frame for this long ends the run with an error (seconds)")
      ->check(CLI::PositiveNumber)->capture_default_str();
  run->add_option("--set", sets, "override a parameter: stage.param=value (repeatable)");
  run->add_flag("--quiet,-q", quiet, "no progress output");
  int threads = 0;
  run->add_option("--threads", threads,
                  "threads the graph runs on: 1 = serial; default the pipeline's threads:, else the number of cores")
      ->check(CLI::Range(1, kMaxGraphThreads));
  std::string watchdog = "on";
  run->add_option("--watchdog", watchdog,
                  "stage deadlines (deadline_ms: per stage, else per kind): a stage that does not answer in time makes the "
                  "frame's decision hold; off = wait for every stage (as evaluations do)")
      ->check(CLI::IsMember({"on", "off"}))->capture_default_str();

  auto* validate = app.add_subcommand("validate", "check a pipeline as `run` would, run nothing");
  validate->add_option("pipeline", file, "pipeline YAML file")->required();
  validate->add_option("--set", sets, "override a parameter: stage.param=value (repeatable)");

  std::string image, depth;
  double altitude_m = 0.0, fx_px = 0.0;
  bool as_json = false;
  auto* detect = app.add_subcommand("detect", "run the pipeline's detector stages on one image");
  detect->add_option("pipeline", file, "pipeline YAML file")->required();
  detect->add_option("--image", image, "BGR image file")->required()->check(CLI::ExistingFile);
  detect->add_option("--altitude-m", altitude_m, "height above ground in metres")->required()->check(CLI::PositiveNumber);
  detect->add_option("--fx-px", fx_px, "focal length in pixels")->required()->check(CLI::PositiveNumber);
  detect->add_option("--depth", depth, "depth image (16-bit PNG in mm, or 32-bit float in m)")->check(CLI::ExistingFile);
  detect->add_flag("--json", as_json, "print a JSON array");
  PreviousView previous;
  std::string depth_out;
  detect->add_option("--previous", previous.image_path, "an earlier photo of the same ground (a pair for motion depth)")->check(CLI::ExistingFile);
  detect->add_option("--previous-offset-m", previous.offset_m, "where the previous photo was taken: X,Y metres in this image's axes (x right, y down)")
      ->delimiter(',')->expected(2);
  detect->add_option("--previous-altitude-m", previous.altitude_m, "height above ground of the previous photo (default: --altitude-m)")
      ->check(CLI::PositiveNumber);
  detect->add_option("--previous-yaw-deg", previous.yaw_deg, "yaw of the previous photo relative to this one, degrees");
  detect->add_option("--exif-csv", previous.exif_csv, "CSV with file, lat, lon[, exif_gps_altitude_m, dji_camera_yaw_deg] per photo: "
                                                      "the pair's offset, height difference and yaw from GPS")->check(CLI::ExistingFile);
  detect->add_option("--depth-out", depth_out, "write the frame filters' depth as --depth reads it: .tiff 32-bit float m, else 16-bit PNG mm (0 = unknown)");
  ZoneLabels labels;
  auto* labels_option =
      detect->add_option("--labels", labels.labels_path, "label image of --image (class ids or colours): print what lies under each zone")
          ->check(CLI::ExistingFile);
  auto* classes_option =
      detect->add_option("--classes", labels.classes_path, "class table of --labels (configs/classes/*.yaml)")->check(CLI::ExistingFile);
  classes_option->needs(labels_option);
  detect->add_option("--set", sets, "override a parameter: stage.param=value (repeatable)");

  auto* plugins = app.add_subcommand("plugins", "list every plugin found, with ports and parameters");
  plugins->add_flag("--json", as_json, "print JSON");

  auto* version = app.add_subcommand("version", "print the version");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? kExitOk : kExitConfig;
  }

  LoadOptions options;
  options.plugin_paths = plugin_paths;
  options.allowed_plugin_paths = allowed_plugin_paths;
  options.overrides = sets;
  options.threads = threads;
  options.watchdog = *run && watchdog == "on";  // only `run` flies; validate and detect run no frame loop
  try {
    if (*version) {
      std::cout << fmt::format("safeland {} (plugin ABI {})\n", kVersion, kAbiVersion);
      return kExitOk;
    }
    if (*plugins) return cmdPlugins(plugin_paths, as_json);
    if (*validate) {
      std::vector<ConfigError> errors;
      if (!Pipeline::load(file, options, errors)) return reportErrors(errors);
      std::cout << fmt::format("{}: ok\n", file);
      return kExitOk;
    }
    if (*detect) return cmdDetect(file, options, image, altitude_m, fx_px, depth, as_json, previous, depth_out, labels);
    if (*run) return cmdRun(file, options, out_dir, max_frames, not_ready_limit_s, quiet);
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return kExitRuntime;
  }
  return kExitConfig;
}
