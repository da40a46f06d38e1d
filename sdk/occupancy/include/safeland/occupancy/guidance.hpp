#pragma once
/// Descent guidance shared by the occupancy stages (quadrant_grid and octomap): given classified
/// cells of a rows x cols grid over the camera footprint, pick the freest cell and say where to
/// steer. Both stages call the same code so that a decision stage sees the same semantics whichever
/// occupancy plugin the pipeline uses. Header-only, in the SDK (target safeland::occupancy) so that
/// no plugin reads another's folder.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include <safeland/camera_model.hpp>
#include <safeland/params.hpp>
#include <safeland/status.hpp>
#include <safeland/types.hpp>

namespace safeland::occupancy {

/// How the steer target is chosen among the free cells.
enum class SteerMode {
  /// Towards the free cell best aligned with the clearance gradient (away from shallow cells).
  kAwayFromObstacles,
  /// The paper's rule: towards the free cell with the largest mean depth (clearance).
  kFreestCell,
};

inline bool parseSteerMode(const std::string& text, SteerMode& mode) {
  if (text == "away_from_obstacles") {
    mode = SteerMode::kAwayFromObstacles;
    return true;
  }
  if (text == "freest_cell") {
    mode = SteerMode::kFreestCell;
    return true;
  }
  return false;
}

/// Reads the `steer_mode` parameter into `mode`; an unknown value is a configuration error.
inline Status readSteerMode(const Params& p, SteerMode& mode) {
  if (!parseSteerMode(p.getString("steer_mode"), mode))
    return Status::error("steer_mode: unknown value '" + p.getString("steer_mode") + "'");
  return Status::ok();
}

/// The `steer_mode` parameter; each stage words its own description.
inline ParamSpec steerModeParam(const std::string& description) {
  return ParamSpec::text("steer_mode", "away_from_obstacles", description)
      .oneOf({"away_from_obstacles", "freest_cell"});
}

/// The `require_rangefinder` parameter, the same in both stages.
inline ParamSpec requireRangefinderParam() {
  return ParamSpec::boolean("require_rangefinder", true,
                            "without a range-finder reading the area below is at best unknown, never free");
}

/// The same two parameters as lines of a stage's ParamTable: steer_mode as a SteerMode member
/// (default: the member's initial value), require_rangefinder as a bool member.
template <class C, class Member>
ParamSpec& addSteerMode(ParamTable<C>& table, Member member, std::string description) {
  return table.choice(member, "steer_mode",
                      {{"away_from_obstacles", SteerMode::kAwayFromObstacles}, {"freest_cell", SteerMode::kFreestCell}},
                      std::move(description));
}
template <class C, class Member>
ParamSpec& addRequireRangefinder(ParamTable<C>& table, Member member) {
  return table.add(member, "require_rangefinder", "", "without a range-finder reading the area below is at best unknown, never free");
}

/// Clears `result` for a new frame, keeping the capacity of its cells and reason.
inline void resetResult(OccupancyResult& result, int rows, int cols) {
  result.valid = false;
  result.rows = rows;
  result.cols = cols;
  result.cells.clear();
  result.freest_cell = -1;
  result.steer_direction_ground = {0.0, 0.0};
  result.steer_magnitude = 0.0;
  result.below = CellState::kUnknown;
  result.rangefinder_disagreement_m = std::numeric_limits<double>::quiet_NaN();
  result.highest_obstacle_m = 0.0;
  result.reason.clear();
}

/// Unit vectors (camera axes) from the point below the drone to the centre of each cell of a rows x
/// cols split of the image, seen on flat ground. A cell whose centre is right below gets (0, 0).
inline void cellDirectionsCamera(const CameraIntrinsics& k, int rows, int cols, std::vector<Vec2>& out) {
  out.assign(static_cast<size_t>(rows) * static_cast<size_t>(cols), Vec2{});
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      // Cell c spans pixels [c*W/cols, (c+1)*W/cols); its centre in pixel coordinates:
      const double u = (c + 0.5) * k.width_px / cols - 0.5;
      const double v = (r + 0.5) * k.height_px / rows - 0.5;
      const double x = (u - k.cx_px) / k.fx_px;
      const double y = (v - k.cy_px) / k.fy_px;
      const double n = std::hypot(x, y);
      // Half a pixel off centre counts as "below" (odd grids put a cell there).
      const double eps = 0.5 / std::max(k.fx_px, k.fy_px);
      out[static_cast<size_t>(r * cols + c)] = n > eps ? Vec2{x / n, y / n} : Vec2{0.0, 0.0};
    }
  }
}

/// Clearance of a cell: how much deeper than flat ground it looks (<= 0 with obstacles). NaN when
/// the cell has no measured mean.
inline double cellClearance(const OccupancyCell& cell) {
  if (!std::isfinite(cell.mean_depth_m) || !std::isfinite(cell.expected_depth_m)) return std::nan("");
  return cell.mean_depth_m - cell.expected_depth_m;
}

/// Appends to `why` that the range finder disagrees with the `source` ("camera", "map") depth below.
inline void appendRangefinderDisagrees(std::string& why, double rangefinder_m, const char* source, double below_m) {
  char text[160];
  std::snprintf(text, sizeof(text), "%srange finder %.2f m vs %s %.2f m below (relocate)", why.empty() ? "" : ", ",
                rangefinder_m, source, below_m);
  why += text;
}

