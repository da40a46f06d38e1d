// `safeland tlog-to-csv`: a recorded flight (a MAVLink .tlog and the video or frames of its camera)
// into the telemetry CSV of safeland.source.replay: one row per frame, the vehicle's state at the
// frame's time computed as the live source does (safeland/telemetry/at_time.hpp: interpolation,
// height above ground from DISTANCE_SENSOR or ALTITUDE, never NED z; NED to ground). The clock
// offset between log and video is given or estimated; docs/flying-a-drone.md, "Recorded flights".
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/videoio.hpp>

#include <safeland/exit_codes.hpp>
#include <safeland/output_paths.hpp>

#include "tlog.hpp"

namespace fs = std::filesystem;
using namespace safeland;

namespace {

struct FrameTime {
  std::string file;    ///< image name (frame folders), empty for a video
  double video_s = 0;  ///< time from the first frame
};

bool isImageFile(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" || ext == ".tif" || ext == ".tiff" || ext == ".exr";
}

/// Each frame's presentation time from the video's own timestamps (CAP_PROP_POS_MSEC after a grab,
/// which follows the stream's timestamps, so variable frame rates are kept), from the first frame.
std::vector<FrameTime> videoFrameTimes(const std::string& path) {
  cv::VideoCapture video(path);
  if (!video.isOpened()) throw std::runtime_error(path + ": cannot open as a video");
  std::vector<FrameTime> out;
  double first_ms = NAN, last_ms = -INFINITY;
  while (video.grab()) {
    double ms = video.get(cv::CAP_PROP_POS_MSEC);
    if (!std::isfinite(ms)) throw std::runtime_error(fmt::format("{}: frame {} has no timestamp", path, out.size()));
    if (std::isnan(first_ms)) first_ms = ms;
    if (ms <= last_ms)  // never twice the same time (replay and the tracker need increasing times)
      ms = std::nextafter(last_ms, INFINITY);
    last_ms = ms;
    out.push_back({"", (ms - first_ms) * 1e-3});
  }
  if (out.empty()) throw std::runtime_error(path + ": no frame could be read");
  return out;
}

std::vector<FrameTime> folderFrameTimes(const std::string& dir, double fps) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_regular_file() && isImageFile(e.path())) names.push_back(e.path().filename().string());
  if (ec) throw std::runtime_error(dir + ": cannot list: " + ec.message());
  std::sort(names.begin(), names.end());  // the replay source's order
  if (names.empty()) throw std::runtime_error(dir + ": no image files in this folder");
  std::vector<FrameTime> out;
  for (std::size_t i = 0; i < names.size(); ++i) out.push_back({names[i], static_cast<double>(i) / fps});
  return out;
}

std::string shellQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

/// "2026-12-17T10:00:00.250000Z" (ffmpeg's form of creation_time) -> UNIX seconds; nullopt otherwise.
std::optional<double> parseIsoUtc(const std::string& text) {
  int y, mo, d, h, mi;
  double sec;
  char zone = 0;
  if (std::sscanf(text.c_str(), "%d-%d-%dT%d:%d:%lf%c", &y, &mo, &d, &h, &mi, &sec, &zone) != 7 || zone != 'Z') return std::nullopt;
  std::tm tm{};
  tm.tm_year = y - 1900, tm.tm_mon = mo - 1, tm.tm_mday = d, tm.tm_hour = h, tm.tm_min = mi, tm.tm_sec = 0;
  const std::time_t t = ::timegm(&tm);
  if (t == static_cast<std::time_t>(-1) || sec < 0 || sec >= 61) return std::nullopt;
  return static_cast<double>(t) + sec;
}

