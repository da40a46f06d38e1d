#include "motion_tracker_core.hpp"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <limits>
#include <sstream>

namespace safeland::motion {

namespace {

double threadCpuMs() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string sizeText(int w, int h) {
  std::ostringstream os;
  os << w << "x" << h;
  return os.str();
}

}  // namespace

Status MotionTrackerCore::configure(const TrackerConfig& config) {
  if (config.ego_motion != "features" && config.ego_motion != "vehicle" && config.ego_motion != "off")
    return Status::error("ego_motion must be features, vehicle or off, got " + config.ego_motion);
  if (config.motion_model != "homography" && config.motion_model != "similarity")
    return Status::error("motion_model must be homography or similarity, got " + config.motion_model);
  if (config.altitude_mode != "required" && config.altitude_mode != "optional")
    return Status::error("altitude_mode must be required or optional, got " + config.altitude_mode);
  if (config.work_width_px < 32) return Status::error("work_width_px must be at least 32");
  if (config.confirm_hits < 1) return Status::error("confirm_hits must be at least 1");
  if (config.min_inliers < 4) return Status::error("min_inliers must be at least 4");
  if (config.max_features < config.min_inliers)
    return Status::error("max_features must be at least min_inliers");
  if (config.fg_learning_rate > config.bg_learning_rate)
    return Status::error("fg_learning_rate must not exceed bg_learning_rate");
  cfg_ = config;
  ego_.configure(cfg_);
  change_.configure(cfg_);
  blobs_.configure(cfg_);
  tracks_.configure(cfg_);
  configured_ = true;
  reset();
  return Status::ok();
}

void MotionTrackerCore::reset() {
  resetState();
  tracks_.restartIds();
}

void MotionTrackerCore::resetState() {
  has_prev_ = false;
  prev_time_s_ = 0.0;
  width_px_ = 0;
  height_px_ = 0;
  tracks_.clear();
  blobs_.clear();
  ego_.reset();
  change_.reset();
  diag_ = FrameDiagnostics();
}

bool MotionTrackerCore::usableDepth(const Frame& frame) const {
  return cfg_.use_depth && frame.hasDepth() && frame.depth_m.type() == CV_32FC1 &&
         frame.depth_m.size() == frame.image_bgr.size();
}

Status MotionTrackerCore::validate(const Frame& frame, double& altitude_m) {
  if (!configured_) return Status::error("tracker not configured");
  if (frame.image_bgr.empty()) return Status::invalidInput("frame image is empty");
  if (frame.image_bgr.type() != CV_8UC3 && frame.image_bgr.type() != CV_8UC1)
    return Status::invalidInput("frame image must be CV_8UC3 (or CV_8UC1)");
  if (!frame.intrinsics.isValid())
    return Status::invalidInput("camera intrinsics are invalid (need fx, fy > 0, finite cx, cy and a size)");
  const std::string mismatch =
      intrinsicsSizeMismatch(frame.intrinsics, frame.image_bgr.cols, frame.image_bgr.rows, "frame image");
  if (!mismatch.empty()) return Status::invalidInput(mismatch);
  if (!std::isfinite(frame.time_s)) return Status::invalidInput("frame time is not finite");
  altitude_m = frame.altitudeM();
  if (usableDepth(frame)) {
    // The ground-plane height from the depth image (median over a sparse grid): the range finder
    // measures to whatever is below the drone, which is a car roof when a car passes underneath.
    const double ground = groundDepthM(frame.depth_m);
    if (std::isfinite(ground) && ground > 0.0) altitude_m = ground;
  }
  if (!(std::isfinite(altitude_m) && altitude_m > 0.0)) {
    if (cfg_.altitude_mode == "required")
      return Status::invalidInput("altitude is unknown or not positive (NaN): metric tracking needs it "
                                  "(set altitude_mode: optional for pixel-only tracking)");
    altitude_m = kNaN;
  }
  if (has_prev_) {
    if (frame.image_bgr.cols != width_px_ || frame.image_bgr.rows != height_px_) {
      const std::string msg = "image size changed from " + sizeText(width_px_, height_px_) + " to " +
                              sizeText(frame.image_bgr.cols, frame.image_bgr.rows) + "; tracker state reset";
      resetState();
      return Status::invalidInput(msg);
    }
    if (frame.time_s < prev_time_s_) {
      std::ostringstream os;
      os << "frame time went backwards (" << frame.time_s << " s after " << prev_time_s_
         << " s); tracker state reset";
      resetState();
      return Status::invalidInput(os.str());
    }
    if (frame.time_s == prev_time_s_)
      return Status::invalidInput("frame time did not increase (" + std::to_string(frame.time_s) + " s)");
  }
  return Status::ok();
}

double MotionTrackerCore::groundDepthM(const cv::Mat& depth) {
  depth_samples_.clear();
  const int step_y = std::max(1, depth.rows / 24), step_x = std::max(1, depth.cols / 40);
  for (int y = step_y / 2; y < depth.rows; y += step_y) {
    const float* row = depth.ptr<float>(y);
    for (int x = step_x / 2; x < depth.cols; x += step_x)
      if (row[x] > 0.0f && std::isfinite(row[x])) depth_samples_.push_back(row[x]);
  }
  if (depth_samples_.size() < 50) return kNaN;
  // The median: unbiased under depth noise while the ground fills most of the view.
  auto nth = depth_samples_.begin() + static_cast<std::ptrdiff_t>(0.5 * depth_samples_.size());
  std::nth_element(depth_samples_.begin(), nth, depth_samples_.end());
  return *nth;
}

Status MotionTrackerCore::process(const Frame& frame, TrackList& tracks) {
  tracks.clear();
  double altitude_m = kNaN;
  Status status = validate(frame, altitude_m);
  if (!status.isOk()) return status;
  diag_ = FrameDiagnostics();
  diag_.metric = std::isfinite(altitude_m);
  const double dt_s = has_prev_ ? frame.time_s - prev_time_s_ : 0.0;
  if (has_prev_ && dt_s > cfg_.max_gap_s) {
    resetState();
    diag_.note = "time gap longer than max_gap_s: tracker restarted";
    diag_.metric = std::isfinite(altitude_m);
  }
  double t0 = threadCpuMs();
  auto lap = [&t0](double& slot) {
    const double t = threadCpuMs();
    slot += t - t0;
    t0 = t;
  };
  work_.prepare(frame.image_bgr, cfg_.work_width_px, cfg_.blur_sigma_px);
  lens_.prepare(frame.intrinsics, work_.bgr.size(), work_.scale_x, work_.scale_y);
  lap(diag_.prepare_ms);
  const double px_per_m = std::isfinite(altitude_m) ? frame.intrinsics.fx_px / altitude_m : kNaN;

  if (!has_prev_) {
    change_.restart(work_.bgr);
    ego_.start(work_);
  } else {
    cv::Matx33d h_work;
    const bool registered = ego_.estimate(frame, altitude_m, work_, lens_.active(), change_.foreground(), diag_, h_work);
    lap(diag_.ego_motion_ms);
    if (registered) {
      const cv::Matx33d t = fullToWork(work_.scale_x, work_.scale_y);
      const cv::Matx33d h_full = t.inv() * h_work * t;
      diag_.homography_px = h_full;
      tracks_.propagate(h_full, dt_s, px_per_m, lens_);
      change_.detect(h_work, work_);
      if (cfg_.drop_foreground_features) ego_.dropForegroundFeatures(change_.foreground());
      lap(diag_.change_ms);
      const cv::Mat depth = usableDepth(frame) ? frame.depth_m : cv::Mat();
      const BlobFrame blob_frame{work_, lens_, change_, depth, frame.intrinsics, altitude_m, h_work, tracks_.tracks()};
      blobs_.extract(blob_frame, diag_);
      lap(diag_.blobs_ms);
      change_.updateBackground(work_.bgr);
      lap(diag_.background_ms);
      tracks_.associateAndUpdate(blobs_.blobs(), px_per_m, lens_, width_px_, height_px_);
    } else {
      // Unknown ego-motion: no change detection this frame; tracks coast in place and age.
      tracks_.propagate(cv::Matx33d::eye(), dt_s, px_per_m, lens_);
      change_.restart(work_.bgr);
      blobs_.clear();
      tracks_.associateAndUpdate(blobs_.blobs(), px_per_m, lens_, width_px_, height_px_);
    }
  }
  ego_.endFrame(frame, altitude_m);
  work_.swapToPrevious();
  has_prev_ = true;
  prev_time_s_ = frame.time_s;
  width_px_ = frame.image_bgr.cols;
  height_px_ = frame.image_bgr.rows;
  tracks_.publish(frame, altitude_m, lens_, tracks);
  lap(diag_.tracking_ms);
  return Status::ok();
}

}  // namespace safeland::motion
