#include "motion_tracker_core.hpp"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <limits>
#include <sstream>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include <safeland/camera_model.hpp>

#include "hungarian.hpp"
#include "pixel_kernels.hpp"

namespace safeland::motion {

namespace {

double threadCpuMs() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;
// split_touching: how much too deep the mixed edge pixels of an upper body can be (m): the band
// between its top (1.7 m) and the upper-body cut (1.2 m) is 0.5 m; most edge pixels are within 0.3 m.
constexpr double kEdgeDepthErrorM = 0.3;
// Large finite cost for gated-out pairs: the assignment solver needs finite costs.
constexpr double kForbidden = 1e9;
// Warped background pixels touched by the image border become hugely negative, so that any
// bilinear contribution from outside the previous view is detected and refilled.
constexpr double kBorderValue = -1e7;
constexpr int kLkWindow = 13;
constexpr int kLkLevels = 2;  // with the motion seed (state or last frame) residual motion is a few px

std::string sizeText(int w, int h) {
  std::ostringstream os;
  os << w << "x" << h;
  return os.str();
}

// Full-resolution pixel -> working pixel with the pixel-centre convention.
cv::Matx33d fullToWork(double sx, double sy) {
  return cv::Matx33d(sx, 0, 0.5 * sx - 0.5, 0, sy, 0.5 * sy - 0.5, 0, 0, 1);
}

bool isFiniteMatrix(const cv::Matx33d& m) {
  for (int i = 0; i < 9; ++i)
    if (!std::isfinite(m.val[i])) return false;
  return true;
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
  const int open_size = 2 * cfg_.open_radius_px + 1;
  const int close_size = 2 * cfg_.close_radius_px + 1;
  open_kernel_ = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(open_size, open_size));
  close_kernel_ = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(close_size, close_size));
  configured_ = true;
  reset();
  return Status::ok();
}

void MotionTrackerCore::reset() {
  resetState();
  next_id_ = 1;
}

void MotionTrackerCore::resetState() {
  has_prev_ = false;
  prev_time_s_ = 0.0;
  width_px_ = 0;
  height_px_ = 0;
  tracks_.clear();
  blobs_.clear();
  prev_pts_.clear();
  prev_pyr_.clear();
  last_h_work_ = cv::Matx33d::eye();
  bg_.release();
  fg_.release();
  diag_ = FrameDiagnostics();
}

namespace {
bool sameCamera(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  return a.fx_px == b.fx_px && a.fy_px == b.fy_px && a.cx_px == b.cx_px && a.cy_px == b.cy_px &&
         a.width_px == b.width_px && a.height_px == b.height_px && a.distortion == b.distortion &&
         a.distortion_coeffs == b.distortion_coeffs;
}
}  // namespace

void MotionTrackerCore::prepareLens(const CameraIntrinsics& k) {
  lens_ = k.isDistorted();
  if (!lens_) return;
  const cv::Size work = small_bgr_.size();
  if (sameCamera(k, lens_k_) && plane_x_.size() == work) return;
  lens_k_ = k;
  lens_cam_ = CameraModel(k);
  // Once per camera: the ray of every working pixel (one OpenCV call), as plane pixels.
  std::vector<Vec2> px(static_cast<size_t>(work.area()));
  for (int y = 0; y < work.height; ++y)
    for (int x = 0; x < work.width; ++x)
      px[static_cast<size_t>(y) * work.width + x] = {(x + 0.5) / scale_x_ - 0.5, (y + 0.5) / scale_y_ - 0.5};
  const std::vector<Vec2> rays = lens_cam_.pixelsToRays(px);
  plane_x_.create(work, CV_32FC1);
  plane_y_.create(work, CV_32FC1);
  for (int y = 0; y < work.height; ++y) {
    float* ox = plane_x_.ptr<float>(y);
    float* oy = plane_y_.ptr<float>(y);
    for (int x = 0; x < work.width; ++x) {
      const Vec2& r = rays[static_cast<size_t>(y) * work.width + x];
      ox[x] = static_cast<float>(k.cx_px + k.fx_px * r.x);  // NaN stays NaN
      oy[x] = static_cast<float>(k.cy_px + k.fy_px * r.y);
    }
  }
}

Eigen::Vector2d MotionTrackerCore::imageToPlane(const Vec2& image_px) const {
  const Vec2 r = lens_cam_.pixelToRay(image_px);
  return {lens_k_.cx_px + lens_k_.fx_px * r.x, lens_k_.cy_px + lens_k_.fy_px * r.y};
}

Vec2 MotionTrackerCore::planeToImage(const Eigen::Vector2d& p) const {
  return lens_cam_.rayToPixel({(p.x() - lens_k_.cx_px) / lens_k_.fx_px, (p.y() - lens_k_.cy_px) / lens_k_.fy_px});
}

bool MotionTrackerCore::planeToImageJacobian(const Eigen::Vector2d& p, Eigen::Matrix2d& j) const {
  constexpr double d = 0.5;  // plane px: the lens is smooth at this scale, rounding is not
  for (int axis = 0; axis < 2; ++axis) {
    Eigen::Vector2d e = Eigen::Vector2d::Zero();
    e(axis) = d;
    const Vec2 a = planeToImage(p + e), b = planeToImage(p - e);
    j(0, axis) = (a.x - b.x) / (2 * d);
    j(1, axis) = (a.y - b.y) / (2 * d);
  }
  return j.allFinite();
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

void MotionTrackerCore::prepareImage(const Frame& frame) {
  const cv::Mat& img = frame.image_bgr;
  const int work_w = std::min(img.cols, cfg_.work_width_px);
  const int work_h = std::max(1, static_cast<int>(std::lround(static_cast<double>(img.rows) * work_w / img.cols)));
  scale_x_ = static_cast<double>(work_w) / img.cols;
  scale_y_ = static_cast<double>(work_h) / img.rows;
  const cv::Size work_size(work_w, work_h);
  // Change detection works on colour: a red shirt on green grass can have the grass's grey level.
  if (img.channels() == 1)
    cv::cvtColor(img, bgr_in_, cv::COLOR_GRAY2BGR);
  const cv::Mat& src = img.channels() == 1 ? bgr_in_ : img;
  if (work_size == src.size())
    src.copyTo(small_bgr_);
  else
    cv::resize(src, small_bgr_, work_size, 0, 0, cv::INTER_AREA);
  if (cfg_.blur_sigma_px > 0.0) {
    const int k = cfg_.blur_sigma_px <= 1.0 ? 3 : 2 * static_cast<int>(std::ceil(2.0 * cfg_.blur_sigma_px)) + 1;
    cv::GaussianBlur(small_bgr_, small_bgr_, cv::Size(k, k), cfg_.blur_sigma_px);
  }
  cv::cvtColor(small_bgr_, gray_, cv::COLOR_BGR2GRAY);
}

bool MotionTrackerCore::priorHomography(const Frame& frame, double altitude_m, cv::Matx33d& h_work) const {
  if (!frame.vehicle.valid || !prev_vehicle_.valid) return false;
  if (!std::isfinite(altitude_m) || !(std::isfinite(prev_altitude_m_) && prev_altitude_m_ > 0.0)) return false;
  const CameraModel prev_cam(prev_intrinsics_);
  const CameraModel cur_cam(frame.intrinsics);
  const double w = frame.intrinsics.width_px - 1.0;
  const double h = frame.intrinsics.height_px - 1.0;
  Vec2 corners[4] = {{0, 0}, {w, 0}, {w, h}, {0, h}};
  if (lens_) {
    // Through a lens the ground's image motion is a homography near the centre only: fit it there.
    for (Vec2& c : corners) c = {0.5 * (c.x + 0.5 * w), 0.5 * (c.y + 0.5 * h)};
  }
  std::vector<cv::Point2f> src(4), dst(4);
  for (int i = 0; i < 4; ++i) {
    const Vec2 g = prev_cam.pixelToGround(corners[i], prev_altitude_m_, prev_vehicle_);
    const Vec2 p = cur_cam.groundToPixel(g, altitude_m, frame.vehicle);
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) return false;
    src[i] = cv::Point2f(static_cast<float>(corners[i].x), static_cast<float>(corners[i].y));
    dst[i] = cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y));
  }
  const cv::Mat hf = cv::getPerspectiveTransform(src, dst);
  if (hf.empty()) return false;
  const cv::Matx33d t = fullToWork(scale_x_, scale_y_);
  h_work = t * cv::Matx33d(hf) * t.inv();
  return isFiniteMatrix(h_work);
}

