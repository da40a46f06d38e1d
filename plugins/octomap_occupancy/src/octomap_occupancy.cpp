/// safeland.occupancy.octomap: a 3-D occupancy map of what the downward camera has seen. Depth is
/// down-sampled, projected to a point cloud in the ground frame, voxel-filtered with PCL and
/// ray-cast into an octomap::OcTree at the vehicle pose. Every frame the map answers what the
/// decision stage needs: the descent column below the drone (free / occupied / unknown), the highest
/// obstacle in the landing zones' footprints, and a rows x cols grid of ground sectors with the same
/// meaning and the same steer guidance as safeland.occupancy.quadrant_grid.
///
/// This is the only translation unit of the project that includes PCL (it compiles slowly).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <system_error>
#include <vector>

#include <octomap/OcTree.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <safeland/camera_model.hpp>
#include <safeland/plugin.hpp>

#include <safeland/occupancy/guidance.hpp>
#include <safeland/occupancy/input.hpp>

namespace {

using safeland::CellState;
using safeland::Frame;
using safeland::OccupancyCell;
using safeland::OccupancyResult;
using safeland::Params;
using safeland::StageDescriptor;
using safeland::StageKind;
using safeland::Status;
using safeland::Vec2;

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The map seen from above over an axis-aligned ground rectangle, one entry per vertical column of
/// voxels (octree keys kx0.., ky0..): the top of the highest obstacle voxel and whether the map has
/// observed the ground (or an obstacle) there.
struct ColumnRaster {
  octomap::key_type kx0 = 0, ky0 = 0;
  int nx = 0, ny = 0;
  std::vector<float> top_m;          ///< -inf: no obstacle voxel in the column
  std::vector<unsigned char> seen;   ///< 1: ground band or an obstacle observed

