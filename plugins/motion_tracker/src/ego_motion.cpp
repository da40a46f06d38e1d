#include "ego_motion.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include <safeland/camera_model.hpp>

namespace safeland::motion {

namespace {

constexpr int kLkWindow = 13;
constexpr int kLkLevels = 2;  // with the motion seed (state or last frame) residual motion is a few px

bool isFiniteMatrix(const cv::Matx33d& m) {
  for (int i = 0; i < 9; ++i)
    if (!std::isfinite(m.val[i])) return false;
  return true;
}

}  // namespace

void EgoMotion::configure(const TrackerConfig& config) {
  cfg_ = config;
  const int close_size = 2 * cfg_.close_radius_px + 1;
  fg_kernel_ = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(close_size, close_size));
}

void EgoMotion::reset() {
  prev_pts_.clear();
  prev_pyr_.clear();
  last_h_work_ = cv::Matx33d::eye();
}

void EgoMotion::start(const WorkImages& work) {
  cv::buildOpticalFlowPyramid(work.gray, cur_pyr_, cv::Size(kLkWindow, kLkWindow), kLkLevels, true);
}

void EgoMotion::endFrame(const Frame& frame, double altitude_m) {
  std::swap(prev_pyr_, cur_pyr_);
  prev_vehicle_ = frame.vehicle;
  prev_altitude_m_ = altitude_m;
  prev_intrinsics_ = frame.intrinsics;
}