void MotionTrackerCore::detectFeatures() {
  feature_mask_.create(prev_gray_.size(), CV_8UC1);
  feature_mask_.setTo(255);
  if (!fg_.empty() && fg_.size() == prev_gray_.size()) {
    // Do not seed ego-motion features on the moving objects of the previous frame.
    cv::dilate(fg_, fg_tmp_, close_kernel_, cv::Point(-1, -1), 2);
    feature_mask_.setTo(0, fg_tmp_);
  }
  const double min_distance = std::max(5.0, prev_gray_.cols / 50.0);
  if (prev_gray_.cols >= 480) {
    // Corners from the half-resolution image: four times cheaper, and LK refines them anyway.
    cv::pyrDown(prev_gray_, half_gray_);
    cv::resize(feature_mask_, half_mask_, half_gray_.size(), 0, 0, cv::INTER_NEAREST);
    cv::goodFeaturesToTrack(half_gray_, prev_pts_, cfg_.max_features, 0.01, 0.5 * min_distance, half_mask_, 3);
    for (cv::Point2f& p : prev_pts_) p = p * 2.0f + cv::Point2f(0.5f, 0.5f);
  } else {
    cv::goodFeaturesToTrack(prev_gray_, prev_pts_, cfg_.max_features, 0.01, min_distance, feature_mask_, 3);
  }
}

bool MotionTrackerCore::estimateEgoMotion(const Frame& frame, double altitude_m, cv::Matx33d& h_work) {
  cv::Matx33d prior;
  const bool has_prior = priorHomography(frame, altitude_m, prior);
  cv::buildOpticalFlowPyramid(gray_, cur_pyr_, cv::Size(kLkWindow, kLkWindow), kLkLevels, true);
  if (cfg_.ego_motion == "off") {
    h_work = cv::Matx33d::eye();
    return true;
  }
  if (cfg_.ego_motion == "vehicle") {
    h_work = has_prior ? prior : cv::Matx33d::eye();
    diag_.used_prior_only = has_prior;
    if (!has_prior) diag_.note = "no vehicle state: assumed a static camera";
    return has_prior;
  }
  const cv::Matx33d seed = (has_prior && cfg_.use_vehicle_prior) ? prior : last_h_work_;
  if (static_cast<int>(prev_pts_.size()) < cfg_.max_features / 2) detectFeatures();
  diag_.features = static_cast<int>(prev_pts_.size());
  bool ok = false;
  if (static_cast<int>(prev_pts_.size()) >= cfg_.min_inliers) {
    cv::perspectiveTransform(prev_pts_, cur_pts_, cv::Mat(seed));
    cv::calcOpticalFlowPyrLK(prev_pyr_, cur_pyr_, prev_pts_, cur_pts_, lk_status_, lk_err_,
                             cv::Size(kLkWindow, kLkWindow), kLkLevels,
                             cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.01),
                             cv::OPTFLOW_USE_INITIAL_FLOW);
    in_prev_.clear();
    in_cur_.clear();
    const float max_x = static_cast<float>(gray_.cols - 1);
    const float max_y = static_cast<float>(gray_.rows - 1);
    for (size_t i = 0; i < prev_pts_.size(); ++i) {
      const cv::Point2f& c = cur_pts_[i];
      if (!lk_status_[i] || c.x < 0 || c.y < 0 || c.x > max_x || c.y > max_y) continue;
      in_prev_.push_back(prev_pts_[i]);
      in_cur_.push_back(c);
    }
    if (static_cast<int>(in_prev_.size()) >= cfg_.min_inliers) {
      cv::Mat h;
      if (cfg_.motion_model == "homography") {
        h = cv::findHomography(in_prev_, in_cur_, cv::RANSAC, cfg_.ransac_threshold_px, inlier_mask_, 2000, 0.995);
      } else {
        cv::Mat a = cv::estimateAffinePartial2D(in_prev_, in_cur_, inlier_mask_, cv::RANSAC,
                                                cfg_.ransac_threshold_px, 2000, 0.995, 10);
        if (!a.empty()) {
          h = cv::Mat::eye(3, 3, CV_64F);
          a.copyTo(h.rowRange(0, 2));
        }
      }
      int inliers = 0;
      if (!h.empty()) inliers = cv::countNonZero(inlier_mask_);
      diag_.inliers = inliers;
      if (!h.empty() && inliers >= cfg_.min_inliers && isFiniteMatrix(cv::Matx33d(h))) {
        h_work = cv::Matx33d(h);
        ok = true;
        // Keep the inlier points: they are next frame's features (tracked, not re-detected).
        prev_pts_.clear();
        for (size_t i = 0; i < in_cur_.size(); ++i)
          if (inlier_mask_[i]) prev_pts_.push_back(in_cur_[i]);
      }
    }
  }
  if (ok) {
    if (has_prior) {
      // The image wins over the state; a large disagreement is only reported.
      cv::Vec3d c(gray_.cols * 0.5, gray_.rows * 0.5, 1.0);
      const cv::Vec3d a = h_work * c;
      const cv::Vec3d b = prior * c;
      const double d = std::hypot(a[0] / a[2] - b[0] / b[2], a[1] / a[2] - b[1] / b[2]);
      if (d > cfg_.max_prior_disagreement_px) diag_.note = "vehicle-state motion disagrees with the image";
    }
    diag_.registered = true;
    return true;
  }
  prev_pts_.clear();
  if (has_prior) {
    h_work = prior;
    diag_.used_prior_only = true;
    diag_.note = "image registration failed: used the vehicle-state motion";
    return true;
  }
  diag_.note = "image registration failed and no vehicle state: background restarted";
  return false;
}

void MotionTrackerCore::detectChanges(const cv::Matx33d& h_work) {
  const cv::Size size = small_bgr_.size();
  const bool affine = std::abs(h_work(2, 0)) < 1e-9 && std::abs(h_work(2, 1)) < 1e-9 && std::abs(h_work(2, 2) - 1.0) < 1e-9;
  if (affine) {
    const cv::Matx23d a(h_work(0, 0), h_work(0, 1), h_work(0, 2), h_work(1, 0), h_work(1, 1), h_work(1, 2));
    cv::warpAffine(bg_, bg_warped_, cv::Mat(a), size, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(kBorderValue));
  } else {
    cv::warpPerspective(bg_, bg_warped_, cv::Mat(h_work), size, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                        cv::Scalar::all(kBorderValue));
  }
  // Sub-pixel misregistration leaves residuals proportional to the local gradient: raise the
  // threshold there instead of everywhere.
  cv::morphologyEx(gray_, grad_, cv::MORPH_GRADIENT, cv::Mat());
  fg_.create(size, CV_8UC1);
  const float thr = static_cast<float>(cfg_.diff_threshold);
  const float gw = static_cast<float>(cfg_.gradient_weight);
  for (int y = 0; y < size.height; ++y)
    changeRow(small_bgr_.ptr<cv::Vec3b>(y), bg_warped_.ptr<cv::Vec3f>(y), grad_.ptr<unsigned char>(y),
              diff_.ptr<float>(y), fg_.ptr<unsigned char>(y), size.width, thr, gw);
  if (cfg_.open_radius_px > 0) cv::morphologyEx(fg_, fg_, cv::MORPH_OPEN, open_kernel_);
  if (cfg_.close_radius_px > 0) cv::morphologyEx(fg_, fg_, cv::MORPH_CLOSE, close_kernel_);
}

