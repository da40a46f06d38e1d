// safeland.sink.overlay_video: draws every stage output of a frame onto the camera image and writes
// a video a person can watch (MP4, or AVI/MJPG where the MP4 codec is missing), plus optional PNG
// snapshots. All drawing goes into one reused canvas; nothing image-sized is allocated per frame
// (the grid is blended cell by cell in place; only the optional truth tint uses a second buffer).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/image_io.hpp>
#include <safeland/output_paths.hpp>
#include <safeland/plugin.hpp>

namespace safeland::plugins {
namespace {

namespace fs = std::filesystem;

/// Which streams of one type to draw: every stream of the type, none, or the listed names.
struct StreamSelection {
  bool all = true;
  std::vector<std::string> names;

  static StreamSelection parse(const std::string& text) {
    StreamSelection s;
    if (text.empty() || text == "all") return s;
    s.all = false;
    if (text == "none") return s;
    std::size_t start = 0;
    while (start <= text.size()) {
      const std::size_t comma = text.find(',', start);
      std::string name = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
      name.erase(0, name.find_first_not_of(" \t"));
      name.erase(name.find_last_not_of(" \t") + 1);
      if (!name.empty()) s.names.push_back(name);
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    return s;
  }
  bool wants(const std::string& name) const {
    return all || std::find(names.begin(), names.end(), name) != names.end();
  }
};

// BGR colours. Zone streams cycle through kZonePalette so that several detectors stay apart.
const cv::Scalar kZonePalette[] = {{0, 230, 0}, {255, 200, 0}, {255, 0, 255}, {0, 165, 255}, {0, 255, 255}, {255, 120, 120}};
const cv::Scalar kTrackConfirmed{60, 60, 255};
const cv::Scalar kTrackTentative{170, 170, 170};
const cv::Scalar kCellFree{0, 200, 0};
const cv::Scalar kCellOccupied{0, 0, 230};
const cv::Scalar kCellUnknown{128, 128, 128};
const cv::Scalar kGuidance{0, 255, 255};
const cv::Scalar kWhite{255, 255, 255};
const cv::Scalar kPanel{30, 30, 30};
const cv::Scalar kTruthObstacle{0, 0, 255};

cv::Scalar stateColour(MissionState state) {
  switch (state) {
    case MissionState::kDescend:
    case MissionState::kLanded: return {0, 230, 0};
    case MissionState::kSelect:
    case MissionState::kApproach: return {255, 200, 0};
    case MissionState::kSearch: return {255, 255, 255};
    case MissionState::kWait: return {0, 255, 255};
    case MissionState::kRelocate: return {0, 165, 255};
    case MissionState::kHold:
    case MissionState::kClimb:
    case MissionState::kAbort: return {0, 0, 255};
  }
  return {255, 255, 255};
}

const char* upperName(MissionState state) {
  switch (state) {
    case MissionState::kSearch: return "SEARCH";
    case MissionState::kSelect: return "SELECT";
    case MissionState::kApproach: return "APPROACH";
    case MissionState::kWait: return "WAIT";
    case MissionState::kDescend: return "DESCEND";
    case MissionState::kRelocate: return "RELOCATE";
    case MissionState::kLanded: return "LANDED";
    case MissionState::kHold: return "HOLD";
    case MissionState::kClimb: return "CLIMB";
    case MissionState::kAbort: return "ABORT";
  }
  return "?";
}

struct OverlayConfig {
  std::string file = "overlay.mp4", codec = "auto", snapshot_dir = "snapshots", frame_stream;
  std::string zones_streams = "all", tracks_streams = "all", occupancy_streams = "all", decision_streams = "all";
  bool video = true, draw_truth = false;
  bool kmh = false;  ///< speed_unit: kmh (true) or mps (false)
  std::optional<double> fps;              // unset: from the first two frame times
  double scale = 1.0, arrow_s = 1.0, grid_alpha = 0.25;
  std::optional<long long> snapshot_every;  // unset: no snapshots
  long long zone_labels = 10;
};

/// The parameters, one line each (defaults: the members' initial values); the units
/// kOutputFileUnit / kOutputFolderUnit mark what the sink writes.
const ParamTable<OverlayConfig>& overlayParams() {
  using C = OverlayConfig;
  static const ParamTable<C> table = [] {
    ParamTable<C> t;
    t.add(&C::file, "file", kOutputFileUnit, "video file, relative to the run's output directory (.mp4 or .avi)");
    t.add(&C::codec, "codec", "", "auto (mp4v for .mp4, MJPG for .avi), mp4v, avc1 or mjpg; falls back to <name>.avi with MJPG when the codec cannot be opened")
        .oneOf({"auto", "mp4v", "avc1", "mjpg"});
    t.add(&C::video, "video", "", "write the video (false: snapshots only)");
    t.optional(&C::fps, "fps", 0, "Hz", "video frame rate; unset = from the first two frame times (30 if they do not tell)").range(0.0, 1000.0);
    t.add(&C::scale, "scale", "", "output size relative to the camera image").range(0.05, 4.0);
    t.optional(&C::snapshot_every, "snapshot_every", 0, "frames", "also write a PNG every N frames; unset = never").atLeast(1);
    t.add(&C::snapshot_dir, "snapshot_dir", kOutputFolderUnit, "folder of the PNG snapshots, relative to the output directory");
    t.add(&C::frame_stream, "frame_stream", "", "frame stream to draw on (empty = the first frame stream)");
    t.add(&C::zones_streams, "zones_streams", "", "zone streams to draw: all, none, or a comma-separated list of names");
    t.add(&C::tracks_streams, "tracks_streams", "", "track streams to draw: all, none, or a list");
    t.add(&C::occupancy_streams, "occupancy_streams", "", "occupancy streams to draw: all, none, or a list");
    t.add(&C::decision_streams, "decision_streams", "", "decision streams to draw: all, none, or a list");
    t.add(&C::zone_labels, "zone_labels", "", "label the first N zones of each stream (detectors list the best first); -1 = all").atLeast(-1);
    t.add(&C::draw_truth, "draw_truth", "", "tint ground-truth obstacle pixels red (from the ground-truth stream, when there is one)");
    t.choice(&C::kmh, "speed_unit", {{"mps", false}, {"kmh", true}}, "unit of the track speed labels");
    t.add(&C::arrow_s, "arrow_s", "s", "velocity arrows show the motion over this time").range(0.0, 60.0);
    t.add(&C::grid_alpha, "grid_alpha", "", "opacity of the occupancy cell fill").range(0.0, 1.0);
    return t;
  }();
  return table;
}

class OverlayVideo final : public SinkStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        StageKind::kSink, "safeland.sink.overlay_video",
        "video of every frame with zones, tracks, occupancy grid, guidance, decision, height and time",
        overlayParams().specs());
  }

