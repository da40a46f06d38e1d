/// safeland.occupancy.quadrant_grid: the paper's descent guidance. The depth image is split into a
/// rows x cols grid (2 x 2 = the paper's quadrants); each cell gets its mean valid depth, its count
/// of invalid pixels and the share of pixels that stand above flat ground; the deepest free cell is
/// the freest; the range finder is cross-checked against the camera depth right below the drone.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/core/hal/intrin.hpp>
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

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

constexpr float kInf = std::numeric_limits<float>::infinity();

/// Sums over the valid pixels of one image region. Depth sums are kept in double across rows; the
/// per-row SIMD lanes are float (a row segment holds at most a few thousand pixels).
struct RegionStats {
  long long pixels = 0;
  long long valid = 0;
  long long obstacles = 0;
  double sum_depth = 0.0;     ///< raw image values (z or ray length)
  double sum_expected = 0.0;  ///< flat-ground expectation in the image's units
  float min_z = kInf;         ///< smallest valid depth along the optical axis

  void clear() { *this = RegionStats{}; }
};

/// Accumulates one row segment. A pixel is valid when finite and > 0 (NaN, 0, negative and inf are
/// invalid). z is the depth along the optical axis: the value itself, or value / k with
/// k = 1 / cos(theta) = sqrt(1 + x^2 + y^2) when the image stores ray length. A valid pixel is
/// obstacle evidence when z < limit_z (= H - obstacle_threshold_m), i.e. when it stands more than
/// the threshold above flat ground.
template <bool kRayLength>
void accumulateSpan(const float* d, const float* a_u, int n, float one_plus_b_v, float height_m, float limit_z,
                    RegionStats& s) {
  int u = 0;
  double sum_d = 0.0, sum_e = 0.0;
  long long valid = 0, obstacles = 0;
  float min_z = kInf;
#if CV_SIMD
  {
    const int lanes = cv::v_float32::nlanes;
    const cv::v_float32 vzero = cv::vx_setzero_f32(), vone = cv::vx_setall_f32(1.0f), vinf = cv::vx_setall_f32(kInf);
    const cv::v_float32 vlimit = cv::vx_setall_f32(limit_z), vh = cv::vx_setall_f32(height_m);
    const cv::v_float32 vb = cv::vx_setall_f32(one_plus_b_v);
    cv::v_float32 s_d = vzero, s_e = vzero, n_v = vzero, n_o = vzero, m_z = vinf;
    for (; u + lanes <= n; u += lanes) {
      const cv::v_float32 x = cv::vx_load(d + u);
      const cv::v_float32 ok = (x > vzero) & (x < vinf);
      cv::v_float32 z = x;
      if constexpr (kRayLength) {
        const cv::v_float32 k = cv::v_sqrt(vb + cv::vx_load(a_u + u));
        z = x / k;
        s_e += (vh * k) & ok;
      }
      s_d += x & ok;
      n_v += vone & ok;
      n_o += vone & (ok & (z < vlimit));
      m_z = cv::v_min(m_z, cv::v_select(ok, z, vinf));
    }
    sum_d = cv::v_reduce_sum(s_d);
    sum_e = cv::v_reduce_sum(s_e);
    valid = static_cast<long long>(cv::v_reduce_sum(n_v));
    obstacles = static_cast<long long>(cv::v_reduce_sum(n_o));
    min_z = cv::v_reduce_min(m_z);
  }
#endif
  for (; u < n; ++u) {
    const float x = d[u];
    if (!safeland::depth::isValid(x)) continue;
    float z = x;
    if constexpr (kRayLength) {
      const float k = std::sqrt(one_plus_b_v + a_u[u]);
      z = x / k;
      sum_e += height_m * k;
    }
    sum_d += x;
    ++valid;
    if (z < limit_z) ++obstacles;
    min_z = std::min(min_z, z);
  }
  s.pixels += n;
  s.valid += valid;
  s.obstacles += obstacles;
  s.sum_depth += sum_d;
  if constexpr (kRayLength) s.sum_expected += sum_e;
  s.min_z = std::min(s.min_z, min_z);
}