void MotionTrackerCore::dropForegroundFeatures() {
  // The kept inliers are next frame's features. A corner on a walker moves less than the RANSAC
  // threshold per frame (1.4 m/s at 20 m is 0.4 working px), so it passes as ground and pulls the
  // fit towards the walker's own motion, which the compensation then partly removes from its track.
  // Drop the corners on (or within 2 px of) this frame's foreground.
  size_t kept = 0;
  for (const cv::Point2f& p : prev_pts_) {
    const int x = static_cast<int>(std::lround(p.x)), y = static_cast<int>(std::lround(p.y));
    bool on_fg = false;
    for (int yy = std::max(0, y - 2); yy <= std::min(fg_.rows - 1, y + 2) && !on_fg; ++yy) {
      const unsigned char* m = fg_.ptr<unsigned char>(yy);
      for (int xx = std::max(0, x - 2); xx <= std::min(fg_.cols - 1, x + 2); ++xx)
        if (m[xx]) {
          on_fg = true;
          break;
        }
    }
    if (!on_fg) prev_pts_[kept++] = p;
  }
  prev_pts_.resize(kept);
}

void MotionTrackerCore::updateBackground() {
  const float a_bg = static_cast<float>(cfg_.bg_learning_rate);
  const float a_fg = static_cast<float>(cfg_.fg_learning_rate);
  for (int y = 0; y < bg_warped_.rows; ++y)
    updateRow(small_bgr_.ptr<cv::Vec3b>(y), bg_warped_.ptr<cv::Vec3f>(y), fg_.ptr<unsigned char>(y), bg_warped_.cols,
              a_fg, a_bg);
  std::swap(bg_, bg_warped_);
}

void MotionTrackerCore::resetBackground() {
  small_bgr_.convertTo(bg_, CV_32F);
  diff_.create(small_bgr_.size(), CV_32FC1);
  fg_ = cv::Mat::zeros(small_bgr_.size(), CV_8UC1);
}

bool MotionTrackerCore::measureBlob(int label, const cv::Rect& box, const cv::Matx33d& h_work, const cv::Mat& depth,
                                    const CameraIntrinsics& k, double altitude_m, Blob& blob) {
  // A blob with no frame-to-frame change anywhere is not an object in motion: it is a ghost (ground
  // that an object covered when the background was learnt) or a stopped object. Compare this
  // frame with the compensated previous frame inside the blob only.
  const cv::Rect roi = (box + cv::Size(2, 2) - cv::Point(1, 1)) & cv::Rect(0, 0, fg_.cols, fg_.rows);
  cv::compare(labels_(roi), label, roi_mask_, cv::CMP_EQ);
  int changed = 0, area = 0;
  if (cfg_.ghost_motion_fraction > 0.0) {
    const cv::Matx33d shift(1, 0, -roi.x, 0, 1, -roi.y, 0, 0, 1);
    cv::warpPerspective(prev_bgr_, roi_prev_, cv::Mat(shift * h_work), roi.size(), cv::INTER_LINEAR,
                        cv::BORDER_REPLICATE);
    cv::absdiff(small_bgr_(roi), roi_prev_, roi_diff_);
    const double thr = 0.5 * cfg_.diff_threshold;
    for (int y = 0; y < roi.height; ++y) {
      const unsigned char* m = roi_mask_.ptr<unsigned char>(y);
      const cv::Vec3b* d = roi_diff_.ptr<cv::Vec3b>(y);
      for (int x = 0; x < roi.width; ++x) {
        if (!m[x]) continue;
        ++area;
        if (std::max({d[x][0], d[x][1], d[x][2]}) > thr) ++changed;
      }
    }
    if (changed < cfg_.ghost_motion_fraction * area) {
      // Absorb it into the background at once.
      small_bgr_(roi).convertTo(roi_f_, CV_32F);
      roi_f_.copyTo(bg_warped_(roi), roi_mask_);
      fg_(roi).setTo(0, roi_mask_);
      return false;
    }
  }
  const double* c = centroids_.ptr<double>(label);
  prepareRoiDepth(roi, depth, altitude_m);
  measureRegion(roi, cv::Mat(), Eigen::Vector2d(c[0], c[1]), k, altitude_m, blob);
  return true;
}

void MotionTrackerCore::prepareRoiDepth(const cv::Rect& roi, const cv::Mat& depth, double altitude_m) {
  roi_depth_ok_ = false;
  if (depth.empty() || !std::isfinite(altitude_m)) return;
  // Depth of each working pixel (mean of its full-resolution block, noise averaged), then 3x3.
  roi_depth_.create(roi.size(), CV_32FC1);
  const int bx = std::max(1, static_cast<int>(std::lround(1.0 / scale_x_)));
  const int by = std::max(1, static_cast<int>(std::lround(1.0 / scale_y_)));
  double zsum = 0.0;
  int zn = 0;
  for (int y = 0; y < roi.height; ++y) {
    float* zr = roi_depth_.ptr<float>(y);
    const int fy0 = std::min(depth.rows - by, static_cast<int>((roi.y + y) / scale_y_));
    for (int x = 0; x < roi.width; ++x) {
      const int fx0 = std::min(depth.cols - bx, static_cast<int>((roi.x + x) / scale_x_));
      double acc = 0.0;
      int n = 0;
      for (int yy = 0; yy < by; ++yy) {
        const float* drow = depth.ptr<float>(fy0 + yy) + fx0;
        for (int xx = 0; xx < bx; ++xx)
          if (drow[xx] > 0.0f && std::isfinite(drow[xx])) {
            acc += drow[xx];
            ++n;
          }
      }
      zr[x] = n > 0 ? static_cast<float>(acc / n) : -1.0f;
      if (n > 0) {
        zsum += zr[x];
        ++zn;
      }
    }
  }
  if (zn < 0.3 * roi.area()) return;
  const float zfill = static_cast<float>(zsum / zn);
  for (int y = 0; y < roi.height; ++y) {
    float* zr = roi_depth_.ptr<float>(y);
    for (int x = 0; x < roi.width; ++x)
      if (zr[x] < 0.0f) zr[x] = zfill;
  }
  cv::blur(roi_depth_, roi_depth_, cv::Size(3, 3));
  roi_depth_ok_ = true;
}