/// Appends to `why` that the range-finder beam is shorter than the vehicle height (something below).
inline void appendRangefinderShort(std::string& why, double rangefinder_m, double height_m) {
  char text[160];
  std::snprintf(text, sizeof(text), "%srange finder %.2f m is %.2f m short of the vehicle height",
                why.empty() ? "" : ", ", rangefinder_m, height_m - rangefinder_m);
  why += text;
}

/// Fills freest_cell, steer_direction_ground and steer_magnitude of `result` (cells and below must
/// be set) and appends a short explanation to `why`.
///
/// - freest_cell: the free cell with the largest clearance (the paper's largest mean depth; with the
///   flat-ground expectation subtracted so that ray-length depth does not favour the corners).
/// - No obstacle evidence (no occupied cell and below not occupied): stay, direction (0, 0),
///   magnitude 0. Flat ground raises nothing.
/// - Otherwise the target is a free cell (never an unknown or occupied one): in kFreestCell mode the
///   freest cell; in kAwayFromObstacles mode the free cell whose direction best matches the
///   clearance gradient sum_i (clearance_i - mean clearance) * dir_i, so that an obstacle in one
///   quadrant sends the drone to the opposite quadrant rather than to a tie-broken neighbour.
/// - Magnitude: 1 when the area below is occupied (move a full cell), else the largest obstacle
///   fraction of the occupied cells.
inline void computeGuidance(OccupancyResult& result, const std::vector<Vec2>& dirs_cam, double yaw_rad,
                            SteerMode mode, std::string& why) {
  result.freest_cell = -1;
  result.steer_direction_ground = {0.0, 0.0};
  result.steer_magnitude = 0.0;
  const int n = static_cast<int>(result.cells.size());

  double best_clearance = -std::numeric_limits<double>::infinity();
  double clearance_sum = 0.0;
  int clearance_count = 0;
  double max_obstacle_fraction = 0.0;
  bool any_occupied = false;
  for (int i = 0; i < n; ++i) {
    const OccupancyCell& cell = result.cells[static_cast<size_t>(i)];
    const double c = cellClearance(cell);
    if (cell.state != CellState::kUnknown && std::isfinite(c)) {
      clearance_sum += c;
      ++clearance_count;
    }
    if (cell.state == CellState::kOccupied) {
      any_occupied = true;
      max_obstacle_fraction = std::max(max_obstacle_fraction, cell.obstacle_fraction);
    }
    if (cell.state == CellState::kFree && std::isfinite(c) && c > best_clearance) {
      best_clearance = c;
      result.freest_cell = i;
    }
  }

  const bool below_occupied = result.below == CellState::kOccupied;
  if (!any_occupied && !below_occupied) {
    why += "; no obstacle evidence, stay";
    return;
  }
  int target = result.freest_cell;
  if (mode == SteerMode::kAwayFromObstacles && clearance_count > 0) {
    const double mean_clearance = clearance_sum / clearance_count;
    Vec2 g{0.0, 0.0};
    for (int i = 0; i < n; ++i) {
      const OccupancyCell& cell = result.cells[static_cast<size_t>(i)];
      const double c = cellClearance(cell);
      if (cell.state == CellState::kUnknown || !std::isfinite(c)) continue;
      g.x += (c - mean_clearance) * dirs_cam[static_cast<size_t>(i)].x;
      g.y += (c - mean_clearance) * dirs_cam[static_cast<size_t>(i)].y;
    }
    const double g_norm = std::hypot(g.x, g.y);
    if (g_norm > 1e-9) {
      double best_dot = -std::numeric_limits<double>::infinity();
      double best_c = -std::numeric_limits<double>::infinity();
      for (int i = 0; i < n; ++i) {
        const OccupancyCell& cell = result.cells[static_cast<size_t>(i)];
        const double c = cellClearance(cell);
        if (cell.state != CellState::kFree || !std::isfinite(c)) continue;
        const Vec2 d = dirs_cam[static_cast<size_t>(i)];
        const double dot = (d.x * g.x + d.y * g.y) / g_norm;
        // Ties (within 1e-6) go to the larger clearance.
        if (dot > best_dot + 1e-6 || (std::fabs(dot - best_dot) <= 1e-6 && c > best_c)) {
          best_dot = dot;
          best_c = c;
          target = i;
        }
      }
    }
  }
  char text[160];
  if (target < 0) {
    why += "; obstacle evidence but no free cell to steer to, stay";
    return;
  }
  const Vec2 d = dirs_cam[static_cast<size_t>(target)];
  if (d.x == 0.0 && d.y == 0.0) {
    why += "; the best free cell is right below, stay";
    return;
  }
  Vec2 g = CameraModel::cameraToGroundAxes(d, yaw_rad);
  const double norm = std::hypot(g.x, g.y);
  result.steer_direction_ground = {g.x / norm, g.y / norm};
  result.steer_magnitude = below_occupied ? 1.0 : std::min(1.0, max_obstacle_fraction);
  std::snprintf(text, sizeof(text), "; steer %.2f towards cell %d (r%d c%d)", result.steer_magnitude, target,
                result.cells[static_cast<size_t>(target)].row, result.cells[static_cast<size_t>(target)].col);
  why += text;
}

}  // namespace safeland::occupancy
