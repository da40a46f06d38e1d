#pragma once
/// Metrics of `safeland compare`: how well each detector's zones match the ground truth of a frame.
/// Definitions (also in docs/compare.md):
/// - Free radius at a pixel: distance from the pixel centre to the nearest non-free pixel of
///   GroundTruth::free_mask (the image border counts as non-free: nothing beyond the field of view is
///   known to be free), minus half a pixel (the edge between the free and the non-free pixel).
/// - Ground-truth free regions: maximal inscribed circles of the free mask picked greedily, largest
///   first, none overlapping another, down to `min_region_m2` (3 m^2).
/// - Precision: free pixels inside the union of the reported zone discs (clipped to the image)
///   over all pixels of that union; pixel counts are ground areas for a nadir camera over flat ground.
/// - Recall: share of ground-truth regions that contain the centre of at least one reported zone.
/// - Size error: each zone's diameter against the ground-truth free diameter at its centre.
#include <cstdint>
#include <limits>
#include <vector>

#include <opencv2/core/mat.hpp>

#include <safeland/status.hpp>
#include <safeland/types.hpp>

namespace safeland::compare {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// A ground-truth free region: a free circle in the image.
struct GtRegion {
  Vec2 center_px;
  double radius_px = 0.0;
  double area_m2 = 0.0;
};

/// The ground-truth analysis of one frame, shared by every detector. Buffers are reused.
class TruthAnalysis {
 public:
  /// Distance transform of the free mask and the free regions of at least `min_region_m2`.
  /// Fails (invalid input) on an empty or non-CV_8UC1 mask or a non-positive metres_per_px.
  Status analyse(const GroundTruth& truth, double min_region_m2);

  const std::vector<GtRegion>& regions() const { return regions_; }
  /// Radius in pixels of the largest free circle centred at `p` (0 outside free space or the image).
  double freeRadiusPx(Vec2 p) const;
  double metresPerPx() const { return metres_per_px_; }
  const cv::Mat& freeMask() const { return free_; }
  /// Ground-truth free pixels of the frame.
  long long freePixels() const { return free_pixels_; }

 private:
  cv::Mat free_;    // view of the truth mask (not copied)
  cv::Mat padded_;  // mask with a one-pixel non-free border
  cv::Mat dist_;    // distance transform of padded_
  cv::Mat avail_;   // free radius not yet taken by a picked region
  std::vector<GtRegion> regions_;
  double metres_per_px_ = kNaN;
  long long free_pixels_ = 0;
};

/// How one reported zone compares with the ground truth.
struct ZoneOutcome {
  double diameter_m = 0.0;     ///< as reported
  double gt_diameter_m = 0.0;  ///< largest free circle at the zone centre; 0 when the centre is not free
  double area_m2 = 0.0;
  double gt_area_m2 = 0.0;
  double free_fraction = 0.0;  ///< share of the zone disc that is free (outside the image counts as not free)
};

/// Scores of one detector on one frame.
struct FrameScore {
  int zones = 0;
  long long zone_px = 0;       ///< pixels of the union of the zone discs inside the image
  long long zone_free_px = 0;  ///< of those, ground-truth free
  int regions = 0;             ///< ground-truth regions of at least the minimum area
  int regions_recalled = 0;
  double region_area_m2 = 0.0;
  double recalled_area_m2 = 0.0;
  std::vector<ZoneOutcome> outcomes;

  void clear();
  double precision() const { return zone_px > 0 ? static_cast<double>(zone_free_px) / zone_px : kNaN; }
  double recall() const { return regions > 0 ? static_cast<double>(regions_recalled) / regions : kNaN; }
};

/// A zone is "clean" when at least this share of its disc is free (1 % slack for the rasterised rim).
constexpr double kCleanFreeFraction = 0.99;

/// Scores zones against a TruthAnalysis. Buffers are reused across frames.
class ZoneScorer {
 public:
  void score(const TruthAnalysis& truth, const ZoneList& zones, FrameScore& out);

 private:
  cv::Mat union_;
};

/// q-quantile (0..1) with linear interpolation between closest ranks; NaN for no values.
double quantile(std::vector<double> values, double q);

/// Everything the report says about one detector over a run.
struct DetectorSummary {
  long long frames = 0;            ///< frames the detector ran on
  long long failures = 0;          ///< frames where it returned an error
  long long scored_frames = 0;     ///< frames with valid zones and valid ground truth
  long long zones = 0;
  double zones_per_frame = kNaN;
  double precision = kNaN;         ///< micro-averaged over frames (pixel sums)
  double clean_zone_rate = kNaN;   ///< zones with free_fraction >= kCleanFreeFraction / zones
  long long regions = 0;
  long long regions_recalled = 0;
  double recall = kNaN;
  double recall_area = kNaN;       ///< recalled region area / region area
  long long sized_zones = 0;       ///< zones whose centre is free (size errors are over these)
  long long zones_on_obstacle = 0; ///< zones whose centre is not free (or whose size is not a number)
  double diameter_error_mean_pct = kNaN;    ///< mean |D - D_gt| / D_gt
  double diameter_error_median_pct = kNaN;
  double diameter_bias_m = kNaN;            ///< mean D - D_gt (positive = larger than the free space)
  double area_error_mean_pct = kNaN;        ///< mean |A - A_gt| / A_gt
  double area_error_median_pct = kNaN;
  double latency_median_ms = kNaN;
  double latency_p99_ms = kNaN;
  double latency_mean_ms = kNaN;
  double latency_max_ms = kNaN;
};

/// Collects one detector's frames.
class DetectorAccumulator {
 public:
  /// A frame the detector ran on: `latency_ms` from the runner's timing; `score` null when the
  /// detector failed or there was no ground truth (then only latency and failures count).
  void add(double latency_ms, bool failed, const FrameScore* score);
  DetectorSummary summary() const;

  const std::vector<double>& latenciesMs() const { return latencies_ms_; }
  /// (reported, ground-truth) diameter of every sized zone, in metres.
  const std::vector<std::pair<double, double>>& diameters() const { return diameters_; }

 private:
  long long frames_ = 0, failures_ = 0, scored_frames_ = 0, zones_ = 0, clean_zones_ = 0;
  long long zone_px_ = 0, zone_free_px_ = 0, regions_ = 0, recalled_ = 0, on_obstacle_ = 0;
  double region_area_m2_ = 0.0, recalled_area_m2_ = 0.0;
  std::vector<double> latencies_ms_, diameter_err_pct_, area_err_pct_, diameter_diff_m_;
  std::vector<std::pair<double, double>> diameters_;
};

}  // namespace safeland::compare