  Status configure(const Params& p) override {
    c_ = overlayParams().read(p);
    zones_sel_ = StreamSelection::parse(c_.zones_streams);
    tracks_sel_ = StreamSelection::parse(c_.tracks_streams);
    occupancy_sel_ = StreamSelection::parse(c_.occupancy_streams);
    decision_sel_ = StreamSelection::parse(c_.decision_streams);
    if (c_.video)
      if (const std::string problem = outputNameProblem("file", c_.file); !problem.empty()) return Status::invalidInput(problem);
    if (c_.snapshot_every)
      if (const std::string problem = outputNameProblem("snapshot_dir", c_.snapshot_dir); !problem.empty())
        return Status::invalidInput(problem);
    if (!c_.video && !c_.snapshot_every) return Status::invalidInput("video is off and snapshot_every is unset: nothing to write");
    return Status::ok();
  }

  Status open(const RunInfo& info) override {
    output_dir_ = info.output_dir.empty() ? fs::path(".") : fs::path(info.output_dir);
    writer_.release();
    pending_ = false;
    frames_written_ = 0;
    frames_seen_ = 0;
    video_path_.clear();
    out_size_ = cv::Size();
    if (c_.snapshot_every) {
      snapshot_dir_ = output_dir_ / c_.snapshot_dir;
      std::error_code ec;
      fs::create_directories(snapshot_dir_, ec);
      if (ec) return Status::error("cannot create snapshot folder " + snapshot_dir_.string() + ": " + ec.message());
    }
    return Status::ok();
  }

