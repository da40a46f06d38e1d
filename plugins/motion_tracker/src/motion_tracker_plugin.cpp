/// safeland.tracker.motion: the plugin glue around MotionTrackerCore (parameters <-> TrackerConfig).
#include <safeland/plugin.hpp>

#include "motion_tracker_core.hpp"

namespace safeland::plugins {

namespace {

using safeland::ParamSpec;

class MotionTracker final : public TrackerStage {
 public:
  static StageDescriptor describe() {
    const motion::TrackerConfig d;
    return StageDescriptor::forKind(
        StageKind::kTracker, "safeland.tracker.motion",
        "moving objects by ego-motion compensated change detection; constant-velocity Kalman tracks, metric velocity",
        {
            ParamSpec::integer("work_width_px", d.work_width_px, "px", "images wider than this are downscaled to it for processing").range(32, 4096),
            ParamSpec::real("blur_sigma_px", d.blur_sigma_px, "px", "Gaussian pre-blur at working resolution (0 = none)").range(0, 5),
            ParamSpec::text("ego_motion", d.ego_motion, "features: register frames from image features (vehicle state as the seed); vehicle: vehicle state only; off: static camera").oneOf({"features", "vehicle", "off"}),
            ParamSpec::text("motion_model", d.motion_model, "image-to-image model of the ground motion").oneOf({"homography", "similarity"}),
            ParamSpec::boolean("use_vehicle_prior", d.use_vehicle_prior, "seed feature tracking with the motion predicted from vehicle velocity, yaw and altitude"),
            ParamSpec::integer("max_features", d.max_features, "", "corners tracked for ego-motion").range(10, 5000),
            ParamSpec::integer("min_inliers", d.min_inliers, "", "RANSAC inliers needed to accept the registration").range(4, 5000),
            ParamSpec::real("ransac_threshold_px", d.ransac_threshold_px, "px", "RANSAC reprojection threshold at working resolution").range(0.1, 20),
            ParamSpec::real("max_prior_disagreement_px", d.max_prior_disagreement_px, "px", "image vs vehicle-state motion difference that is reported (working px)").range(0, 1000),
            ParamSpec::boolean("drop_foreground_features", d.drop_foreground_features, "drop ego-motion corners that lie on this frame's moving objects (a slow walker's corners pass the RANSAC test and bias the registration towards its motion; false = safeland 0.5 behaviour)"),
            ParamSpec::real("diff_threshold", d.diff_threshold, "grey levels", "change threshold against the compensated background").range(1, 255),
            ParamSpec::real("gradient_weight", d.gradient_weight, "", "threshold increase per grey level of local gradient (absorbs sub-pixel misregistration)").range(0, 10),
            ParamSpec::real("bg_learning_rate", d.bg_learning_rate, "1/frame", "background update rate on background pixels").range(0.001, 1),
            ParamSpec::real("fg_learning_rate", d.fg_learning_rate, "1/frame", "background update rate on foreground pixels (0: moving objects never leak into the background; ghosts are removed by the blob motion test)").range(0, 1),
            ParamSpec::integer("open_radius_px", d.open_radius_px, "px", "morphological opening radius (working px, 0 = none)").range(0, 10),
            ParamSpec::integer("close_radius_px", d.close_radius_px, "px", "morphological closing radius (working px, 0 = none)").range(0, 20),
            ParamSpec::real("min_blob_area_px", d.min_blob_area_px, "px^2", "smallest blob, full-resolution pixels").range(1, 1e6),
            ParamSpec::real("max_blob_area_fraction", d.max_blob_area_fraction, "", "blobs larger than this share of the image are ignored").range(0.001, 1),
            ParamSpec::real("ghost_motion_fraction", d.ghost_motion_fraction, "", "a blob with less frame-to-frame change than this share of its pixels is a ghost or a stopped object and is absorbed into the background (0 = off)").range(0, 1),
            ParamSpec::real("meas_sigma_px", d.meas_sigma_px, "px", "blob centre noise, full-resolution pixels").range(0.01, 100),
            ParamSpec::real("accel_sigma_mps2", d.accel_sigma_mps2, "m/s^2", "Kalman process noise (white acceleration), metric mode").range(0.001, 50),
            ParamSpec::real("accel_sigma_px_per_s2", d.accel_sigma_px_per_s2, "px/s^2", "Kalman process noise, pixel mode").range(0.01, 1e5),
            ParamSpec::real("init_velocity_sigma_mps", d.init_velocity_sigma_mps, "m/s", "velocity uncertainty of a new track, metric mode").range(0.01, 100),
            ParamSpec::real("init_velocity_sigma_px_per_s", d.init_velocity_sigma_px_per_s, "px/s", "velocity uncertainty of a new track, pixel mode").range(0.1, 1e5),
            ParamSpec::real("gate_chi2", d.gate_chi2, "", "Mahalanobis gate (squared) for track-blob pairs").range(1, 1000),
            ParamSpec::real("max_area_change", d.max_area_change, "", "blob area / track area ratio beyond which a blob is an unreliable measurement (merge, split, ghost)").range(1.01, 100),
            ParamSpec::real("unreliable_noise_factor", d.unreliable_noise_factor, "", "measurement sigma multiplier for unreliable blobs (cut by the border or changing size)").range(1, 1000),
            ParamSpec::integer("confirm_hits", d.confirm_hits, "frames", "hits before a moving track is confirmed").range(1, 1000),
            ParamSpec::integer("max_misses", d.max_misses, "frames", "consecutive misses before a confirmed track is deleted").range(0, 1000),
            ParamSpec::integer("tentative_max_misses", d.tentative_max_misses, "frames", "consecutive misses before a tentative track is deleted").range(0, 1000),
            ParamSpec::real("min_speed_mps", d.min_speed_mps, "m/s", "a track is confirmed only above this speed (metric mode)").range(0, 100),
            ParamSpec::real("min_speed_px_per_s", d.min_speed_px_per_s, "px/s", "same in pixel mode").range(0, 1e5),
            ParamSpec::real("max_gap_s", d.max_gap_s, "s", "a longer gap between frames restarts the tracker").range(0.001, 1e6),
            ParamSpec::boolean("use_depth", d.use_depth, "when the frame has depth: each object is placed on the ground plane from the depth of its top, and the ground height is the median depth (corrects the perspective and parallax of people and vehicles standing above the ground)"),
            ParamSpec::real("top_band_m", d.top_band_m, "m", "with depth: an object's position is that of its top, the pixels within this distance of its nearest part (side walls and shadows excluded)").range(0.05, 5),
            ParamSpec::real("object_height_m", d.object_height_m, "m", "without depth: height above ground of the tracked surface (0 = flat-ground Eq. 2)").range(0, 10),
            ParamSpec::text("altitude_mode", d.altitude_mode, "required: unknown altitude is invalid input; optional: pixel-only tracks (metres NaN) without altitude").oneOf({"required", "optional"}),
            ParamSpec::boolean("publish_tentative", d.publish_tentative, "also output unconfirmed tracks (confirmed = false)"),
        });
  }