void MotionTrackerCore::measureRegion(const cv::Rect& roi, const cv::Mat& exclude, const Eigen::Vector2d& fallback_work,
                                      const CameraIntrinsics& k, double altitude_m, Blob& blob) {
  // Centre weighted by the background difference over the blob and a one-pixel band around it:
  // partly covered boundary pixels count partly, which makes the centre sub-pixel accurate. A part
  // of a split blob does not reach into its neighbours (`exclude`).
  cv::dilate(roi_mask_, roi_band_, cv::Mat());
  if (!exclude.empty()) roi_band_.setTo(0, exclude);
  const double lo = 0.5 * cfg_.diff_threshold, hi = 2.0 * cfg_.diff_threshold;
  double sw = 0.0, sx = 0.0, sy = 0.0;
  for (int y = 0; y < roi.height; ++y) {
    const unsigned char* m = roi_band_.ptr<unsigned char>(y);
    const float* d = diff_.ptr<float>(roi.y + y) + roi.x;
    for (int x = 0; x < roi.width; ++x) {
      if (!m[x]) continue;
      const double w = std::clamp((d[x] - lo) / (hi - lo), 0.0, 1.0);
      sw += w;
      sx += w * x;
      sy += w * y;
    }
  }
  double cx = fallback_work.x(), cy = fallback_work.y();
  if (sw > 0.0) {
    cx = roi.x + sx / sw;
    cy = roi.y + sy / sw;
  }
  blob.center_px = Eigen::Vector2d((cx + 0.5) / scale_x_ - 0.5, (cy + 0.5) / scale_y_ - 0.5);
  if (lens_) {
    // The same weighted centre, of the pixels' plane positions (a lens bends the blob).
    double pw = 0.0, px = 0.0, py = 0.0;
    for (int y = 0; y < roi.height; ++y) {
      const unsigned char* m = roi_band_.ptr<unsigned char>(y);
      const float* d = diff_.ptr<float>(roi.y + y) + roi.x;
      const float* plx = plane_x_.ptr<float>(roi.y + y) + roi.x;
      const float* ply = plane_y_.ptr<float>(roi.y + y) + roi.x;
      for (int x = 0; x < roi.width; ++x) {
        if (!m[x] || !std::isfinite(plx[x])) continue;
        const double w = std::clamp((d[x] - lo) / (hi - lo), 0.0, 1.0);
        pw += w;
        px += w * plx[x];
        py += w * ply[x];
      }
    }
    blob.center_px = pw > 0.0 ? Eigen::Vector2d(px / pw, py / pw) : imageToPlane({blob.center_px.x(), blob.center_px.y()});
    // Noise shape: the local plane/image Jacobian from the maps (central differences, working px).
    const int xi = std::clamp(static_cast<int>(std::lround(cx)), 1, fg_.cols - 2);
    const int yi = std::clamp(static_cast<int>(std::lround(cy)), 1, fg_.rows - 2);
    Eigen::Matrix2d j;
    j << (plane_x_.at<float>(yi, xi + 1) - plane_x_.at<float>(yi, xi - 1)) * 0.5 * scale_x_,
        (plane_x_.at<float>(yi + 1, xi) - plane_x_.at<float>(yi - 1, xi)) * 0.5 * scale_y_,
        (plane_y_.at<float>(yi, xi + 1) - plane_y_.at<float>(yi, xi - 1)) * 0.5 * scale_x_,
        (plane_y_.at<float>(yi + 1, xi) - plane_y_.at<float>(yi - 1, xi)) * 0.5 * scale_y_;
    if (j.allFinite()) blob.meas_cov = j * j.transpose();
  }
  blob.range_m = kNaN;
  if (roi_depth_ok_) {
    // Objects stand up from the ground: their visible surface is nearer than the ground, so their
    // image is larger, leans away from the principal point and moves faster by H / z (and shows
    // parallax from a flying drone). Use the object's top (the pixels within top_band_m of its
    // nearest part: a roof, head and shoulders), whose ground projection c + (u - c) * z / H is
    // its footprint: side walls come into view and disappear as the object crosses the image and
    // would drag the centre, shadows lie on the ground beside it.
    const double cxw = (k.cx_px + 0.5) * scale_x_ - 0.5, cyw = (k.cy_px + 0.5) * scale_y_ - 0.5;
    {
      double z_top = 1e30;
      for (int y = 0; y < roi.height; ++y) {
        const unsigned char* m = roi_mask_.ptr<unsigned char>(y);
        const float* zr = roi_depth_.ptr<float>(y);
        for (int x = 0; x < roi.width; ++x)
          if (m[x]) z_top = std::min(z_top, static_cast<double>(zr[x]));
      }
      // A flat object (a marking on a trailer, a mat) has no top to speak of: use all of it.
      const double z_cut = z_top < altitude_m - 2.0 * cfg_.top_band_m ? z_top + cfg_.top_band_m : 1e30;
      double inv_sum = 0.0, gw = 0.0, gx = 0.0, gy = 0.0;
      int used = 0;
      for (int y = 0; y < roi.height; ++y) {
        const unsigned char* m = roi_band_.ptr<unsigned char>(y);
        const float* d = diff_.ptr<float>(roi.y + y) + roi.x;
        const float* zr = roi_depth_.ptr<float>(y);
        const float* plx = lens_ ? plane_x_.ptr<float>(roi.y + y) + roi.x : nullptr;
        const float* ply = lens_ ? plane_y_.ptr<float>(roi.y + y) + roi.x : nullptr;
        for (int x = 0; x < roi.width; ++x) {
          if (!m[x] || zr[x] > z_cut) continue;
          const double w = std::clamp((d[x] - lo) / (hi - lo), 0.0, 1.0);
          if (w <= 0.0) continue;
          const double sc = std::min(1.0, zr[x] / altitude_m);
          if (plx) {
            // Lens: the same projection along the pixel's own ray (plane px, full resolution).
            if (!std::isfinite(plx[x])) continue;
            gx += w * (k.cx_px + (plx[x] - k.cx_px) * sc);
            gy += w * (k.cy_px + (ply[x] - k.cy_px) * sc);
          } else {
            gx += w * (cxw + (roi.x + x - cxw) * sc);
            gy += w * (cyw + (roi.y + y - cyw) * sc);
          }
          gw += w;
          inv_sum += 1.0 / zr[x];
          ++used;
        }
      }
      if (gw > 0.0 && used > 0) {
        blob.range_m = used / inv_sum;
        blob.center_px = lens_ ? Eigen::Vector2d(gx / gw, gy / gw)
                               : Eigen::Vector2d((gx / gw + 0.5) / scale_x_ - 0.5, (gy / gw + 0.5) / scale_y_ - 0.5);
      }
    }
  }
}