  Status write(const FrameRecord& record) override {
    const StreamView* frame_view = findFrame(record);
    const bool have_frame = frame_view && frame_view->valid && !frame_view->as<Frame>().image_bgr.empty();
    if (have_frame) {
      const Frame& frame = frame_view->as<Frame>();
      if (frame.image_bgr.type() != CV_8UC3)
        return Status::invalidInput("overlay_video: frame image is not CV_8UC3 BGR");
      render(record, frame);
    } else {
      if (out_size_.area() == 0) return Status::ok();  // nothing seen yet: no size to draw a placeholder in
      canvas_.create(out_size_, CV_8UC3);
      canvas_.setTo(cv::Scalar::all(0));
      const std::string why = frame_view ? "no frame: " + frame_view->error : "no frame stream";
      drawWrapped(why, {text_margin_, out_size_.height / 2}, kCellOccupied, 1.0, 3);
    }
    ++frames_seen_;
    if (c_.snapshot_every && (frames_seen_ - 1) % *c_.snapshot_every == 0) {
      char name[64];
      std::snprintf(name, sizeof name, "frame_%06lld.png", static_cast<long long>(record.sequence));
      if (const Status written = writeImage((snapshot_dir_ / name).string(), canvas_); !written.isOk())
        return Status::error("cannot write snapshot " + written.message());
    }
    if (!c_.video) return Status::ok();
    return writeVideoFrame(record.time_s);
  }

  Status close(const RunSummary& /*summary*/) override {
    Status result;
    if (pending_) {  // only one frame arrived: its time alone gives no rate
      result = openWriter(c_.fps && *c_.fps > 0 ? *c_.fps : 30.0);
      if (result.isOk()) writer_.write(pending_canvas_);
      pending_ = false;
    }
    writer_.release();  // flushes the container (moov atom / AVI index)
    return result;
  }

 private:
  const StreamView* findFrame(const FrameRecord& record) const {
    for (const auto& s : record.streams) {
      if (s.type != StreamType::kFrame) continue;
      if (c_.frame_stream.empty() || s.name == c_.frame_stream) return &s;
    }
    return nullptr;
  }

  // ---- drawing ----