  Status configure(const Params& p) override {
    motion::TrackerConfig c;
    c.work_width_px = static_cast<int>(p.getInt("work_width_px"));
    c.blur_sigma_px = p.getDouble("blur_sigma_px");
    c.ego_motion = p.getString("ego_motion");
    c.motion_model = p.getString("motion_model");
    c.use_vehicle_prior = p.getBool("use_vehicle_prior");
    c.max_features = static_cast<int>(p.getInt("max_features"));
    c.min_inliers = static_cast<int>(p.getInt("min_inliers"));
    c.ransac_threshold_px = p.getDouble("ransac_threshold_px");
    c.max_prior_disagreement_px = p.getDouble("max_prior_disagreement_px");
    c.drop_foreground_features = p.getBool("drop_foreground_features");
    c.diff_threshold = p.getDouble("diff_threshold");
    c.gradient_weight = p.getDouble("gradient_weight");
    c.bg_learning_rate = p.getDouble("bg_learning_rate");
    c.fg_learning_rate = p.getDouble("fg_learning_rate");
    c.open_radius_px = static_cast<int>(p.getInt("open_radius_px"));
    c.close_radius_px = static_cast<int>(p.getInt("close_radius_px"));
    c.min_blob_area_px = p.getDouble("min_blob_area_px");
    c.max_blob_area_fraction = p.getDouble("max_blob_area_fraction");
    c.ghost_motion_fraction = p.getDouble("ghost_motion_fraction");
    c.meas_sigma_px = p.getDouble("meas_sigma_px");
    c.max_area_change = p.getDouble("max_area_change");
    c.unreliable_noise_factor = p.getDouble("unreliable_noise_factor");
    c.accel_sigma_mps2 = p.getDouble("accel_sigma_mps2");
    c.accel_sigma_px_per_s2 = p.getDouble("accel_sigma_px_per_s2");
    c.init_velocity_sigma_mps = p.getDouble("init_velocity_sigma_mps");
    c.init_velocity_sigma_px_per_s = p.getDouble("init_velocity_sigma_px_per_s");
    c.gate_chi2 = p.getDouble("gate_chi2");
    c.confirm_hits = static_cast<int>(p.getInt("confirm_hits"));
    c.max_misses = static_cast<int>(p.getInt("max_misses"));
    c.tentative_max_misses = static_cast<int>(p.getInt("tentative_max_misses"));
    c.min_speed_mps = p.getDouble("min_speed_mps");
    c.min_speed_px_per_s = p.getDouble("min_speed_px_per_s");
    c.max_gap_s = p.getDouble("max_gap_s");
    c.use_depth = p.getBool("use_depth");
    c.top_band_m = p.getDouble("top_band_m");
    c.object_height_m = p.getDouble("object_height_m");
    c.altitude_mode = p.getString("altitude_mode");
    c.publish_tentative = p.getBool("publish_tentative");
    return core_.configure(c);
  }

  void reset() override { core_.reset(); }

  Status track(const Frame& frame, TrackList& tracks) override { return core_.process(frame, tracks); }

 private:
  motion::MotionTrackerCore core_;
};

}  // namespace

}  // namespace safeland::plugins

SAFELAND_PLUGIN(safeland::plugins::MotionTracker)