#if defined(__x86_64__) && defined(__GNUC__)
#define SAFELAND_QG_HAVE_AVX2 1
/// AVX2 build of accumulateSpan<false> (optical-axis depth, the default and the hot path), chosen at
/// run time when the CPU has AVX2: 8 lanes, two accumulator sets to hide the add latency, counts
/// kept as integers (a true compare mask is -1, so subtracting it counts).
__attribute__((target("avx2"))) void accumulateSpanZAvx2(const float* d, int n, float limit_z, RegionStats& s) {
  const __m256 vzero = _mm256_setzero_ps(), vinf = _mm256_set1_ps(kInf), vlimit = _mm256_set1_ps(limit_z);
  __m256 s_d0 = vzero, s_d1 = vzero, m_z0 = vinf, m_z1 = vinf;
  __m256i n_v0 = _mm256_setzero_si256(), n_v1 = n_v0, n_o0 = n_v0, n_o1 = n_v0;
  int u = 0;
  for (; u + 16 <= n; u += 16) {
    const __m256 x0 = _mm256_loadu_ps(d + u), x1 = _mm256_loadu_ps(d + u + 8);
    const __m256 pos0 = _mm256_cmp_ps(x0, vzero, _CMP_GT_OQ), pos1 = _mm256_cmp_ps(x1, vzero, _CMP_GT_OQ);
    const __m256 ok0 = _mm256_and_ps(pos0, _mm256_cmp_ps(x0, vinf, _CMP_LT_OQ));
    const __m256 ok1 = _mm256_and_ps(pos1, _mm256_cmp_ps(x1, vinf, _CMP_LT_OQ));
    const __m256 ob0 = _mm256_and_ps(pos0, _mm256_cmp_ps(x0, vlimit, _CMP_LT_OQ));
    const __m256 ob1 = _mm256_and_ps(pos1, _mm256_cmp_ps(x1, vlimit, _CMP_LT_OQ));
    s_d0 = _mm256_add_ps(s_d0, _mm256_and_ps(x0, ok0));
    s_d1 = _mm256_add_ps(s_d1, _mm256_and_ps(x1, ok1));
    n_v0 = _mm256_sub_epi32(n_v0, _mm256_castps_si256(ok0));
    n_v1 = _mm256_sub_epi32(n_v1, _mm256_castps_si256(ok1));
    n_o0 = _mm256_sub_epi32(n_o0, _mm256_castps_si256(ob0));
    n_o1 = _mm256_sub_epi32(n_o1, _mm256_castps_si256(ob1));
    m_z0 = _mm256_min_ps(_mm256_blendv_ps(vinf, x0, ok0), m_z0);
    m_z1 = _mm256_min_ps(_mm256_blendv_ps(vinf, x1, ok1), m_z1);
  }
  alignas(32) float f_d[8], f_m[8];
  alignas(32) int i_v[8], i_o[8];
  _mm256_store_ps(f_d, _mm256_add_ps(s_d0, s_d1));
  _mm256_store_ps(f_m, _mm256_min_ps(m_z0, m_z1));
  _mm256_store_si256(reinterpret_cast<__m256i*>(i_v), _mm256_add_epi32(n_v0, n_v1));
  _mm256_store_si256(reinterpret_cast<__m256i*>(i_o), _mm256_add_epi32(n_o0, n_o1));
  double sum_d = 0.0;
  long long valid = 0, obstacles = 0;
  float min_z = kInf;
  for (int i = 0; i < 8; ++i) {
    sum_d += f_d[i];
    valid += i_v[i];
    obstacles += i_o[i];
    min_z = std::min(min_z, f_m[i]);
  }
  for (; u < n; ++u) {
    const float x = d[u];
    if (!safeland::depth::isValid(x)) continue;
    sum_d += x;
    ++valid;
    if (x < limit_z) ++obstacles;
    min_z = std::min(min_z, x);
  }
  s.pixels += n;
  s.valid += valid;
  s.obstacles += obstacles;
  s.sum_depth += sum_d;
  s.min_z = std::min(s.min_z, min_z);
}
#endif

