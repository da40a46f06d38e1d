// safeland.source.replay: recorded frames from an image folder or a video file, with optional
// telemetry (CSV) and optional depth frames. Errors name the file and the row.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>

#include <fmt/format.h>
#include <opencv2/videoio.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/input_checks.hpp>
#include <safeland/input_files.hpp>
#include <safeland/plugin.hpp>

#include "replay_io.hpp"

namespace {

using namespace safeland;
namespace fs = std::filesystem;
using replay::TelemetryRow;

bool isImageFile(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" || ext == ".tif" || ext == ".tiff" ||
         ext == ".exr";
}

/// The parameters, one line each (defaults: the members' initial values).
struct ReplayConfig {
  std::string input;
  double fps = 10.0;
  std::optional<double> fx_px;  // unset: from the telemetry column fx_column
  std::string distortion_model, distortion_coeffs, calibration_file;
  std::optional<double> altitude_m;  // unset: from telemetry, or none
  std::string telemetry_csv, file_column = "file", time_column = "time_s", altitude_column = "altitude_m",
                             fx_column = "fx_px", x_column = "x_m", y_column = "y_m", yaw_column = "yaw_rad";
  std::string depth;
  double depth_scale_m = 0.001;
  long long start_frame = 0, frame_step = 1;
  std::optional<long long> max_frames;  // unset: all
  double max_image_pixels = 1e8;
};

const ParamTable<ReplayConfig>& replayParams() {
  using C = ReplayConfig;
  static const ParamTable<C> table = [] {
    ParamTable<C> t;
    t.path(&C::input, "input", "image folder (sorted by name) or video file (required)");
    t.add(&C::fps, "fps", "Hz", "frame rate for image folders without a telemetry time column").range(0.01, 1000);
    t.optional(&C::fx_px, "fx_px", -1, "px", "focal length (> 0); unset = from the telemetry column fx_column");
    t.add(&C::distortion_model, "distortion_model", "", "lens model: none, radtan or fisheye (docs/cameras.md); empty = none").oneOf({"", "none", "radtan", "fisheye"});
    t.add(&C::distortion_coeffs, "distortion_coeffs", "", "lens coefficients, comma-separated: radtan k1,k2,p1,p2[,k3]; fisheye k1,k2,k3,k4");
    t.path(&C::calibration_file, "calibration_file", "OpenCV (%YAML:1.0) or ROS camera_info YAML calibration: fx, fy, cx, cy and the lens (scaled to the image size); replaces fx_px");
    t.optional(&C::altitude_m, "altitude_m", -1, "m", "fixed height above ground (> 0); unset = from telemetry, or none");
    t.path(&C::telemetry_csv, "telemetry_csv", "CSV with a header row; one row per frame, matched by file name or order");
    t.add(&C::file_column, "file_column", "", "CSV column with the image file name (matched by name when present)");
    t.add(&C::time_column, "time_column", "", "CSV column: time in seconds (optional)");
    t.add(&C::altitude_column, "altitude_column", "", "CSV column: height above ground in metres");
    t.add(&C::fx_column, "fx_column", "", "CSV column: focal length in pixels (optional)");
    t.add(&C::x_column, "x_column", "", "CSV column: ground x position in metres (optional)");
    t.add(&C::y_column, "y_column", "", "CSV column: ground y position in metres (optional)");
    t.add(&C::yaw_column, "yaw_column", "", "CSV column: yaw in radians (optional)");
    t.path(&C::depth, "depth", "folder of depth frames, matched by file stem or order (optional)");
    t.add(&C::depth_scale_m, "depth_scale_m", "m", "metres per unit of 16-bit depth PNGs (float images are metres)").range(1e-9, 1e3);
    t.add(&C::start_frame, "start_frame", "frames", "skip this many frames first").atLeast(0);
    t.add(&C::frame_step, "frame_step", "frames", "use every n-th frame").atLeast(1);
    t.optional(&C::max_frames, "max_frames", -1, "frames", "stop after this many frames; unset = all").atLeast(0);
    t.add(&C::max_image_pixels, "max_image_pixels", "px", "an image or depth frame with more pixels is refused before it is decoded").range(1, 1e9);
    return t;
  }();
  return table;
}

class ReplaySource final : public SourceStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        StageKind::kSource, "safeland.source.replay",
        "recorded frames: image folder or video file, optional telemetry CSV and depth frames",
        replayParams().specs());
  }

  Status configure(const Params& params) override {
    c_ = replayParams().read(params);
    // Any value <= 0 used to mean "from telemetry"; -1 is still read as unset (deprecated), others are refused.
    if (c_.fx_px && !(*c_.fx_px > 0))
      return Status::invalidInput("replay: parameter 'fx_px' must be positive (leave it out to read the fx column)");
    if (c_.altitude_m && !(*c_.altitude_m > 0))
      return Status::invalidInput("replay: parameter 'altitude_m' must be positive (leave it out to read the altitude column)");
    const std::string input = c_.input;
    if (input.empty()) return Status::invalidInput("parameter 'input' is required (an image folder or a video file)");
    std::error_code ec;
    if (fs::is_directory(input, ec)) {
      for (const auto& entry : fs::directory_iterator(input, ec))
        if (entry.is_regular_file() && isImageFile(entry.path())) images_.push_back(entry.path().string());
      std::sort(images_.begin(), images_.end());
      if (images_.empty()) return Status::invalidInput(fmt::format("input {}: no image files in this folder", input));
    } else if (fs::is_regular_file(input, ec)) {
      if (!video_.open(input)) return Status::invalidInput(fmt::format("input {}: cannot open as a video", input));
      video_fps_ = video_.get(cv::CAP_PROP_FPS);
    } else {
      return Status::invalidInput(fmt::format("input {}: no such file or folder", input));
    }
    input_ = input;
    if (const std::string csv = c_.telemetry_csv; !csv.empty())
      if (Status s = loadTelemetry(csv); !s.isOk()) return s;
    if (const std::string depth = c_.depth; !depth.empty()) {
      if (!fs::is_directory(depth, ec)) return Status::invalidInput(fmt::format("depth {}: not a folder", depth));
      for (const auto& entry : fs::directory_iterator(depth, ec))
        if (entry.is_regular_file() && isImageFile(entry.path())) depth_files_.push_back(entry.path().string());
      std::sort(depth_files_.begin(), depth_files_.end());
      if (depth_files_.empty()) return Status::invalidInput(fmt::format("depth {}: no depth images", depth));
    }
    lens_ = CameraIntrinsics{};
    if (Status s = applyCameraParams("replay", c_.distortion_model, c_.distortion_coeffs,
                                     "", lens_);
        !s.isOk())
      return s;
    calibration_file_ = c_.calibration_file;
    if (!calibration_file_.empty()) {
      if (lens_.isDistorted() || !c_.distortion_coeffs.empty())
        return Status::invalidInput("replay: give either 'calibration_file' or 'distortion_model'/'distortion_coeffs', not both");
      if (Status s = loadCameraCalibration(calibration_file_, calibration_); !s.isOk())
        return Status::invalidInput("replay: parameter 'calibration_file': " + s.message());
    }
    if (!c_.fx_px && telemetry_.empty() && by_file_.empty() && calibration_file_.empty())
      return Status::invalidInput("no focal length: set fx_px or give a telemetry_csv with an fx column");
    reset();
    return Status::ok();
  }

  void reset() override {
    index_ = 0;
    emitted_ = 0;
    if (video_.isOpened()) video_.set(cv::CAP_PROP_POS_FRAMES, 0);
  }

  Status read(Frame& frame, GroundTruth& truth) override {
    truth.valid = false;
    if (c_.max_frames && emitted_ >= *c_.max_frames) return Status::endOfStream();
    const long long target = c_.start_frame + emitted_ * c_.frame_step;
    // A bad frame (unreadable, truncated, without its telemetry row) is skipped with its reason: the
    // next read moves on, and the runner ends the run only after 10 failures in a row.
    const Status status = readFrame(target, frame);
    if (!status.isEndOfStream()) ++emitted_;
    return status;
  }

 private:
  Status readFrame(long long target, Frame& frame) {
    std::string name;
    cv::Mat image;
    if (!images_.empty()) {
      if (target >= static_cast<long long>(images_.size())) return Status::endOfStream();
      name = images_[target];
      if (Status s = readRegularFile(name, kMaxImageFileBytes, "image", bytes_); !s.isOk()) return s;
      if (Status s = replay::decodeImage(bytes_, name, c_.max_image_pixels, image); !s.isOk()) return s;
    } else {
      while (index_ <= target) {
        if (!video_.read(image)) return Status::endOfStream();
        ++index_;
      }
      name = fmt::format("{}#{}", input_, target);
    }
    const TelemetryRow* row = telemetryFor(target, name);
    if ((!telemetry_.empty() || !by_file_.empty()) && !row)
      return Status::invalidInput(fmt::format("{}: no row for frame {} ({}) in {}", c_.telemetry_csv,
                                              target, fs::path(name).filename().string(), c_.telemetry_csv));
    const double fps = video_.isOpened() && video_fps_ > 0 ? video_fps_ : c_.fps;
    frame.sequence = emitted_;
    frame.time_s = row && std::isfinite(row->time_s) ? row->time_s : target / fps;
    frame.image_bgr = image;
    if (!calibration_file_.empty()) {
      if (Status s = scaleCalibration("replay: calibration_file " + calibration_file_ + " for " + name, calibration_, image.cols,
                                      image.rows, frame.intrinsics);
          !s.isOk())
        return s;
    } else {
      double fx = c_.fx_px.value_or(0.0);
      if (!c_.fx_px && row) fx = row->fx_px;
      if (!(fx > 0)) return Status::invalidInput(fmt::format("{}: no focal length for frame {}", name, target));
      frame.intrinsics = makeIntrinsics(image.cols, image.rows, fx);
      frame.intrinsics.distortion = lens_.distortion;
      frame.intrinsics.distortion_coeffs = lens_.distortion_coeffs;
    }
    double altitude = c_.altitude_m.value_or(0.0);
    if (!c_.altitude_m && row) altitude = row->altitude_m;
    frame.rangefinder_altitude_m.reset();
    frame.vehicle = VehicleState{};
    if (altitude > 0) {
      frame.rangefinder_altitude_m = altitude;
      frame.vehicle.valid = true;
      frame.vehicle.position_m = {row && std::isfinite(row->x_m) ? row->x_m : 0.0,
                                  row && std::isfinite(row->y_m) ? row->y_m : 0.0, altitude};
      frame.vehicle.yaw_rad = row && std::isfinite(row->yaw_rad) ? row->yaw_rad : 0.0;
    }
    frame.depth_m.release();
    if (!depth_files_.empty()) {
      if (Status s = readDepth(target, name, image.size(), frame.depth_m); !s.isOk()) return s;
    }
    return Status::ok();
  }

  Status loadTelemetry(const std::string& path) {
    std::vector<std::uint8_t> bytes;
    if (Status s = readRegularFile(path, kMaxTelemetryFileBytes, "telemetry_csv", bytes); !s.isOk()) return s;
    std::istringstream in(std::string(bytes.begin(), bytes.end()));
    replay::TelemetryColumns columns;
    columns.file = c_.file_column;
    columns.time = c_.time_column;
    columns.altitude = c_.altitude_column;
    columns.fx = c_.fx_column;
    columns.x = c_.x_column;
    columns.y = c_.y_column;
    columns.yaw = c_.yaw_column;
    replay::Telemetry telemetry;
    if (Status s = replay::parseTelemetryCsv(in, path, columns, c_.altitude_m.has_value(), telemetry); !s.isOk()) return s;
    telemetry_ = std::move(telemetry.by_order);
    by_file_ = std::move(telemetry.by_file);
    return Status::ok();
  }

  const TelemetryRow* telemetryFor(long long index, const std::string& name) const {
    if (!by_file_.empty()) {
      auto it = by_file_.find(fs::path(name).filename().string());
      return it == by_file_.end() ? nullptr : &it->second;
    }
    return index < static_cast<long long>(telemetry_.size()) ? &telemetry_[index] : nullptr;
  }

  Status readDepth(long long index, const std::string& image_name, cv::Size size, cv::Mat& depth_m) const {
    std::string path;
    const std::string stem = fs::path(image_name).stem().string();
    for (const auto& candidate : depth_files_)
      if (fs::path(candidate).stem().string() == stem) path = candidate;
    if (path.empty() && index < static_cast<long long>(depth_files_.size())) path = depth_files_[index];
    if (path.empty()) return Status::invalidInput(fmt::format("no depth frame for {} (frame {})", image_name, index));
    std::vector<std::uint8_t> bytes;
    if (Status s = readRegularFile(path, kMaxImageFileBytes, "depth", bytes); !s.isOk()) return s;
    return replay::decodeDepth(bytes, path, size, c_.depth_scale_m, c_.max_image_pixels, depth_m);
  }

  ReplayConfig c_;
  std::string input_;
  CameraIntrinsics lens_;         // distortion_model / distortion_coeffs (fx, cx, cy unused)
  CameraIntrinsics calibration_;  // calibration_file, at its own image size
  std::string calibration_file_;
  std::vector<std::string> images_;
  std::vector<std::uint8_t> bytes_;  // the encoded image file, reused across frames
  cv::VideoCapture video_;
  double video_fps_ = 0.0;
  std::vector<TelemetryRow> telemetry_;
  std::map<std::string, TelemetryRow> by_file_;
  std::vector<std::string> depth_files_;
  long long index_ = 0;    // next video frame index
  long long emitted_ = 0;  // frames produced
};

}  // namespace

SAFELAND_PLUGIN(ReplaySource)