  void render(const FrameRecord& record, const Frame& frame) {
    const cv::Size image_size = frame.image_bgr.size();
    if (out_size_.area() == 0)
      out_size_ = cv::Size(std::max(2, static_cast<int>(std::lround(image_size.width * c_.scale))) & ~1,
                           std::max(2, static_cast<int>(std::lround(image_size.height * c_.scale))) & ~1);
    // The writer's size is fixed; a later frame of another size is fitted into it.
    sx_ = static_cast<double>(out_size_.width) / image_size.width;
    sy_ = static_cast<double>(out_size_.height) / image_size.height;
    if (out_size_ == image_size) frame.image_bgr.copyTo(canvas_);
    else cv::resize(frame.image_bgr, canvas_, out_size_, 0, 0, cv::INTER_AREA);

    font_ = std::max(0.35, out_size_.width / 1800.0);
    thick_ = out_size_.width >= 1000 ? 2 : 1;
    text_margin_ = std::max(4, out_size_.width / 160);

    const GroundTruth* truth = nullptr;
    for (const auto& s : record.streams)
      if (s.type == StreamType::kGroundTruth && s.valid) truth = &s.as<GroundTruth>();
    if (c_.draw_truth && truth) drawTruth(*truth);

    const Decision* decision = nullptr;
    for (const auto& s : record.streams)
      if (s.type == StreamType::kOccupancy && s.valid && occupancy_sel_.wants(s.name)) drawOccupancy(s.as<OccupancyResult>(), frame);
    int zone_stream_index = 0;
    int legend_y = out_size_.height - 3 * lineHeight();
    for (const auto& s : record.streams) {
      if (s.type != StreamType::kZones || !zones_sel_.wants(s.name)) continue;
      const cv::Scalar colour = kZonePalette[zone_stream_index++ % (sizeof kZonePalette / sizeof kZonePalette[0])];
      if (s.valid) drawZones(s.as<ZoneList>(), colour);
      char text[160];
      std::snprintf(text, sizeof text, "%s: %s", s.name.c_str(),
                    s.valid ? (std::to_string(s.as<ZoneList>().size()) + " zones").c_str() : "failed");
      drawLabel(text, {text_margin_, legend_y}, colour, 1.0);
      legend_y -= lineHeight();
    }
    for (const auto& s : record.streams)
      if (s.type == StreamType::kTracks && s.valid && tracks_sel_.wants(s.name)) drawTracks(s.as<TrackList>());
    for (const auto& s : record.streams)
      if (s.type == StreamType::kDecision && s.valid && decision_sel_.wants(s.name)) decision = &s.as<Decision>();
    if (decision) drawDecision(*decision);
    drawStatus(record, frame, truth);
  }

  cv::Point toCanvas(Vec2 p) const {
    return {static_cast<int>(std::lround(p.x * sx_)), static_cast<int>(std::lround(p.y * sy_))};
  }
  int lineHeight() const { return static_cast<int>(std::lround(28 * font_)) + 4; }

