#pragma once
/// The tracker's configuration, blobs and per-frame diagnostics: shared by MotionTrackerCore and the
/// parts it is made of (ego_motion, change_detection, blob_measurement, association).
#include <limits>
#include <string>

#include <Eigen/Core>
#include <opencv2/core.hpp>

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
  double unreliable_noise_factor = 5.0;   ///< measurement sigma multiplier for biased blob axes (border cut, size jump)
  int area_settle_frames = 3;             ///< a blob that shrank below area / max_area_change and kept its size this many frames resets the track's area (0 = off)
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
  /// Cut by the image's left or right border (cut_x) or its top or bottom border (cut_y): the centre
  /// is biased along that axis only (a walker along the bottom edge, its shadow beyond it, still
  /// gives its x exactly).
  bool cut_x = false, cut_y = false;
  bool touchesBorder() const { return cut_x || cut_y; }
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

}  // namespace safeland::motion