/// The parameters, one line each (defaults: the members' initial values).
struct QuadrantGridConfig {
  int rows = 2, cols = 2;
  double min_valid_fraction = 0.5, obstacle_threshold_m = 0.5, depth_noise_k = 0.001, noise_sigmas = 3.0;
  double occupied_fraction = 0.05, below_radius_m = 1.0, rangefinder_threshold_m = 0.5;
  bool depth_is_ray_length = false;
  bool prefer_rangefinder = false;  ///< flat_ground_altitude: rangefinder (true) or vehicle (false)
  bool require_rangefinder = true;
  safeland::occupancy::SteerMode steer_mode = safeland::occupancy::SteerMode::kAwayFromObstacles;
};

const safeland::ParamTable<QuadrantGridConfig>& quadrantGridParams() {
  using C = QuadrantGridConfig;
  static const safeland::ParamTable<C> table = [] {
    safeland::ParamTable<C> t;
    t.add(&C::rows, "rows", "", "grid rows over the depth image (2 x 2 = the paper's quadrants)").range(1, 32);
    t.add(&C::cols, "cols", "", "grid columns over the depth image").range(1, 32);
    t.add(&C::min_valid_fraction, "min_valid_fraction", "", "share of a cell's pixels that must hold valid depth; fewer makes the cell unknown").range(0.0, 1.0);
    t.add(&C::obstacle_threshold_m, "obstacle_threshold_m", "m", "a pixel is obstacle evidence when it stands more than this above flat ground").range(0.01, 100.0);
    t.add(&C::depth_noise_k, "depth_noise_k", "1/m",
          "depth noise model sigma = k * z^2 (stereo-like; 0.1 m at 10 m); the obstacle threshold "
          "is raised to noise_sigmas * sigma(H) when that is larger; 0 = noise-free depth")
        .range(0.0, 1.0);
    t.add(&C::noise_sigmas, "noise_sigmas", "", "how many noise sigmas a pixel must stand above flat ground").range(0.0, 10.0);
    t.add(&C::occupied_fraction, "occupied_fraction", "",
          "a cell (or the window below) is occupied when at least this share of its valid pixels is obstacle evidence")
        .range(0.001, 1.0);
    t.add(&C::depth_is_ray_length, "depth_is_ray_length", "",
          "the depth image stores ray length (flat ground = H / cos(theta), the paper's Eq. 5) "
          "instead of distance along the optical axis (flat ground = H)");
    t.choice(&C::prefer_rangefinder, "flat_ground_altitude", {{"vehicle", false}, {"rangefinder", true}},
             "height used for the flat-ground expectation: vehicle (vehicle state, else range finder) "
             "or rangefinder (range finder, else vehicle state)");
    t.add(&C::below_radius_m, "below_radius_m", "m", "half-width on the ground of the square window right below the drone (descent column)").range(0.05, 50.0);
    t.add(&C::rangefinder_threshold_m, "rangefinder_threshold_m", "m", "range finder vs mean camera depth below: a larger difference means something is below").range(0.01, 100.0);
    safeland::occupancy::addRequireRangefinder(t, &C::require_rangefinder);
    safeland::occupancy::addSteerMode(t, &C::steer_mode,
                                      "away_from_obstacles: free cell best aligned with the clearance gradient; freest_cell: "
                                      "the paper's deepest free cell");
    return t;
  }();
  return table;
}

