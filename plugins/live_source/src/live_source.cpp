// safeland.source.live: frames from a live camera (OpenCV VideoCapture: V4L2, GStreamer, RTSP/HTTP,
// or a file played in real time), each stamped with its arrival time on steady_clock, the clock
// the MAVLink link stamps telemetry with; telemetry from a shared Link, interpolated to the frame's
// time (safeland/telemetry/at_time.hpp, an SDK library). See plugins/live_source/README.md.
//
// A capture thread reads the camera continuously and keeps only the newest frame, so a frame's
// time is its arrival, not when the pipeline got round to it; read() waits up to frame_wait_s for
// a frame it has not given yet and otherwise says "no frame yet" (Status::notReady). A camera that
// fails to open, or delivers nothing for reopen_after_s, is closed and reopened with back-off.
#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/output_paths.hpp>
#include <safeland/plugin.hpp>

#include <safeland/mavlink/stage_signing.hpp>
#include <safeland/telemetry/at_time.hpp>

namespace {

using namespace safeland;
using namespace safeland::telemetry;

Clock::duration toDuration(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

/// Above this, a time_usec is UNIX time (after 2001), not time since boot.
constexpr std::uint64_t kUnixTimeUs = 1000000000ULL * 1000000ULL;
/// An autopilot sample time mapped later than its arrival by more than this, or earlier by more than
/// kMaxTransportS, is not believed (a wrong offset, a field left 0): its arrival time is used.
constexpr double kFutureToleranceS = 0.010;  // twice the offset's bound (half the largest round trip accepted, 5 ms)
constexpr double kMaxTransportS = 1.0;

/// A link's history timed by the autopilot's clock: `remote_ns(message)` (nullopt: not usable)
/// minus the TIMESYNC offset, on the steady clock; an implausible time falls back to the arrival.
template <class M, class F>
std::vector<Timed<M>> byAutopilotTime(const std::vector<mavlink::Stamped<M>>& history, std::int64_t offset_ns, F remote_ns,
                                      std::uint64_t& implausible) {
  std::vector<Timed<M>> out;
  out.reserve(history.size());
  for (const auto& s : history) {
    const double arrival_s = seconds(s.time.steady);
    double t_s = arrival_s;
    if (const std::optional<std::int64_t> remote = remote_ns(s.message)) {
      const double mapped_s = static_cast<double>(*remote - offset_ns) * 1e-9;
      if (mapped_s <= arrival_s + kFutureToleranceS && mapped_s >= arrival_s - kMaxTransportS) t_s = std::min(mapped_s, arrival_s);
      else ++implausible;
    } else {
      ++implausible;
    }
    out.push_back({t_s, s.message});
  }
  // Oldest first by the new times (the interpolation's order).
  std::stable_sort(out.begin(), out.end(), [](const Timed<M>& a, const Timed<M>& b) { return a.t_s < b.t_s; });
  return out;
}

bool allDigits(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c) != 0; });
}

/// Counters of the camera, for the stats file and the "no frame yet" messages.
struct CameraStats {
  std::uint64_t frames_captured = 0;  ///< frames read from the camera
  std::uint64_t frames_given = 0;     ///< frames handed to the pipeline
  std::uint64_t frames_dropped = 0;   ///< captured but replaced by a newer one before read()
  std::uint64_t opens = 0;            ///< successful opens (the first one included)
  std::uint64_t open_failures = 0;
  std::uint64_t read_failures = 0;    ///< VideoCapture::read returning false or an empty image
  std::uint64_t reopens = 0;          ///< closed after delivering nothing for reopen_after_s (or an end of stream)
  std::uint64_t not_ready = 0;        ///< read() calls answered "no frame yet"
  std::uint64_t frames_without_vehicle = 0;
  std::uint64_t frames_autopilot_time = 0;  ///< telemetry timed by the autopilot's clock (TIMESYNC valid)
  std::uint64_t frames_arrival_time = 0;    ///< telemetry timed by arrival (sample_time arrival, or no valid TIMESYNC)
  std::uint64_t samples_implausible_time = 0;  ///< autopilot times after their arrival or 1 s before it: arrival used
  std::string arrival_time_reason;          ///< why the latest frame's telemetry was timed by arrival
  std::string last_error;
};

