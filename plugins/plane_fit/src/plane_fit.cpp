// safeland.detector.plane_fit: landing zones from robust plane fits to the depth, the way
// Auterion's landing manager judges a site (a ground plane fitted in a 2 m square window; slope at
// most 10 deg, every point within +-0.3 m of the plane, spread at most 0.1 m), with PCL's RANSAC.
//
// Per frame:
//   depth pixels -> camera-axes ground points (X, Y, h = H - z)
//   -> square windows of window_size_m on a grid with half-window steps, and (scales > 1) windows
//      of 2x, 4x ... that size, each fully inside the observed footprint and with points in every
//      half-window cell
//   -> RANSAC plane per window (pcl::SACSegmentation, SACMODEL_PLANE); the window passes when the
//      plane's slope <= max_slope_deg, |residual| <= max_deviation_m for every point and the
//      residuals' standard deviation <= max_spread_m, and (check_surroundings) the points of the
//      ring of cells around the window lie within max_deviation_m of the plane too
//   -> zones: the inscribed circle of each passing window, largest (then flattest) first, never
//      overlapping, at least min_area_m2.
// PCL stays inside this one translation unit.
#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include <pcl/ModelCoefficients.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/method_types.h>
#include <pcl/sample_consensus/model_types.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <safeland/camera_model.hpp>
#include <safeland/depth.hpp>
#include <safeland/depth_gaps.hpp>
#include <safeland/plugin.hpp>