bool MotionTrackerCore::splitBlob(const cv::Rect& box, const CameraIntrinsics& k, double altitude_m) {
  // People who walk together touch in the change mask (bodies leaning away from the image centre,
  // shadows, the closing) but their upper bodies stay apart: the blob pixels higher than
  // split_min_height_m above the ground form one component per person, and one per vehicle roof.
  // Each component of at least a quarter of a person's area (person_area_m2, measured at its own
  // range) becomes a part; every blob pixel goes to the nearest part. A car's roof is one
  // component, so a car alone is never cut; a person beside a car is split off it.
  if (!roi_depth_ok_ || lens_ || !std::isfinite(altitude_m)) return false;
  const cv::Rect roi = (box + cv::Size(2, 2) - cv::Point(1, 1)) & cv::Rect(0, 0, fg_.cols, fg_.rows);
  cv::compare(roi_depth_, altitude_m - cfg_.split_min_height_m, roi_high_, cv::CMP_LT);
  cv::bitwise_and(roi_high_, roi_mask_, roi_high_);
  const int n = cv::connectedComponents(roi_high_, roi_labels_, 8, CV_32S);
  // Background + fewer than two upper bodies; split_touching may cut one upper body.
  if (n < (cfg_.split_touching ? 2 : 3)) return false;
  // Area of each component in m^2 at its own range: full-res px * (z / fx) * (z / fy).
  std::vector<double> z_sum(n, 0.0);
  std::vector<int> count(n, 0);
  for (int y = 0; y < roi.height; ++y) {
    const int* l = roi_labels_.ptr<int>(y);
    const float* zr = roi_depth_.ptr<float>(y);
    for (int x = 0; x < roi.width; ++x)
      if (l[x] > 0) {
        z_sum[l[x]] += zr[x];
        ++count[l[x]];
      }
  }
  std::vector<int> part_of(n, -1);
  int parts = 0;
  for (int c = 1; c < n; ++c) {
    if (count[c] == 0) continue;
    const double z = z_sum[c] / count[c];
    const double area_m2 = count[c] / (scale_x_ * scale_y_) * (z / k.fx_px) * (z / k.fy_px);
    if (area_m2 >= 0.25 * cfg_.person_area_m2) part_of[c] = parts++;
  }
  // The part of every upper-body pixel (-1: none).
  roi_part_.create(roi.size(), CV_32SC1);
  for (int y = 0; y < roi.height; ++y) {
    const int* l = roi_labels_.ptr<int>(y);
    int* pp = roi_part_.ptr<int>(y);
    for (int x = 0; x < roi.width; ++x) pp[x] = l[x] > 0 ? part_of[l[x]] : -1;
  }
  // A blob cut by the image border does not show its objects' lengths: no cut by size or tracks.
  const bool blob_at_border = box.x <= 0 || box.y <= 0 || box.x + box.width >= fg_.cols || box.y + box.height >= fg_.rows;
  if (cfg_.split_touching && !blob_at_border) {
    const int whole_parts = parts;
    for (int c = 1; c < n; ++c)
      if (part_of[c] >= 0 && part_of[c] < whole_parts) splitTouching(roi, c, part_of[c], parts, k, altitude_m);
  }
  if (parts < 2) return false;
  // Up to 48 pixels of each part's upper body as its "seeds" (nearest-seed assignment = Voronoi
  // regions of the upper bodies, which follows their shapes, unlike the regions of their centres).
  std::vector<std::vector<cv::Point>> seeds(parts);
  for (int y = 0; y < roi.height; ++y) {
    const int* pp = roi_part_.ptr<int>(y);
    for (int x = 0; x < roi.width; ++x)
      if (pp[x] >= 0) seeds[pp[x]].emplace_back(x, y);
  }
  for (auto& sd : seeds)
    if (sd.size() > 48) {
      std::vector<cv::Point> sub;
      const double step = static_cast<double>(sd.size()) / 48.0;
      for (int j = 0; j < 48; ++j) sub.push_back(sd[static_cast<size_t>(j * step)]);
      sd.swap(sub);
    }
  roi_blob_ = roi_mask_.clone();
  roi_assign_.create(roi.size(), CV_8UC1);
  roi_assign_.setTo(255);
  for (int y = 0; y < roi.height; ++y) {
    const unsigned char* m = roi_blob_.ptr<unsigned char>(y);
    unsigned char* a = roi_assign_.ptr<unsigned char>(y);
    for (int x = 0; x < roi.width; ++x) {
      if (!m[x]) continue;
      int best = 0;
      long best_d2 = std::numeric_limits<long>::max();
      for (int p = 0; p < parts; ++p)
        for (const cv::Point& q : seeds[p]) {
          const long d2 = static_cast<long>(q.x - x) * (q.x - x) + static_cast<long>(q.y - y) * (q.y - y);
          if (d2 < best_d2) best_d2 = d2, best = p;
        }
      a[x] = static_cast<unsigned char>(std::min(best, 254));
    }
  }
  const double area_to_full = 1.0 / (scale_x_ * scale_y_);
  for (int p = 0; p < parts && p < 255; ++p) {
    cv::compare(roi_assign_, p, roi_mask_, cv::CMP_EQ);
    const int area_work = cv::countNonZero(roi_mask_);
    if (area_work == 0) continue;
    cv::bitwise_xor(roi_blob_, roi_mask_, roi_exclude_);  // the other parts
    const cv::Rect pb = cv::boundingRect(roi_mask_) + roi.tl();
    const cv::Moments mo = cv::moments(roi_mask_, true);
    Blob b;
    measureRegion(roi, roi_exclude_, Eigen::Vector2d(roi.x + mo.m10 / mo.m00, roi.y + mo.m01 / mo.m00), k, altitude_m, b);
    b.box_px = {pb.x / scale_x_ - 0.5, pb.y / scale_y_ - 0.5, pb.width / scale_x_, pb.height / scale_y_};
    b.area_px = area_work * area_to_full;
    b.touches_border = pb.x <= 0 || pb.y <= 0 || pb.x + pb.width >= fg_.cols || pb.y + pb.height >= fg_.rows;
    b.split = true;
    blobs_.push_back(b);
  }
  ++diag_.split_blobs;
  return true;
}

