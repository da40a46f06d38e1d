/// safeland.tracker.motion: the plugin glue around MotionTrackerCore (parameters <-> TrackerConfig).
#include <safeland/plugin.hpp>

#include "motion_tracker_core.hpp"

namespace safeland::plugins {

namespace {

/// The parameters, one line each, bound to TrackerConfig (defaults: its initial values).
const ParamTable<motion::TrackerConfig>& motionTrackerParams() {
  using C = motion::TrackerConfig;
  static const ParamTable<C> table = [] {
    ParamTable<C> t;
    t.add(&C::work_width_px, "work_width_px", "px", "images wider than this are downscaled to it for processing").range(32, 4096);
    t.add(&C::blur_sigma_px, "blur_sigma_px", "px", "Gaussian pre-blur at working resolution (0 = none)").range(0, 5);
    t.add(&C::ego_motion, "ego_motion", "", "features: register frames from image features (vehicle state as the seed); vehicle: vehicle state only; off: static camera").oneOf({"features", "vehicle", "off"});
    t.add(&C::motion_model, "motion_model", "", "image-to-image model of the ground motion").oneOf({"homography", "similarity"});
    t.add(&C::use_vehicle_prior, "use_vehicle_prior", "", "seed feature tracking with the motion predicted from vehicle velocity, yaw and altitude");
    t.add(&C::max_features, "max_features", "", "corners tracked for ego-motion").range(10, 5000);
    t.add(&C::min_inliers, "min_inliers", "", "RANSAC inliers needed to accept the registration").range(4, 5000);
    t.add(&C::ransac_threshold_px, "ransac_threshold_px", "px", "RANSAC reprojection threshold at working resolution").range(0.1, 20);
    t.add(&C::max_prior_disagreement_px, "max_prior_disagreement_px", "px", "image vs vehicle-state motion difference that is reported (working px)").range(0, 1000);
    t.add(&C::drop_foreground_features, "drop_foreground_features", "", "drop ego-motion corners that lie on this frame's moving objects (a slow walker's corners pass the RANSAC test and bias the registration towards its motion; false = safeland 0.5 behaviour)");
    t.add(&C::diff_threshold, "diff_threshold", "grey levels", "change threshold against the compensated background").range(1, 255);
    t.add(&C::gradient_weight, "gradient_weight", "", "threshold increase per grey level of local gradient (absorbs sub-pixel misregistration)").range(0, 10);
    t.add(&C::bg_learning_rate, "bg_learning_rate", "1/frame", "background update rate on background pixels").range(0.001, 1);
    t.add(&C::fg_learning_rate, "fg_learning_rate", "1/frame", "background update rate on foreground pixels (0: moving objects never leak into the background; ghosts are removed by the blob motion test)").range(0, 1);
    t.add(&C::open_radius_px, "open_radius_px", "px", "morphological opening radius (working px, 0 = none)").range(0, 10);
    t.add(&C::close_radius_px, "close_radius_px", "px", "morphological closing radius (working px, 0 = none)").range(0, 20);
    t.add(&C::min_blob_area_px, "min_blob_area_px", "px^2", "smallest blob, full-resolution pixels").range(1, 1e6);
    t.add(&C::max_blob_area_fraction, "max_blob_area_fraction", "", "blobs larger than this share of the image are ignored").range(0.001, 1);
    t.add(&C::ghost_motion_fraction, "ghost_motion_fraction", "", "a blob with less frame-to-frame change than this share of its pixels is a ghost or a stopped object and is absorbed into the background (0 = off)").range(0, 1);
    t.add(&C::meas_sigma_px, "meas_sigma_px", "px", "blob centre noise, full-resolution pixels").range(0.01, 100);
    t.add(&C::accel_sigma_mps2, "accel_sigma_mps2", "m/s^2", "Kalman process noise (white acceleration), metric mode").range(0.001, 50);
    t.add(&C::accel_sigma_px_per_s2, "accel_sigma_px_per_s2", "px/s^2", "Kalman process noise, pixel mode").range(0.01, 1e5);
    t.add(&C::init_velocity_sigma_mps, "init_velocity_sigma_mps", "m/s", "velocity uncertainty of a new track, metric mode").range(0.01, 100);
    t.add(&C::init_velocity_sigma_px_per_s, "init_velocity_sigma_px_per_s", "px/s", "velocity uncertainty of a new track, pixel mode").range(0.1, 1e5);
    t.add(&C::gate_chi2, "gate_chi2", "", "Mahalanobis gate (squared) for track-blob pairs").range(1, 1000);
    t.add(&C::max_area_change, "max_area_change", "", "blob area / track area ratio beyond which a blob is an unreliable measurement (merge, split, ghost)").range(1.01, 100);
    t.add(&C::unreliable_noise_factor, "unreliable_noise_factor", "", "measurement sigma multiplier for biased blob axes (the cut axis of a blob cut by the border; both axes of a blob changing size)").range(1, 1000);
    t.add(&C::area_settle_frames, "area_settle_frames", "frames", "a blob smaller than its track's smoothed area / max_area_change that kept its size (within 10 % of the first of them) this many frames in a row is the object alone: the track takes its area (0 = off)").range(0, 1000);
    t.add(&C::confirm_hits, "confirm_hits", "frames", "hits before a moving track is confirmed").range(1, 1000);
    t.add(&C::max_misses, "max_misses", "frames", "consecutive misses before a confirmed track is deleted").range(0, 1000);
    t.add(&C::tentative_max_misses, "tentative_max_misses", "frames", "consecutive misses before a tentative track is deleted").range(0, 1000);
    t.add(&C::min_speed_mps, "min_speed_mps", "m/s", "a track is confirmed only above this speed (metric mode)").range(0, 100);
    t.add(&C::min_speed_px_per_s, "min_speed_px_per_s", "px/s", "same in pixel mode").range(0, 1e5);
    t.add(&C::max_gap_s, "max_gap_s", "s", "a longer gap between frames restarts the tracker").range(0.001, 1e6);
    t.add(&C::use_depth, "use_depth", "", "when the frame has depth: each object is placed on the ground plane from the depth of its top, and the ground height is the median depth (corrects the perspective and parallax of people and vehicles standing above the ground)");
    t.add(&C::top_band_m, "top_band_m", "m", "with depth: an object's position is that of its top, the pixels within this distance of its nearest part (side walls and shadows excluded)").range(0.05, 5);
    t.add(&C::object_height_m, "object_height_m", "m", "without depth: height above ground of the tracked surface (0 = flat-ground Eq. 2)").range(0, 10);
    t.add(&C::split_people, "split_people", "", "with depth: split a blob that holds several upper bodies (pixels above split_min_height_m) into one part per body, so that people walking together get a track each; a vehicle roof is one part");
    t.add(&C::split_min_height_m, "split_min_height_m", "m", "split_people: height above the ground of the pixels that form an upper body").range(0.3, 3);
    t.add(&C::person_area_m2, "person_area_m2", "m^2", "split_people: area of one person's upper body seen from above; a part needs a quarter of it").range(0.01, 2);
    t.add(&C::split_touching, "split_touching", "", "split_people: also cut one upper body that holds several people (heads touching, about 0.6 m apart or closer) by k-means on its ground points, seeded by the predictions of the tracks on it, or without two such tracks by its length in person diameters; false = the behaviour before this option");
    t.add(&C::split_max_people, "split_max_people", "", "split_touching without tracks: most people one upper body is cut into by its size (a cyclist's 1.8 m top measures about 3.6 person diameters)").range(2, 8);
    t.add(&C::altitude_mode, "altitude_mode", "", "required: unknown altitude is invalid input; optional: pixel-only tracks (metres NaN) without altitude").oneOf({"required", "optional"});
    t.add(&C::publish_tentative, "publish_tentative", "", "also output unconfirmed tracks (confirmed = false)");
    return t;
  }();
  return table;
}

class MotionTracker final : public TrackerStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        StageKind::kTracker, "safeland.tracker.motion",
        "moving objects by ego-motion compensated change detection; constant-velocity Kalman tracks, metric velocity",
        motionTrackerParams().specs());
  }

  Status configure(const Params& p) override { return core_.configure(motionTrackerParams().read(p)); }

  void reset() override { core_.reset(); }

  Status track(const Frame& frame, TrackList& tracks) override { return core_.process(frame, tracks); }

 private:
  motion::MotionTrackerCore core_;
};

}  // namespace

}  // namespace safeland::plugins

SAFELAND_PLUGIN(safeland::plugins::MotionTracker)
