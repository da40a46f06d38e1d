#pragma once
/// Moving-object tracker: ego-motion compensated change detection plus constant-velocity Kalman
/// tracks with Hungarian assignment. Plain C++ (no plugin glue) so that tests, the benchmark and the
/// evaluation tool can drive it directly; the plugin wraps it as safeland.tracker.motion.
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/status.hpp>
#include <safeland/types.hpp>

namespace safeland::motion {

/// Every tunable of the tracker. Defaults are the plugin's defaults (see README.md).
struct TrackerConfig {
  // Working resolution.
  int work_width_px = 640;      ///< images wider than this are downscaled to it
  double blur_sigma_px = 1.0;   ///< Gaussian pre-blur at working resolution (0 = none)
  // Ego-motion compensation.
  std::string ego_motion = "features";     ///< features | vehicle | off
  std::string motion_model = "similarity"; ///< homography | similarity
  bool use_vehicle_prior = true;           ///< seed feature tracking with the vehicle-state motion
  int max_features = 200;
  int min_inliers = 25;
  double ransac_threshold_px = 1.0;        ///< at working resolution
  double max_prior_disagreement_px = 20.0; ///< working px; beyond it the prior is ignored
  bool drop_foreground_features = true;    ///< corners on moving objects are not kept for the next registration
  // Change detection.
  double diff_threshold = 18.0;     ///< grey levels
  double gradient_weight = 0.6;     ///< extra threshold per grey level of local gradient
  double bg_learning_rate = 0.05;   ///< per frame, background pixels
  double fg_learning_rate = 0.0;    ///< per frame, foreground pixels (0: objects never leak into the background)
  int open_radius_px = 1;           ///< working px
  int close_radius_px = 2;          ///< working px
  double min_blob_area_px = 40.0;   ///< full-resolution px
  double max_blob_area_fraction = 0.2;
  double ghost_motion_fraction = 0.01;  ///< blobs with less frame-to-frame change are ghosts (0 = off)
  // Tracking.
  double meas_sigma_px = 1.5;             ///< full-resolution px
  double accel_sigma_mps2 = 0.5;          ///< metric mode process noise
  double accel_sigma_px_per_s2 = 30.0;    ///< pixel mode process noise
  double init_velocity_sigma_mps = 8.0;   ///< metric mode
  double init_velocity_sigma_px_per_s = 200.0;  ///< pixel mode
  double gate_chi2 = 16.0;
  double max_area_change = 1.25;          ///< blob/track area ratio beyond which a blob is unreliable
  double unreliable_noise_factor = 5.0;   ///< measurement sigma multiplier for unreliable blobs
  int confirm_hits = 5;
  int max_misses = 10;
  int tentative_max_misses = 2;
  double min_speed_mps = 0.3;
  double min_speed_px_per_s = 5.0;
  double max_gap_s = 1.0;
  bool use_depth = true;          ///< object range from the depth image when the frame has one
  double top_band_m = 0.3;        ///< with depth: pixels this close to an object's nearest part are its top
  double object_height_m = 0.0;   ///< without depth: height of the tracked surface above ground
  // Crowds (issue 18): split blobs that hold several people.
  bool split_people = true;         ///< with depth: one part per upper body (see splitBlob)
  double split_min_height_m = 1.2;  ///< upper body: blob pixels this high above the ground
  double person_area_m2 = 0.2;      ///< one person's upper body seen from above; parts need a quarter of it
  /// With split_people: also split one upper body that holds several people (heads touching), by
  /// k-means on its pixels' ground points, seeded by the predictions of the tracks inside it or,
  /// without two of them, by its length measured in person diameters (see splitBlob).
  bool split_touching = true;
  int split_max_people = 2;         ///< split_touching without tracks: at most this many people per upper body
  std::string altitude_mode = "required";  ///< required | optional
  bool publish_tentative = false;
};

/// One change-detection blob, full-resolution pixels. With a lens (CameraIntrinsics::distortion)
/// center_px is in plane pixels (see MotionTrackerCore); box_px is always in image pixels.
struct Blob {
  Eigen::Vector2d center_px;
  BoxPx box_px;
  double area_px = 0.0;
  bool touches_border = false;  ///< cut by the image border: its centre is biased
  /// 1 / mean(1/depth) over the object's top; NaN = no depth. When finite, center_px is the
  /// ground-plane projection of that top.
  double range_m = std::numeric_limits<double>::quiet_NaN();
  /// Shape of the centre's noise in plane pixels per meas_sigma_px^2: identity for a pinhole, J J^T
  /// with a lens (J = d plane px / d image px at the blob: off axis one image pixel spans more ground).
  Eigen::Matrix2d meas_cov = Eigen::Matrix2d::Identity();
  bool split = false;  ///< a part of a connected blob that held several upper bodies (split_people)
};

/// Per-frame diagnostics for tests and tools.
struct FrameDiagnostics {
  bool registered = false;         ///< ego-motion estimated from image features this frame
  bool used_prior_only = false;    ///< fell back to the vehicle-state motion
  int features = 0;
  int inliers = 0;
  cv::Matx33d homography_px = cv::Matx33d::eye();  ///< previous -> current, full-resolution px
  int blobs = 0;
  int ghosts = 0;  ///< blobs without frame-to-frame change, absorbed into the background
  int split_blobs = 0;  ///< blobs split into one part per upper body (split_people)
  bool metric = false;
  std::string note;
  // Thread CPU time of the parts of this frame.
  double prepare_ms = 0.0, ego_motion_ms = 0.0, change_ms = 0.0, blobs_ms = 0.0, background_ms = 0.0, tracking_ms = 0.0;
};

/// Tracks live in image pixels for a pinhole camera. With a lens they live in *plane pixels*: the
/// pixels of the pinhole with the same fx, fy, cx, cy (p = c + f * ray(image pixel), through
/// CameraModel), in which flat ground is a similarity of the ground plane, so constant ground
/// velocity is constant velocity and H / f converts it to metres everywhere in the image, not only
/// at the centre. Change detection and ego-motion stay in image pixels.
class MotionTrackerCore {
 public:
  MotionTrackerCore() = default;
  /// Checks and stores the configuration; returns an error naming a bad combination.
  Status configure(const TrackerConfig& config);
  /// Process one frame; `tracks` receives the published tracks.
  Status process(const Frame& frame, TrackList& tracks);
  /// Forget everything (tracks, background, ids).
  void reset();