  /// Text on a dark box so that it reads on any background.
  void drawLabel(const std::string& text, cv::Point origin, const cv::Scalar& colour, double size) {
    int baseline = 0;
    const double scale = font_ * size;
    const cv::Size ts = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, thick_, &baseline);
    const cv::Rect box(origin.x - 2, origin.y - ts.height - 3, ts.width + 4, ts.height + baseline + 5);
    cv::rectangle(canvas_, box & cv::Rect(0, 0, canvas_.cols, canvas_.rows), kPanel, cv::FILLED);
    cv::putText(canvas_, text, origin, cv::FONT_HERSHEY_SIMPLEX, scale, colour, thick_, cv::LINE_AA);
  }

  /// Long text (decision reasons) wrapped on word boundaries to the canvas width.
  int drawWrapped(const std::string& text, cv::Point origin, const cv::Scalar& colour, double size, int max_lines) {
    int baseline = 0;
    const double char_w = cv::getTextSize("n", cv::FONT_HERSHEY_SIMPLEX, font_ * size, thick_, &baseline).width;
    const std::size_t per_line = std::max<std::size_t>(10, static_cast<std::size_t>((out_size_.width - 2 * origin.x) / std::max(1.0, char_w)));
    std::size_t start = 0;
    int lines = 0;
    while (start < text.size() && lines < max_lines) {
      std::size_t end = std::min(text.size(), start + per_line);
      if (end < text.size()) {
        const std::size_t space = text.rfind(' ', end);
        if (space != std::string::npos && space > start) end = space;
      }
      std::string line = text.substr(start, end - start);
      if (lines == max_lines - 1 && end < text.size()) line += " ...";
      drawLabel(line, origin, colour, size);
      origin.y += lineHeight();
      ++lines;
      start = end;
      while (start < text.size() && text[start] == ' ') ++start;
    }
    return lines;
  }

  void drawTruth(const GroundTruth& truth) {
    if (truth.free_mask.empty() || truth.free_mask.type() != CV_8UC1) return;
    if (truth.free_mask.size() == out_size_) cv::bitwise_not(truth.free_mask, truth_obstacle_);
    else {
      cv::resize(truth.free_mask, truth_resized_, out_size_, 0, 0, cv::INTER_NEAREST);
      cv::bitwise_not(truth_resized_, truth_obstacle_);
    }
    canvas_.copyTo(blend_);
    blend_.setTo(kTruthObstacle, truth_obstacle_);
    cv::addWeighted(blend_, 0.35, canvas_, 0.65, 0.0, canvas_);
  }

  void drawZones(const ZoneList& zones, const cv::Scalar& colour) {
    char text[96];
    long long index = 0;
    for (const auto& z : zones) {
      const bool label = c_.zone_labels < 0 || index++ < c_.zone_labels;
      const cv::Point c = toCanvas(z.center_px);
      const int r = std::max(1, static_cast<int>(std::lround(z.radius_px * sx_)));
      cv::circle(canvas_, c, r, colour, thick_ + 1, cv::LINE_AA);
      cv::drawMarker(canvas_, c, colour, cv::MARKER_CROSS, std::max(6, r / 6), thick_);
      if (!label) continue;
      // A zone filter's reason (why it cut or vetoed the zone) says more than the size.
      if (z.reason.empty()) std::snprintf(text, sizeof text, "%.2f m  %.1f m2", z.diameter_m, z.area_m2);
      else std::snprintf(text, sizeof text, "%.2f m  %s", z.diameter_m, z.reason.c_str());
      drawLabel(text, {c.x - r / 2, c.y - std::max(8, r / 8)}, colour, 0.8);
    }
  }

  void drawTracks(const TrackList& tracks) {
    char text[96];
    for (const auto& t : tracks) {
      const cv::Scalar colour = t.confirmed ? kTrackConfirmed : kTrackTentative;
      const cv::Rect box(toCanvas({t.box_px.x_px, t.box_px.y_px}),
                         toCanvas({t.box_px.x_px + t.box_px.width_px, t.box_px.y_px + t.box_px.height_px}));
      cv::rectangle(canvas_, box, colour, thick_, cv::LINE_AA);
      const cv::Point c = toCanvas(t.center_px);
      const cv::Point tip = toCanvas({t.center_px.x + t.velocity_px_per_s.x * c_.arrow_s, t.center_px.y + t.velocity_px_per_s.y * c_.arrow_s});
      if (tip != c) cv::arrowedLine(canvas_, c, tip, colour, thick_ + 1, cv::LINE_AA, 0, 0.25);
      std::snprintf(text, sizeof text, "#%d %.1f %s", t.id, c_.kmh ? t.speed_mps * 3.6 : t.speed_mps, c_.kmh ? "km/h" : "m/s");
      drawLabel(text, {box.x, box.y - 4}, colour, 0.8);
    }
  }

  void drawOccupancy(const OccupancyResult& occ, const Frame& frame) {
    if (!occ.valid || occ.rows <= 0 || occ.cols <= 0 || occ.cells.size() != static_cast<std::size_t>(occ.rows * occ.cols)) return;
    // Cells divide the whole image evenly (row-major), the layout every occupancy stage uses.
    const double cw = static_cast<double>(out_size_.width) / occ.cols;
    const double ch = static_cast<double>(out_size_.height) / occ.rows;
    auto cellRect = [&](const OccupancyCell& cell) {
      const int x0 = static_cast<int>(std::lround(cell.col * cw)), y0 = static_cast<int>(std::lround(cell.row * ch));
      const int x1 = static_cast<int>(std::lround((cell.col + 1) * cw)), y1 = static_cast<int>(std::lround((cell.row + 1) * ch));
      return cv::Rect(x0, y0, x1 - x0, y1 - y0);
    };
    if (c_.grid_alpha > 0) {
      // Blend each cell in place (no copy of the whole canvas): out = (1 - a) * image + a * colour.
      const cv::Rect bounds(0, 0, canvas_.cols, canvas_.rows);
      for (const auto& cell : occ.cells) {
        const cv::Rect rect = cellRect(cell) & bounds;
        if (rect.area() == 0) continue;
        const cv::Scalar& colour = cell.state == CellState::kFree ? kCellFree : cell.state == CellState::kOccupied ? kCellOccupied : kCellUnknown;
        cv::Mat roi = canvas_(rect);
        roi.convertTo(roi, -1, 1.0 - c_.grid_alpha, 0.0);
        roi += colour * c_.grid_alpha;
      }
    }
    char text[96];
    for (std::size_t i = 0; i < occ.cells.size(); ++i) {
      const auto& cell = occ.cells[i];
      const cv::Rect rect = cellRect(cell);
      const bool freest = static_cast<int>(i) == occ.freest_cell;
      cv::rectangle(canvas_, rect, freest ? kGuidance : kWhite, freest ? thick_ + 2 : 1);
      if (std::isfinite(cell.mean_depth_m)) std::snprintf(text, sizeof text, "%s %.1f m obst %.0f%%", toString(cell.state), cell.mean_depth_m, 100.0 * cell.obstacle_fraction);
      else std::snprintf(text, sizeof text, "%s", toString(cell.state));
      // At mid-height: the corners belong to the decision panel (top) and the status line (bottom).
      drawLabel(text, {rect.x + text_margin_, rect.y + rect.height / 2}, kWhite, 0.7);
    }
    // Guidance: where the occupancy stage wants to steer, drawn from the image centre in camera axes.
    const cv::Point centre(out_size_.width / 2, out_size_.height / 2);
    const Vec2 dir = CameraModel::groundToCameraAxes(occ.steer_direction_ground, frame.vehicle.valid ? frame.vehicle.yaw_rad : 0.0);
    const double len = occ.steer_magnitude * std::min(cw, ch);
    if (len >= 2.0) {
      cv::arrowedLine(canvas_, centre, {centre.x + static_cast<int>(std::lround(dir.x * len)), centre.y + static_cast<int>(std::lround(dir.y * len))},
                      kGuidance, thick_ + 2, cv::LINE_AA, 0, 0.2);
    } else {
      cv::circle(canvas_, centre, std::max(4, static_cast<int>(std::min(cw, ch) / 12)), kGuidance, thick_ + 1, cv::LINE_AA);
    }
    if (std::isfinite(occ.rangefinder_disagreement_m))
      std::snprintf(text, sizeof text, "below: %s  range-depth %.2f m", toString(occ.below), occ.rangefinder_disagreement_m);
    else
      std::snprintf(text, sizeof text, "below: %s", toString(occ.below));
    drawLabel(text, {centre.x + text_margin_, centre.y + lineHeight()}, kGuidance, 0.8);
  }

  void drawDecision(const Decision& d) {
    const cv::Scalar colour = stateColour(d.state);
    cv::Point origin(text_margin_, text_margin_ + static_cast<int>(std::lround(40 * font_)));
    drawLabel(upperName(d.state), origin, colour, 1.6);
    origin.y += static_cast<int>(std::lround(20 * font_)) + 4;
    origin.y += lineHeight();
    drawWrapped(d.reason, origin, colour, 0.9, 3);
    if (d.has_target) {
      const cv::Point c = toCanvas(d.target.center_px);
      const int r = std::max(3, static_cast<int>(std::lround(d.target.radius_px * sx_)));
      cv::circle(canvas_, c, r + 2 * thick_ + 2, colour, thick_ + 1, cv::LINE_AA);
      cv::drawMarker(canvas_, c, colour, cv::MARKER_TILTED_CROSS, std::max(10, r / 3), thick_ + 1);
    }
  }

  void drawStatus(const FrameRecord& record, const Frame& frame, const GroundTruth* truth) {
    char text[200];
    const double h = frame.altitudeM();
    const char* source = frame.rangefinder_altitude_m && std::isfinite(*frame.rangefinder_altitude_m) ? "range finder"
                         : std::isfinite(h)                                                           ? "vehicle"
                                                                                                      : "none";
    int n = std::snprintf(text, sizeof text, "t %.2f s  frame %lld  height %s", record.time_s,
                          static_cast<long long>(record.sequence), std::isfinite(h) ? "" : "unknown");
    if (std::isfinite(h) && n > 0 && n < static_cast<int>(sizeof text))
      n += std::snprintf(text + n, sizeof text - n, "%.2f m (%s)", h, source);
    if (truth && std::isfinite(truth->height_m) && n > 0 && n < static_cast<int>(sizeof text))
      std::snprintf(text + n, sizeof text - n, "  true %.2f m", truth->height_m);
    drawLabel(text, {text_margin_, out_size_.height - text_margin_}, kWhite, 1.0);
  }

  // ---- video ----

  Status openWriter(double fps) {
    fs::path path = output_dir_ / c_.file;
    std::string ext = path.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
    std::string codec = c_.codec;
    if (codec == "auto") codec = ext == ".avi" ? "mjpg" : "mp4v";
    auto fourcc = [](const std::string& c) {
      if (c == "avc1") return VideoFileWriter::fourcc('a', 'v', 'c', '1');
      if (c == "mjpg") return VideoFileWriter::fourcc('M', 'J', 'P', 'G');
      return VideoFileWriter::fourcc('m', 'p', '4', 'v');
    };
    std::error_code ec;
    if (path.has_parent_path()) fs::create_directories(path.parent_path(), ec);
    if (const std::string problem = symlinkProblem(path); !problem.empty()) return Status::error(problem);
    if (writer_.open(path.string(), VideoFileWriter::kApiFfmpeg, fourcc(codec), fps, out_size_, true) && writer_.isOpened()) {
      video_path_ = path.string();
      return Status::ok();
    }
    // The MP4 codec is missing (or the container is unknown): MJPG in AVI is always available.
    fs::path fallback = path;
    fallback.replace_extension(".avi");
    std::cerr << "overlay_video: cannot open " << path.string() << " with codec " << codec << "; writing "
              << fallback.string() << " (MJPG) instead\n";
    if (writer_.open(fallback.string(), VideoFileWriter::kApiAny, fourcc("mjpg"), fps, out_size_, true) && writer_.isOpened()) {
      video_path_ = fallback.string();
      return Status::ok();
    }
    return Status::error("cannot open a video writer for " + path.string() + " (nor " + fallback.string() + " with MJPG)");
  }

  Status writeVideoFrame(double time_s) {
    if (!writer_.isOpened()) {
      if (c_.fps && *c_.fps > 0) {
        const Status s = openWriter(*c_.fps);
        if (!s.isOk()) return s;
      } else if (!pending_) {  // wait for the second frame to learn the rate
        canvas_.copyTo(pending_canvas_);
        pending_time_s_ = time_s;
        pending_ = true;
        return Status::ok();
      } else {
        const double dt = time_s - pending_time_s_;
        const double fps = dt > 1e-3 && dt <= 2.0 ? 1.0 / dt : 30.0;
        const Status s = openWriter(fps);
        if (!s.isOk()) return s;
        writer_.write(pending_canvas_);
        ++frames_written_;
        pending_ = false;
      }
    }
    writer_.write(canvas_);
    ++frames_written_;
    return Status::ok();
  }

  // parameters
  OverlayConfig c_;
  StreamSelection zones_sel_, tracks_sel_, occupancy_sel_, decision_sel_;

  // run state
  fs::path output_dir_, snapshot_dir_;
  std::string video_path_;
  VideoFileWriter writer_;  // cv::VideoWriter, through the codec library opened on first use
  cv::Size out_size_;
  double sx_ = 1.0, sy_ = 1.0, font_ = 0.5;
  int thick_ = 1, text_margin_ = 4;
  long long frames_written_ = 0, frames_seen_ = 0;
  bool pending_ = false;
  double pending_time_s_ = 0.0;

  // reused image buffers
  cv::Mat canvas_, blend_, pending_canvas_, truth_resized_, truth_obstacle_;
};

}  // namespace
}  // namespace safeland::plugins

SAFELAND_PLUGIN(safeland::plugins::OverlayVideo)
