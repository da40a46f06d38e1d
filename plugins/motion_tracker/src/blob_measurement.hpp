#pragma once
/// Blob measurement: the connected components of the foreground as Blobs (ghosts absorbed into the
/// background), each centre weighted by the change and, with depth, the ground point of the
/// object's top; with split_people a blob holding several upper bodies becomes one part each
/// (splitBlob, splitTouching).
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <safeland/types.hpp>

#include "association.hpp"
#include "change_detection.hpp"
#include "lens.hpp"
#include "tracker_types.hpp"
#include "work_image.hpp"

namespace safeland::motion {

/// What blob measurement works on in one frame.
struct BlobFrame {
  const WorkImages& work;
  const Lens& lens;
  ChangeDetector& change;   ///< its foreground and difference; ghosts are absorbed into it
  const cv::Mat& depth;     ///< full resolution CV_32FC1 (m), or empty
  const CameraIntrinsics& k;
  double altitude_m;        ///< NaN: pixel mode
  const cv::Matx33d& h_work;  ///< ego-motion, previous -> current working px
  const std::vector<KfTrack>& tracks;  ///< predicted into this frame: split_touching's seeds
};

class BlobMeasurement {
 public:
  void configure(const TrackerConfig& config) { cfg_ = config; }
  void clear() { blobs_.clear(); }
  /// This frame's blobs into blobs() (diag: blobs, ghosts, split_blobs).
  void extract(const BlobFrame& f, FrameDiagnostics& diag);
  const std::vector<Blob>& blobs() const { return blobs_; }

 private:
  bool measureBlob(const BlobFrame& f, int label, const cv::Rect& box, Blob& blob);
  /// Smoothed depth of the working pixels of roi into roi_depth_ (roi_depth_ok_).
  void prepareRoiDepth(const BlobFrame& f, const cv::Rect& roi);
  /// Centre (and with depth the top's ground point) of the pixels roi_mask_ of roi; `exclude`
  /// (optional) are pixels of other parts the boundary band must not reach.
  void measureRegion(const BlobFrame& f, const cv::Rect& roi, const cv::Mat& exclude,
                     const Eigen::Vector2d& fallback_work, Blob& blob);
  /// After measureBlob of the same blob: split it into one part per upper body, appended to
  /// blobs_; false (nothing appended) when it holds fewer than two.
  bool splitBlob(const BlobFrame& f, const cv::Rect& box, FrameDiagnostics& diag);
  /// split_touching: cuts upper-body component `label` of roi_labels_ (its pixels are part `part`
  /// in roi_part_) into several people when its shape or the tracks inside it say so; new parts
  /// get the ids parts, parts + 1, ... (parts is advanced).
  void splitTouching(const BlobFrame& f, const cv::Rect& roi, int label, int part, int& parts);

  TrackerConfig cfg_;
  std::vector<Blob> blobs_;

  // Reused buffers (working resolution).
  cv::Mat labels_, stats_, centroids_;
  cv::Mat roi_prev_, roi_diff_, roi_mask_, roi_band_, roi_depth_;
  bool roi_depth_ok_ = false;
  cv::Mat roi_high_, roi_labels_, roi_blob_, roi_assign_, roi_exclude_, roi_part_;
  std::vector<cv::Point> split_pixels_;     // splitTouching: the upper body's pixels (roi) ...
  std::vector<cv::Point2f> split_ground_m_; // ... and their ground points (m)
  cv::Mat km_points_, km_labels_, km_centers_;  ///< split_touching: one upper body's ground points (m)
  std::vector<char> track_claimed_;  ///< split_touching: the track already seeded a split this frame
};

}  // namespace safeland::motion