  const FrameDiagnostics& diagnostics() const { return diag_; }
  const std::vector<Blob>& blobs() const { return blobs_; }
  /// Foreground mask of the last frame at working resolution (CV_8UC1).
  const cv::Mat& foregroundMask() const { return fg_; }

 private:
  struct KfTrack {
    int id = 0;
    Eigen::Vector4d x = Eigen::Vector4d::Zero();  ///< u, v, du/dt, dv/dt (full-res px, px/s)
    Eigen::Matrix4d p = Eigen::Matrix4d::Identity();
    double width_px = 0.0;
    double height_px = 0.0;
    double area_px = 0.0;  ///< smoothed blob area
    double range_m = std::numeric_limits<double>::quiet_NaN();  ///< smoothed camera distance to the object surface
    BoxPx last_box_px;
    bool matched_now = false;
    bool had_unreliable = false;  ///< the last matched blobs were cut by the border or changed size
    int hits = 0;
    int misses = 0;
    int age_frames = 0;
    bool confirmed = false;
  };

  void resetState();
  Status validate(const Frame& frame, double& altitude_m);
  /// use_depth is on and the frame has a CV_32FC1 depth image of the image's size.
  bool usableDepth(const Frame& frame) const;
  void prepareImage(const Frame& frame);
  double groundDepthM(const cv::Mat& depth);
  bool priorHomography(const Frame& frame, double altitude_m, cv::Matx33d& h_work) const;
  bool estimateEgoMotion(const Frame& frame, double altitude_m, cv::Matx33d& h_work);
  void detectFeatures();
  void detectChanges(const cv::Matx33d& h_work);
  void updateBackground();
  void dropForegroundFeatures();
  void resetBackground();
  void extractBlobs(const cv::Matx33d& h_work, const cv::Mat& depth, const CameraIntrinsics& k, double altitude_m);
  bool measureBlob(int label, const cv::Rect& box, const cv::Matx33d& h_work, const cv::Mat& depth,
                   const CameraIntrinsics& k, double altitude_m, Blob& blob);
  /// Smoothed depth of the working pixels of roi into roi_depth_ (roi_depth_ok_).
  void prepareRoiDepth(const cv::Rect& roi, const cv::Mat& depth, double altitude_m);
  /// Centre (and with depth the top's ground point) of the pixels roi_mask_ of roi; `exclude`
  /// (optional) are pixels of other parts the boundary band must not reach.
  void measureRegion(const cv::Rect& roi, const cv::Mat& exclude, const Eigen::Vector2d& fallback_work,
                     const CameraIntrinsics& k, double altitude_m, Blob& blob);
  /// After measureBlob of the same blob: split it into one part per upper body, appended to
  /// blobs_; false (nothing appended) when it holds fewer than two.
  bool splitBlob(const cv::Rect& box, const CameraIntrinsics& k, double altitude_m);
  /// split_touching: cuts upper-body component `label` of roi_labels_ (its pixels are part `part`
  /// in roi_part_) into several people when its shape or the tracks inside it say so; new parts
  /// get the ids parts, parts + 1, ... (parts is advanced).
  void splitTouching(const cv::Rect& roi, int label, int part, int& parts, const CameraIntrinsics& k, double altitude_m);
  void propagateTracks(const cv::Matx33d& h_full, double dt_s, double px_per_m);
  void associateAndUpdate(double px_per_m);
  void publish(const Frame& frame, double altitude_m, TrackList& tracks) const;
  /// Lens handling: (re)computes the plane-pixel maps when the camera changes; lens_ = distorted.
  void prepareLens(const CameraIntrinsics& k);
  Eigen::Vector2d imageToPlane(const Vec2& image_px) const;
  Vec2 planeToImage(const Eigen::Vector2d& plane_px) const;
  /// d image px / d plane px at a plane point (central differences); false where it has no image.
  bool planeToImageJacobian(const Eigen::Vector2d& plane_px, Eigen::Matrix2d& j) const;