/// The video's creation_time (container, else first stream) through ffprobe (Debian's ffmpeg).
double creationTimeUnixS(const std::string& video) {
  const std::string command = "ffprobe -v error -print_format json -show_entries format_tags=creation_time:stream_tags=creation_time " +
                              shellQuote(video) + " 2>&1";
  FILE* pipe = ::popen(command.c_str(), "r");
  if (!pipe) throw std::runtime_error("--offset-from creation_time: cannot run ffprobe (Debian package ffmpeg)");
  std::string text;
  char buffer[4096];
  std::size_t got;
  while ((got = std::fread(buffer, 1, sizeof buffer, pipe)) > 0) text.append(buffer, got);
  const int rc = ::pclose(pipe);
  if (rc != 0)
    throw std::runtime_error(fmt::format("--offset-from creation_time: ffprobe failed on {} (is Debian's ffmpeg installed?): {}", video, text));
  std::string found;
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    if (j.contains("format") && j["format"].contains("tags") && j["format"]["tags"].contains("creation_time"))
      found = j["format"]["tags"]["creation_time"].get<std::string>();
    else if (j.contains("streams"))
      for (const auto& s : j["streams"])
        if (s.contains("tags") && s["tags"].contains("creation_time")) {
          found = s["tags"]["creation_time"].get<std::string>();
          break;
        }
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format("--offset-from creation_time: ffprobe's answer on {} is not JSON: {}", video, e.what()));
  }
  if (found.empty())
    throw std::runtime_error(video + ": no creation_time in its metadata; give --offset-s (see docs/flying-a-drone.md, \"Recorded flights\")");
  const auto t = parseIsoUtc(found);
  if (!t) throw std::runtime_error(fmt::format("{}: creation_time '{}' is not an ISO 8601 UTC time", video, found));
  return *t;
}