/// The parameters, one line each (defaults: the members' initial values).
struct LiveSourceConfig {
  std::string camera;
  std::string video_file;
  std::string backend = "auto";
  std::optional<long long> width_px;   // unset: the camera's default
  std::optional<long long> height_px;
  std::optional<double> camera_fps;
  std::optional<double> file_fps;      // unset: the file's
  std::optional<double> fx_px;         // required
  std::optional<double> fy_px;         // unset: fx_px
  std::optional<double> cx_px;         // unset: the image centre
  std::optional<double> cy_px;
  std::optional<long long> calibration_width_px;  // unset: the delivered width (no scaling)
  double camera_latency_s = 0.0;
  double frame_wait_s = 0.05;
  double reopen_after_s = 2.0;
  double reopen_backoff_s = 0.5;
  double reopen_backoff_max_s = 5.0;
  std::string endpoint = "udpin:0.0.0.0:14540";
  double telemetry_max_age_s = 0.5;
  std::string height_source = "auto";
  long long rangefinder_orientation = 25;
  bool tilt_compensation = true;
  double camera_yaw_deg = 90.0;
  long long source_system = 0;
  long long source_component = 191;
  mavlink::SigningParams signing;
  double timesync_hz = 10.0;
  std::string sample_time = "auto";
  std::string stats_file;
};

const ParamTable<LiveSourceConfig>& liveSourceParams() {
  using C = LiveSourceConfig;
  static const ParamTable<C> table = [] {
    ParamTable<C> t;
    t.add(&C::camera, "camera", "", "V4L2 index (0) or device (/dev/video0), GStreamer pipeline ending in appsink, or rtsp:// / http:// URL; or give video_file");
    t.path(&C::video_file, "video_file", "a video file played in real time at its frame rate (instead of camera)");
    t.add(&C::backend, "backend", "", "VideoCapture backend: auto (a string with '!' = GStreamer, an index or /dev/video* = V4L2, else any), v4l2, gstreamer, ffmpeg, any").oneOf({"auto", "v4l2", "gstreamer", "ffmpeg", "any"});
    t.optional(&C::width_px, "width_px", 0, "px", "width asked of a V4L2 camera; unset = its default").range(1, 16384);
    t.optional(&C::height_px, "height_px", 0, "px", "height asked of a V4L2 camera; unset = its default").range(1, 16384);
    t.optional(&C::camera_fps, "camera_fps", 0, "Hz", "frame rate asked of a V4L2 camera; unset = its default").range(0.0, 1000.0);
    t.optional(&C::file_fps, "file_fps", 0, "Hz", "video_file: playback rate; unset = the file's (30 if it has none)").range(0.0, 1000.0);
    t.add(&C::fx_px, "fx_px", "px", "focal length in x at calibration_width_px (required, > 0)");
    t.optional(&C::fy_px, "fy_px", -1, "px", "focal length in y; unset = fx_px");
    t.optional(&C::cx_px, "cx_px", -1, "px", "principal point x; unset = image centre").atLeast(0.0);
    t.optional(&C::cy_px, "cy_px", -1, "px", "principal point y; unset = image centre").atLeast(0.0);
    t.optional(&C::calibration_width_px, "calibration_width_px", 0, "px", "image width the intrinsics were calibrated at (scaled to the delivered width); unset = the delivered width").range(1, 16384);
    t.add(&C::camera_latency_s, "camera_latency_s", "s", "exposure-to-arrival delay of the camera, subtracted from each frame's arrival time").range(0.0, 2.0);
    t.add(&C::frame_wait_s, "frame_wait_s", "s", "how long read() waits for a new frame before answering \"no frame yet\"").range(0.0, 5.0);
    t.add(&C::reopen_after_s, "reopen_after_s", "s", "a camera that delivers nothing for this long is closed and reopened").range(0.1, 600.0);
    t.add(&C::reopen_backoff_s, "reopen_backoff_s", "s", "first wait before reopening; doubles per failed attempt").range(0.01, 60.0);
    t.add(&C::reopen_backoff_max_s, "reopen_backoff_max_s", "s", "longest wait between reopening attempts").range(0.01, 600.0);
    t.add(&C::endpoint, "endpoint", "", "MAVLink telemetry link (udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT, serial:DEVICE:BAUD; HOST IPv4 or [IPV6], e.g. udpin:[::]:14540; shared with the MAVLink sink on the same string); empty = no telemetry");
    t.add(&C::telemetry_max_age_s, "telemetry_max_age_s", "s", "telemetry farther than this from a frame's capture time is stale: the frame gets no vehicle state / height").range(0.01, 60.0);
    t.add(&C::height_source, "height_source", "", "height above ground: auto (DISTANCE_SENSOR, else ALTITUDE), distance_sensor, altitude (bottom_clearance, else altitude_terrain); never NED z").oneOf({"auto", "distance_sensor", "altitude"});
    t.add(&C::rangefinder_orientation, "rangefinder_orientation", "", "DISTANCE_SENSOR orientation used (25 = MAV_SENSOR_ROTATION_PITCH_270, down); -1 = any").range(-1, 255);
    t.add(&C::tilt_compensation, "tilt_compensation", "", "DISTANCE_SENSOR height = range x cos(roll) x cos(pitch) (flat ground)");
    t.add(&C::camera_yaw_deg, "camera_yaw_deg", "deg", "heading of the image's u axis (right) relative to the vehicle's nose, clockwise; 90 = image top at the nose (the MAVLink sink's value)").range(-180.0, 180.0);
    t.add(&C::source_system, "source_system", "", "the link's system id (as the MAVLink sink's); 0 = the autopilot's").range(0, 255);
    t.add(&C::source_component, "source_component", "", "the link's component id (as the MAVLink sink's)").range(1, 255);
    t.include(&C::signing, mavlink::signingParamTable());
    t.add(&C::timesync_hz, "timesync_hz", "Hz", "TIMESYNC requests to the autopilot per second, to put its sample times on our clock; 0 = none").range(0.0, 50.0);
    t.add(&C::sample_time, "sample_time", "", "telemetry sample times: auto (the autopilot's time_boot_ms / time_usec through TIMESYNC when the estimate is valid, else arrival), arrival (always the arrival on this computer)").oneOf({"auto", "arrival"});
    t.path(&C::stats_file, "stats_file", "camera and telemetry counters (JSON), rewritten on every camera event and when the stage ends; empty = none");
    return t;
  }();
  return table;
}