  size_t index(int ix, int iy) const { return static_cast<size_t>(iy) * static_cast<size_t>(nx) + static_cast<size_t>(ix); }
  bool known(size_t i) const { return seen[i] != 0; }
  bool obstacle(size_t i) const { return top_m[i] > -kInf; }
};

enum class Downsample { kMean, kNearest, kMin };

/// The parameters, one line each (defaults: the members' initial values).
struct OctomapConfig {
  double resolution_m = 0.25, max_insert_height_m = 12.0;
  std::optional<double> voxel_leaf_m;  // unset: resolution_m
  std::optional<double> max_range_m;   // unset: unlimited
  long long insert_every_n_frames = 3;
  std::optional<long long> save_every_n_frames;  // unset: only on reset and destruction
  int cloud_max_width_px = 160, cloud_max_height_px = 90, rows = 2, cols = 2;
  Downsample downsample = Downsample::kMean;
  double prob_hit = 0.7, prob_miss = 0.4;
  bool depth_is_ray_length = false, require_rangefinder = true;
  double obstacle_threshold_m = 0.5, depth_noise_k = 0.001, noise_sigmas = 4.0, occupied_fraction = 0.05;
  double min_valid_fraction = 0.5, below_radius_m = 1.0, column_min_known_fraction = 0.9, rangefinder_threshold_m = 0.5;
  safeland::occupancy::SteerMode steer_mode = safeland::occupancy::SteerMode::kAwayFromObstacles;
  std::string save_path;
};

const safeland::ParamTable<OctomapConfig>& octomapParams() {
  using C = OctomapConfig;
  static const safeland::ParamTable<C> table = [] {
    safeland::ParamTable<C> t;
    t.add(&C::resolution_m, "resolution_m", "m", "octree voxel size").range(0.02, 5.0);
    t.add(&C::insert_every_n_frames, "insert_every_n_frames", "frames",
          "insert the depth of every n-th frame (the first after a reset always); queries run every frame")
        .range(1, 100000);
    t.add(&C::max_insert_height_m, "max_insert_height_m", "m",
          "no insertion above this height (the work of one insertion grows with H^3: ~11 ms at 10 m, "
          "~100 ms at 20 m); queries still run; 0 = always insert")
        .range(0.0, 10000.0);
    t.add(&C::cloud_max_width_px, "cloud_max_width_px", "px", "depth is down-sampled by one integer stride so that it fits this width...")
        .range(4, 8192);
    t.add(&C::cloud_max_height_px, "cloud_max_height_px", "px", "...and this height before projection").range(4, 8192);
    t.choice(&C::downsample, "downsample", {{"mean", Downsample::kMean}, {"nearest", Downsample::kNearest}, {"min", Downsample::kMin}},
             "mean: mean valid depth of each stride x stride block (unbiased, noise / stride); "
             "nearest: the block's centre pixel; min: the block's nearest valid depth (keeps thin "
             "obstacles, biased towards the camera by noise: for noise-free depth)");
    t.optional(&C::voxel_leaf_m, "voxel_leaf_m", 0, "m", "PCL voxel-grid leaf size; unset = resolution_m").range(0.0, 10.0);
    t.optional(&C::max_range_m, "max_range_m", 0, "m", "rays longer than this are cut (free space only, no endpoint); unset = unlimited")
        .range(0.0, 10000.0);
    t.add(&C::prob_hit, "prob_hit", "", "OctoMap hit probability of an endpoint").range(0.5, 1.0);
    t.add(&C::prob_miss, "prob_miss", "", "OctoMap hit probability of a voxel a ray passes").range(0.0, 0.5);
    t.add(&C::depth_is_ray_length, "depth_is_ray_length", "", "the depth image stores ray length instead of distance along the optical axis");
    t.add(&C::rows, "rows", "", "rows of ground sectors over the camera footprint (as quadrant_grid)").range(1, 32);
    t.add(&C::cols, "cols", "", "columns of ground sectors over the camera footprint").range(1, 32);
    t.add(&C::obstacle_threshold_m, "obstacle_threshold_m", "m",
          "an occupied voxel whose centre is at least this high above ground is an obstacle; lower ones are ground")
        .range(0.01, 100.0);
    t.add(&C::depth_noise_k, "depth_noise_k", "1/m",
          "depth noise model sigma = k * z^2; the obstacle threshold is raised to noise_sigmas * "
          "the noise of one map point at the current height when that is larger; 0 = noise-free")
        .range(0.0, 1.0);
    t.add(&C::noise_sigmas, "noise_sigmas", "",
          "how many noise sigmas a voxel must stand above the ground (4: about one false voxel per 30000 points)")
        .range(0.0, 10.0);
    t.add(&C::occupied_fraction, "occupied_fraction", "",
          "a sector is occupied when at least this share of its known map columns holds an obstacle")
        .range(0.001, 1.0);
    t.add(&C::min_valid_fraction, "min_valid_fraction", "",
          "share of a sector's map columns that must be known (ground or obstacle seen), else unknown")
        .range(0.0, 1.0);
    t.add(&C::below_radius_m, "below_radius_m", "m", "radius of the descent column below the drone").range(0.05, 50.0);
    t.add(&C::column_min_known_fraction, "column_min_known_fraction", "",
          "share of the descent column's map columns that must be known for it to be free")
        .range(0.0, 1.0);
    t.add(&C::rangefinder_threshold_m, "rangefinder_threshold_m", "m",
          "range finder vs the map's depth right below: a larger difference means something is below")
        .range(0.01, 100.0);
    safeland::occupancy::addRequireRangefinder(t, &C::require_rangefinder);
    safeland::occupancy::addSteerMode(t, &C::steer_mode, "away_from_obstacles or freest_cell (as quadrant_grid)");
    t.path(&C::save_path, "save_path", "write the map as an OctoMap .bt file here (empty = never)");
    t.optional(&C::save_every_n_frames, "save_every_n_frames", 0, "frames", "also save every n frames; unset = only on reset and destruction").atLeast(1);
    return t;
  }();
  return table;
}

class OctomapOccupancy final : public safeland::OccupancyStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        StageKind::kOccupancy, "safeland.occupancy.octomap",
        "OctoMap of the depth seen so far (PCL voxel filter, ray-cast insertion): descent column, highest obstacle "
        "in the zones, quadrant-compatible cells and steer guidance",
        octomapParams().specs());
  }

  ~OctomapOccupancy() override { saveQuietly(); }

  Status configure(const Params& p) override {
    c_ = octomapParams().read(p);
    voxel_leaf_m_ = c_.voxel_leaf_m && *c_.voxel_leaf_m > 0.0 ? *c_.voxel_leaf_m : c_.resolution_m;
    max_range_m_ = c_.max_range_m && *c_.max_range_m > 0.0 ? *c_.max_range_m : -1.0;  // OctoMap's "unlimited" is -1
    if (!c_.save_path.empty()) {
      const std::filesystem::path parent = std::filesystem::path(c_.save_path).parent_path();
      std::error_code ec;
      if (!parent.empty() && !std::filesystem::is_directory(parent, ec))
        return Status::error("save_path: folder " + parent.string() + " does not exist");
    }
    tree_ = std::make_unique<octomap::OcTree>(c_.resolution_m);
    tree_->setProbHit(c_.prob_hit);
    tree_->setProbMiss(c_.prob_miss);
    cloud_ = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
    frame_index_ = 0;
    last_time_s_ = kNaN;
    cached_k_ = safeland::CameraIntrinsics{};
    return Status::ok();
  }

  void reset() override {
    saveQuietly();
    if (tree_) tree_->clear();
    frame_index_ = 0;
    last_time_s_ = kNaN;
  }

  Status evaluate(const Frame& frame, const safeland::ZoneList* zones, OccupancyResult& result) override {
    safeland::occupancy::resetResult(result, c_.rows, c_.cols);
    if (Status s = checkFrame(frame); !s.isOk()) {
      result.reason = s.message();
      return s;
    }
    last_time_s_ = frame.time_s;
    // The depth image's own pinhole (the image's intrinsics when the sizes are equal).
    const safeland::CameraIntrinsics k = safeland::depth::DepthCamera::of(frame).intrinsics;
    prepareGeometry(k);
    const double height_m = frame.vehicle.position_m.z;
    const double px = frame.vehicle.position_m.x, py = frame.vehicle.position_m.y;
    const double yaw = frame.vehicle.yaw_rad;
    const std::optional<double> rangefinder = safeland::occupancy::rangefinderReading(frame);

    // One map point's noise at this height: sigma(H) = k H^2, divided by the stride for block means.
    const double point_sigma_m = c_.depth_noise_k * height_m * height_m / (c_.downsample == Downsample::kMean ? stride_ : 1);
    threshold_m_ = std::max(c_.obstacle_threshold_m, c_.noise_sigmas * point_sigma_m);
    char text[256];
    why_.clear();
    if (frame_index_ % c_.insert_every_n_frames == 0) {
      if (c_.max_insert_height_m > 0.0 && height_m > c_.max_insert_height_m) {
        std::snprintf(text, sizeof(text), "not inserted: %.1f m is above max_insert_height_m %.1f m; ", height_m,
                      c_.max_insert_height_m);
      } else {
        insertDepth(frame, k);
        std::snprintf(text, sizeof(text), "inserted %zu points (%zu after voxel filter); ", cloud_->size(),
                      filtered_.size());
      }
      why_ += text;
    }
    ++frame_index_;

    // Sectors: the camera footprint on the ground split like the image.
    const double corner_u[2] = {-0.5, k.width_px - 0.5}, corner_v[2] = {-0.5, k.height_px - 0.5};
    double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
    for (double u : corner_u)
      for (double v : corner_v) {
        const Vec2 g = safeland::CameraModel::cameraToGroundAxes(
            {(u - k.cx_px) / k.fx_px * height_m, (v - k.cy_px) / k.fy_px * height_m}, yaw);
        x0 = std::min(x0, px + g.x);
        x1 = std::max(x1, px + g.x);
        y0 = std::min(y0, py + g.y);
        y1 = std::max(y1, py + g.y);
      }
    rasterize(x0, y0, x1, y1, height_m, footprint_);
    const size_t n_cells = static_cast<size_t>(c_.rows * c_.cols);
    cell_total_.assign(n_cells, 0);
    cell_known_.assign(n_cells, 0);
    cell_obstacle_.assign(n_cells, 0);
    cell_depth_sum_.assign(n_cells, 0.0);
    cell_top_.assign(n_cells, 0.0);
    for (int iy = 0; iy < footprint_.ny; ++iy) {
      for (int ix = 0; ix < footprint_.nx; ++ix) {
        const Vec2 off = safeland::CameraModel::groundToCameraAxes(
            {keyCentre(footprint_.kx0, ix) - px, keyCentre(footprint_.ky0, iy) - py}, yaw);
        const long iu = std::lround(std::floor(k.cx_px + off.x * k.fx_px / height_m + 0.5));
        const long iv = std::lround(std::floor(k.cy_px + off.y * k.fy_px / height_m + 0.5));
        if (iu < 0 || iv < 0 || iu >= k.width_px || iv >= k.height_px) continue;
        const size_t c = static_cast<size_t>(row_of_v_[static_cast<size_t>(iv)] * c_.cols + col_of_u_[static_cast<size_t>(iu)]);
        const size_t i = footprint_.index(ix, iy);
        ++cell_total_[c];
        if (!footprint_.known(i)) continue;
        ++cell_known_[c];
        const double top = footprint_.obstacle(i) ? footprint_.top_m[i] : 0.0;
        cell_depth_sum_[c] += height_m - top;
        if (footprint_.obstacle(i)) {
          ++cell_obstacle_[c];
          cell_top_[c] = std::max(cell_top_[c], top);
        }
      }
    }
    int occupied = 0, unknown = 0;
    result.cells.resize(n_cells);
    for (int r = 0; r < c_.rows; ++r) {
      for (int c = 0; c < c_.cols; ++c) {
        const size_t i = static_cast<size_t>(r * c_.cols + c);
        OccupancyCell& cell = result.cells[i];
        cell.row = r;
        cell.col = c;
        cell.valid_pixels = cell_known_[i];
        cell.invalid_pixels = cell_total_[i] - cell_known_[i];
        cell.mean_depth_m = cell_known_[i] > 0 ? cell_depth_sum_[i] / cell_known_[i] : kNaN;
        cell.expected_depth_m = height_m;
        cell.obstacle_fraction = cell_known_[i] > 0 ? static_cast<double>(cell_obstacle_[i]) / cell_known_[i] : 0.0;
        if (cell_known_[i] == 0 || cell_known_[i] < c_.min_valid_fraction * cell_total_[i]) {
          cell.state = CellState::kUnknown;
          ++unknown;
        } else if (cell_obstacle_[i] >= c_.occupied_fraction * cell_known_[i]) {
          cell.state = CellState::kOccupied;
          ++occupied;
        } else {
          cell.state = CellState::kFree;
        }
      }
    }

    // The descent column: map columns whose centre lies within below_radius_m (+ half a voxel).
    const double reach = c_.below_radius_m + 0.5 * c_.resolution_m;
    rasterize(px - reach, py - reach, px + reach, py + reach, height_m, column_);
    int col_total = 0, col_known = 0, col_obstacle = 0;
    double column_top = 0.0;
    for (int iy = 0; iy < column_.ny; ++iy)
      for (int ix = 0; ix < column_.nx; ++ix) {
        if (std::hypot(keyCentre(column_.kx0, ix) - px, keyCentre(column_.ky0, iy) - py) > reach) continue;
        const size_t i = column_.index(ix, iy);
        ++col_total;
        col_known += column_.known(i);
        if (column_.obstacle(i)) {
          ++col_obstacle;
          column_top = std::max(column_top, static_cast<double>(column_.top_m[i]));
        }
      }
    // The map's depth right below (the range finder's beam), when the map knows that column.
    const octomap::key_type kx = tree_->coordToKey(px), ky = tree_->coordToKey(py);
    double map_below_m = kNaN;
    if (kx >= column_.kx0 && ky >= column_.ky0 && kx - column_.kx0 < column_.nx && ky - column_.ky0 < column_.ny) {
      const size_t i = column_.index(kx - column_.kx0, ky - column_.ky0);
      if (column_.known(i)) map_below_m = height_m - (column_.obstacle(i) ? column_.top_m[i] : 0.0);
    }

    bool below_occupied = false;
    std::string below_why;
    if (col_obstacle > 0) {
      below_occupied = true;
      std::snprintf(text, sizeof(text), "%d of %d map columns hold an obstacle up to %.2f m", col_obstacle,
                    col_total, column_top);
      below_why = text;
    }
    if (rangefinder && std::isfinite(map_below_m)) {
      result.rangefinder_disagreement_m = std::fabs(*rangefinder - map_below_m);
      if (result.rangefinder_disagreement_m > c_.rangefinder_threshold_m) {
        below_occupied = true;
        safeland::occupancy::appendRangefinderDisagrees(below_why, *rangefinder, "map", map_below_m);
      }
    }
    if (rangefinder && height_m - *rangefinder > c_.obstacle_threshold_m) {
      below_occupied = true;
      safeland::occupancy::appendRangefinderShort(below_why, *rangefinder, height_m);
      column_top = std::max(column_top, height_m - *rangefinder);
    }
    if (below_occupied) {
      result.below = CellState::kOccupied;
    } else if (!rangefinder && c_.require_rangefinder) {
      result.below = CellState::kUnknown;
      below_why = "no range-finder reading";
    } else if (col_total == 0 || col_known < c_.column_min_known_fraction * col_total) {
      result.below = CellState::kUnknown;
      std::snprintf(text, sizeof(text), "only %d of %d map columns below observed", col_known, col_total);
      below_why = text;
    } else {
      result.below = CellState::kFree;
      below_why = rangefinder ? "map and range finder agree" : "map only";
    }

    // Highest obstacle: over every zone's footprint when zones are wired and present, else (as
    // quadrant_grid) over the occupied sectors and the descent column.
    double highest = column_top;
    for (size_t i = 0; i < n_cells; ++i)
      if (result.cells[i].state == CellState::kOccupied) highest = std::max(highest, cell_top_[i]);
    if (zones && !zones->empty()) {
      highest = 0.0;
      why_ += "zones";
      for (const safeland::LandingZone& z : *zones) {
        // Zones larger than 200 m across are clipped (they would only make the raster huge).
        const double radius = std::min(0.5 * z.diameter_m, 100.0);
        if (!(radius > 0.0) || !std::isfinite(z.center_ground_m.x) || !std::isfinite(z.center_ground_m.y)) continue;
        const double zr = radius + 0.5 * c_.resolution_m;
        rasterize(z.center_ground_m.x - zr, z.center_ground_m.y - zr, z.center_ground_m.x + zr,
                  z.center_ground_m.y + zr, height_m, zone_);
        double zone_top = 0.0;
        for (int iy = 0; iy < zone_.ny; ++iy)
          for (int ix = 0; ix < zone_.nx; ++ix) {
            const size_t i = zone_.index(ix, iy);
            if (!zone_.obstacle(i)) continue;
            if (std::hypot(keyCentre(zone_.kx0, ix) - z.center_ground_m.x, keyCentre(zone_.ky0, iy) - z.center_ground_m.y) > zr)
              continue;
            zone_top = std::max(zone_top, static_cast<double>(zone_.top_m[i]));
          }
        highest = std::max(highest, zone_top);
        std::snprintf(text, sizeof(text), " %d:%.2fm", z.id, zone_top);
        why_ += text;
      }
      why_ += "; ";
    }

    std::snprintf(text, sizeof(text), "map %zu nodes, obstacle above %.2f m; %d occupied, %d unknown of %d sectors; below %s: ",
                  tree_->size(), threshold_m_, occupied, unknown, c_.rows * c_.cols, safeland::toString(result.below));
    why_ += text;
    why_ += below_why;
    safeland::occupancy::computeGuidance(result, dirs_cam_, yaw, c_.steer_mode, why_);
    result.highest_obstacle_m = std::max(0.0, highest);
    result.valid = true;

    if (c_.save_every_n_frames && frame_index_ % *c_.save_every_n_frames == 0) {
      if (!save()) {
        result.reason = why_ + "; cannot write map to " + c_.save_path;
        return Status::error("cannot write map to " + c_.save_path);
      }
    }
    result.reason = why_;
    return Status::ok();
  }

 private:
  Status checkFrame(const Frame& frame) const {
    if (Status s = safeland::occupancy::checkDepthFrame(frame, c_.rows, c_.cols, "octomap"); !s.isOk()) return s;
    const auto& veh = frame.vehicle;
    if (!veh.valid) return Status::invalidInput("vehicle state invalid: the map needs the vehicle pose");
    if (!std::isfinite(veh.position_m.x) || !std::isfinite(veh.position_m.y) || !std::isfinite(veh.position_m.z) ||
        !std::isfinite(veh.yaw_rad))
      return Status::invalidInput("vehicle pose is not finite");
    if (!(veh.position_m.z > 0.0)) return Status::invalidInput("vehicle height above ground is not positive");
    // OctoMap keys cover +-32768 voxels around the origin; keep the footprint well inside.
    const double reach_m = 0.5 * 32768.0 * c_.resolution_m;
    if (std::fabs(veh.position_m.x) > reach_m || std::fabs(veh.position_m.y) > reach_m ||
        veh.position_m.z > 0.25 * reach_m)
      return Status::invalidInput("vehicle position is outside the map's range (+-" + std::to_string(reach_m) + " m)");
    if (!std::isfinite(frame.time_s)) return Status::invalidInput("frame time is not finite");
    if (std::isfinite(last_time_s_) && frame.time_s < last_time_s_)
      return Status::invalidInput("time went backwards (" + std::to_string(frame.time_s) + " s after " +
                                  std::to_string(last_time_s_) + " s)");
    return Status::ok();
  }

  void prepareGeometry(const safeland::CameraIntrinsics& k) {
    if (safeland::occupancy::sameIntrinsics(k, cached_k_)) return;
    cached_k_ = k;
    col_of_u_.resize(static_cast<size_t>(k.width_px));
    row_of_v_.resize(static_cast<size_t>(k.height_px));
    // Same split as quadrant_grid: cell c spans pixels [c*W/cols, (c+1)*W/cols).
    for (int c = 0; c < c_.cols; ++c)
      for (int u = c * k.width_px / c_.cols; u < (c + 1) * k.width_px / c_.cols; ++u) col_of_u_[static_cast<size_t>(u)] = c;
    for (int r = 0; r < c_.rows; ++r)
      for (int v = r * k.height_px / c_.rows; v < (r + 1) * k.height_px / c_.rows; ++v) row_of_v_[static_cast<size_t>(v)] = r;
    safeland::occupancy::cellDirectionsCamera(k, c_.rows, c_.cols, dirs_cam_);
    stride_ = std::max({1, (k.width_px + c_.cloud_max_width_px - 1) / c_.cloud_max_width_px, (k.height_px + c_.cloud_max_height_px - 1) / c_.cloud_max_height_px});
    block_min_.resize(static_cast<size_t>(k.width_px / stride_));
    block_sum_.resize(block_min_.size());
    block_count_.resize(block_min_.size());
  }

  double keyCentre(octomap::key_type k0, int i) const { return tree_->keyToCoord(static_cast<octomap::key_type>(k0 + i)); }

  /// Down-sample, project, voxel-filter and ray-cast one depth frame into the map (`k`: the depth
  /// image's pinhole).
  void insertDepth(const Frame& frame, const safeland::CameraIntrinsics& k) {
    const int s = stride_, bw = k.width_px / s, bh = k.height_px / s;
    const double height_m = frame.vehicle.position_m.z;
    const double px = frame.vehicle.position_m.x, py = frame.vehicle.position_m.y;
    // Camera axes to ground axes, taken from the framework so the convention cannot drift.
    const Vec2 ex = safeland::CameraModel::cameraToGroundAxes({1.0, 0.0}, frame.vehicle.yaw_rad);
    const Vec2 ey = safeland::CameraModel::cameraToGroundAxes({0.0, 1.0}, frame.vehicle.yaw_rad);
    cloud_->clear();
    cloud_->reserve(static_cast<size_t>(bw) * static_cast<size_t>(bh));
    auto zOf = [&](float d, int u, int v) -> float {
      if (!safeland::depth::isValid(d)) return kInf;
      if (!c_.depth_is_ray_length) return d;
      const double xn = (u - k.cx_px) / k.fx_px, yn = (v - k.cy_px) / k.fy_px;
      return static_cast<float>(d / std::sqrt(1.0 + xn * xn + yn * yn));
    };
    for (int by = 0; by < bh; ++by) {
      std::fill(block_min_.begin(), block_min_.end(), kInf);
      if (c_.downsample == Downsample::kMean) {
        std::fill(block_sum_.begin(), block_sum_.end(), 0.0f);
        std::fill(block_count_.begin(), block_count_.end(), 0);
        for (int v = by * s; v < (by + 1) * s; ++v) {
          const float* row = frame.depth_m.ptr<float>(v);
          for (int bx = 0; bx < bw; ++bx) {
            float sum = 0.0f;
            int count = 0;
            for (int u = bx * s; u < (bx + 1) * s; ++u) {
              const float z = zOf(row[u], u, v);
              if (z < kInf) {
                sum += z;
                ++count;
              }
            }
            block_sum_[static_cast<size_t>(bx)] += sum;
            block_count_[static_cast<size_t>(bx)] += count;
          }
        }
        for (int bx = 0; bx < bw; ++bx)
          if (block_count_[static_cast<size_t>(bx)] > 0)
            block_min_[static_cast<size_t>(bx)] = block_sum_[static_cast<size_t>(bx)] / block_count_[static_cast<size_t>(bx)];
      } else if (c_.downsample == Downsample::kMin) {
        for (int v = by * s; v < (by + 1) * s; ++v) {
          const float* row = frame.depth_m.ptr<float>(v);
          for (int bx = 0; bx < bw; ++bx) {
            float m = block_min_[static_cast<size_t>(bx)];
            for (int u = bx * s; u < (bx + 1) * s; ++u) m = std::min(m, zOf(row[u], u, v));
            block_min_[static_cast<size_t>(bx)] = m;
          }
        }
      } else {
        const int v = by * s + s / 2;
        const float* row = frame.depth_m.ptr<float>(v);
        for (int bx = 0; bx < bw; ++bx) block_min_[static_cast<size_t>(bx)] = zOf(row[bx * s + s / 2], bx * s + s / 2, v);
      }
      // The block's centre pixel carries its depth (at most half a stride of lateral error).
      const bool centred = c_.downsample != Downsample::kNearest;
      const double vc = centred ? by * s + 0.5 * (s - 1) : by * s + s / 2;
      const double yn = (vc - k.cy_px) / k.fy_px;
      for (int bx = 0; bx < bw; ++bx) {
        const float z = block_min_[static_cast<size_t>(bx)];
        if (!(z < kInf)) continue;
        const double uc = centred ? bx * s + 0.5 * (s - 1) : bx * s + s / 2;
        const double xc = (uc - k.cx_px) / k.fx_px * z, yc = yn * z;
        cloud_->push_back(pcl::PointXYZ(static_cast<float>(px + ex.x * xc + ey.x * yc),
                                        static_cast<float>(py + ex.y * xc + ey.y * yc),
                                        static_cast<float>(height_m - z)));
      }
    }
    cloud_->width = static_cast<std::uint32_t>(cloud_->size());
    cloud_->height = 1;
    cloud_->is_dense = true;
    filtered_.clear();
    if (!cloud_->empty()) {
      voxel_.setInputCloud(cloud_);
      voxel_.setLeafSize(static_cast<float>(voxel_leaf_m_), static_cast<float>(voxel_leaf_m_),
                         static_cast<float>(voxel_leaf_m_));
      voxel_.filter(filtered_);
    }
    scan_.clear();
    scan_.reserve(filtered_.size());
    for (const pcl::PointXYZ& p : filtered_.points) scan_.push_back(p.x, p.y, p.z);
    if (scan_.size() > 0)
      tree_->insertPointCloud(scan_, octomap::point3d(static_cast<float>(px), static_cast<float>(py),
                                                      static_cast<float>(height_m)),
                              max_range_m_, /*lazy_eval=*/false, /*discretize=*/false);
  }

  /// Rasterize the map over [x0, x1] x [y0, y1] (ground metres) for z from just below the ground up
  /// to z_top: per column, the highest obstacle voxel top and whether the ground or an obstacle
  /// was observed. Pruned leaves are spread over every column they cover.
  void rasterize(double x0, double y0, double x1, double y1, double z_top, ColumnRaster& out) const {
    const double res = c_.resolution_m;
    out.kx0 = tree_->coordToKey(x0);
    out.ky0 = tree_->coordToKey(y0);
    const octomap::key_type kx1 = tree_->coordToKey(x1), ky1 = tree_->coordToKey(y1);
    out.nx = kx1 - out.kx0 + 1;
    out.ny = ky1 - out.ky0 + 1;
    const size_t n = static_cast<size_t>(out.nx) * static_cast<size_t>(out.ny);
    out.top_m.assign(n, -kInf);
    out.seen.assign(n, 0);
    const double ground_band_top = std::max(threshold_m_, res);
    const octomap::OcTreeKey kmin(out.kx0, out.ky0, tree_->coordToKey(-1.5 * res));
    const octomap::OcTreeKey kmax(kx1, ky1, tree_->coordToKey(std::max(z_top, 0.0)));
    for (auto it = tree_->begin_leafs_bbx(kmin, kmax), end = tree_->end_leafs_bbx(); it != end; ++it) {
      const double size = it.getSize(), half = 0.5 * size;
      const octomap::point3d c = it.getCoordinate();
      const double zlo = c.z() - half, zhi = c.z() + half;
      const bool occupied = tree_->isNodeOccupied(*it);
      // The highest voxel of the leaf decides whether it reaches obstacle height.
      const bool obstacle = occupied && zhi - 0.5 * res >= threshold_m_;
      const bool ground = zlo < ground_band_top && zhi > -res;
      if (!obstacle && !ground) continue;
      const int ix0 = std::max(0, static_cast<int>(tree_->coordToKey(c.x() - half + 0.5 * res)) - static_cast<int>(out.kx0));
      const int ix1 = std::min(out.nx - 1, static_cast<int>(tree_->coordToKey(c.x() + half - 0.5 * res)) - static_cast<int>(out.kx0));
      const int iy0 = std::max(0, static_cast<int>(tree_->coordToKey(c.y() - half + 0.5 * res)) - static_cast<int>(out.ky0));
      const int iy1 = std::min(out.ny - 1, static_cast<int>(tree_->coordToKey(c.y() + half - 0.5 * res)) - static_cast<int>(out.ky0));
      for (int iy = iy0; iy <= iy1; ++iy)
        for (int ix = ix0; ix <= ix1; ++ix) {
          const size_t i = out.index(ix, iy);
          out.seen[i] = 1;
          if (obstacle) out.top_m[i] = std::max(out.top_m[i], static_cast<float>(zhi));
        }
    }
  }

  bool save() const {
    if (c_.save_path.empty() || !tree_) return true;
    const std::string tmp = c_.save_path + ".tmp";
    if (!tree_->writeBinaryConst(tmp)) return false;
    std::error_code ec;
    std::filesystem::rename(tmp, c_.save_path, ec);
    return !ec;
  }

  void saveQuietly() const {
    try {
      if (!save()) std::fprintf(stderr, "safeland.occupancy.octomap: cannot write map to %s\n", c_.save_path.c_str());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "safeland.occupancy.octomap: cannot write map to %s: %s\n", c_.save_path.c_str(), e.what());
    }
  }

  OctomapConfig c_;
  double threshold_m_ = 0.5;  ///< obstacle threshold of this frame (noise-adjusted)
  double voxel_leaf_m_ = 0.25;  ///< voxel_leaf_m, or resolution_m when unset
  double max_range_m_ = -1.0;   ///< max_range_m, or -1 (OctoMap's unlimited) when unset

  std::unique_ptr<octomap::OcTree> tree_;
  long long frame_index_ = 0;
  double last_time_s_ = kNaN;

  safeland::CameraIntrinsics cached_k_;
  int stride_ = 1;
  std::vector<int> col_of_u_, row_of_v_;
  std::vector<Vec2> dirs_cam_;
  std::vector<float> block_min_, block_sum_;
  std::vector<int> block_count_;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud_;
  pcl::PointCloud<pcl::PointXYZ> filtered_;
  pcl::VoxelGrid<pcl::PointXYZ> voxel_;
  octomap::Pointcloud scan_;
  ColumnRaster footprint_, column_, zone_;
  std::vector<int> cell_total_, cell_known_, cell_obstacle_;
  std::vector<double> cell_depth_sum_, cell_top_;
  std::string why_;
};

}  // namespace

SAFELAND_PLUGIN(OctomapOccupancy)