void MotionTrackerCore::splitTouching(const cv::Rect& roi, int label, int part, int& parts, const CameraIntrinsics& k,
                                      double altitude_m) {
  // People closer than about a body width (heads touching) form one upper-body component. Each of
  // its pixels is put on the ground plane with its own depth (as the centre in measureRegion): a
  // person's head and the side walls seen below it land inside the person's footprint, so one
  // person is a disc of diameter D = 2 sqrt(person_area_m2 / pi) there whatever the lean, and
  // people side by side are a row of such discs. Ground metres relative to the principal point.
  const double cxw = (k.cx_px + 0.5) * scale_x_ - 0.5, cyw = (k.cy_px + 0.5) * scale_y_ - 0.5;
  const double mx = altitude_m / k.fx_px, my = altitude_m / k.fy_px;
  std::vector<cv::Point>& pix = split_pixels_;  // reused across blobs and frames
  std::vector<cv::Point2f>& g = split_ground_m_;
  pix.clear();
  g.clear();
  const double px_area = 1.0 / (scale_x_ * scale_y_);
  bool at_edge = false;  // cut by the roi (the blob's box) or the image: its shape is not the people's
  for (int y = 0; y < roi.height; ++y) {
    const int* l = roi_labels_.ptr<int>(y);
    const float* zr = roi_depth_.ptr<float>(y);
    for (int x = 0; x < roi.width; ++x) {
      if (l[x] != label) continue;
      const double sc = std::min(1.0, zr[x] / altitude_m);
      const double gx = ((cxw + (roi.x + x - cxw) * sc) + 0.5) / scale_x_ - 0.5;
      const double gy = ((cyw + (roi.y + y - cyw) * sc) + 0.5) / scale_y_ - 0.5;
      pix.emplace_back(x, y);
      g.emplace_back(static_cast<float>((gx - k.cx_px) * mx), static_cast<float>((gy - k.cy_px) * my));
      const int ix = roi.x + x, iy = roi.y + y;
      if (ix <= 0 || iy <= 0 || ix >= fg_.cols - 1 || iy >= fg_.rows - 1) at_edge = true;
    }
  }
  if (pix.size() < 8 || at_edge) return;
  // Spread along the component's long and short axes.
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const cv::Point2f& q : g) mean += Eigen::Vector2d(q.x, q.y);
  mean /= static_cast<double>(g.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const cv::Point2f& q : g) {
    const Eigen::Vector2d d = Eigen::Vector2d(q.x, q.y) - mean;
    cov += d * d.transpose();
  }
  cov /= static_cast<double>(g.size());
  // The depth of an upper body's edge pixels is mixed with the ground behind them (block mean and
  // 3x3 blur at working resolution, over a head only about 6 working px across): up to about
  // kEdgeDepthErrorM too deep, which moves their ground point outwards by r / H times that, along
  // the radial direction. Remove that radial spread (a single walker 50 deg off axis measured 1.5-2.5
  // people without it).
  const double r_m = mean.norm();
  if (r_m > 1e-6) {
    const Eigen::Vector2d ur = mean / r_m;
    const double smear2 = std::pow(kEdgeDepthErrorM * r_m / altitude_m, 2.0);
    const double var_r = ur.dot(cov * ur);
    const double var_r_fixed = std::max(0.25 * var_r, var_r - smear2);
    const Eigen::Vector2d ut(-ur.y(), ur.x());
    const double var_t = ut.dot(cov * ut), cov_rt = ur.dot(cov * ut) * std::sqrt(var_r_fixed / std::max(var_r, 1e-12));
    Eigen::Matrix2d basis;
    basis << ur, ut;
    Eigen::Matrix2d c_rt;
    c_rt << var_r_fixed, cov_rt, cov_rt, var_t;
    cov = basis * c_rt * basis.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
  const double var_minor = std::max(0.0, eig.eigenvalues()(0)), var_major = std::max(0.0, eig.eigenvalues()(1));
  const Eigen::Vector2d axis = eig.eigenvectors().col(1);
  const double diameter_m = 2.0 * std::sqrt(cfg_.person_area_m2 / kPi);
  // n discs of diameter D in a row, touching: variance D^2 ((n^2 - 1) / 12 + 1 / 16) along the row.
  // One person gives n about 1.0 (1.3 with its walls on the footprint's rim), a pair 2.
  const double n_est = std::sqrt(std::max(0.0, 12.0 * (var_major / (diameter_m * diameter_m) - 1.0 / 16.0)) + 1.0);
  // A row of people is one body wide (one disc: 0.25 D, with its walls up to 0.35 D); a car roof
  // (1.8 m across, 0.52 m) is not, and is never cut.
  if (std::sqrt(var_minor) > 0.45 * diameter_m) return;
  const int n_people = static_cast<int>(std::lround(n_est));
  if (n_people < 2) return;
  // The tracks whose predicted ground point lies on this upper body (within a quarter diameter of
  // one of its points), each claimed by one upper body per frame.
  struct Seed {
    Eigen::Vector2d at;
    bool confirmed;
    int age;
  };
  std::vector<Seed> from_tracks;
  track_claimed_.resize(tracks_.size(), 0);
  const double near2 = 0.0625 * diameter_m * diameter_m;
  for (size_t i = 0; i < tracks_.size(); ++i) {
    if (track_claimed_[i]) continue;
    const Eigen::Vector2d p((tracks_[i].x(0) - k.cx_px) * mx, (tracks_[i].x(1) - k.cy_px) * my);
    if ((p - mean).norm() > std::sqrt(var_major) * 3.0 + diameter_m) continue;
    bool on = false;
    for (const cv::Point2f& q : g)
      if ((q.x - p.x()) * (q.x - p.x()) + (q.y - p.y()) * (q.y - p.y()) <= near2) {
        on = true;
        break;
      }
    if (!on) continue;
    from_tracks.push_back({p, tracks_[i].confirmed, tracks_[i].age_frames});
    track_claimed_[i] = 1;
  }
  std::vector<Eigen::Vector2d> seeds;
  const size_t k_tracks = std::min(from_tracks.size(), static_cast<size_t>(n_people));
  if (k_tracks >= 2 && n_est < k_tracks + 0.75) {
    // Seeded by the tracks (confirmed, then oldest first), as many as the size allows; not when
    // the body is much longer than those tracks' people (a cyclist, 3.6 diameters, holding two
    // tracks is not cut into two).
    std::stable_sort(from_tracks.begin(), from_tracks.end(), [](const Seed& a, const Seed& b) {
      return a.confirmed != b.confirmed ? a.confirmed : a.age > b.age;
    });
    for (size_t i = 0; i < k_tracks; ++i) seeds.push_back(from_tracks[i].at);
  } else if (n_people <= cfg_.split_max_people) {
    // By size: n people one diameter apart along the long axis.
    for (int i = 0; i < n_people; ++i) seeds.push_back(mean + (i - 0.5 * (n_people - 1)) * diameter_m * axis);
  } else {
    return;
  }
  // k-means (OpenCV) on the ground points from the nearest-seed labels; parts smaller than a
  // quarter of a person (the rule for a whole upper body) undo the cut.
  const int kk = static_cast<int>(seeds.size());
  const int np = static_cast<int>(g.size());
  km_points_ = cv::Mat(np, 2, CV_32F, g.data()).clone();
  km_labels_.create(np, 1, CV_32S);
  std::vector<int> count(kk, 0);
  for (int i = 0; i < np; ++i) {
    int best = 0;
    double best_d2 = 1e300;
    for (int s = 0; s < kk; ++s) {
      const double d2 = (Eigen::Vector2d(g[i].x, g[i].y) - seeds[s]).squaredNorm();
      if (d2 < best_d2) best_d2 = d2, best = s;
    }
    km_labels_.at<int>(i) = best;
    ++count[best];
  }
  for (int s = 0; s < kk; ++s)
    if (count[s] == 0) return;  // a seed with no pixel: the tracks do not describe this body
  cv::kmeans(km_points_, kk, km_labels_, cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 10, 1e-4), 1,
             cv::KMEANS_USE_INITIAL_LABELS, km_centers_);
  std::vector<double> part_area(kk, 0.0);
  for (int i = 0; i < np; ++i) {
    const float z = roi_depth_.at<float>(pix[i].y, pix[i].x);
    part_area[km_labels_.at<int>(i)] += px_area * (z / k.fx_px) * (z / k.fy_px);
  }
  for (int s = 0; s < kk; ++s)
    if (part_area[s] < 0.25 * cfg_.person_area_m2) return;
  // Cluster 0 keeps the component's part id, the others are new parts.
  std::vector<int> id(kk, part);
  for (int s = 1; s < kk; ++s) id[s] = parts++;
  for (int i = 0; i < np; ++i) roi_part_.at<int>(pix[i].y, pix[i].x) = id[km_labels_.at<int>(i)];
}

void MotionTrackerCore::extractBlobs(const cv::Matx33d& h_work, const cv::Mat& depth, const CameraIntrinsics& k,
                                     double altitude_m) {
  blobs_.clear();
  track_claimed_.assign(tracks_.size(), 0);
  // Grana's block-based algorithm: the same labels, statistics and centroids as the default
  // (Spaghetti) in OpenCV 4.6, about 3x faster with statistics (tested in motion_tracker_test).
  const int n = cv::connectedComponentsWithStats(fg_, labels_, stats_, centroids_, 8, CV_32S, cv::CCL_GRANA);
  const double work_area = static_cast<double>(fg_.rows) * fg_.cols;
  const double area_to_full = 1.0 / (scale_x_ * scale_y_);
  for (int i = 1; i < n; ++i) {
    const int* s = stats_.ptr<int>(i);
    const double area_work = s[cv::CC_STAT_AREA];
    if (area_work * area_to_full < cfg_.min_blob_area_px) continue;
    if (area_work > cfg_.max_blob_area_fraction * work_area) continue;
    const cv::Rect box(s[cv::CC_STAT_LEFT], s[cv::CC_STAT_TOP], s[cv::CC_STAT_WIDTH], s[cv::CC_STAT_HEIGHT]);
    Blob b;
    if (!measureBlob(i, box, h_work, depth, k, altitude_m, b)) {
      ++diag_.ghosts;
      continue;
    }
    if (cfg_.split_people && splitBlob(box, k, altitude_m)) continue;  // its parts are in blobs_
    b.box_px.x_px = box.x / scale_x_ - 0.5;
    b.box_px.y_px = box.y / scale_y_ - 0.5;
    b.box_px.width_px = box.width / scale_x_;
    b.box_px.height_px = box.height / scale_y_;
    b.area_px = area_work * area_to_full;
    b.touches_border = box.x <= 0 || box.y <= 0 || box.x + box.width >= fg_.cols || box.y + box.height >= fg_.rows;
    if (std::isfinite(altitude_m) && !std::isfinite(b.range_m) && cfg_.object_height_m > 0.0) {
      // Without depth: the same projection with an assumed object height.
      const double s = std::clamp((altitude_m - cfg_.object_height_m) / altitude_m, 0.3, 1.0);
      b.center_px.x() = k.cx_px + (b.center_px.x() - k.cx_px) * s;
      b.center_px.y() = k.cy_px + (b.center_px.y() - k.cy_px) * s;
    }
    blobs_.push_back(b);
  }
  diag_.blobs = static_cast<int>(blobs_.size());
}