class LiveSource final : public SourceStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        StageKind::kSource, "safeland.source.live",
        "live camera (V4L2, GStreamer, RTSP/HTTP, or a file in real time) with MAVLink telemetry interpolated to each frame",
        liveSourceParams().specs());
  }

  ~LiveSource() override { stop(); }

  Status configure(const Params& p) override {
    stop();
    const LiveSourceConfig c = liveSourceParams().read(p);
    camera_ = c.camera;
    video_file_ = c.video_file;
    if (camera_.empty() == video_file_.empty())
      return Status::error(camera_.empty() ? "parameter 'camera' or 'video_file' is required (a camera, pipeline, URL, or a video file)"
                                           : "give 'camera' or 'video_file', not both");
    if (!video_file_.empty() && !std::filesystem::is_regular_file(video_file_))
      return Status::error("parameter 'video_file': no such file: " + video_file_);
    backend_ = c.backend;
    width_px_ = c.width_px;
    height_px_ = c.height_px;
    camera_fps_ = c.camera_fps;
    file_fps_ = c.file_fps;
    if (!c.fx_px || !(*c.fx_px > 0)) return Status::error("parameter 'fx_px' is required: the camera's focal length in pixels (> 0)");
    if (c.fy_px && !(*c.fy_px > 0)) return Status::error("parameter 'fy_px' must be positive (leave it out for fy = fx_px)");
    fx_px_ = *c.fx_px;
    fy_px_ = c.fy_px.value_or(fx_px_);
    cx_px_ = c.cx_px;
    cy_px_ = c.cy_px;
    calibration_width_px_ = c.calibration_width_px;
    camera_latency_s_ = c.camera_latency_s;
    frame_wait_ = toDuration(c.frame_wait_s);
    reopen_after_ = toDuration(c.reopen_after_s);
    backoff_first_ = toDuration(c.reopen_backoff_s);
    backoff_max_ = toDuration(c.reopen_backoff_max_s);
    if (backoff_max_ < backoff_first_) return Status::error("reopen_backoff_max_s is below reopen_backoff_s");
    endpoint_ = c.endpoint;
    if (!endpoint_.empty()) {
      try {
        mavlink::parseEndpoint(endpoint_);
      } catch (const mavlink::LinkError& e) {
        return Status::error(std::string("parameter 'endpoint': ") + e.what());
      }
    }
    telemetry_.max_age_s = c.telemetry_max_age_s;
    telemetry_.height_source = c.height_source;
    telemetry_.rangefinder_orientation = static_cast<int>(c.rangefinder_orientation);
    telemetry_.tilt_compensation = c.tilt_compensation;
    telemetry_.camera_yaw_rad = c.camera_yaw_deg * 3.14159265358979323846 / 180.0;
    link_options_.system_id = static_cast<std::uint8_t>(c.source_system);
    link_options_.component_id = static_cast<std::uint8_t>(c.source_component);
    if (std::string error; !mavlink::signingFromParams(c.signing, link_options_.signing, error)) return Status::error(error);
    signing_timestamp_file_ = c.signing.timestamp_file;
    timesync_hz_ = c.timesync_hz;
    sample_time_ = c.sample_time;
    stats_file_ = c.stats_file;
    if (!stats_file_.empty()) {
      // A source is given no output directory (only sinks are opened with one), so stats_file is a
      // path relative to the pipeline file; what output_paths.hpp checks beyond the directory holds.
      const std::filesystem::path stats(stats_file_);
      std::error_code ec;
      if (std::filesystem::is_directory(stats, ec))
        return Status::error("parameter 'stats_file': " + stats_file_ + " is a folder, not a file");
      if (!std::filesystem::is_directory(stats.parent_path(), ec))
        return Status::error("parameter 'stats_file': the folder " + stats.parent_path().string() + " does not exist");
      if (const std::string problem = symlinkProblem(stats); !problem.empty())
        return Status::error("parameter 'stats_file': " + problem);
    }
    return Status::ok();
  }

  void reset() override {
    stop();
    sequence_ = 0;
    last_time_s_ = -1.0;
    std::lock_guard<std::mutex> lock(mutex_);
    stats_ = CameraStats{};
    have_time_base_ = false;
  }

  Status read(Frame& frame, GroundTruth& /*truth*/) override {
    if (!running_) {
      const Status started = start();
      if (!started.isOk()) return started;
    }
    if (link_ && link_options_.signing) signing_clock_.tick(*link_);
    std::unique_lock<std::mutex> lock(mutex_);
    wake_reader_.wait_for(lock, frame_wait_, [this] { return have_pending_ || end_of_file_; });
    if (!have_pending_) {
      if (end_of_file_) return Status::endOfStream();
      ++stats_.not_ready;
      return Status::notReady(waitingMessage(Clock::now()));
    }
    // Hand the newest frame over. Each frame has a buffer of its own: the pipeline's streams may
    // still share the previous one (frame filters copy headers), so it is never written again.
    frame.image_bgr = pending_image_;
    pending_image_ = cv::Mat();
    const Clock::time_point arrival = pending_arrival_;
    have_pending_ = false;
    ++stats_.frames_given;
    lock.unlock();

    frame.depth_m.release();
    frame.sequence = sequence_++;
    double capture_s = seconds(arrival) - camera_latency_s_;
    if (capture_s <= last_time_s_) capture_s = std::nextafter(last_time_s_, INFINITY);  // never twice the same time
    last_time_s_ = capture_s;
    frame.time_s = capture_s;
    frame.capture_steady_s = capture_s;
    frame.intrinsics = intrinsicsFor(frame.image_bgr.cols, frame.image_bgr.rows);
    frame.rangefinder_altitude_m.reset();
    frame.vehicle = VehicleState{};
    if (link_) {
      const Clock::time_point since = arrival - toDuration(telemetry_.max_age_s + 1.0 + camera_latency_s_);
      const auto positions = link_->history<mavlink::LocalPositionNed>(since);
      const auto attitudes = link_->history<mavlink::Attitude>(since);
      const auto distances = link_->history<mavlink::DistanceSensor>(since);
      const auto altitudes = link_->history<mavlink::Altitude>(since);
      TelemetryInput in;
      std::string arrival_reason;
      std::uint64_t implausible = 0;
      const mavlink::TimeSyncStatus sync = sample_time_ == "auto" && timesync_hz_ > 0 ? link_->timeSync() : mavlink::TimeSyncStatus{};
      if (sample_time_ == "arrival") arrival_reason = "sample_time is arrival";
      else if (timesync_hz_ <= 0) arrival_reason = "timesync_hz is 0";
      else if (!sync.valid) arrival_reason = sync.reason;
      if (arrival_reason.empty()) {
        // The autopilot's own sample times (ms or us since its boot) on our clock: remote - offset.
        auto boot_ms = [](const auto& m) -> std::optional<std::int64_t> { return static_cast<std::int64_t>(m.time_boot_ms) * 1000000; };
        in.position = byAutopilotTime(positions, sync.offset_ns, boot_ms, implausible);
        in.attitude = byAutopilotTime(attitudes, sync.offset_ns, boot_ms, implausible);
        in.distance = byAutopilotTime(distances, sync.offset_ns, boot_ms, implausible);
        in.altitude = byAutopilotTime(altitudes, sync.offset_ns, [](const mavlink::Altitude& m) -> std::optional<std::int64_t> {
          // time_usec may be UNIX time (an autopilot with GPS time), not time since boot: not TIMESYNC's clock.
          if (m.time_usec == 0 || m.time_usec >= kUnixTimeUs) return std::nullopt;
          return static_cast<std::int64_t>(m.time_usec) * 1000;
        }, implausible);
      } else {
        in = TelemetryInput{byArrival(positions), byArrival(attitudes), byArrival(distances), byArrival(altitudes)};
      }
      const TelemetryResult t = telemetryAt(in, capture_s, telemetry_);
      if (t.height_m) frame.rangefinder_altitude_m = *t.height_m;
      frame.vehicle = t.vehicle;
      bool time_base_changed;
      {
        std::lock_guard<std::mutex> stats_lock(mutex_);
        if (!t.vehicle.valid) ++stats_.frames_without_vehicle;
        if (arrival_reason.empty()) ++stats_.frames_autopilot_time;
        else ++stats_.frames_arrival_time;
        stats_.samples_implausible_time += implausible;
        time_base_changed = !have_time_base_ || arrival_reason.empty() != stats_.arrival_time_reason.empty();
        stats_.arrival_time_reason = arrival_reason;
        have_time_base_ = true;
      }
      if (time_base_changed)
        event(arrival_reason.empty()
                  ? fmt::format("telemetry timed by the autopilot's clock (TIMESYNC offset {:.3f} ms, shortest round trip {:.2f} ms)",
                                sync.offset_ns * 1e-6, sync.min_rtt_s * 1e3)
                  : "telemetry timed by its arrival: " + arrival_reason);
    }
    return Status::ok();
  }

 private:
  CameraIntrinsics intrinsicsFor(int cols, int rows) const {
    const double scale = calibration_width_px_ ? static_cast<double>(cols) / static_cast<double>(*calibration_width_px_) : 1.0;
    CameraIntrinsics k = makeIntrinsics(cols, rows, fx_px_ * scale);
    k.fy_px = fy_px_ * scale;
    if (cx_px_) k.cx_px = *cx_px_ * scale;
    if (cy_px_) k.cy_px = *cy_px_ * scale;
    return k;
  }

  std::string cameraName() const { return video_file_.empty() ? camera_ : video_file_; }

  // Under mutex_.
  std::string waitingMessage(Clock::time_point now) const {
    const std::string name = "camera '" + cameraName() + "'";
    if (stats_.frames_captured == 0 && stats_.opens == 0)
      return name + (stats_.open_failures == 0 ? " opening" : fmt::format(" not open ({} attempts): {}", stats_.open_failures, stats_.last_error));
    const double since_s = std::chrono::duration<double>(now - last_capture_).count();
    if (!camera_open_)
      return fmt::format("{} lost: no frame for {:.1f} s, reopening (reopens {}, failed opens {}): {}", name, since_s,
                         stats_.reopens, stats_.open_failures, stats_.last_error);
    return fmt::format("{}: no new frame for {:.2f} s", name, since_s);
  }

  Status start() {
    if (!endpoint_.empty()) {
      try {
        link_ = mavlink::Link::open(endpoint_, link_options_);
      } catch (const mavlink::LinkError& e) {
        return Status::error(e.what());
      }
      if (timesync_hz_ > 0) link_->enableTimeSync(timesync_hz_);
      if (std::string error; link_options_.signing && !signing_clock_.start(signing_timestamp_file_, *link_, error)) {
        link_.reset();
        return Status::error(error);
      }
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = false;
      end_of_file_ = false;
      have_pending_ = false;
      camera_open_ = false;
      last_capture_ = Clock::now();
    }
    running_ = true;
    thread_ = std::thread([this] { captureLoop(); });
    return Status::ok();
  }

  void stop() {
    if (!running_) return;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_capture_.notify_all();
    if (thread_.joinable()) thread_.join();
    running_ = false;
    if (link_ && link_options_.signing) signing_clock_.store(*link_);
    writeStats();
    link_.reset();
  }

  int apiPreference() const {
    if (!video_file_.empty()) return backend_ == "gstreamer" ? cv::CAP_GSTREAMER : backend_ == "ffmpeg" ? cv::CAP_FFMPEG : cv::CAP_ANY;
    if (backend_ == "v4l2") return cv::CAP_V4L2;
    if (backend_ == "gstreamer") return cv::CAP_GSTREAMER;
    if (backend_ == "ffmpeg") return cv::CAP_FFMPEG;
    if (backend_ == "any") return cv::CAP_ANY;
    if (camera_.find('!') != std::string::npos) return cv::CAP_GSTREAMER;
    if (allDigits(camera_) || camera_.rfind("/dev/video", 0) == 0) return cv::CAP_V4L2;
    return cv::CAP_ANY;
  }

  bool openCamera(cv::VideoCapture& cap, std::string& error) {
    const int api = apiPreference();
    try {
      bool ok;
      if (video_file_.empty() && allDigits(camera_)) ok = cap.open(std::stoi(camera_), api);
      else ok = cap.open(video_file_.empty() ? camera_ : video_file_, api);
      if (!ok || !cap.isOpened()) {
        error = "VideoCapture could not open it (backend " + backend_ + ")";
        return false;
      }
      if (video_file_.empty() && api == cv::CAP_V4L2) {
        if (width_px_) cap.set(cv::CAP_PROP_FRAME_WIDTH, static_cast<double>(*width_px_));
        if (height_px_) cap.set(cv::CAP_PROP_FRAME_HEIGHT, static_cast<double>(*height_px_));
        if (camera_fps_ && *camera_fps_ > 0) cap.set(cv::CAP_PROP_FPS, *camera_fps_);
      }
    } catch (const cv::Exception& e) {
      error = std::string("VideoCapture threw: ") + e.what();
      return false;
    }
    return true;
  }

  // Waits until `until` or a stop request; false when stopping.
  bool sleepUntil(Clock::time_point until) {
    std::unique_lock<std::mutex> lock(mutex_);
    return !wake_capture_.wait_until(lock, until, [this] { return stop_; });
  }

  void event(const std::string& text) {
    std::fprintf(stderr, "safeland.source.live: %s\n", text.c_str());
    writeStats();
  }

  void captureLoop() {
    cv::VideoCapture cap;
    cv::Mat image, bgr;
    Clock::duration backoff = backoff_first_;
    Clock::time_point next_open = Clock::now();
    Clock::time_point file_start{};
    double file_period_s = 1.0 / 30.0;
    long long file_index = 0;
    int failed_in_a_row = 0;
    bool open = false;
    for (;;) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (stop_) break;
      }
      if (!open) {
        if (!sleepUntil(next_open)) break;
        std::string error;
        if (!openCamera(cap, error)) {
          {
            std::lock_guard<std::mutex> lock(mutex_);
            ++stats_.open_failures;
            stats_.last_error = error;
          }
          event(fmt::format("camera '{}': {}; next attempt in {:.2f} s", cameraName(), error,
                            std::chrono::duration<double>(backoff).count()));
          next_open = Clock::now() + backoff;
          backoff = std::min(backoff * 2, backoff_max_);
          continue;
        }
        open = true;
        const double fps = file_fps_ && *file_fps_ > 0 ? *file_fps_ : cap.get(cv::CAP_PROP_FPS);
        file_period_s = 1.0 / (std::isfinite(fps) && fps > 0 ? fps : 30.0);
        file_start = Clock::now();
        file_index = 0;
        {
          std::lock_guard<std::mutex> lock(mutex_);
          ++stats_.opens;
          camera_open_ = true;
          last_capture_ = Clock::now();
        }
        event("camera '" + cameraName() + "' open (" + cap.getBackendName() + ")");
      }
      bool ok = false;
      try {
        ok = cap.read(image) && !image.empty();
      } catch (const cv::Exception& e) {
        std::lock_guard<std::mutex> lock(mutex_);
        stats_.last_error = std::string("VideoCapture::read threw: ") + e.what();
      }
      Clock::time_point now = Clock::now();
      if (!ok) {
        if (!video_file_.empty()) {  // a file ends: the end of the stream
          std::lock_guard<std::mutex> lock(mutex_);
          end_of_file_ = true;
          camera_open_ = false;
          wake_reader_.notify_all();
          break;
        }
        bool lost;
        {
          std::lock_guard<std::mutex> lock(mutex_);
          ++stats_.read_failures;
          if (stats_.last_error.empty()) stats_.last_error = "VideoCapture::read gave no frame";
          // A stream that ended (a pipeline's end of stream, a closed RTSP session) fails every
          // read at once and never delivers again: reopen after 5 failed reads in a row; a camera
          // that fails slowly, after reopen_after_s without a frame.
          lost = !cap.isOpened() || now - last_capture_ >= reopen_after_ || ++failed_in_a_row >= 5;
          if (lost) {
            ++stats_.reopens;
            camera_open_ = false;
            stats_.last_error = "VideoCapture::read gave no frame (camera stopped delivering)";
          }
        }
        if (lost) {
          cap.release();
          open = false;
          failed_in_a_row = 0;
          next_open = now + backoff;
          event(fmt::format("camera '{}' stopped delivering; reopening in {:.2f} s", cameraName(),
                            std::chrono::duration<double>(backoff).count()));
          backoff = std::min(backoff * 2, backoff_max_);
        } else if (!sleepUntil(now + std::chrono::milliseconds(10))) {
          break;
        }
        continue;
      }
      if (!video_file_.empty()) {  // real time: frame n at start + n / fps
        if (!sleepUntil(file_start + toDuration(file_index * file_period_s))) break;
        ++file_index;
        now = Clock::now();
      }
      backoff = backoff_first_;
      failed_in_a_row = 0;
      if (image.type() == CV_8UC3) {
        bgr = image;
        image = cv::Mat();  // the next read fills a new buffer
      } else if (image.type() == CV_8UC1) {
        cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
      } else if (image.type() == CV_8UC4) {
        cv::cvtColor(image, bgr, cv::COLOR_BGRA2BGR);
      } else {
        std::lock_guard<std::mutex> lock(mutex_);
        ++stats_.read_failures;
        stats_.last_error = "camera delivers images of OpenCV type " + std::to_string(image.type()) + ", not 8-bit";
        continue;
      }
      {
        std::lock_guard<std::mutex> lock(mutex_);
        ++stats_.frames_captured;
        if (have_pending_) ++stats_.frames_dropped;
        pending_image_ = bgr;  // a newer frame replaces one read() has not taken
        bgr = cv::Mat();
        pending_arrival_ = now;
        have_pending_ = true;
        last_capture_ = now;
        camera_open_ = true;
      }
      wake_reader_.notify_all();
    }
    cap.release();
  }

  void writeStats() {
    if (stats_file_.empty()) return;
    std::lock_guard<std::mutex> writing(stats_file_mutex_);  // the capture thread and read() both write
    nlohmann::json j;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      j["camera"] = cameraName();
      j["frames_captured"] = stats_.frames_captured;
      j["frames_given"] = stats_.frames_given;
      j["frames_dropped"] = stats_.frames_dropped;
      j["frames_without_vehicle"] = stats_.frames_without_vehicle;
      j["frames_autopilot_time"] = stats_.frames_autopilot_time;
      j["frames_arrival_time"] = stats_.frames_arrival_time;
      j["samples_implausible_time"] = stats_.samples_implausible_time;
      j["arrival_time_reason"] = stats_.arrival_time_reason;
      j["opens"] = stats_.opens;
      j["open_failures"] = stats_.open_failures;
      j["read_failures"] = stats_.read_failures;
      j["reopens"] = stats_.reopens;
      j["not_ready"] = stats_.not_ready;
      j["last_error"] = stats_.last_error;
    }
    if (link_) {
      const mavlink::LinkStats s = link_->stats();
      j["link"] = {{"endpoint", endpoint_}, {"messages", s.parser.messages}, {"bad_crc", s.parser.bad_crc},
                   {"sequence_lost", s.parser.sequence_lost}, {"receive_errors", s.receive_errors}, {"last_error", s.last_error},
                   {"signing", mavlink::signingStatsJson(link_options_.signing.has_value(), s.parser)}};
      if (link_options_.signing) j["link"]["signing"]["timestamp"] = signing_clock_.statsJson();
      const mavlink::TimeSyncStatus ts = link_->timeSync();
      j["link"]["timesync"] = {{"valid", ts.valid}, {"reason", ts.reason}, {"offset_ms", ts.offset_ns * 1e-6}, {"requests_sent", ts.requests_sent},
                       {"answers", ts.samples}, {"accepted", ts.accepted}, {"rejected_rtt", ts.rejected_rtt},
                       {"rejected_deviation", ts.rejected_deviation}, {"resets", ts.resets}, {"min_rtt_ms", ts.min_rtt_s * 1e3},
                       {"last_rtt_ms", ts.last_rtt_s * 1e3}, {"requests_answered", ts.requests_answered}, {"ignored", ts.ignored}};
    }
    // Whole or not at all, never through a planted symbolic link (safeland/output_paths.hpp, as the
    // sinks write); a failure is said once on stderr, not on every camera event.
    const std::string problem = writeFileWhole(stats_file_, j.dump(2) + "\n");
    if (!problem.empty() && problem != stats_problem_)
      std::fprintf(stderr, "safeland.source.live: parameter 'stats_file': %s\n", problem.c_str());
    stats_problem_ = problem;
  }

  // Parameters.
  std::string camera_, video_file_, backend_, endpoint_, stats_file_;
  std::string stats_problem_;  // the last failure to write stats_file (said once), under stats_file_mutex_
  std::mutex stats_file_mutex_;
  double timesync_hz_ = 10.0;
  std::string sample_time_ = "auto";
  std::optional<long long> width_px_, height_px_, calibration_width_px_;  // unset: the camera's, the delivered width
  std::optional<double> camera_fps_, file_fps_, cx_px_, cy_px_;           // unset: the camera's, the file's, the centre
  double fx_px_ = 0, fy_px_ = 0, camera_latency_s_ = 0;
  Clock::duration frame_wait_{}, reopen_after_{}, backoff_first_{}, backoff_max_{};
  TelemetryOptions telemetry_;
  mavlink::LinkOptions link_options_;

  // Reader (the runner's thread).
  bool running_ = false;
  std::int64_t sequence_ = 0;
  bool have_time_base_ = false;  // under mutex_: a frame's telemetry has been timed (for the change events)
  double last_time_s_ = -1.0;
  std::shared_ptr<mavlink::Link> link_;
  std::string signing_timestamp_file_;
  mavlink::SigningTimestampKeeper signing_clock_;
  std::thread thread_;

  // Shared with the capture thread.
  std::mutex mutex_;
  std::condition_variable wake_reader_, wake_capture_;
  bool stop_ = false, end_of_file_ = false, have_pending_ = false, camera_open_ = false;
  cv::Mat pending_image_;
  Clock::time_point pending_arrival_{}, last_capture_{};
  CameraStats stats_;
};

}  // namespace

SAFELAND_PLUGIN(LiveSource)