namespace safeland::plugins {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kMaxCellsPerSide = 2000;

struct PlaneFitConfig {
  double window_size_m = 2.0, max_slope_deg = 10.0, max_deviation_m = 0.3, max_spread_m = 0.1, ransac_threshold_m = 0.05;
  double max_depth_gap_m = 0.5, min_area_m2 = 3.0;
  int scales = 3, ransac_iterations = 100, max_points_per_window = 400, min_points_per_cell = 3, pixel_stride = 2, max_zones = 32;
  bool check_surroundings = true;
};

/// The parameters, one line each (defaults: the members' initial values).
const ParamTable<PlaneFitConfig>& planeFitParams() {
  using C = PlaneFitConfig;
  static const ParamTable<C> table = [] {
    ParamTable<C> t;
    t.add(&C::window_size_m, "window_size_m", "m", "side of the smallest square window").range(0.1, 100);
    t.add(&C::scales, "scales", "", "window sizes tried: window_size_m * 2^k, k < scales").range(1, 8);
    t.add(&C::max_slope_deg, "max_slope_deg", "deg", "largest plane inclination").range(0, 90);
    t.add(&C::max_deviation_m, "max_deviation_m", "m", "every point within this distance of the plane").range(0, 100);
    t.add(&C::max_spread_m, "max_spread_m", "m", "largest standard deviation of the residuals").range(0, 100);
    t.add(&C::ransac_threshold_m, "ransac_threshold_m", "m", "RANSAC inlier distance").range(0.001, 10);
    t.add(&C::ransac_iterations, "ransac_iterations", "", "RANSAC iterations per window").range(1, 100000);
    t.add(&C::max_points_per_window, "max_points_per_window", "", "points per window after uniform subsampling").range(10, 1000000);
    t.add(&C::min_points_per_cell, "min_points_per_cell", "", "every half-window cell of a window needs this many points (else unobserved)")
        .range(1, 1000000);
    t.add(&C::check_surroundings, "check_surroundings", "",
          "the plane must also fit (within max_deviation_m) the ring of half-window cells "
          "around the window, so that raised flat tops (boxes, roofs) do not pass");
    depth::addDetectorTail(t, &C::max_depth_gap_m, &C::pixel_stride, &C::min_area_m2, &C::max_zones,
                           "no window that it reaches passes");
    return t;
  }();
  return table;
}

class PlaneFit final : public DetectorStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        StageKind::kDetector, "safeland.detector.plane_fit",
        "Auterion-like: PCL RANSAC ground plane per 2 m window; slope, deviation and spread tests",
        planeFitParams().specs());
  }

  Status configure(const Params& p) override {
    c_ = planeFitParams().read(p);
    max_slope_rad_ = c_.max_slope_deg * kPi / 180.0;
    seg_.setOptimizeCoefficients(true);
    seg_.setModelType(pcl::SACMODEL_PLANE);
    seg_.setMethodType(pcl::SAC_RANSAC);
    seg_.setDistanceThreshold(c_.ransac_threshold_m);
    seg_.setMaxIterations(c_.ransac_iterations);
    return Status::ok();
  }

  Status detect(const Frame& frame, ZoneList& zones) override {
    zones.clear();
    if (Status s = depth::checkFrame(frame, "plane_fit"); !s.isOk()) return s;
    const depth::DepthCamera cam = depth::DepthCamera::of(frame);  // scaled depth: its own pinhole
    const double fx = cam.fx_px, fy = cam.fy_px, cx = cam.cx_px, cy = cam.cy_px;

    pts_.clear();
    depth::forEachPoint(frame.depth_m, cam, c_.pixel_stride, [&](float x, float y, float z) { pts_.push_back({x, y, z}); });
    if (pts_.empty()) return Status::invalidInput("plane_fit: depth image has no valid pixel");
    double height_m = frame.altitudeM();
    if (!std::isfinite(height_m) || height_m <= 0.0) {
      median_scratch_.resize(pts_.size());
      for (size_t i = 0; i < pts_.size(); ++i) median_scratch_[i] = pts_[i][2];
      height_m = *depth::medianInPlace(median_scratch_);
    }
    for (auto& p : pts_) p[2] = static_cast<float>(height_m - p[2]);  // height above the reference plane

    // Half-window cells, CSR-indexed.
    const double cell = 0.5 * c_.window_size_m;
    float xmin = pts_[0][0], xmax = xmin, ymin = pts_[0][1], ymax = ymin;
    for (const auto& p : pts_) {
      xmin = std::min(xmin, p[0]), xmax = std::max(xmax, p[0]);
      ymin = std::min(ymin, p[1]), ymax = std::max(ymax, p[1]);
    }
    const int nx = static_cast<int>(std::floor((xmax - xmin) / cell)) + 1;
    const int ny = static_cast<int>(std::floor((ymax - ymin) / cell)) + 1;
    if (nx > kMaxCellsPerSide || ny > kMaxCellsPerSide)
      return Status::invalidInput("plane_fit: depth footprint too large for the window grid; depth outliers?");
    start_.assign(static_cast<size_t>(nx) * ny + 1, 0);
    cell_of_.resize(pts_.size());
    for (size_t i = 0; i < pts_.size(); ++i) {
      const int ix = std::min(nx - 1, static_cast<int>((pts_[i][0] - xmin) / cell));
      const int iy = std::min(ny - 1, static_cast<int>((pts_[i][1] - ymin) / cell));
      cell_of_[i] = iy * nx + ix;
      ++start_[cell_of_[i] + 1];
    }
    for (size_t c = 0; c + 1 < start_.size(); ++c) start_[c + 1] += start_[c];
    order_.resize(pts_.size());
    fill_.assign(start_.begin(), start_.end() - 1);
    for (size_t i = 0; i < pts_.size(); ++i) order_[fill_[cell_of_[i]]++] = static_cast<int>(i);
    // Unobserved ground wider than max_depth_gap_m is an obstacle: a window is never judged flat over
    // a hole of missing depth, even when the hole's rim leaves points in each of its cells.
    gap_cell_.assign(static_cast<size_t>(nx) * ny, 0);
    if (gaps_.find(frame.depth_m, std::min(fx, fy), height_m, c_.max_depth_gap_m) > 0) {
      cv::findNonZero(gaps_.mask(), gap_points_);
      for (const cv::Point& q : gap_points_) {
        const int ix = static_cast<int>(std::floor(((q.x - cx) * height_m / fx - xmin) / cell));
        const int iy = static_cast<int>(std::floor(((q.y - cy) * height_m / fy - ymin) / cell));
        if (ix >= 0 && iy >= 0 && ix < nx && iy < ny) gap_cell_[static_cast<size_t>(iy) * nx + ix] = 1;
      }
    }
    // Only whole cells are inside the observed footprint: the last partial row/column is not.
    const int full_x = static_cast<int>(std::floor((xmax - xmin) / cell));
    const int full_y = static_cast<int>(std::floor((ymax - ymin) / cell));

    candidates_.clear();
    for (int s = 0; s < c_.scales; ++s) {
      const int span = 2 << s;  // cells per window side
      const int step = span / 2;
      for (int wy = 0; wy + span <= full_y; wy += step)
        for (int wx = 0; wx + span <= full_x; wx += step) testWindow(wx, wy, span, nx, xmin, ymin, cell);
    }
    std::stable_sort(candidates_.begin(), candidates_.end(), [](const Candidate& a, const Candidate& b) {
      return a.radius_m != b.radius_m ? a.radius_m > b.radius_m : a.spread_m < b.spread_m;
    });
    const double min_r = std::sqrt(c_.min_area_m2 / kPi);
    for (const Candidate& c : candidates_) {
      if (c.radius_m < min_r) continue;
      bool overlap = false;
      for (const auto& z : zones) {
        const double dx = c.x_m - z_x_[z.id - 1], dy = c.y_m - z_y_[z.id - 1];
        if (std::hypot(dx, dy) < c.radius_m + 0.5 * z.diameter_m - 1e-9) {
          overlap = true;
          break;
        }
      }
      if (overlap) continue;
      const double z_depth = height_m - c.h_m;
      LandingZone zone;
      zone.id = static_cast<int>(zones.size()) + 1;
      zone.center_px = cam.toImage(cam.project(c.x_m, c.y_m, z_depth));
      zone.radius_px = c.radius_m * frame.intrinsics.fx_px / z_depth;
      const Vec2 g = CameraModel::cameraToGroundAxes({c.x_m, c.y_m}, frame.vehicle.yaw_rad);
      zone.center_ground_m = {frame.vehicle.position_m.x + g.x, frame.vehicle.position_m.y + g.y};
      zone.diameter_m = 2.0 * c.radius_m;
      zone.area_m2 = kPi * c.radius_m * c.radius_m;
      zone.score = zone.area_m2;
      if (z_x_.size() < zones.size() + 1) {
        z_x_.resize(zones.size() + 1);
        z_y_.resize(zones.size() + 1);
      }
      z_x_[zones.size()] = c.x_m;
      z_y_[zones.size()] = c.y_m;
      zones.push_back(zone);
      if (c_.max_zones > 0 && static_cast<int>(zones.size()) >= c_.max_zones) break;
    }
    return Status::ok();
  }

 private:
  struct Candidate {
    double x_m, y_m, radius_m, h_m, spread_m;
  };

  void testWindow(int wx, int wy, int span, int nx, double xmin, double ymin, double cell) {
    size_t total = 0;
    for (int j = wy; j < wy + span; ++j)
      for (int i = wx; i < wx + span; ++i) {
        const int c = j * nx + i;
        const int n = start_[c + 1] - start_[c];
        if (n < c_.min_points_per_cell || gap_cell_[c]) return;  // unobserved part: not judged
        total += n;
      }
    const size_t keep_every = std::max<size_t>(1, (total + c_.max_points_per_window - 1) / c_.max_points_per_window);
    cloud_->points.clear();
    size_t k = 0;
    for (int j = wy; j < wy + span; ++j)
      for (int i = wx; i < wx + span; ++i) {
        const int c = j * nx + i;
        for (int q = start_[c]; q < start_[c + 1]; ++q, ++k)
          if (k % keep_every == 0) {
            const auto& p = pts_[order_[q]];
            cloud_->points.emplace_back(p[0], p[1], p[2]);
          }
      }
    cloud_->width = static_cast<std::uint32_t>(cloud_->points.size());
    cloud_->height = 1;
    if (cloud_->points.size() < 3) return;
    seg_.setInputCloud(cloud_);
    seg_.segment(inliers_, coefficients_);
    if (inliers_.indices.size() < 3 || coefficients_.values.size() != 4) return;
    double a = coefficients_.values[0], b = coefficients_.values[1], c = coefficients_.values[2],
           d = coefficients_.values[3];
    const double norm = std::sqrt(a * a + b * b + c * c);
    if (!(norm > 0.0) || c == 0.0) return;
    a /= norm, b /= norm, c /= norm, d /= norm;
    if (std::acos(std::min(1.0, std::abs(c))) > max_slope_rad_) return;
    double sum = 0.0, sum2 = 0.0, worst = 0.0;
    for (const auto& p : cloud_->points) {
      const double r = a * p.x + b * p.y + c * p.z + d;
      sum += r, sum2 += r * r, worst = std::max(worst, std::abs(r));
    }
    const double n = static_cast<double>(cloud_->points.size());
    const double spread = std::sqrt(std::max(0.0, sum2 / n - (sum / n) * (sum / n)));
    if (worst > c_.max_deviation_m || spread > c_.max_spread_m) return;
    if (c_.check_surroundings) {
      // The plane must continue into the ring of cells around the window: a flat box top or roof
      // is a perfect plane but stands above its surroundings.
      const int ny = static_cast<int>((start_.size() - 1) / nx);
      for (int j = wy - 1; j <= wy + span; ++j)
        for (int i = wx - 1; i <= wx + span; ++i) {
          if (i >= wx && i < wx + span && j >= wy && j < wy + span) continue;
          if (i < 0 || j < 0 || i >= nx || j >= ny) continue;
          const int cidx = j * nx + i;
          const int count = start_[cidx + 1] - start_[cidx];
          const int every = std::max(1, count / 32);
          for (int q = start_[cidx]; q < start_[cidx + 1]; q += every) {
            const auto& p = pts_[order_[q]];
            if (std::abs(a * p[0] + b * p[1] + c * p[2] + d) > c_.max_deviation_m) return;
          }
        }
    }
    const double x = xmin + (wx + 0.5 * span) * cell, y = ymin + (wy + 0.5 * span) * cell;
    const double h = -(a * x + b * y + d) / c;  // plane height at the centre
    candidates_.push_back({x, y, 0.5 * span * cell, h, spread});
  }

  PlaneFitConfig c_;
  double max_slope_rad_ = 0.1745;  // max_slope_deg in radians
  DepthGapFinder gaps_;
  std::vector<cv::Point> gap_points_;
  std::vector<std::uint8_t> gap_cell_;
  std::vector<std::array<float, 3>> pts_;
  std::vector<float> median_scratch_;
  std::vector<int> start_, cell_of_, order_, fill_;
  std::vector<Candidate> candidates_;
  std::vector<double> z_x_, z_y_;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud_{new pcl::PointCloud<pcl::PointXYZ>};
  pcl::SACSegmentation<pcl::PointXYZ> seg_;
  pcl::PointIndices inliers_;
  pcl::ModelCoefficients coefficients_;
};

}  // namespace
}  // namespace safeland::plugins

SAFELAND_PLUGIN(safeland::plugins::PlaneFit)