void MotionTrackerCore::propagateTracks(const cv::Matx33d& h, double dt_s, double px_per_m) {
  const double accel = std::isfinite(px_per_m) ? cfg_.accel_sigma_mps2 * px_per_m : cfg_.accel_sigma_px_per_s2;
  const double q = accel * accel;
  const double dt2 = dt_s * dt_s;
  Eigen::Matrix2d q_block;
  q_block << dt2 * dt2 / 4.0, dt2 * dt_s / 2.0, dt2 * dt_s / 2.0, dt2;
  Eigen::Matrix4d qm = Eigen::Matrix4d::Zero();
  for (int axis = 0; axis < 2; ++axis) {
    qm(axis, axis) = q * q_block(0, 0);
    qm(axis, axis + 2) = q * q_block(0, 1);
    qm(axis + 2, axis) = q * q_block(1, 0);
    qm(axis + 2, axis + 2) = q * q_block(1, 1);
  }
  Eigen::Matrix4d f = Eigen::Matrix4d::Identity();
  f(0, 2) = dt_s;
  f(1, 3) = dt_s;
  for (KfTrack& t : tracks_) {
    // Ego-motion: carry the state into the current image with the homography and its Jacobian.
    const double u = t.x(0), v = t.x(1);
    const double w = h(2, 0) * u + h(2, 1) * v + h(2, 2);
    double u2 = (h(0, 0) * u + h(0, 1) * v + h(0, 2)) / w;
    double v2 = (h(1, 0) * u + h(1, 1) * v + h(1, 2)) / w;
    Eigen::Matrix2d j;
    j << (h(0, 0) - u2 * h(2, 0)) / w, (h(0, 1) - u2 * h(2, 1)) / w, (h(1, 0) - v2 * h(2, 0)) / w,
        (h(1, 1) - v2 * h(2, 1)) / w;
    if (lens_) {
      // h maps image pixels: carry the plane-pixel state plane -> image -> h -> plane, Jacobian by
      // central differences (d = 0.5 plane px).
      auto warp = [&](const Eigen::Vector2d& p) {
        const Vec2 q = planeToImage(p);
        const double wq = h(2, 0) * q.x + h(2, 1) * q.y + h(2, 2);
        return imageToPlane({(h(0, 0) * q.x + h(0, 1) * q.y + h(0, 2)) / wq, (h(1, 0) * q.x + h(1, 1) * q.y + h(1, 2)) / wq});
      };
      const Eigen::Vector2d p0(u, v), p2 = warp(p0);
      Eigen::Matrix2d jl;
      for (int axis = 0; axis < 2; ++axis) {
        Eigen::Vector2d e = Eigen::Vector2d::Zero();
        e(axis) = 0.5;
        jl.col(axis) = warp(p0 + e) - warp(p0 - e);
      }
      if (p2.allFinite() && jl.allFinite()) {
        u2 = p2.x();
        v2 = p2.y();
        j = jl;
      } else {
        u2 = u;
        v2 = v;
        j.setIdentity();
      }
    }
    Eigen::Matrix4d a = Eigen::Matrix4d::Zero();
    a.topLeftCorner<2, 2>() = j;
    a.bottomRightCorner<2, 2>() = j;
    t.x.head<2>() = Eigen::Vector2d(u2, v2);
    t.x.tail<2>() = j * t.x.tail<2>();
    t.p = a * t.p * a.transpose();
    const double box_scale = std::sqrt(std::abs(j.determinant()));
    t.width_px *= box_scale;
    t.height_px *= box_scale;
    // Constant velocity in the (compensated) image.
    t.x = f * t.x;
    t.p = f * t.p * f.transpose() + qm;
    t.matched_now = false;
    ++t.age_frames;
  }
}

void MotionTrackerCore::associateAndUpdate(double px_per_m) {
  const int nt = static_cast<int>(tracks_.size());
  const int nb = static_cast<int>(blobs_.size());
  const double r = cfg_.meas_sigma_px * cfg_.meas_sigma_px;
  std::vector<int> blob_to_track(nb, -1);
  const double v0 = std::isfinite(px_per_m) ? cfg_.init_velocity_sigma_mps * px_per_m
                                             : cfg_.init_velocity_sigma_px_per_s;
  if (nt > 0 && nb > 0) {
    cost_.assign(static_cast<size_t>(nt) * nb, kForbidden);
    for (int i = 0; i < nt; ++i) {
      Eigen::Matrix2d s = tracks_[i].p.topLeftCorner<2, 2>();
      s(0, 0) += r;
      s(1, 1) += r;
      const Eigen::Matrix2d s_inv = s.inverse();
      for (int k = 0; k < nb; ++k) {
        const Eigen::Vector2d y = blobs_[k].center_px - tracks_[i].x.head<2>();
        // With a lens each blob has its own noise shape (Blob::meas_cov).
        const double d2 = lens_ ? y.dot((tracks_[i].p.topLeftCorner<2, 2>() + r * blobs_[k].meas_cov).inverse() * y)
                                : y.dot(s_inv * y);
        if (d2 <= cfg_.gate_chi2) cost_[static_cast<size_t>(i) * nb + k] = d2;
      }
    }
    const std::vector<int> assignment = solveAssignment(cost_, nt, nb);
    for (int i = 0; i < nt; ++i) {
      const int k = assignment[i];
      if (k < 0 || cost_[static_cast<size_t>(i) * nb + k] >= kForbidden) continue;
      blob_to_track[k] = i;
      KfTrack& t = tracks_[i];
      const Blob& b = blobs_[k];
      // A blob cut by the image border, or one whose size jumps (a merge, a split, a ghost still
      // attached), has a biased centre: keep the track alive on it but trust it little.
      double rk = r;
      const double area_ratio = t.area_px > 0.0 ? b.area_px / t.area_px : 1.0;
      const bool unreliable =
          b.touches_border || area_ratio > cfg_.max_area_change || area_ratio < 1.0 / cfg_.max_area_change;
      // A confirmed track keeps its velocity through a biased stretch (it coasts on the inflated
      // measurement noise); a tentative one re-learns it from clean views only.
      const bool forget_velocity = !t.confirmed && (unreliable || t.had_unreliable);
      if (unreliable) rk *= cfg_.unreliable_noise_factor * cfg_.unreliable_noise_factor;
      t.had_unreliable = unreliable;
      if (forget_velocity) {
        // Do not learn a velocity from a biased centre; on the first clean view after a biased
        // stretch start the velocity afresh. A wide velocity prior also keeps the gate open for
        // the jump of the centre when a merged blob separates.
        t.p.block<2, 2>(2, 0).setZero();
        t.p.block<2, 2>(0, 2).setZero();
        t.p.block<2, 2>(2, 2) = Eigen::Matrix2d::Identity() * (v0 * v0);
      }
      Eigen::Matrix<double, 2, 4> hm = Eigen::Matrix<double, 2, 4>::Zero();
      hm(0, 0) = 1.0;
      hm(1, 1) = 1.0;
      Eigen::Matrix2d s = t.p.topLeftCorner<2, 2>();
      Eigen::Matrix2d rm = rk * Eigen::Matrix2d::Identity();
      if (lens_) {
        rm = rk * b.meas_cov;
        s += rm;
      } else {
        s(0, 0) += rk;
        s(1, 1) += rk;
      }
      const Eigen::Matrix<double, 4, 2> gain = t.p * hm.transpose() * s.inverse();
      t.x += gain * (b.center_px - t.x.head<2>());
      const Eigen::Matrix4d ikh = Eigen::Matrix4d::Identity() - gain * hm;
      t.p = ikh * t.p * ikh.transpose() + gain * rm * gain.transpose();
      t.area_px = t.area_px > 0.0 ? 0.9 * t.area_px + 0.1 * b.area_px : b.area_px;  // slow: a merge grows gradually
      t.width_px = 0.5 * t.width_px + 0.5 * blobs_[k].box_px.width_px;
      t.height_px = 0.5 * t.height_px + 0.5 * blobs_[k].box_px.height_px;
      t.last_box_px = blobs_[k].box_px;
      if (std::isfinite(b.range_m)) t.range_m = std::isfinite(t.range_m) ? 0.8 * t.range_m + 0.2 * b.range_m : b.range_m;
      t.matched_now = true;
      t.hits = unreliable ? 0 : t.hits + 1;  // confirmation needs consecutive clean views
      t.misses = 0;
    }
  }
  // Birth/death with hysteresis, confirmation only for objects that really move.
  const double min_speed = std::isfinite(px_per_m) ? cfg_.min_speed_mps * px_per_m : cfg_.min_speed_px_per_s;
  const double margin_x = 0.1 * width_px_, margin_y = 0.1 * height_px_;
  std::vector<KfTrack> kept;
  kept.reserve(tracks_.size() + blobs_.size());
  for (KfTrack& t : tracks_) {
    if (!t.matched_now) ++t.misses;
    Vec2 at{t.x(0), t.x(1)};
    if (lens_) at = planeToImage(t.x.head<2>());  // the border is in the image
    const bool outside = !(at.x >= -margin_x && at.y >= -margin_y && at.x <= width_px_ + margin_x &&
                           at.y <= height_px_ + margin_y);
    const int allowed = t.confirmed ? cfg_.max_misses : cfg_.tentative_max_misses;
    if (outside || t.misses > allowed) continue;
    if (!t.confirmed && t.hits >= cfg_.confirm_hits) {
      const double speed = t.x.tail<2>().norm();
      const double sigma = std::sqrt(std::max(t.p(2, 2), t.p(3, 3)));
      if (speed >= min_speed && speed > 2.0 * sigma) t.confirmed = true;
    }
    kept.push_back(std::move(t));
  }
  for (int k = 0; k < nb; ++k) {
    if (blob_to_track[k] >= 0) continue;
    KfTrack t;
    t.id = next_id_++;
    t.x << blobs_[k].center_px, 0.0, 0.0;
    t.p = Eigen::Vector4d(r, r, v0 * v0, v0 * v0).asDiagonal();
    if (lens_) t.p.topLeftCorner<2, 2>() = r * blobs_[k].meas_cov;
    t.width_px = blobs_[k].box_px.width_px;
    t.height_px = blobs_[k].box_px.height_px;
    t.last_box_px = blobs_[k].box_px;
    t.area_px = blobs_[k].area_px;
    t.range_m = blobs_[k].range_m;
    t.matched_now = true;
    t.hits = 1;
    t.age_frames = 1;
    kept.push_back(std::move(t));
  }
  tracks_.swap(kept);
}