std::string number(double v, int decimals) { return std::isfinite(v) ? fmt::format("{:.{}f}", v, decimals) : ""; }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"A MAVLink telemetry log (.tlog) and the camera's video or frames -> safeland.source.replay's telemetry CSV"};
  std::string tlog_path, video, frames_dir, out_path, offset_from;
  std::optional<double> offset_s, video_start_unix_s;
  double fps = 0, max_age_s = 0.5, camera_yaw_deg = 90.0, fx_px = -1;
  std::string height_source = "auto";
  int orientation = 25, sysid = -1;
  bool no_tilt = false;
  app.add_option("--tlog", tlog_path, "the telemetry log (.tlog: big-endian microsecond UNIX timestamp before each MAVLink frame)")->required();
  auto* video_opt = app.add_option("--video", video, "the camera's video file");
  auto* frames_opt = app.add_option("--frames", frames_dir, "a folder of frames instead (sorted by name; needs --fps)");
  video_opt->excludes(frames_opt);
  app.add_option("--fps", fps, "frames per second of --frames (frame i at i / fps after the first)")->check(CLI::PositiveNumber);
  app.add_option("--out", out_path, "the CSV to write (a JSON report is written beside it, OUT.json)")->required();
  auto* offset_opt = app.add_option("--offset-s", offset_s, "the video's first frame was taken this many seconds after the log's first record (negative: before)");
  auto* start_opt = app.add_option("--video-start-unix-s", video_start_unix_s, "the UNIX time (s) of the video's first frame, on the log's clock");
  auto* from_opt = app.add_option("--offset-from", offset_from, "estimate the offset: creation_time (the video's metadata, through ffprobe) or first_record (the video starts with the log)")
                       ->check(CLI::IsMember({"creation_time", "first_record"}));
  offset_opt->excludes(start_opt)->excludes(from_opt);
  start_opt->excludes(from_opt);
  app.add_option("--max-age-s", max_age_s, "telemetry farther than this from a frame's time is not used (the live source's telemetry_max_age_s)")->check(CLI::Range(0.01, 60.0));
  app.add_option("--height-source", height_source, "auto, distance_sensor or altitude (never NED z)")->check(CLI::IsMember({"auto", "distance_sensor", "altitude"}));
  app.add_option("--rangefinder-orientation", orientation, "DISTANCE_SENSOR orientation used (25 = down); -1 = any")->check(CLI::Range(-1, 255));
  app.add_flag("--no-tilt-compensation", no_tilt, "use the range as it is, not times cos(roll) cos(pitch)");
  app.add_option("--camera-yaw-deg", camera_yaw_deg, "heading of the image's u axis relative to the nose, clockwise (the live source's camera_yaw_deg)")->check(CLI::Range(-180.0, 180.0));
  app.add_option("--sysid", sysid, "use telemetry from this system id only; -1 = any")->check(CLI::Range(-1, 255));
  app.add_option("--fx-px", fx_px, "write this focal length (px) into an fx_px column");
  std::string signing_key_file;
  bool accept_unsigned = false;
  app.add_option("--signing-key-file", signing_key_file,
                 "MAVLink 2 signing: read only frames signed with this key (64 hex digits, chmod 600), each newer than its stream's last; "
                 "without it signed frames are read unverified");
  app.add_flag("--accept-unsigned", accept_unsigned, "with --signing-key-file: read unsigned (and MAVLink 1) frames too");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitConfig;
  }
  auto fail = [](int code, const std::string& message) {
    std::cerr << "safeland tlog-to-csv: " << message << "\n";
    return code;
  };
  if (video.empty() == frames_dir.empty()) return fail(kExitConfig, "give --video or --frames (one of them)");
  if (!frames_dir.empty() && fps <= 0) return fail(kExitConfig, "--frames needs --fps (the frame rate the frames were taken at)");
  if (!offset_s && !video_start_unix_s && offset_from.empty())
    return fail(kExitConfig, "say how log and video line up: --offset-s S, --video-start-unix-s T, or --offset-from creation_time|first_record");
  if (offset_from == "creation_time" && video.empty()) return fail(kExitConfig, "--offset-from creation_time needs --video (frames have no metadata)");
  if (const std::string problem = symlinkProblem(out_path); !problem.empty()) return fail(kExitConfig, "--out: " + problem);

  if (accept_unsigned && signing_key_file.empty()) return fail(kExitConfig, "--accept-unsigned needs --signing-key-file");
  tlog::SigningCheck signing;
  signing.accept_unsigned = accept_unsigned;
  if (!signing_key_file.empty()) {
    try {
      signing.key = mavlink::readSigningKeyFile(signing_key_file);
    } catch (const std::exception& e) {
      return fail(kExitConfig, std::string("--signing-key-file: ") + e.what());
    }
  }
  tlog::ReadStats stats;
  std::vector<tlog::Record> records;
  std::vector<FrameTime> frames;
  double video_start = 0;
  std::string method, method_error;
  try {
    records = tlog::readTlog(tlog_path, stats, signing);
    frames = video.empty() ? folderFrameTimes(frames_dir, fps) : videoFrameTimes(video);
    if (offset_s) {
      video_start = stats.first_t_s + *offset_s;
      method = "--offset-s";
      method_error = "as given";
    } else if (video_start_unix_s) {
      video_start = *video_start_unix_s;
      method = "--video-start-unix-s";
      method_error = "as given";
    } else if (offset_from == "creation_time") {
      video_start = creationTimeUnixS(video);
      method = "creation_time";
      method_error = "MP4/MOV store creation_time in whole seconds (+-1 s), on the camera's own clock (its error adds), and "
                     "some cameras write the end of the recording instead of its start (off by the duration)";
    } else {
      video_start = stats.first_t_s;
      method = "first_record";
      method_error = "assumes the recording started with the log; off by whatever lay between the two starts";
    }
  } catch (const std::exception& e) {
    return fail(kExitConfig, e.what());
  }
  if (stats.resyncs > 0)
    std::cerr << fmt::format("safeland tlog-to-csv: {}: {} damaged place(s), {} byte(s) skipped (first at byte {})\n", tlog_path,
                             stats.resyncs, stats.bytes_skipped, stats.first_bad_offset);

  const double video_end = video_start + frames.back().video_s;
  if (video_end < stats.first_t_s - max_age_s || video_start > stats.last_t_s + max_age_s)
    return fail(kExitRuntime, fmt::format("the video ({:.3f} .. {:.3f} UNIX s, by {}) and the log ({:.3f} .. {:.3f}) do not overlap: "
                                          "is the offset right? (video start - log start = {:.3f} s)",
                                          video_start, video_end, method, stats.first_t_s, stats.last_t_s, video_start - stats.first_t_s));

  telemetry::TelemetryOptions options;
  options.max_age_s = max_age_s;
  options.height_source = height_source;
  options.rangefinder_orientation = orientation;
  options.tilt_compensation = !no_tilt;
  options.camera_yaw_rad = camera_yaw_deg * 3.14159265358979323846 / 180.0;
  const telemetry::TelemetryInput all = tlog::telemetryInput(records, sysid);

  std::ostringstream csv;
  const bool named = !frames_dir.empty();
  csv << (named ? "file," : "") << "time_s,log_time_s,altitude_m,x_m,y_m,yaw_rad,vx_mps,vy_mps,vz_mps,height_m"
      << (fx_px > 0 ? ",fx_px" : "") << ",missing\n";
  std::size_t with_vehicle = 0;
  for (const FrameTime& f : frames) {
    const double t = video_start + f.video_s;
    const telemetry::TelemetryResult r = telemetry::telemetryAt(tlog::window(all, t - max_age_s, t + max_age_s), t, options);
    const VehicleState& v = r.vehicle;
    if (v.valid) ++with_vehicle;
    std::string missing = r.missing;
    std::replace(missing.begin(), missing.end(), ',', ';');  // one CSV cell
    // altitude_m only with a whole vehicle state: the replay source takes a row with a height as a
    // valid state at (x_m, y_m), so a row without fresh position or attitude leaves it empty.
    csv << (named ? f.file + "," : "") << number(f.video_s, 6) << ',' << number(t, 6) << ','
        << (v.valid ? number(v.position_m.z, 4) : "") << ',' << (v.valid ? number(v.position_m.x, 4) : "") << ','
        << (v.valid ? number(v.position_m.y, 4) : "") << ',' << (v.valid ? number(v.yaw_rad, 6) : "") << ','
        << (v.valid ? number(v.velocity_mps.x, 4) : "") << ',' << (v.valid ? number(v.velocity_mps.y, 4) : "") << ','
        << (v.valid ? number(v.velocity_mps.z, 4) : "") << ',' << (r.height_m ? number(*r.height_m, 4) : "")
        << (fx_px > 0 ? "," + number(fx_px, 3) : "") << ',' << missing << '\n';
  }
  if (const std::string problem = writeFileWhole(out_path, csv.str()); !problem.empty()) return fail(kExitRuntime, "--out: " + problem);

  nlohmann::json report;
  report["tlog"] = tlog_path;
  report[named ? "frames" : "video"] = named ? frames_dir : video;
  report["offset_method"] = method;
  report["offset_error"] = method_error;
  report["video_start_unix_s"] = video_start;
  report["video_start_minus_log_start_s"] = video_start - stats.first_t_s;
  report["frame_count"] = frames.size();
  report["frames_with_vehicle"] = with_vehicle;
  report["log"] = {{"first_unix_s", stats.first_t_s}, {"last_unix_s", stats.last_t_s}, {"records", stats.records},
                   {"messages", stats.messages}, {"unknown_msgid", stats.unknown_msgid}, {"bad_frames", stats.bad_frames},
                   {"damaged_places", stats.resyncs}, {"bytes_skipped", stats.bytes_skipped},
                   {"signing", {{"key", !signing_key_file.empty()}, {"signed_frames", stats.signed_frames},
                                {"verified", stats.signed_verified}, {"bad_signature", stats.bad_signature},
                                {"replayed", stats.signature_replayed}, {"unsigned_dropped", stats.unsigned_dropped}}},
                   {"position", all.position.size()}, {"attitude", all.attitude.size()}, {"distance_sensor", all.distance.size()},
                   {"altitude", all.altitude.size()}};
  const std::string report_path = out_path + ".json";
  if (const std::string problem = writeFileWhole(report_path, report.dump(2) + "\n"); !problem.empty())
    return fail(kExitRuntime, problem);
  std::cout << fmt::format("{}: {} frames, {} with a vehicle state; video start - log start = {:.3f} s ({})\n", out_path,
                           frames.size(), with_vehicle, video_start - stats.first_t_s, method);
  return kExitOk;
}