  TrackerConfig cfg_;
  bool configured_ = false;

  // Run state.
  bool has_prev_ = false;
  double prev_time_s_ = 0.0;
  int width_px_ = 0;
  int height_px_ = 0;
  double scale_x_ = 1.0;  ///< working px per full-res px
  double scale_y_ = 1.0;
  cv::Matx33d last_h_work_ = cv::Matx33d::eye();  ///< previous ego-motion, the prior when no state
  VehicleState prev_vehicle_;
  double prev_altitude_m_ = 0.0;
  CameraIntrinsics prev_intrinsics_;
  bool lens_ = false;
  CameraIntrinsics lens_k_;  ///< camera of plane_x_, plane_y_
  CameraModel lens_cam_;
  cv::Mat plane_x_, plane_y_;  ///< CV_32FC1, working resolution: plane px (full-res) of each working pixel; NaN = no ray
  int next_id_ = 1;
  std::vector<KfTrack> tracks_;
  std::vector<Blob> blobs_;
  FrameDiagnostics diag_;

  // Reused buffers (working resolution).
  cv::Mat bgr_in_, small_bgr_, prev_bgr_, gray_, prev_gray_, half_gray_, half_mask_, roi_f_;
  cv::Mat roi_prev_, roi_diff_, roi_mask_, roi_band_, roi_depth_;
  bool roi_depth_ok_ = false;
  cv::Mat roi_high_, roi_labels_, roi_blob_, roi_assign_, roi_exclude_, roi_part_;
  std::vector<cv::Point> split_pixels_;     // splitTouching: the upper body's pixels (roi) ...
  std::vector<cv::Point2f> split_ground_m_; // ... and their ground points (m)
  cv::Mat km_points_, km_labels_, km_centers_;  ///< split_touching: one upper body's ground points (m)
  std::vector<char> track_claimed_;  ///< split_touching: the track already seeded a split this frame
  std::vector<cv::Mat> prev_pyr_, cur_pyr_;
  cv::Mat bg_, bg_warped_, diff_, grad_, fg_, fg_tmp_;  // bg_: CV_32FC3 in current-image coordinates
  cv::Mat labels_, stats_, centroids_;
  cv::Mat feature_mask_;
  cv::Mat open_kernel_, close_kernel_;
  std::vector<cv::Point2f> prev_pts_, cur_pts_, pred_pts_, in_prev_, in_cur_;
  std::vector<unsigned char> lk_status_;
  std::vector<float> lk_err_;
  std::vector<unsigned char> inlier_mask_;
  std::vector<double> cost_;
  std::vector<float> depth_samples_;
};

}  // namespace safeland::motion