void MotionTrackerCore::publish(const Frame& frame, double altitude_m, TrackList& tracks) const {
  const bool metric = std::isfinite(altitude_m);
  const CameraModel cam(frame.intrinsics);
  const double yaw = frame.vehicle.valid ? frame.vehicle.yaw_rad : 0.0;
  for (const KfTrack& t : tracks_) {
    if (!t.confirmed && !cfg_.publish_tentative) continue;
    Track out;
    out.id = t.id;
    out.center_px = {t.x(0), t.x(1)};
    out.velocity_px_per_s = {t.x(2), t.x(3)};
    if (lens_) {
      // Image pixels out (boxes, overlays); the state is in plane pixels.
      out.center_px = planeToImage(t.x.head<2>());
      Eigen::Matrix2d j;
      if (planeToImageJacobian(t.x.head<2>(), j)) {
        const Eigen::Vector2d vi = j * t.x.tail<2>();
        out.velocity_px_per_s = {vi.x(), vi.y()};
      } else {
        out.velocity_px_per_s = {kNaN, kNaN};
      }
    }
    if (t.matched_now) {
      out.box_px = t.last_box_px;
    } else {
      out.box_px = {out.center_px.x - 0.5 * t.width_px, out.center_px.y - 0.5 * t.height_px, t.width_px, t.height_px};
    }
    out.age_frames = t.age_frames;
    out.confirmed = t.confirmed;
    const double sigma_px = std::sqrt(std::max(t.p(2, 2), t.p(3, 3)));
    if (metric) {
      // The track lives on the ground plane (see extractBlobs): metres from H / f (Eq. 2), which
      // with a lens holds in plane pixels across the whole image.
      const double mx = altitude_m / frame.intrinsics.fx_px, my = altitude_m / frame.intrinsics.fy_px;
      out.center_ground_m = cam.pixelToGround(out.center_px, altitude_m, frame.vehicle);
      out.velocity_mps = CameraModel::cameraToGroundAxes({t.x(2) * mx, t.x(3) * my}, yaw);
      out.speed_mps = std::hypot(out.velocity_mps.x, out.velocity_mps.y);
      out.velocity_sigma_mps = sigma_px * std::max(mx, my);
      // The box is the image silhouette, seen at the object's own range.
      const double z = std::isfinite(t.range_m) ? t.range_m : altitude_m - cfg_.object_height_m;
      const double zx = z / frame.intrinsics.fx_px, zy = z / frame.intrinsics.fy_px;
      out.radius_m = 0.5 * std::max(out.box_px.width_px * zx, out.box_px.height_px * zy);
      if (lens_) {
        // The box's corners along their own rays, at the object's range.
        const BoxPx& b = out.box_px;
        double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
        for (const Vec2 c : {Vec2{b.x_px, b.y_px}, Vec2{b.x_px + b.width_px, b.y_px}, Vec2{b.x_px, b.y_px + b.height_px},
                             Vec2{b.x_px + b.width_px, b.y_px + b.height_px}}) {
          const Vec2 g = cam.pixelToCameraGround(c, z);
          x0 = std::min(x0, g.x), x1 = std::max(x1, g.x), y0 = std::min(y0, g.y), y1 = std::max(y1, g.y);
        }
        out.radius_m = 0.5 * std::max(x1 - x0, y1 - y0);  // NaN if a corner has no ray
      }
    } else {
      // Pixel mode: no height, so no metric claim.
      out.center_ground_m = {kNaN, kNaN};
      out.velocity_mps = {kNaN, kNaN};
      out.speed_mps = kNaN;
      out.velocity_sigma_mps = kNaN;
      out.radius_m = kNaN;
    }
    tracks.push_back(out);
  }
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
  prepareImage(frame);
  prepareLens(frame.intrinsics);
  lap(diag_.prepare_ms);
  const double px_per_m = std::isfinite(altitude_m) ? frame.intrinsics.fx_px / altitude_m : kNaN;

  if (!has_prev_) {
    resetBackground();
    cv::buildOpticalFlowPyramid(gray_, cur_pyr_, cv::Size(kLkWindow, kLkWindow), kLkLevels, true);
  } else {
    cv::Matx33d h_work;
    const bool registered = estimateEgoMotion(frame, altitude_m, h_work);
    lap(diag_.ego_motion_ms);
    if (registered) {
      last_h_work_ = h_work;
      const cv::Matx33d t = fullToWork(scale_x_, scale_y_);
      const cv::Matx33d h_full = t.inv() * h_work * t;
      diag_.homography_px = h_full;
      propagateTracks(h_full, dt_s, px_per_m);
      detectChanges(h_work);
      if (cfg_.drop_foreground_features) dropForegroundFeatures();
      lap(diag_.change_ms);
      const bool depth_ok = usableDepth(frame);
      extractBlobs(h_work, depth_ok ? frame.depth_m : cv::Mat(), frame.intrinsics, altitude_m);
      lap(diag_.blobs_ms);
      updateBackground();
      lap(diag_.background_ms);
      associateAndUpdate(px_per_m);
    } else {
      // Unknown ego-motion: no change detection this frame; tracks coast in place and age.
      propagateTracks(cv::Matx33d::eye(), dt_s, px_per_m);
      resetBackground();
      blobs_.clear();
      associateAndUpdate(px_per_m);
    }
  }
  std::swap(prev_pyr_, cur_pyr_);
  // Swap, not copy: the next frame writes into the old buffers (same size, no reallocation).
  std::swap(prev_gray_, gray_);
  std::swap(prev_bgr_, small_bgr_);
  has_prev_ = true;
  prev_time_s_ = frame.time_s;
  width_px_ = frame.image_bgr.cols;
  height_px_ = frame.image_bgr.rows;
  prev_vehicle_ = frame.vehicle;
  prev_altitude_m_ = altitude_m;
  prev_intrinsics_ = frame.intrinsics;
  publish(frame, altitude_m, tracks);
  lap(diag_.tracking_ms);
  return Status::ok();
}

}  // namespace safeland::motion
