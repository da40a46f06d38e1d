// safeland.detector.depth_grid: landing zones from the depth image, the way PX4-Avoidance's
// safe_landing_planner does it (height statistics in a grid of 0.25 m cells, a spot needs enough
// landable cells around it), plus a slope/step test between neighbouring cells and metric zones.
//
// Per frame:
//   depth pixels -> camera-axes ground points (X, Y) and heights h = H - z (nadir camera)
//   -> grid of cell_size_m cells: count, mean and standard deviation of h
//   -> a cell is landable when it has min_points_per_cell points, std <= max_cell_std_m, and its
//      mean differs from no measured 4-neighbour by more than cell_size * tan(max_slope_deg)
//   -> a spot is a landable cell with at least min_landable_neighbours landable cells in its
//      neighbourhood_cells x neighbourhood_cells window (PX4: more than 70 of 11 x 11)
//   -> zones: circles of landable cells (distance transform of the landable mask), centred on
//      spots, largest first, never overlapping, at least min_area_m2.
#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/depth.hpp>
#include <safeland/depth_gaps.hpp>
#include <safeland/plugin.hpp>

namespace safeland::plugins {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kMaxCellsPerSide = 4000;

/// The parameters, one line each (defaults: the members' initial values).
struct DepthGridConfig {
  double cell_size_m = 0.25, max_cell_std_m = 0.2, max_slope_deg = 15.0, max_height_m = 0.0, max_depth_gap_m = 0.5;
  double min_area_m2 = 3.0;
  int min_points_per_cell = 4, neighbourhood_cells = 11, min_landable_neighbours = 71, pixel_stride = 1, max_zones = 32;
};

const ParamTable<DepthGridConfig>& depthGridParams() {
  using C = DepthGridConfig;
  static const ParamTable<C> table = [] {
    ParamTable<C> t;
    t.add(&C::cell_size_m, "cell_size_m", "m", "side of a grid cell").range(0.01, 10);
    t.add(&C::max_cell_std_m, "max_cell_std_m", "m", "a cell is landable when the std-dev of its heights is at most this").range(0, 10);
    t.add(&C::min_points_per_cell, "min_points_per_cell", "", "fewer depth points make a cell unknown (not landable)").range(1, 1000000);
    t.add(&C::max_slope_deg, "max_slope_deg", "deg", "mean heights of 4-neighbour cells may differ by at most cell_size*tan(this); 90 = off").range(0, 90);
    t.add(&C::neighbourhood_cells, "neighbourhood_cells", "cells", "side of the spot neighbourhood (odd)").range(1, 101);
    t.add(&C::min_landable_neighbours, "min_landable_neighbours", "cells", "landable cells needed in the neighbourhood (PX4: more than 70 of 11x11)").range(0, 10201);
    t.add(&C::max_height_m, "max_height_m", "m",
          "if > 0: cells whose mean height above the ground plane below the range finder exceeds "
          "this are not landable (needs the altitude; 0 = off, PX4 has no such test)")
        .range(0, 1000);
    depth::addDetectorTail(t, &C::max_depth_gap_m, &C::pixel_stride, &C::min_area_m2, &C::max_zones,
                           "every cell it reaches is not landable");
    return t;
  }();
  return table;
}

class DepthGrid final : public DetectorStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        StageKind::kDetector, "safeland.detector.depth_grid",
        "PX4-like: 0.25 m height grid from depth, landable cells by height std-dev, spots by landable neighbours",
        depthGridParams().specs());
  }

  Status configure(const Params& p) override {
    c_ = depthGridParams().read(p);
    max_step_m_ = c_.max_slope_deg >= 90.0 ? 1e300 : c_.cell_size_m * std::tan(c_.max_slope_deg * kPi / 180.0);
    if (c_.neighbourhood_cells % 2 == 0)
      return Status::invalidInput("depth_grid: neighbourhood_cells must be odd, got " + std::to_string(c_.neighbourhood_cells));
    if (c_.min_landable_neighbours > c_.neighbourhood_cells * c_.neighbourhood_cells)
      return Status::invalidInput("depth_grid: min_landable_neighbours exceeds neighbourhood_cells^2");
    return Status::ok();
  }

  Status detect(const Frame& frame, ZoneList& zones) override {
    zones.clear();
    if (Status s = depth::checkFrame(frame, "depth_grid"); !s.isOk()) return s;
    // Depth may be a scaled copy of the image (same field of view): its own pinhole.
    const depth::DepthCamera cam = depth::DepthCamera::of(frame);
    const double fx = cam.fx_px, fy = cam.fy_px, cx = cam.cx_px, cy = cam.cy_px;

    // Points: camera-axes ground offsets and heights relative to the reference plane.
    xs_.clear();
    ys_.clear();
    zs_.clear();
    depth::forEachPoint(frame.depth_m, cam, c_.pixel_stride, [&](float x, float y, float z) {
      xs_.push_back(x);
      ys_.push_back(y);
      zs_.push_back(z);
    });
    if (xs_.empty()) return Status::invalidInput("depth_grid: depth image has no valid pixel");
    double height_m = frame.altitudeM();
    const bool have_altitude = std::isfinite(height_m) && height_m > 0.0;
    if (!have_altitude) {
      // The ground plane is then the median depth (documented): zones keep a metric size.
      median_scratch_ = zs_;
      height_m = *depth::medianInPlace(median_scratch_);
    }
    const auto [xmin_it, xmax_it] = std::minmax_element(xs_.begin(), xs_.end());
    const auto [ymin_it, ymax_it] = std::minmax_element(ys_.begin(), ys_.end());
    const double x0 = *xmin_it, y0 = *ymin_it;
    const int nx = static_cast<int>(std::floor((*xmax_it - x0) / c_.cell_size_m)) + 1;
    const int ny = static_cast<int>(std::floor((*ymax_it - y0) / c_.cell_size_m)) + 1;
    if (nx > kMaxCellsPerSide || ny > kMaxCellsPerSide)
      return Status::invalidInput("depth_grid: depth footprint too large for the grid (" + std::to_string(nx) + "x" +
                                  std::to_string(ny) + " cells); depth outliers?");
    count_.assign(static_cast<size_t>(nx) * ny, 0);
    sum_.assign(count_.size(), 0.0);
    sum2_.assign(count_.size(), 0.0);
    for (size_t i = 0; i < xs_.size(); ++i) {
      const int ix = std::min(nx - 1, static_cast<int>((xs_[i] - x0) / c_.cell_size_m));
      const int iy = std::min(ny - 1, static_cast<int>((ys_[i] - y0) / c_.cell_size_m));
      const size_t c = static_cast<size_t>(iy) * nx + ix;
      const double h = height_m - zs_[i];
      ++count_[c];
      sum_[c] += h;
      sum2_[c] += h * h;
    }
    // Landable cells.
    mean_.assign(count_.size(), 0.0);
    landable_.create(ny, nx, CV_8UC1);
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix) {
        const size_t c = static_cast<size_t>(iy) * nx + ix;
        bool ok = count_[c] >= c_.min_points_per_cell;
        if (ok) {
          mean_[c] = sum_[c] / count_[c];
          const double var = std::max(0.0, sum2_[c] / count_[c] - mean_[c] * mean_[c]);
          ok = std::sqrt(var) <= c_.max_cell_std_m;
          if (ok && c_.max_height_m > 0.0 && have_altitude) ok = std::abs(mean_[c]) <= c_.max_height_m;
        }
        landable_.at<std::uint8_t>(iy, ix) = ok ? 255 : 0;
      }
    // Steps and steep slopes between measured neighbours mark both cells.
    step_.create(ny, nx, CV_8UC1);
    step_.setTo(0);
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix) {
        const size_t c = static_cast<size_t>(iy) * nx + ix;
        if (count_[c] < c_.min_points_per_cell) continue;
        if (ix + 1 < nx && count_[c + 1] >= c_.min_points_per_cell && std::abs(mean_[c] - mean_[c + 1]) > max_step_m_) {
          step_.at<std::uint8_t>(iy, ix) = 1;
          step_.at<std::uint8_t>(iy, ix + 1) = 1;
        }
        if (iy + 1 < ny && count_[c + nx] >= c_.min_points_per_cell && std::abs(mean_[c] - mean_[c + nx]) > max_step_m_) {
          step_.at<std::uint8_t>(iy, ix) = 1;
          step_.at<std::uint8_t>(iy + 1, ix) = 1;
        }
      }
    landable_.setTo(0, step_);
    // Unobserved ground wider than max_depth_gap_m is an obstacle (an object may stand in it unseen):
    // every cell a pixel of such a gap projects into (on the ground plane, at height_m) is not
    // landable, even when the gap's rim left points in it.
    if (gaps_.find(frame.depth_m, std::min(fx, fy), height_m, c_.max_depth_gap_m) > 0) {
      cv::findNonZero(gaps_.mask(), gap_points_);
      for (const cv::Point& q : gap_points_) {
        const int ix = static_cast<int>(std::floor(((q.x - cx) * height_m / fx - x0) / c_.cell_size_m));
        const int iy = static_cast<int>(std::floor(((q.y - cy) * height_m / fy - y0) / c_.cell_size_m));
        if (ix >= 0 && iy >= 0 && ix < nx && iy < ny) landable_.at<std::uint8_t>(iy, ix) = 0;
      }
    }
    // Spots: enough landable cells in the neighbourhood (integral image; outside the grid counts
    // as not landable).
    cv::compare(landable_, 0, binary_, cv::CMP_GT);
    binary_.convertTo(binary_, CV_8U, 1.0 / 255.0);
    cv::integral(binary_, integral_, CV_32S);
    const int half = c_.neighbourhood_cells / 2;
    // Clearance of every cell to the nearest not-landable cell or the grid edge.
    cv::copyMakeBorder(landable_, padded_, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::distanceTransform(padded_, dist_pad_, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
    const cv::Mat dist = dist_pad_(cv::Rect(1, 1, nx, ny));
    candidates_.clear();
    const double min_r_m = std::sqrt(c_.min_area_m2 / kPi);
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix) {
        if (!landable_.at<std::uint8_t>(iy, ix)) continue;
        const int xa = std::max(0, ix - half), xb = std::min(nx, ix + half + 1);
        const int ya = std::max(0, iy - half), yb = std::min(ny, iy + half + 1);
        const int n = integral_.at<int>(yb, xb) - integral_.at<int>(ya, xb) - integral_.at<int>(yb, xa) +
                      integral_.at<int>(ya, xa);
        if (n < c_.min_landable_neighbours) continue;
        const float d = dist.at<float>(iy, ix);
        const double r_m = (d - 0.5) * c_.cell_size_m;
        if (r_m <= 0.0 || r_m < min_r_m) continue;
        bool is_max = true;
        for (int j = std::max(0, iy - 1); j <= std::min(ny - 1, iy + 1) && is_max; ++j)
          for (int i = std::max(0, ix - 1); i <= std::min(nx - 1, ix + 1); ++i)
            if (dist.at<float>(j, i) > d) {
              is_max = false;
              break;
            }
        if (is_max) candidates_.push_back({r_m, ix, iy});
      }
    std::stable_sort(candidates_.begin(), candidates_.end(),
                     [](const Candidate& a, const Candidate& b) { return a.r_m > b.r_m; });
    selected_.clear();
    for (const Candidate& c : candidates_) {
      const double gx = x0 + (c.ix + 0.5) * c_.cell_size_m, gy = y0 + (c.iy + 0.5) * c_.cell_size_m;
      bool overlap = false;
      for (const auto& s : selected_)
        if (std::hypot(gx - s[0], gy - s[1]) < c.r_m + s[2]) {
          overlap = true;
          break;
        }
      if (overlap) continue;
      selected_.push_back({gx, gy, c.r_m, static_cast<double>(c.iy * nx + c.ix)});
      if (c_.max_zones > 0 && static_cast<int>(selected_.size()) >= c_.max_zones) break;
    }
    for (const auto& s : selected_) {
      const size_t c = static_cast<size_t>(s[3]);
      const double z = height_m - mean_[c];  // depth of the zone's surface
      LandingZone zone;
      zone.center_px = cam.toImage(cam.project(s[0], s[1], z));  // image pixels
      zone.radius_px = s[2] * frame.intrinsics.fx_px / z;
      const Vec2 g = CameraModel::cameraToGroundAxes({s[0], s[1]}, frame.vehicle.yaw_rad);
      zone.center_ground_m = {frame.vehicle.position_m.x + g.x, frame.vehicle.position_m.y + g.y};
      zone.diameter_m = 2.0 * s[2];
      zone.area_m2 = kPi * s[2] * s[2];
      zone.score = zone.area_m2;
      zone.id = static_cast<int>(zones.size()) + 1;
      zones.push_back(zone);
    }
    return Status::ok();
  }

 private:
  struct Candidate {
    double r_m;
    int ix, iy;
  };
  DepthGridConfig c_;
  double max_step_m_ = 0.067;  // cell_size_m * tan(max_slope_deg)
  DepthGapFinder gaps_;
  std::vector<cv::Point> gap_points_;
  std::vector<float> xs_, ys_, zs_, median_scratch_;
  std::vector<int> count_;
  std::vector<double> sum_, sum2_, mean_;
  cv::Mat landable_, step_, binary_, integral_, padded_, dist_pad_;
  std::vector<Candidate> candidates_;
  std::vector<std::array<double, 4>> selected_;
};

}  // namespace
}  // namespace safeland::plugins

SAFELAND_PLUGIN(safeland::plugins::DepthGrid)
