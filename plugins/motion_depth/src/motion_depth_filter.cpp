// safeland.filter.motion_depth: depth along the optical axis from the drone's own motion, for a
// single downward camera. Heights measured on keyframe pairs are kept in a ground-frame map, so a
// vertical descent (no parallax below the drone) still sees what was measured on the approach.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <spdlog/spdlog.h>

#include <safeland/depth.hpp>
#include <safeland/plugin.hpp>

#include "parallax.hpp"

namespace {

using namespace safeland;
using motion_depth::ParallaxParams;
using motion_depth::ParallaxResult;
using motion_depth::View;

constexpr float kUnknown = std::numeric_limits<float>::quiet_NaN();

/// cv::resize(src, dst, size, 0, 0, INTER_NEAREST) of a CV_32FC1 image, pixel for pixel (the same
/// source index, floor(x / (dst / src)), as OpenCV 4's resizeNN), but each distinct source row is
/// expanded once and copied to the destination rows that repeat it: OpenCV gathers every pixel of
/// every row, which cost a third of a frame rendered from the map at 1280x720.
void upscaleNearest(const cv::Mat& src, cv::Mat& dst, cv::Size size) {
  CV_Assert(src.type() == CV_32FC1);
  if (src.size() == size) {
    src.copyTo(dst);
    return;
  }
  dst.create(size, CV_32FC1);
  thread_local std::vector<int> x_ofs;
  x_ofs.resize(size.width);
  // As cv::resize computes them (the inverse of dst / src, not src / dst: they may differ in the last bit).
  const double ifx = 1.0 / (static_cast<double>(size.width) / src.cols), ify = 1.0 / (static_cast<double>(size.height) / src.rows);
  for (int x = 0; x < size.width; ++x) x_ofs[x] = std::min(cvFloor(x * ifx), src.cols - 1);
  int last_sy = -1;
  for (int y = 0; y < size.height; ++y) {
    const int sy = std::min(cvFloor(y * ify), src.rows - 1);
    float* d = dst.ptr<float>(y);
    if (sy == last_sy) {
      std::copy_n(dst.ptr<float>(y - 1), size.width, d);
      continue;
    }
    const float* srow = src.ptr<float>(sy);
    for (int x = 0; x < size.width; ++x) d[x] = srow[x_ofs[x]];
    last_sy = sy;
  }
}

struct MotionDepthConfig {
  bool replace = false;  ///< mode: replace (true) or fill (false)
  int working_width_px = 640;
  double baseline_ratio = 0.06, max_baseline_ratio = 0.5;
  ParallaxParams parallax;  ///< its defaults are the parameters' defaults
  double map_cell_m = 0.25, map_extent_m = 400.0;
};

/// The parameters, one line each (defaults: the members' initial values).
const ParamTable<MotionDepthConfig>& motionDepthParams() {
  using C = MotionDepthConfig;
  static const ParamTable<C> table = [] {
    ParamTable<C> t;
    t.choice(&C::replace, "mode", {{"fill", false}, {"replace", true}},
             "fill: keep the frame's own valid depth and fill the rest; replace: motion depth only");
    t.add(&C::working_width_px, "working_width_px", "px", "images are measured at this width (never upscaled)").range(64, 4096);
    t.add(&C::baseline_ratio, "baseline_ratio", "", "a keyframe pair is measured once baseline / height reaches this").range(0.005, 1);
    t.add(&C::max_baseline_ratio, "max_baseline_ratio", "", "beyond this the keyframe is replaced without measuring (too little overlap)")
        .range(0.01, 10);
    t.add([](C& c) -> double& { return c.parallax.max_orthogonal_px; }, "max_orthogonal_px", "px",
          "residual flow across the baseline above this: moving object or mismatch (unknown)")
        .range(0, 100);
    t.add([](C& c) -> double& { return c.parallax.max_round_trip_px; }, "max_round_trip_px", "px",
          "forward-backward flow disagreement above this: occlusion (unknown)")
        .range(0, 100);
    t.add([](C& c) -> double& { return c.parallax.min_gradient; }, "min_gradient", "grey levels/px",
          "pixels with less image gradient are unknown (no texture)")
        .range(0, 255);
    t.add([](C& c) -> int& { return c.parallax.ground_residual_degree; }, "ground_residual_degree", "",
          "degree of the smooth ground residual (lens distortion, terrain, homography error) subtracted after the homography; 0: none")
        .range(0, 3);
    t.add([](C& c) -> int& { return c.parallax.median_min_measured; }, "median_min_measured", "pixels",
          "measured pixels of the 5x5 median window (the pixel included) needed for a depth; fewer: unknown")
        .range(1, 25);
    t.choice([](C& c) -> int& { return c.parallax.flow_preset; }, "flow_preset",
             {{"ultrafast", cv::DISOpticalFlow::PRESET_ULTRAFAST}, {"fast", cv::DISOpticalFlow::PRESET_FAST},
              {"medium", cv::DISOpticalFlow::PRESET_MEDIUM}},
             "dense residual flow (cv::DISOpticalFlow preset): medium is the most accurate, "
             "fast and ultrafast 2-3 times faster (README.md has the trade)");
    t.add(&C::map_cell_m, "map_cell_m", "m", "cell of the ground-frame height map").range(0.01, 10);
    t.add(&C::map_extent_m, "map_extent_m", "m", "side of the square height map, centred where the filter first saw the drone")
        .range(1, 10000);
    return t;
  }();
  return table;
}

class MotionDepthFilter final : public FrameFilterStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        kKind, "safeland.filter.motion_depth",
        "depth from motion parallax for one downward camera: ground homography (vehicle state + RANSAC), DIS residual "
        "flow, heights kept in a ground map; NaN where unknown (hover, no texture, moving objects)",
        motionDepthParams().specs());
  }

  Status configure(const Params& p) override {
    c_ = motionDepthParams().read(p);
    const int cells = static_cast<int>(std::ceil(c_.map_extent_m / c_.map_cell_m));
    if (cells > 16384) return Status::invalidInput("motion_depth: map_extent_m / map_cell_m must be at most 16384 cells");
    if (c_.max_baseline_ratio <= c_.baseline_ratio) return Status::invalidInput("motion_depth: max_baseline_ratio must exceed baseline_ratio");
    map_cells_ = cells;
    reset();
    return Status::ok();
  }

  void reset() override {
    have_key_ = false;
    have_map_ = false;
    height_map_.create(map_cells_, map_cells_, CV_32FC1);
    height_map_.setTo(kUnknown);
    map_update_.create(map_cells_, map_cells_, CV_32SC1);
    map_update_.setTo(0);
    update_ = 0;
  }

  Status filter(const Frame& in, Frame& out) override {
    if (in.image_bgr.empty()) return Status::invalidInput("motion_depth: frame has no image");
    if (in.image_bgr.type() != CV_8UC3) return Status::invalidInput("motion_depth: image must be CV_8UC3");
    if (!in.intrinsics.isValid()) return Status::invalidInput("motion_depth: invalid camera intrinsics");
    const std::string mismatch = intrinsicsSizeMismatch(in.intrinsics, in.image_bgr.cols, in.image_bgr.rows, "image");
    if (!mismatch.empty()) return Status::invalidInput("motion_depth: " + mismatch);
    cv::Mat own_depth = std::move(out.depth_m);  // this stage's buffer from the last frame
    out = in;
    const double height_m = in.altitudeM();
    View& current = current_;  // reused: its grey buffer is kept across frames
    current.gray.release();
    bool have_view = false;
    std::string reason;
    if (!in.vehicle.valid || !std::isfinite(in.vehicle.position_m.x) || !std::isfinite(in.vehicle.position_m.y)) {
      reason = "no vehicle state: depth unknown";
    } else if (!std::isfinite(height_m) || height_m <= 0.0) {
      reason = "no valid altitude: depth unknown";
    } else {
      makeView(in, height_m, current);
      have_view = true;
      reason = measure(in, current);
    }
    // Why the depth is what it is: at debug level (the frame has no field for it; see README.md).
    if (reason.rfind("waiting", 0) != 0) spdlog::debug("motion_depth: frame {}: {}", in.sequence, reason);

    // Depth of every working pixel from the map (NaN where nothing was measured), at the input size.
    working_depth_.create(have_view ? view_size_ : cv::Size(1, 1), CV_32FC1);
    working_depth_.setTo(kUnknown);
    if (have_map_ && have_view) renderFromMap(current, working_depth_);
    upscaleNearest(working_depth_, own_depth, in.image_bgr.size());
    if (!c_.replace && in.hasDepth() && in.depth_m.type() == CV_32FC1 && in.depth_m.size() == own_depth.size()) {
      // The sensor's valid samples (finite, > 0), into buffers kept across frames.
      depth::validMask(in.depth_m, sensor_valid_, finite_);
      in.depth_m.copyTo(own_depth, sensor_valid_);
    }
    out.depth_m = own_depth;
    return Status::ok();
  }

 private:
  // The view's geometry at the working size; its grey image only when a frame is measured or kept
  // (grey(): most frames are only rendered from the map and need none).
  void makeView(const Frame& in, double height_m, View& view) {
    const double scale = std::min(1.0, static_cast<double>(c_.working_width_px) / in.image_bgr.cols);
    const cv::Size size(std::max(8, static_cast<int>(std::lround(in.image_bgr.cols * scale))),
                        std::max(8, static_cast<int>(std::lround(in.image_bgr.rows * scale))));
    view_size_ = size;
    const double sx = static_cast<double>(size.width) / in.image_bgr.cols, sy = static_cast<double>(size.height) / in.image_bgr.rows;
    view.fx_px = in.intrinsics.fx_px * sx;
    view.fy_px = in.intrinsics.fy_px * sy;
    view.cx_px = (in.intrinsics.cx_px + 0.5) * sx - 0.5;
    view.cy_px = (in.intrinsics.cy_px + 0.5) * sy - 0.5;
    view.height_m = height_m;
    view.vehicle = in.vehicle;
  }

  void grey(const Frame& in, View& view) {
    if (!view.gray.empty()) return;
    cv::cvtColor(in.image_bgr, gray_full_, cv::COLOR_BGR2GRAY);
    if (view_size_ == gray_full_.size()) view.gray = gray_full_;
    else cv::resize(gray_full_, gray_small_, view_size_, 0, 0, cv::INTER_AREA), view.gray = gray_small_;
  }

  std::string measure(const Frame& in, View& current) {
    if (!have_map_) {  // the map is centred where the drone is first seen
      map_origin_m_ = {current.vehicle.position_m.x - 0.5 * map_cells_ * c_.map_cell_m, current.vehicle.position_m.y - 0.5 * map_cells_ * c_.map_cell_m};
    }
    if (!have_key_) {
      grey(in, current);
      keepKey(current);
      return "waiting for a baseline (first keyframe)";
    }
    const double baseline_m = std::hypot(current.vehicle.position_m.x - key_.vehicle.position_m.x,
                                         current.vehicle.position_m.y - key_.vehicle.position_m.y);
    const double ratio = baseline_m / current.height_m;
    if (ratio > c_.max_baseline_ratio) {
      grey(in, current);
      keepKey(current);
      return fmt::format("keyframe replaced: baseline / height {:.3f} beyond {:.3f}", ratio, c_.max_baseline_ratio);
    }
    if (ratio < c_.baseline_ratio) return fmt::format("waiting for a baseline: baseline / height {:.3f} < {:.3f}", ratio, c_.baseline_ratio);
    grey(in, current);
    motion_depth::depthFromParallax(key_, current, c_.parallax, result_);
    keepKey(current);
    if (!result_.ok) return "pair not measured: " + result_.reason;
    updateMap(current, result_.depth_m);
    return "measured: " + result_.reason;
  }

  void keepKey(const View& view) {
    view.gray.copyTo(key_gray_);  // our own copy: the frame's buffers are reused
    key_ = view;
    key_.gray = key_gray_;
    have_key_ = true;
  }

  bool cellOf(double x_m, double y_m, int& col, int& row) const {
    col = static_cast<int>(std::floor((x_m - map_origin_m_.x) / c_.map_cell_m));
    row = static_cast<int>(std::floor((y_m - map_origin_m_.y) / c_.map_cell_m));
    return col >= 0 && row >= 0 && col < map_cells_ && row < map_cells_;
  }

  /// Ground position of the surface seen at working pixel (u, v) at depth z, for one view.
  struct Projector {
    double cx, cy, inv_fx, inv_fy, c, s, x0, y0;
    explicit Projector(const View& v)
        : cx(v.cx_px), cy(v.cy_px), inv_fx(1.0 / v.fx_px), inv_fy(1.0 / v.fy_px), c(std::cos(v.vehicle.yaw_rad)),
          s(std::sin(v.vehicle.yaw_rad)), x0(v.vehicle.position_m.x), y0(v.vehicle.position_m.y) {}
    Vec2 operator()(double u, double w, double z) const {
      const double ox = (u - cx) * z * inv_fx, oy = (w - cy) * z * inv_fy;
      return {x0 + c * ox - s * oy, y0 + s * ox + c * oy};
    }
  };

  // A cell takes the highest surface any pixel of this pair measured in it (an obstacle's edge is
  // never averaged down to the ground), and replaces what older pairs said (things move).
  void updateMap(const View& view, const cv::Mat& depth) {
    ++update_;
    const Projector surfacePoint(view);
    for (int y = 0; y < depth.rows; ++y) {
      const float* z = depth.ptr<float>(y);
      for (int x = 0; x < depth.cols; ++x) {
        if (!std::isfinite(z[x])) continue;
        const Vec2 p = surfacePoint(x, y, z[x]);
        int col, row;
        if (!cellOf(p.x, p.y, col, row)) continue;
        float& h = height_map_.at<float>(row, col);
        int& stamp = map_update_.at<int>(row, col);
        const float measured = static_cast<float>(view.height_m - z[x]);
        h = stamp == update_ ? std::max(h, measured) : measured;
        stamp = update_;
      }
    }
    have_map_ = true;
  }

  // Depth = height - surface height, the nearest surface along each pixel's ray: every measured cell
  // in view is drawn at its own height (z-buffer, nearest wins). Looking up the cell under a pixel's
  // ground point instead finds the ground beyond a tall roof (its top projects further out than its
  // foot), and would render the roof "flat". Only cells whose ground point lies in the image can be
  // seen: a raised point projects further from the centre than its foot.
  void renderFromMap(const View& view, cv::Mat& depth) const {
    const Projector groundPoint(view);
    const double c = std::cos(view.vehicle.yaw_rad), s = std::sin(view.vehicle.yaw_rad);
    const double x0 = view.vehicle.position_m.x, y0 = view.vehicle.position_m.y;
    double min_x = 1e300, max_x = -1e300, min_y = 1e300, max_y = -1e300;
    for (const auto& [u, w] : {std::pair<double, double>{-0.5, -0.5}, {depth.cols - 0.5, -0.5}, {-0.5, depth.rows - 0.5},
                               {depth.cols - 0.5, depth.rows - 0.5}}) {
      const Vec2 g = groundPoint(u, w, view.height_m);
      min_x = std::min(min_x, g.x), max_x = std::max(max_x, g.x), min_y = std::min(min_y, g.y), max_y = std::max(max_y, g.y);
    }
    int col0, row0, col1, row1;
    cellOf(min_x, min_y, col0, row0);
    cellOf(max_x, max_y, col1, row1);
    col0 = std::max(col0, 0), row0 = std::max(row0, 0), col1 = std::min(col1, map_cells_ - 1), row1 = std::min(row1, map_cells_ - 1);
    const cv::Rect image(0, 0, depth.cols, depth.rows);
    for (int row = row0; row <= row1; ++row) {
      const float* heights = height_map_.ptr<float>(row);
      for (int col = col0; col <= col1; ++col) {
        const float h = heights[col];
        const double z = view.height_m - h;
        if (!std::isfinite(h) || z <= 0.05) continue;
        // An edge cell (a measured neighbour lower by more than kEdgeStepM) holds the highest surface measured
        // in it, which covers only part of it: it is drawn from its inner half towards that
        // neighbour, so that edges are neither dilated nor eroded on average by the cell size.
        constexpr float kEdgeStepM = 0.5f;
        constexpr double kEdgeInset = 0.5;
        auto lower = [&](int r, int cc) {
          if (r < 0 || cc < 0 || r >= map_cells_ || cc >= map_cells_) return false;
          const float n = height_map_.at<float>(r, cc);
          return std::isfinite(n) && n < h - kEdgeStepM;  // an unmeasured neighbour says nothing
        };
        const double x_lo = lower(row, col - 1) ? kEdgeInset : 0.0, x_hi = lower(row, col + 1) ? 1.0 - kEdgeInset : 1.0;
        const double y_lo = lower(row - 1, col) ? kEdgeInset : 0.0, y_hi = lower(row + 1, col) ? 1.0 - kEdgeInset : 1.0;
        // The cell's corners at its height, in working pixels; fill their bounding box.
        double u_min = 1e300, u_max = -1e300, v_min = 1e300, v_max = -1e300;
        for (int corner = 0; corner < 4; ++corner) {
          const double gx = map_origin_m_.x + (col + ((corner & 1) ? x_hi : x_lo)) * c_.map_cell_m - x0;
          const double gy = map_origin_m_.y + (row + ((corner >> 1) ? y_hi : y_lo)) * c_.map_cell_m - y0;
          const double ox = c * gx + s * gy, oy = -s * gx + c * gy;  // camera axes (inverse of Projector)
          const double u = view.cx_px + ox * view.fx_px / z, v = view.cy_px + oy * view.fy_px / z;
          u_min = std::min(u_min, u), u_max = std::max(u_max, u), v_min = std::min(v_min, v), v_max = std::max(v_max, v);
        }
        // Pixels whose centres lie in the box (a pixel centre is at integer coordinates).
        const cv::Rect box = cv::Rect(cv::Point(static_cast<int>(std::ceil(u_min)), static_cast<int>(std::ceil(v_min))),
                                      cv::Point(static_cast<int>(std::ceil(u_max)), static_cast<int>(std::ceil(v_max)))) &
                             image;
        const float zf = static_cast<float>(z);
        for (int y = box.y; y < box.br().y; ++y) {
          float* out = depth.ptr<float>(y);
          for (int x = box.x; x < box.br().x; ++x)
            if (!(out[x] <= zf)) out[x] = zf;  // NaN (nothing yet) or farther: this surface is nearer
        }
      }
    }
  }

  MotionDepthConfig c_;
  int map_cells_ = 1600;
  Vec2 map_origin_m_;
  cv::Mat height_map_;  ///< CV_32FC1 surface height above ground per cell, NaN = never measured
  cv::Mat map_update_;  ///< CV_32SC1 which pair last wrote each cell
  int update_ = 0;
  bool have_key_ = false, have_map_ = false;
  View key_, current_;
  cv::Size view_size_;  ///< the current frame's working size
  cv::Mat key_gray_, gray_full_, gray_small_, working_depth_, sensor_valid_, finite_;
  ParallaxResult result_;
};

}  // namespace

SAFELAND_PLUGIN(MotionDepthFilter)
