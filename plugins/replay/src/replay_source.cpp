// safeland.source.replay: recorded frames from an image folder or a video file, with optional
// telemetry (CSV) and optional depth frames. Errors name the file and the row.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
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

class ReplaySource final : public SourceStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        StageKind::kSource, "safeland.source.replay",
        "recorded frames: image folder or video file, optional telemetry CSV and depth frames",
        {ParamSpec::path("input", "", "image folder (sorted by name) or video file (required)"),
         ParamSpec::real("fps", 10.0, "Hz", "frame rate for image folders without a telemetry time column").range(0.01, 1000),
         ParamSpec::real("fx_px", -1.0, "px", "focal length; -1 = from the telemetry column fx_column"),
         ParamSpec::text("distortion_model", "", "lens model: none, radtan or fisheye (docs/cameras.md); empty = none").oneOf({"", "none", "radtan", "fisheye"}),
         ParamSpec::text("distortion_coeffs", "", "lens coefficients, comma-separated: radtan k1,k2,p1,p2[,k3]; fisheye k1,k2,k3,k4"),
         ParamSpec::path("calibration_file", "", "OpenCV (%YAML:1.0) or ROS camera_info YAML calibration: fx, fy, cx, cy and the lens (scaled to the image size); replaces fx_px"),
         ParamSpec::real("altitude_m", -1.0, "m", "fixed height above ground; -1 = from telemetry, or none"),
         ParamSpec::path("telemetry_csv", "", "CSV with a header row; one row per frame, matched by file name or order"),
         ParamSpec::text("file_column", "file", "CSV column with the image file name (matched by name when present)"),
         ParamSpec::text("time_column", "time_s", "CSV column: time in seconds (optional)"),
         ParamSpec::text("altitude_column", "altitude_m", "CSV column: height above ground in metres"),
         ParamSpec::text("fx_column", "fx_px", "CSV column: focal length in pixels (optional)"),
         ParamSpec::text("x_column", "x_m", "CSV column: ground x position in metres (optional)"),
         ParamSpec::text("y_column", "y_m", "CSV column: ground y position in metres (optional)"),
         ParamSpec::text("yaw_column", "yaw_rad", "CSV column: yaw in radians (optional)"),
         ParamSpec::path("depth", "", "folder of depth frames, matched by file stem or order (optional)"),
         ParamSpec::real("depth_scale_m", 0.001, "m", "metres per unit of 16-bit depth PNGs (float images are metres)").range(1e-9, 1e3),
         ParamSpec::integer("start_frame", 0, "frames", "skip this many frames first").atLeast(0),
         ParamSpec::integer("frame_step", 1, "frames", "use every n-th frame").atLeast(1),
         ParamSpec::integer("max_frames", -1, "frames", "stop after this many frames; -1 = all").atLeast(-1),
         ParamSpec::real("max_image_pixels", 1e8, "px", "an image or depth frame with more pixels is refused before it is decoded").range(1, 1e9)});
  }

  Status configure(const Params& params) override {
    params_ = params;
    const std::string input = params.getString("input");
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
    if (const std::string csv = params.getString("telemetry_csv"); !csv.empty())
      if (Status s = loadTelemetry(csv); !s.isOk()) return s;
    if (const std::string depth = params.getString("depth"); !depth.empty()) {
      if (!fs::is_directory(depth, ec)) return Status::invalidInput(fmt::format("depth {}: not a folder", depth));
      for (const auto& entry : fs::directory_iterator(depth, ec))
        if (entry.is_regular_file() && isImageFile(entry.path())) depth_files_.push_back(entry.path().string());
      std::sort(depth_files_.begin(), depth_files_.end());
      if (depth_files_.empty()) return Status::invalidInput(fmt::format("depth {}: no depth images", depth));
    }
    lens_ = CameraIntrinsics{};
    if (Status s = applyCameraParams("replay", params.getString("distortion_model"), params.getString("distortion_coeffs"),
                                     "", lens_);
        !s.isOk())
      return s;
    calibration_file_ = params.getString("calibration_file");
    if (!calibration_file_.empty()) {
      if (lens_.isDistorted() || !params.getString("distortion_coeffs").empty())
        return Status::invalidInput("replay: give either 'calibration_file' or 'distortion_model'/'distortion_coeffs', not both");
      if (Status s = loadCameraCalibration(calibration_file_, calibration_); !s.isOk())
        return Status::invalidInput("replay: parameter 'calibration_file': " + s.message());
    }
    if (params.getDouble("fx_px") <= 0 && telemetry_.empty() && by_file_.empty() && calibration_file_.empty())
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
    const long long max_frames = params_.getInt("max_frames");
    if (max_frames >= 0 && emitted_ >= max_frames) return Status::endOfStream();
    const long long target = params_.getInt("start_frame") + emitted_ * params_.getInt("frame_step");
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
      if (Status s = readRegularFile(name, replay::kMaxImageFileBytes, "image", bytes_); !s.isOk()) return s;
      if (Status s = replay::decodeImage(bytes_, name, params_.getDouble("max_image_pixels"), image); !s.isOk()) return s;
    } else {
      while (index_ <= target) {
        if (!video_.read(image)) return Status::endOfStream();
        ++index_;
      }
      name = fmt::format("{}#{}", input_, target);
    }
    const TelemetryRow* row = telemetryFor(target, name);
    if ((!telemetry_.empty() || !by_file_.empty()) && !row)
      return Status::invalidInput(fmt::format("{}: no row for frame {} ({}) in {}", params_.getString("telemetry_csv"),
                                              target, fs::path(name).filename().string(), params_.getString("telemetry_csv")));
    const double fps = video_.isOpened() && video_fps_ > 0 ? video_fps_ : params_.getDouble("fps");
    frame.sequence = emitted_;
    frame.time_s = row && std::isfinite(row->time_s) ? row->time_s : target / fps;
    frame.image_bgr = image;
    if (!calibration_file_.empty()) {
      if (Status s = scaleCalibration("replay: calibration_file " + calibration_file_ + " for " + name, calibration_, image.cols,
                                      image.rows, frame.intrinsics);
          !s.isOk())
        return s;
    } else {
      double fx = params_.getDouble("fx_px");
      if (fx <= 0 && row) fx = row->fx_px;
      if (!(fx > 0)) return Status::invalidInput(fmt::format("{}: no focal length for frame {}", name, target));
      frame.intrinsics = makeIntrinsics(image.cols, image.rows, fx);
      frame.intrinsics.distortion = lens_.distortion;
      frame.intrinsics.distortion_coeffs = lens_.distortion_coeffs;
    }
    double altitude = params_.getDouble("altitude_m");
    if (altitude <= 0 && row) altitude = row->altitude_m;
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
    if (Status s = readRegularFile(path, replay::kMaxTelemetryBytes, "telemetry_csv", bytes); !s.isOk()) return s;
    std::istringstream in(std::string(bytes.begin(), bytes.end()));
    replay::TelemetryColumns columns;
    columns.file = params_.getString("file_column");
    columns.time = params_.getString("time_column");
    columns.altitude = params_.getString("altitude_column");
    columns.fx = params_.getString("fx_column");
    columns.x = params_.getString("x_column");
    columns.y = params_.getString("y_column");
    columns.yaw = params_.getString("yaw_column");
    replay::Telemetry telemetry;
    if (Status s = replay::parseTelemetryCsv(in, path, columns, params_.getDouble("altitude_m") > 0, telemetry); !s.isOk()) return s;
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
    if (Status s = readRegularFile(path, replay::kMaxImageFileBytes, "depth", bytes); !s.isOk()) return s;
    return replay::decodeDepth(bytes, path, size, params_.getDouble("depth_scale_m"), params_.getDouble("max_image_pixels"), depth_m);
  }

  Params params_;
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