class QuadrantGrid final : public safeland::OccupancyStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        StageKind::kOccupancy, "safeland.occupancy.quadrant_grid",
        "the paper's depth quadrants: mean depth per cell, obstacle evidence against flat ground, range-finder "
        "cross-check, steer towards the freest cell",
        quadrantGridParams().specs());
  }

  Status configure(const Params& p) override {
    c_ = quadrantGridParams().read(p);
    cached_k_ = safeland::CameraIntrinsics{};
    return Status::ok();
  }

  Status evaluate(const Frame& frame, const safeland::ZoneList* /*zones*/, OccupancyResult& result) override {
    safeland::occupancy::resetResult(result, c_.rows, c_.cols);
    if (Status s = checkFrame(frame); !s.isOk()) {
      result.reason = s.message();
      return s;
    }
    // The depth image's own pinhole (the image's intrinsics when the sizes are equal): cells,
    // rays and the window below are all in depth pixels.
    const safeland::CameraIntrinsics k = safeland::depth::DepthCamera::of(frame).intrinsics;
    prepareGeometry(k);

    // Heights: the range finder (a drop-out, NaN or <= 0 reading is "no reading") and the vehicle.
    const std::optional<double> rangefinder = safeland::occupancy::rangefinderReading(frame);
    const bool vehicle_ok = frame.vehicle.valid && std::isfinite(frame.vehicle.position_m.z) &&
                            frame.vehicle.position_m.z > 0.0;
    double height_m = std::numeric_limits<double>::quiet_NaN();
    bool height_from_vehicle = false;
    if (vehicle_ok && (!c_.prefer_rangefinder || !rangefinder)) {
      height_m = frame.vehicle.position_m.z;
      height_from_vehicle = true;
    } else if (rangefinder) {
      height_m = *rangefinder;
    }
    if (!std::isfinite(height_m)) {
      result.reason = "no altitude: no range-finder reading and no valid vehicle height";
      return Status::invalidInput(result.reason);
    }
    const double yaw_rad = frame.vehicle.valid ? frame.vehicle.yaw_rad : 0.0;

    // One pass over the image, cell by cell and row by row.
    const float h = static_cast<float>(height_m);
    // Noisy depth far away must not look like obstacles: the threshold grows with the noise at H.
    const double threshold_m =
        std::max(c_.obstacle_threshold_m, c_.noise_sigmas * c_.depth_noise_k * height_m * height_m);
    const float limit_z = static_cast<float>(height_m - threshold_m);
    for (RegionStats& s : acc_) s.clear();
    for (int r = 0; r < c_.rows; ++r) {
      for (int v = row_start_[static_cast<size_t>(r)]; v < row_start_[static_cast<size_t>(r) + 1]; ++v) {
        const float* row = frame.depth_m.ptr<float>(v);
        const float one_plus_b = static_cast<float>(1.0 + ray_b_v_[static_cast<size_t>(v)]);
        for (int c = 0; c < c_.cols; ++c) {
          const int u0 = col_start_[static_cast<size_t>(c)], u1 = col_start_[static_cast<size_t>(c) + 1];
          RegionStats& s = acc_[static_cast<size_t>(r * c_.cols + c)];
          if (c_.depth_is_ray_length)
            accumulateSpan<true>(row + u0, ray_a_u_.data() + u0, u1 - u0, one_plus_b, h, limit_z, s);
#ifdef SAFELAND_QG_HAVE_AVX2
          else if (use_avx2_)
            accumulateSpanZAvx2(row + u0, u1 - u0, limit_z, s);
#endif
          else
            accumulateSpan<false>(row + u0, nullptr, u1 - u0, one_plus_b, h, limit_z, s);
        }
      }
    }

    why_.clear();
    double highest_m = 0.0;
    int occupied = 0, unknown = 0;
    result.cells.resize(acc_.size());
    for (int r = 0; r < c_.rows; ++r) {
      for (int c = 0; c < c_.cols; ++c) {
        const size_t i = static_cast<size_t>(r * c_.cols + c);
        const RegionStats& s = acc_[i];
        OccupancyCell& cell = result.cells[i];
        cell.row = r;
        cell.col = c;
        cell.valid_pixels = static_cast<int>(s.valid);
        cell.invalid_pixels = static_cast<int>(s.pixels - s.valid);
        cell.mean_depth_m = s.valid > 0 ? s.sum_depth / static_cast<double>(s.valid)
                                        : std::numeric_limits<double>::quiet_NaN();
        cell.expected_depth_m = expectedDepth(s, r, c, height_m, k);
        cell.obstacle_fraction = s.valid > 0 ? static_cast<double>(s.obstacles) / static_cast<double>(s.valid) : 0.0;
        cell.state = classify(s);
        if (cell.state == CellState::kUnknown) ++unknown;
        if (cell.state == CellState::kOccupied) {
          ++occupied;
          highest_m = std::max(highest_m, height_m - static_cast<double>(s.min_z));
        }
      }
    }

    // The window right below the drone: a square of below_radius_m on flat ground, at least 3 px.
    below_.clear();
    const int half_u = std::max(1, static_cast<int>(std::lround(c_.below_radius_m * k.fx_px / height_m)));
    const int half_v = std::max(1, static_cast<int>(std::lround(c_.below_radius_m * k.fy_px / height_m)));
    const int cu = static_cast<int>(std::lround(k.cx_px)), cv_ = static_cast<int>(std::lround(k.cy_px));
    const int wu0 = std::clamp(cu - half_u, 0, k.width_px - 1), wu1 = std::clamp(cu + half_u, 0, k.width_px - 1);
    const int wv0 = std::clamp(cv_ - half_v, 0, k.height_px - 1), wv1 = std::clamp(cv_ + half_v, 0, k.height_px - 1);
    for (int v = wv0; v <= wv1; ++v) {
      const float one_plus_b = static_cast<float>(1.0 + ray_b_v_[static_cast<size_t>(v)]);
      const float* row = frame.depth_m.ptr<float>(v) + wu0;
      if (c_.depth_is_ray_length)
        accumulateSpan<true>(row, ray_a_u_.data() + wu0, wu1 - wu0 + 1, one_plus_b, h, limit_z, below_);
      else
        accumulateSpan<false>(row, nullptr, wu1 - wu0 + 1, one_plus_b, h, limit_z, below_);
    }
    const CellState window_state = classify(below_);
    // Mean depth below along the optical axis: what a vertical range finder should read.
    double camera_below_m = std::numeric_limits<double>::quiet_NaN();
    if (below_.valid > 0) {
      camera_below_m = c_.depth_is_ray_length ? meanZBelow(frame, wu0, wu1, wv0, wv1)
                                   : below_.sum_depth / static_cast<double>(below_.valid);
    }

    char text[200];
    std::string below_why;
    bool below_occupied = false;
    if (window_state == CellState::kOccupied) {
      below_occupied = true;
      std::snprintf(text, sizeof(text), "%.0f%% of the window below stands above flat ground",
                    100.0 * static_cast<double>(below_.obstacles) / static_cast<double>(below_.valid));
      below_why = text;
      highest_m = std::max(highest_m, height_m - static_cast<double>(below_.min_z));
    }
    if (rangefinder && window_state != CellState::kUnknown && std::isfinite(camera_below_m)) {
      result.rangefinder_disagreement_m = std::fabs(*rangefinder - camera_below_m);
      if (result.rangefinder_disagreement_m > c_.rangefinder_threshold_m) {
        below_occupied = true;
        safeland::occupancy::appendRangefinderDisagrees(below_why, *rangefinder, "camera", camera_below_m);
        highest_m = std::max(highest_m, height_m - std::min(*rangefinder, camera_below_m));
      }
    }
    // The beam itself is one more depth sample when the flat-ground height does not come from it.
    if (rangefinder && height_from_vehicle && height_m - *rangefinder > c_.obstacle_threshold_m) {
      below_occupied = true;
      safeland::occupancy::appendRangefinderShort(below_why, *rangefinder, height_m);
      highest_m = std::max(highest_m, height_m - *rangefinder);
    }
    if (below_occupied) {
      result.below = CellState::kOccupied;
    } else if (!rangefinder && c_.require_rangefinder) {
      result.below = CellState::kUnknown;
      below_why = "no range-finder reading";
    } else if (window_state == CellState::kUnknown) {
      result.below = CellState::kUnknown;
      std::snprintf(text, sizeof(text), "only %lld of %lld pixels below hold valid depth", below_.valid, below_.pixels);
      below_why = text;
    } else {
      result.below = CellState::kFree;
      below_why = rangefinder ? "camera and range finder agree" : "camera only";
    }

    std::snprintf(text, sizeof(text), "H %.2f m (%s), obstacle above %.2f m; %d occupied, %d unknown of %d cells; below %s: ", height_m,
                  height_from_vehicle ? "vehicle" : "range finder", threshold_m, occupied, unknown, c_.rows * c_.cols,
                  safeland::toString(result.below));
    why_ = text;
    why_ += below_why;
    safeland::occupancy::computeGuidance(result, dirs_cam_, yaw_rad, c_.steer_mode, why_);
    result.highest_obstacle_m = std::max(0.0, highest_m);
    result.valid = true;
    result.reason = why_;
    return Status::ok();
  }

 private:
  Status checkFrame(const Frame& frame) const {
    if (Status s = safeland::occupancy::checkDepthFrame(frame, c_.rows, c_.cols, "quadrant_grid"); !s.isOk()) return s;
    if (frame.vehicle.valid && !std::isfinite(frame.vehicle.yaw_rad))
      return Status::invalidInput("vehicle yaw is not finite");
    return Status::ok();
  }

  /// Cell boundaries, ray factors and cell directions depend only on the intrinsics and the grid.
  void prepareGeometry(const safeland::CameraIntrinsics& k) {
    if (safeland::occupancy::sameIntrinsics(k, cached_k_)) return;
    cached_k_ = k;
    col_start_.resize(static_cast<size_t>(c_.cols) + 1);
    row_start_.resize(static_cast<size_t>(c_.rows) + 1);
    for (int c = 0; c <= c_.cols; ++c) col_start_[static_cast<size_t>(c)] = c * k.width_px / c_.cols;
    for (int r = 0; r <= c_.rows; ++r) row_start_[static_cast<size_t>(r)] = r * k.height_px / c_.rows;
    ray_a_u_.resize(static_cast<size_t>(k.width_px));
    ray_b_v_.resize(static_cast<size_t>(k.height_px));
    for (int u = 0; u < k.width_px; ++u) {
      const double x = (u - k.cx_px) / k.fx_px;
      ray_a_u_[static_cast<size_t>(u)] = static_cast<float>(x * x);
    }
    for (int v = 0; v < k.height_px; ++v) {
      const double y = (v - k.cy_px) / k.fy_px;
      ray_b_v_[static_cast<size_t>(v)] = y * y;
    }
    acc_.assign(static_cast<size_t>(c_.rows * c_.cols), RegionStats{});
    safeland::occupancy::cellDirectionsCamera(k, c_.rows, c_.cols, dirs_cam_);
  }

  CellState classify(const RegionStats& s) const {
    if (s.valid == 0 || static_cast<double>(s.valid) < c_.min_valid_fraction * static_cast<double>(s.pixels))
      return CellState::kUnknown;
    if (static_cast<double>(s.obstacles) >= c_.occupied_fraction * static_cast<double>(s.valid))
      return CellState::kOccupied;
    return CellState::kFree;
  }

  /// Flat-ground expectation in the image's units: H for z depth; for ray length the mean of
  /// H / cos(theta) over the valid pixels (the cell centre's value when none is valid).
  double expectedDepth(const RegionStats& s, int r, int c, double height_m, const safeland::CameraIntrinsics& k) const {
    if (!c_.depth_is_ray_length) return height_m;
    if (s.valid > 0) return s.sum_expected / static_cast<double>(s.valid);
    const safeland::Vec2 centre{(c + 0.5) * k.width_px / c_.cols - 0.5, (r + 0.5) * k.height_px / c_.rows - 0.5};
    return safeland::CameraModel(k).flatGroundRayLengthM(centre, height_m);
  }

  /// Mean z (optical-axis depth) of the valid pixels of the window, for ray-length images.
  double meanZBelow(const Frame& frame, int u0, int u1, int v0, int v1) const {
    double sum = 0.0;
    long long n = 0;
    for (int v = v0; v <= v1; ++v) {
      const float* row = frame.depth_m.ptr<float>(v);
      for (int u = u0; u <= u1; ++u) {
        const float x = row[u];
        if (!safeland::depth::isValid(x)) continue;
        sum += x / std::sqrt(1.0 + ray_a_u_[static_cast<size_t>(u)] + ray_b_v_[static_cast<size_t>(v)]);
        ++n;
      }
    }
    return n > 0 ? sum / static_cast<double>(n) : std::numeric_limits<double>::quiet_NaN();
  }

#ifdef SAFELAND_QG_HAVE_AVX2
  const bool use_avx2_ = __builtin_cpu_supports("avx2");
#endif
  QuadrantGridConfig c_;

  safeland::CameraIntrinsics cached_k_;
  std::vector<int> col_start_, row_start_;
  std::vector<float> ray_a_u_;
  std::vector<double> ray_b_v_;
  std::vector<RegionStats> acc_;
  RegionStats below_;
  std::vector<safeland::Vec2> dirs_cam_;
  std::string why_;
};

}  // namespace

SAFELAND_PLUGIN(QuadrantGrid)
