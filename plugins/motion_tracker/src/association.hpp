#pragma once
/// Tracks: constant-velocity Kalman filters carried through the ego-motion (propagate), matched to
/// the blobs by Hungarian assignment inside a chi-square gate and updated (associateAndUpdate),
/// born, confirmed and dropped with hysteresis, and published as safeland::Track.
#include <limits>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <safeland/types.hpp>

#include "lens.hpp"
#include "tracker_types.hpp"

namespace safeland::motion {

/// Bits of KfTrack::biased_axes: the axes along which a blob's centre is biased.
inline constexpr int kAxisX = 1, kAxisY = 2, kBothAxes = kAxisX | kAxisY;

struct KfTrack {
  int id = 0;
  Eigen::Vector4d x = Eigen::Vector4d::Zero();  ///< u, v, du/dt, dv/dt (full-res px, px/s)
  Eigen::Matrix4d p = Eigen::Matrix4d::Identity();
  double width_px = 0.0;
  double height_px = 0.0;
  double area_px = 0.0;  ///< smoothed blob area
  int steady_area_frames = 0;       ///< consecutive clean blobs within 10 % of the run's first one
  double steady_area_ref_px = 0.0;  ///< that first blob's area (carried through the ego-motion)
  double range_m = std::numeric_limits<double>::quiet_NaN();  ///< smoothed camera distance to the object surface
  BoxPx last_box_px;
  bool matched_now = false;
  int biased_axes = 0;  ///< kAxisX | kAxisY: the axes along which the last matched blob's centre was biased
  int hits = 0;
  int misses = 0;
  int age_frames = 0;
  bool confirmed = false;
};

class TrackSet {
 public:
  void configure(const TrackerConfig& config) { cfg_ = config; }
  /// Drop every track (ids go on).
  void clear() { tracks_.clear(); }
  /// Ids start again at 1.
  void restartIds() { next_id_ = 1; }
  /// Carries the tracks through h (previous -> current full-res image px) and dt_s.
  /// px_per_m: NaN in pixel mode.
  void propagate(const cv::Matx33d& h, double dt_s, double px_per_m, const Lens& lens);
  /// Matches and updates, births and deaths; width_px, height_px: the image (tracks far outside die).
  void associateAndUpdate(const std::vector<Blob>& blobs, double px_per_m, const Lens& lens, int width_px,
                          int height_px);
  /// Appends the confirmed tracks (all with publish_tentative) to tracks.
  void publish(const Frame& frame, double altitude_m, const Lens& lens, TrackList& tracks) const;
  const std::vector<KfTrack>& tracks() const { return tracks_; }

 private:
  TrackerConfig cfg_;
  int next_id_ = 1;
  std::vector<KfTrack> tracks_;
  std::vector<double> cost_;  ///< reused: the assignment's cost matrix
};

}  // namespace safeland::motion