bool EgoMotion::priorHomography(const Frame& frame, double altitude_m, const WorkImages& work, bool lens,
                                cv::Matx33d& h_work) const {
  if (!frame.vehicle.valid || !prev_vehicle_.valid) return false;
  if (!std::isfinite(altitude_m) || !(std::isfinite(prev_altitude_m_) && prev_altitude_m_ > 0.0)) return false;
  const CameraModel prev_cam(prev_intrinsics_);
  const CameraModel cur_cam(frame.intrinsics);
  const double w = frame.intrinsics.width_px - 1.0;
  const double h = frame.intrinsics.height_px - 1.0;
  Vec2 corners[4] = {{0, 0}, {w, 0}, {w, h}, {0, h}};
  if (lens) {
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
  const cv::Matx33d t = fullToWork(work.scale_x, work.scale_y);
  h_work = t * cv::Matx33d(hf) * t.inv();
  return isFiniteMatrix(h_work);
}

void EgoMotion::detectFeatures(const cv::Mat& prev_gray, const cv::Mat& prev_fg) {
  feature_mask_.create(prev_gray.size(), CV_8UC1);
  feature_mask_.setTo(255);
  if (!prev_fg.empty() && prev_fg.size() == prev_gray.size()) {
    // Do not seed ego-motion features on the moving objects of the previous frame.
    cv::dilate(prev_fg, fg_dilated_, fg_kernel_, cv::Point(-1, -1), 2);
    feature_mask_.setTo(0, fg_dilated_);
  }
  const double min_distance = std::max(5.0, prev_gray.cols / 50.0);
  if (prev_gray.cols >= 480) {
    // Corners from the half-resolution image: four times cheaper, and LK refines them anyway.
    cv::pyrDown(prev_gray, half_gray_);
    cv::resize(feature_mask_, half_mask_, half_gray_.size(), 0, 0, cv::INTER_NEAREST);
    cv::goodFeaturesToTrack(half_gray_, prev_pts_, cfg_.max_features, 0.01, 0.5 * min_distance, half_mask_, 3);
    for (cv::Point2f& p : prev_pts_) p = p * 2.0f + cv::Point2f(0.5f, 0.5f);
  } else {
    cv::goodFeaturesToTrack(prev_gray, prev_pts_, cfg_.max_features, 0.01, min_distance, feature_mask_, 3);
  }
}

bool EgoMotion::estimate(const Frame& frame, double altitude_m, const WorkImages& work, bool lens,
                         const cv::Mat& prev_fg, FrameDiagnostics& diag, cv::Matx33d& h_work) {
  const bool registered = registerImages(frame, altitude_m, work, lens, prev_fg, diag, h_work);
  if (registered) last_h_work_ = h_work;
  return registered;
}

bool EgoMotion::registerImages(const Frame& frame, double altitude_m, const WorkImages& work, bool lens,
                               const cv::Mat& prev_fg, FrameDiagnostics& diag, cv::Matx33d& h_work) {
  const cv::Mat& gray = work.gray;
  cv::Matx33d prior;
  const bool has_prior = priorHomography(frame, altitude_m, work, lens, prior);
  cv::buildOpticalFlowPyramid(gray, cur_pyr_, cv::Size(kLkWindow, kLkWindow), kLkLevels, true);
  if (cfg_.ego_motion == "off") {
    h_work = cv::Matx33d::eye();
    return true;
  }
  if (cfg_.ego_motion == "vehicle") {
    h_work = has_prior ? prior : cv::Matx33d::eye();
    diag.used_prior_only = has_prior;
    if (!has_prior) diag.note = "no vehicle state: assumed a static camera";
    return has_prior;
  }
  const cv::Matx33d seed = (has_prior && cfg_.use_vehicle_prior) ? prior : last_h_work_;
  if (static_cast<int>(prev_pts_.size()) < cfg_.max_features / 2) detectFeatures(work.prev_gray, prev_fg);
  diag.features = static_cast<int>(prev_pts_.size());
  bool ok = false;
  if (static_cast<int>(prev_pts_.size()) >= cfg_.min_inliers) {
    cv::perspectiveTransform(prev_pts_, cur_pts_, cv::Mat(seed));
    cv::calcOpticalFlowPyrLK(prev_pyr_, cur_pyr_, prev_pts_, cur_pts_, lk_status_, lk_err_,
                             cv::Size(kLkWindow, kLkWindow), kLkLevels,
                             cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.01),
                             cv::OPTFLOW_USE_INITIAL_FLOW);
    in_prev_.clear();
    in_cur_.clear();
    const float max_x = static_cast<float>(gray.cols - 1);
    const float max_y = static_cast<float>(gray.rows - 1);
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
      diag.inliers = inliers;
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
      cv::Vec3d c(gray.cols * 0.5, gray.rows * 0.5, 1.0);
      const cv::Vec3d a = h_work * c;
      const cv::Vec3d b = prior * c;
      const double d = std::hypot(a[0] / a[2] - b[0] / b[2], a[1] / a[2] - b[1] / b[2]);
      if (d > cfg_.max_prior_disagreement_px) diag.note = "vehicle-state motion disagrees with the image";
    }
    diag.registered = true;
    return true;
  }
  prev_pts_.clear();
  if (has_prior) {
    h_work = prior;
    diag.used_prior_only = true;
    diag.note = "image registration failed: used the vehicle-state motion";
    return true;
  }
  diag.note = "image registration failed and no vehicle state: background restarted";
  return false;
}

void EgoMotion::dropForegroundFeatures(const cv::Mat& fg) {
  // The kept inliers are next frame's features. A corner on a walker moves less than the RANSAC
  // threshold per frame (1.4 m/s at 20 m is 0.4 working px), so it passes as ground and pulls the
  // fit towards the walker's own motion, which the compensation then partly removes from its track.
  // Drop the corners on (or within 2 px of) this frame's foreground.
  size_t kept = 0;
  for (const cv::Point2f& p : prev_pts_) {
    const int x = static_cast<int>(std::lround(p.x)), y = static_cast<int>(std::lround(p.y));
    bool on_fg = false;
    for (int yy = std::max(0, y - 2); yy <= std::min(fg.rows - 1, y + 2) && !on_fg; ++yy) {
      const unsigned char* m = fg.ptr<unsigned char>(yy);
      for (int xx = std::max(0, x - 2); xx <= std::min(fg.cols - 1, x + 2); ++xx)
        if (m[xx]) {
          on_fg = true;
          break;
        }
    }
    if (!on_fg) prev_pts_[kept++] = p;
  }
  prev_pts_.resize(kept);
}

}  // namespace safeland::motion
