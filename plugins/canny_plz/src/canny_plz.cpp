// safeland.detector.canny_plz: the paper's Stage 1 (potential landing zones from one image).
//
// Pipeline per frame (see README.md for the reasoning and every parameter):
//   grayscale -> optional resize to a working ground resolution -> optional Gaussian pre-blur ->
//   Canny -> maximal edge-free circles that keep clear of the 30 px edge clusters and of the image
//   borders -> greedy non-overlapping selection by size -> sub-pixel radius -> edge guard (radius
//   minus the edge localisation bound, see edgeGuardWorkPx) -> metric size.
//
// Clustering. Edges closer than `cluster_distance_px` are one obstacle: the obstacle mask is the
// morphological closing of the edge mask by a disc of radius r_c = cluster_distance_px / 2 (a gap
// narrower than the cluster distance is filled). Closing the obstacles is opening the free space:
// the closed free space is the union of all edge-free discs of radius r_c. Hence every edge-free
// disc of radius R >= r_c is free in the closed mask too, and the distance of its centre to the
// closed obstacle equals its distance to the raw edges. So for circles of diameter >= the
// cluster distance (the only ones the clustering leaves) the raw edge distance is exact, and the
// closing never has to be computed: that is the first reason this stage is fast.
//
// Distance transform. Instead of a full-resolution Euclidean distance transform (about 12 ms at
// 1280x720 on one core) the stage computes it on a 4x4-block obstacle mask (1/16 of the pixels),
// where every pixel's true distance d satisfies |d - 4 D_block| <= 3 sqrt(2) px. Candidate centres
// are the coarse local maxima; each is refined exactly (hill climbing on the exact distance to the
// edge pixels of the few blocks that can hold the nearest edge) only when a lazy priority queue says
// it can still be selected. Selection equals the greedy "largest admissible circle first" rule of
// the straightforward implementation (bench/canny_plz_bench.cpp checks that).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <optional>
#include <queue>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/depth.hpp>
#include <safeland/depth_gaps.hpp>
#include <safeland/plugin.hpp>

namespace safeland::plugins {
namespace {

constexpr int kBlock = 4;                               // side of a coarse block, px
constexpr double kPixelToBlockCentre = 1.5 * M_SQRT2;  // max offset of a pixel from its block centre
constexpr double kBound = 2.0 * kPixelToBlockCentre;   // |d - 4 D| bound, px
constexpr double kRegionHalfDiag = 5.5 * M_SQRT2;      // 3x3-block search region around a block centre
constexpr double kPi = 3.14159265358979323846;
constexpr double kMaxAveragingGainPx = 0.2;   // see PlzEngine::subpixel
constexpr double kAveragingArcPx = 2.5;       // half arc length of the boundary averaging window
constexpr double kMaxCentreShiftPx = 0.75;   // sub-pixel centre stays this close to the integer maximum
constexpr double kResampleHalfWidthPx = 0.5;  // INTER_AREA downscaling averages +-0.5 working px
constexpr double kMaxParabolaOffsetPx = 0.5;  // sub-pixel edge stays within half a pixel of Canny's pixel

/// Edge guard (working pixels): how far a located edge can lie from the obstacle boundary that
/// caused it, towards the free side. A step edge changes the blurred gradient only within the
/// support of blur + Sobel (their half-widths, plus half a working pixel of area averaging when the
/// image was downscaled), so Canny's edge pixel lies inside that band; where the band is asymmetric
/// (a convex obstacle corner, rounded by the blur) the magnitude peak is pulled off the boundary,
/// towards the free side, by up to the band's half-width. The sub-pixel stage can then move the
/// point by its clamps: the parabola offset (kMaxParabolaOffsetPx) and the boundary-averaging gain
/// (kMaxAveragingGainPx). Subtracting the sum from every radius makes "no zone overlaps an
/// obstacle" hold by construction of these bounds instead of by the estimate's luck.
double edgeGuardWorkPx(int blur_ksize, int aperture, bool resampled) {
  const double blur_half = blur_ksize >= 3 ? 0.5 * (blur_ksize - 1) : 0.0;
  const double sobel_half = 0.5 * (aperture - 1);
  return blur_half + sobel_half + (resampled ? kResampleHalfWidthPx : 0.0) + kMaxParabolaOffsetPx +
         kMaxAveragingGainPx;
}

/// A selected circle in working-image pixels. radius = distance from the centre to the boundary
/// of the nearest obstacle (edge pixel side facing the centre) or the image border.
struct WorkZone {
  double u = 0.0;
  double v = 0.0;
  double radius = 0.0;
  int px = 0;           // integer centre
  int py = 0;
  double d_int = 0.0;   // exact distance of (px, py) to the nearest edge-pixel centre / border pixel
};

struct EngineConfig {
  double canny_low = 50.0;
  double canny_high = 150.0;
  int aperture = 3;
  bool l2_gradient = false;
  int blur_ksize = 0;
  double min_radius_px = 15.0;  // working px, integer convention (d - 0.5)
  int max_zones = 0;             // 0 = unlimited
  bool subpixel = true;
};

/// Finds the zones in a working-resolution grayscale image. Keeps every buffer between frames.
class PlzEngine {
 public:
  /// `accept` (optional) vetoes a zone before it is selected (working pixels: u, v, radius); a
  /// vetoed zone does not suppress its neighbours.
  void run(const cv::Mat& gray, const EngineConfig& config, std::vector<WorkZone>& zones,
           const std::function<bool(double, double, double)>& accept = {});

 private:
  struct Candidate {
    double key;  // upper bound of the radius (unrefined) or exact integer-convention radius
    int bx, by;  // interior block
    bool exact;
    int px, py;
    double d;
    bool operator<(const Candidate& other) const {
      if (key != other.key) return key < other.key;
      if (exact != other.exact) return !exact;  // exact first on ties
      if (by != other.by) return by > other.by;  // then raster order (like minMaxLoc)
      return bx > other.bx;
    }
  };

  void buildBlocks();
  void gatherRing(int bx, int by, double reach_px);
  int exactDistance2(int x, int y) const;
  void refine(Candidate& c);
  void subpixel(WorkZone& z);
  double magnitudeAt(int x, int y) const;

  cv::Mat blurred_, edges_, coarse_, coarse_dt_;
  int width_ = 0, height_ = 0, bw_ = 0, bh_ = 0;
  std::vector<std::int32_t> ring_x_, ring_y_;
  std::vector<Candidate> heap_;
  std::vector<double> sub_x_, sub_y_;
  std::vector<std::pair<double, double>> support_;  // (angle, distance) of the points near the circle
};

void PlzEngine::buildBlocks() {
  bw_ = (width_ + kBlock - 1) / kBlock;
  bh_ = (height_ + kBlock - 1) / kBlock;
  // Coarse mask with a one-block obstacle frame (the image border bounds free space). A block is
  // an obstacle when any of its pixels is an edge (OR of four rows, four bytes at a time); a
  // partial block at the right or bottom holds the border pixel (u = W or v = H): obstacle too.
  coarse_.create(bh_ + 2, bw_ + 2, CV_8UC1);
  coarse_.setTo(0);
  const int full_bw = width_ / kBlock;
  for (int by = 0; by < bh_; ++by) {
    std::uint8_t* out = coarse_.ptr<std::uint8_t>(by + 1) + 1;
    if ((by + 1) * kBlock > height_) break;  // partial last block row stays obstacle
    const std::uint8_t* r0 = edges_.ptr<std::uint8_t>(by * kBlock);
    const std::uint8_t* r1 = edges_.ptr<std::uint8_t>(by * kBlock + 1);
    const std::uint8_t* r2 = edges_.ptr<std::uint8_t>(by * kBlock + 2);
    const std::uint8_t* r3 = edges_.ptr<std::uint8_t>(by * kBlock + 3);
    for (int bx = 0; bx < full_bw; ++bx) {
      std::uint32_t a, b, c, d;
      std::memcpy(&a, r0 + kBlock * bx, 4);
      std::memcpy(&b, r1 + kBlock * bx, 4);
      std::memcpy(&c, r2 + kBlock * bx, 4);
      std::memcpy(&d, r3 + kBlock * bx, 4);
      out[bx] = (a | b | c | d) ? 0 : 255;
    }
  }
}

// Collect the edge pixels within reach_px of the centre of block (bx, by).
void PlzEngine::gatherRing(int bx, int by, double reach_px) {
  ring_x_.clear();
  ring_y_.clear();
  const double cx = bx * kBlock + 1.5, cy = by * kBlock + 1.5;
  const double reach_blocks = (reach_px + kPixelToBlockCentre) / kBlock;
  const double d_block = coarse_dt_.at<float>(by + 1, bx + 1);
  // Blocks closer than the coarse distance are free by definition of the coarse distance.
  const double inner2 = std::max(0.0, d_block - 1e-3) * std::max(0.0, d_block - 1e-3);
  const double reach2 = reach_px * reach_px;
  const double outer2 = reach_blocks * reach_blocks;
  const int r = static_cast<int>(std::ceil(reach_blocks));
  auto gatherBlock = [&](int i, int j) {
    if (coarse_.at<std::uint8_t>(j + 1, i + 1)) return;  // free block: no edge inside
    for (int y = j * kBlock; y < std::min(height_, (j + 1) * kBlock); ++y) {
      const std::uint8_t* row = edges_.ptr<std::uint8_t>(y);
      for (int x = i * kBlock; x < std::min(width_, (i + 1) * kBlock); ++x) {
        if (!row[x]) continue;
        const double dx = x - cx, dy = y - cy;
        if (dx * dx + dy * dy <= reach2) {
          ring_x_.push_back(x);
          ring_y_.push_back(y);
        }
      }
    }
  };
  // Only the annulus inner2 <= di^2 + dj^2 <= outer2 (in blocks) can hold a needed edge: per block
  // row, walk its left and right spans instead of the whole square (the annulus is a few blocks
  // wide, the square grows with the zone's area). Same blocks, same order as a full raster scan.
  for (int j = std::max(0, by - r); j <= std::min(bh_ - 1, by + r); ++j) {
    const double dj2 = double(j - by) * (j - by);
    if (dj2 > outer2) continue;
    int i_out = static_cast<int>(std::floor(std::sqrt(outer2 - dj2)));
    while (dj2 + double(i_out + 1) * (i_out + 1) <= outer2) ++i_out;
    while (i_out > 0 && dj2 + double(i_out) * i_out > outer2) --i_out;
    int i_in = 0;  // smallest |di| with dj^2 + di^2 >= inner2
    if (inner2 > dj2) {
      i_in = static_cast<int>(std::ceil(std::sqrt(inner2 - dj2)));
      while (i_in > 0 && dj2 + double(i_in - 1) * (i_in - 1) >= inner2) --i_in;
      while (dj2 + double(i_in) * i_in < inner2) ++i_in;
    }
    if (i_in > i_out) continue;
    const int left_lo = std::max(0, bx - i_out), left_hi = std::min(bw_ - 1, bx - std::max(i_in, 1));
    for (int i = left_lo; i <= left_hi; ++i) gatherBlock(i, j);
    const int right_lo = std::max(0, bx + i_in), right_hi = std::min(bw_ - 1, bx + i_out);
    for (int i = right_lo; i <= right_hi; ++i) gatherBlock(i, j);
  }
}

// Squared distance of pixel (x, y) to the nearest ring edge pixel or border pixel (u = -1, u = W,
// v = -1, v = H): the same convention as cv::distanceTransform on a mask with an obstacle frame.
int PlzEngine::exactDistance2(int x, int y) const {
  const int border = std::min({x + 1, width_ - x, y + 1, height_ - y});
  int best = border * border;
  const std::int32_t* xs = ring_x_.data();
  const std::int32_t* ys = ring_y_.data();
  const size_t n = ring_x_.size();
  for (size_t k = 0; k < n; ++k) {
    const int dx = xs[k] - x, dy = ys[k] - y;
    best = std::min(best, dx * dx + dy * dy);
  }
  return best;
}

void PlzEngine::refine(Candidate& c) {
  // Start from the best pixel of the block itself, then climb (steepest ascent on the exact
  // distance). The ring of edges is valid inside the 3x3-block region around the current block;
  // when the climb reaches the region's border, the region moves with it.
  int cbx = c.bx, cby = c.by;
  gatherRing(cbx, cby, kBlock * coarse_dt_.at<float>(cby + 1, cbx + 1) + kBound + kRegionHalfDiag);
  int best = -1, bx = 0, by = 0;
  for (int y = cby * kBlock; y < std::min(height_, (cby + 1) * kBlock); ++y) {
    for (int x = cbx * kBlock; x < std::min(width_, (cbx + 1) * kBlock); ++x) {
      const int d2 = exactDistance2(x, y);
      if (d2 > best) best = d2, bx = x, by = y;
    }
  }
  for (int step = 0; step < 64; ++step) {
    const int x0 = std::max(0, (cbx - 1) * kBlock), y0 = std::max(0, (cby - 1) * kBlock);
    const int x1 = std::min(width_ - 1, (cbx + 2) * kBlock - 1), y1 = std::min(height_ - 1, (cby + 2) * kBlock - 1);
    int nb = best, nx = bx, ny = by;
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const int x = bx + dx, y = by + dy;
        if ((dx == 0 && dy == 0) || x < x0 || y < y0 || x > x1 || y > y1) continue;
        const int d2 = exactDistance2(x, y);
        if (d2 > nb) nb = d2, nx = x, ny = y;
      }
    }
    if (nb <= best) {
      const bool on_border = (bx == x0 && x0 > 0) || (by == y0 && y0 > 0) || (bx == x1 && x1 < width_ - 1) ||
                             (by == y1 && y1 < height_ - 1);
      const int nbx = bx / kBlock, nby = by / kBlock;
      if (!on_border || (nbx == cbx && nby == cby)) break;
      cbx = nbx;
      cby = nby;
      gatherRing(cbx, cby, kBlock * coarse_dt_.at<float>(cby + 1, cbx + 1) + kBound + kRegionHalfDiag);
      best = exactDistance2(bx, by);
      continue;
    }
    best = nb, bx = nx, by = ny;
  }
  c.bx = cbx;
  c.by = cby;
  c.exact = true;
  c.px = bx;
  c.py = by;
  c.d = std::sqrt(static_cast<double>(best));
  c.key = c.d - 0.5;
}

double PlzEngine::magnitudeAt(int x, int y) const {
  x = std::clamp(x, 1, width_ - 2);
  y = std::clamp(y, 1, height_ - 2);
  const std::uint8_t* r0 = blurred_.ptr<std::uint8_t>(y - 1);
  const std::uint8_t* r1 = blurred_.ptr<std::uint8_t>(y);
  const std::uint8_t* r2 = blurred_.ptr<std::uint8_t>(y + 1);
  const double gx = (r0[x + 1] + 2.0 * r1[x + 1] + r2[x + 1]) - (r0[x - 1] + 2.0 * r1[x - 1] + r2[x - 1]);
  const double gy = (r2[x - 1] + 2.0 * r2[x] + r2[x + 1]) - (r0[x - 1] + 2.0 * r0[x] + r0[x + 1]);
  return std::sqrt(gx * gx + gy * gy);
}

// Sub-pixel radius: locate each nearby edge at the maximum of the gradient magnitude along its
// normal (parabola through three samples), then move the centre (pattern search, at most 1.5 px)
// to the point farthest from every located edge point and from the image border.
void PlzEngine::subpixel(WorkZone& z) {
  sub_x_.clear();
  sub_y_.clear();
  const double reach = z.d_int + 4.0;
  for (size_t k = 0; k < ring_x_.size(); ++k) {
    const int x = ring_x_[k], y = ring_y_[k];
    const double dx0 = x - z.px, dy0 = y - z.py;
    if (dx0 * dx0 + dy0 * dy0 > reach * reach) continue;
    double ox = 0.0, oy = 0.0;
    if (x >= 2 && y >= 2 && x < width_ - 2 && y < height_ - 2) {
      const std::uint8_t* r0 = blurred_.ptr<std::uint8_t>(y - 1);
      const std::uint8_t* r1 = blurred_.ptr<std::uint8_t>(y);
      const std::uint8_t* r2 = blurred_.ptr<std::uint8_t>(y + 1);
      const double gx = (r0[x + 1] + 2.0 * r1[x + 1] + r2[x + 1]) - (r0[x - 1] + 2.0 * r1[x - 1] + r2[x - 1]);
      const double gy = (r2[x - 1] + 2.0 * r2[x] + r2[x + 1]) - (r0[x - 1] + 2.0 * r0[x] + r0[x + 1]);
      const double g = std::hypot(gx, gy);
      if (g > 0.0) {
        const double nx = gx / g, ny = gy / g;
        // Bilinear magnitude at (x, y) +- n from the 3x3 neighbourhood of magnitudes.
        double m[3][3];
        for (int j = -1; j <= 1; ++j)
          for (int i = -1; i <= 1; ++i) m[j + 1][i + 1] = magnitudeAt(x + i, y + j);
        auto sample = [&](double sx, double sy) {
          const double fx = sx + 1.0, fy = sy + 1.0;  // in [0, 2]
          const int ix = std::min(1, static_cast<int>(fx)), iy = std::min(1, static_cast<int>(fy));
          const double ax = fx - ix, ay = fy - iy;
          return (1 - ay) * ((1 - ax) * m[iy][ix] + ax * m[iy][ix + 1]) +
                 ay * ((1 - ax) * m[iy + 1][ix] + ax * m[iy + 1][ix + 1]);
        };
        const double mm = sample(-nx, -ny), m0 = m[1][1], mp = sample(nx, ny);
        const double denom = mm - 2.0 * m0 + mp;
        if (denom < 0.0) {
          const double delta = std::clamp(0.5 * (mm - mp) / denom, -kMaxParabolaOffsetPx, kMaxParabolaOffsetPx);
          ox = delta * nx;
          oy = delta * ny;
        }
      }
    }
    sub_x_.push_back(x + ox);
    sub_y_.push_back(y + oy);
  }
  auto clearance = [&](double u, double v) {
    double best = std::min({u + 0.5, width_ - 0.5 - u, v + 0.5, height_ - 0.5 - v});
    best *= best;
    for (size_t k = 0; k < sub_x_.size(); ++k) {
      const double dx = sub_x_[k] - u, dy = sub_y_[k] - v;
      best = std::min(best, dx * dx + dy * dy);
    }
    return std::sqrt(best);
  };
  double u = z.px, v = z.py, f = clearance(u, v);
  double step = 0.5;
  static const int kDirs[8][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}, {1, 1}, {1, -1}, {-1, 1}, {-1, -1}};
  for (int it = 0; it < 80 && step > 1.0 / 64.0; ++it) {
    double bf = f, bu = u, bv = v;
    for (const auto& d : kDirs) {
      const double nu = u + d[0] * step, nv = v + d[1] * step;
      if (std::abs(nu - z.px) > kMaxCentreShiftPx || std::abs(nv - z.py) > kMaxCentreShiftPx) continue;
      const double nf = clearance(nu, nv);
      if (nf > bf + 1e-9) bf = nf, bu = nu, bv = nv;
    }
    if (bf > f) {
      f = bf, u = bu, v = bv;
    } else {
      step *= 0.5;
    }
  }
  if (!std::isfinite(f) || f <= 0.0) return;
  // The minimum over hundreds of located edge points is biased low by their localisation scatter
  // (pixel locking of the parabola, texture): average each point's distance with its neighbours
  // along the boundary (arc window of +-2.5 px) and take the minimum of the averages. The gain is
  // capped at kMaxAveragingGainPx so that a sharp corner cannot be averaged away.
  support_.clear();
  for (size_t k = 0; k < sub_x_.size(); ++k) {
    const double dx = sub_x_[k] - u, dy = sub_y_[k] - v, d = std::hypot(dx, dy);
    if (d <= f + 0.75) support_.push_back({std::atan2(dy, dx), d});
  }
  double r = f;
  if (support_.size() >= 3) {
    std::sort(support_.begin(), support_.end());
    const double window = kAveragingArcPx / f;
    const size_t n = support_.size();
    double smoothed_min = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < n; ++i) {
      double sum = support_[i].second;
      int count = 1;
      for (size_t step = 1; step < n; ++step) {  // forward, wrapping around
        const auto& q = support_[(i + step) % n];
        double da = q.first - support_[i].first;
        if (da < 0) da += 2.0 * kPi;
        if (da > window) break;
        sum += q.second, ++count;
      }
      for (size_t step = 1; step < n; ++step) {  // backward
        const auto& q = support_[(i + n - step) % n];
        double da = support_[i].first - q.first;
        if (da < 0) da += 2.0 * kPi;
        if (da > window) break;
        sum += q.second, ++count;
      }
      smoothed_min = std::min(smoothed_min, sum / count);
    }
    r = std::clamp(smoothed_min, f, f + kMaxAveragingGainPx);
  }
  r = std::min(r, std::min({u + 0.5, width_ - 0.5 - u, v + 0.5, height_ - 0.5 - v}));
  z.u = u;
  z.v = v;
  z.radius = r;
}

void PlzEngine::run(const cv::Mat& gray, const EngineConfig& config, std::vector<WorkZone>& zones,
                    const std::function<bool(double, double, double)>& accept) {
  zones.clear();
  width_ = gray.cols;
  height_ = gray.rows;
  if (config.blur_ksize >= 3) {
    cv::GaussianBlur(gray, blurred_, cv::Size(config.blur_ksize, config.blur_ksize), 0.0, 0.0,
                     cv::BORDER_REPLICATE);
  } else {
    gray.copyTo(blurred_);
  }
  cv::Canny(blurred_, edges_, config.canny_low, config.canny_high, config.aperture, config.l2_gradient);
  buildBlocks();
  cv::distanceTransform(coarse_, coarse_dt_, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);

  // Coarse local maxima that can still reach the minimum radius.
  heap_.clear();
  const double min_key_d = (config.min_radius_px - 1.5 + 0.5 - kBound) / kBlock;  // generous: sub-pixel may add
  for (int by = 0; by < bh_; ++by) {
    for (int bx = 0; bx < bw_; ++bx) {
      const float d = coarse_dt_.at<float>(by + 1, bx + 1);
      if (d <= 0.0f || d < min_key_d) continue;
      bool is_max = true;
      for (int j = -1; j <= 1 && is_max; ++j)
        for (int i = -1; i <= 1; ++i)
          if (coarse_dt_.at<float>(by + 1 + j, bx + 1 + i) > d) {
            is_max = false;
            break;
          }
      if (!is_max) continue;
      heap_.push_back({kBlock * d + kBound - 0.5, bx, by, false, 0, 0, 0.0});
    }
  }
  std::make_heap(heap_.begin(), heap_.end());

  auto overlaps = [&](double u, double v, double r) {
    for (const WorkZone& z : zones) {
      const double dx = u - z.px, dy = v - z.py;
      const double sum = r + (z.d_int - 0.5);
      if (dx * dx + dy * dy < sum * sum) return true;
    }
    return false;
  };
  const double accept_radius = config.min_radius_px - (config.subpixel ? 1.5 : 0.0);
  while (!heap_.empty()) {
    std::pop_heap(heap_.begin(), heap_.end());
    Candidate c = heap_.back();
    heap_.pop_back();
    if (c.key < accept_radius) break;  // keys are upper bounds: nothing larger remains
    if (!c.exact) {
      // Cheap rejection: every pixel of the search region overlaps a selected zone even with the
      // smallest radius the region can have.
      const double lower_r = kBlock * coarse_dt_.at<float>(c.by + 1, c.bx + 1) - kBound - 0.5;
      const double cu = c.bx * kBlock + 1.5, cv_ = c.by * kBlock + 1.5;
      bool dominated = false;
      for (const WorkZone& z : zones) {
        const double dist = std::hypot(cu - z.px, cv_ - z.py);
        if (dist + kRegionHalfDiag < (z.d_int - 0.5) + lower_r) {
          dominated = true;
          break;
        }
      }
      if (dominated) continue;
      refine(c);
      heap_.push_back(c);
      std::push_heap(heap_.begin(), heap_.end());
      continue;
    }
    if (overlaps(c.px, c.py, c.key)) continue;
    WorkZone z;
    z.px = c.px;
    z.py = c.py;
    z.u = c.px;
    z.v = c.py;
    z.d_int = c.d;
    z.radius = c.d - 0.5;
    if (config.subpixel) {
      const double d_block = coarse_dt_.at<float>(c.by + 1, c.bx + 1);
      gatherRing(c.bx, c.by, kBlock * d_block + kBound + kRegionHalfDiag + 4.5);
      subpixel(z);
    }
    if (accept && !accept(z.u, z.v, z.radius)) continue;
    zones.push_back(z);
    if (config.max_zones > 0 && static_cast<int>(zones.size()) >= config.max_zones) break;
  }
  // Sub-pixel radii can grow by a fraction of a pixel: keep the circles disjoint.
  for (size_t i = 0; i < zones.size(); ++i)
    for (size_t j = 0; j < i; ++j)
      zones[i].radius = std::min(zones[i].radius, std::hypot(zones[i].u - zones[j].u, zones[i].v - zones[j].v) - zones[j].radius);
}

/// The parameters, one line each (defaults: the members' initial values).
struct CannyPlzConfig {
  double canny_low = 50.0, canny_high = 150.0;
  int canny_aperture = 3;
  bool canny_l2_gradient = false;
  double cluster_distance_px = 30.0, min_area_m2 = 3.0, ground_resolution_m = 0.0;
  int blur_ksize_px = 3;
  bool subpixel = true;
  double margin_m = 0.0;
  bool edge_guard = true;
  double depth_check_m = 0.5, max_depth_gap_m = 0.5;
  int max_zones = 64;
};

const ParamTable<CannyPlzConfig>& cannyPlzParams() {
  using C = CannyPlzConfig;
  static const ParamTable<C> table = [] {
    ParamTable<C> t;
    t.add(&C::canny_low, "canny_low", "", "Canny hysteresis low threshold").range(0, 1000);
    t.add(&C::canny_high, "canny_high", "", "Canny hysteresis high threshold").range(0, 1000);
    t.add(&C::canny_aperture, "canny_aperture", "px", "Sobel aperture of Canny (3, 5 or 7)").range(3, 7);
    t.add(&C::canny_l2_gradient, "canny_l2_gradient", "", "Canny uses the L2 gradient norm (else L1)");
    t.add(&C::cluster_distance_px, "cluster_distance_px", "px",
          "edges closer than this (input-image pixels) form one obstacle; zones are at least this wide")
        .range(0, 1000);
    t.add(&C::min_area_m2, "min_area_m2", "m^2", "smallest zone area pi*(D/2)^2 reported").range(0, 1e6);
    t.add(&C::ground_resolution_m, "ground_resolution_m", "m/px",
          "working ground resolution: the image is downscaled until one pixel covers this much "
          "ground (never upscaled); 0 = work at input resolution")
        .range(0, 100);
    t.add(&C::blur_ksize_px, "blur_ksize_px", "px",
          "Gaussian pre-blur kernel at working scale (odd; 0 or 1 = none, OpenCV's bare Canny)")
        .range(0, 31);
    t.add(&C::subpixel, "subpixel", "", "refine zone radius and centre to sub-pixel precision");
    t.add(&C::margin_m, "margin_m", "m",
          "safety margin: every zone radius is reduced by this much (covers the edge "
          "localisation error of coarse working resolutions)")
        .range(0, 1000);
    t.add(&C::edge_guard, "edge_guard", "",
          "subtract the edge localisation bound (blur + Sobel half-widths, resampling, "
          "sub-pixel parabola and averaging clamps; README.md) from every zone radius so that no zone "
          "overlaps an obstacle; false = unbiased radius (the paper's accuracy)");
    t.add(&C::depth_check_m, "depth_check_m", "m",
          "when the frame has depth: a zone whose median depth sample stands more "
          "than this above the ground plane (altitude below the camera) is dropped - roofs, "
          "tree crowns and uniform tops are edge-free too; 0 = off (the paper's image-only method)")
        .range(0, 1000);
    t.add(&C::max_depth_gap_m, "max_depth_gap_m", "m",
          "with the depth check: a zone that reaches into a gap of missing depth wider than this "
          "(the largest circle without a depth sample, on the ground) is dropped - unobserved ground "
          "may hide an obstacle")
        .range(0.01, 1000);
    t.add(&C::max_zones, "max_zones", "", "most zones reported per frame, largest first (0 = all)").range(0, 100000);
    return t;
  }();
  return table;
}

class CannyPlz final : public DetectorStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        StageKind::kDetector, "safeland.detector.canny_plz",
        "paper Stage 1: Canny edges, 30 px edge clusters, maximal edge-free circles sized by D = d_px*H/f",
        cannyPlzParams().specs());
  }

  Status configure(const Params& p) override {
    const CannyPlzConfig c = cannyPlzParams().read(p);
    config_.canny_low = c.canny_low;
    config_.canny_high = c.canny_high;
    config_.aperture = c.canny_aperture;
    config_.l2_gradient = c.canny_l2_gradient;
    cluster_px_ = c.cluster_distance_px;
    min_area_m2_ = c.min_area_m2;
    margin_m_ = c.margin_m;
    depth_check_m_ = c.depth_check_m;
    max_gap_m_ = c.max_depth_gap_m;
    ground_resolution_m_ = c.ground_resolution_m;
    config_.blur_ksize = c.blur_ksize_px;
    config_.subpixel = c.subpixel;
    edge_guard_ = c.edge_guard;
    config_.max_zones = c.max_zones;
    if (config_.aperture % 2 == 0)
      return Status::invalidInput("canny_plz: canny_aperture must be 3, 5 or 7, got " + std::to_string(config_.aperture));
    if (config_.blur_ksize > 1 && config_.blur_ksize % 2 == 0)
      return Status::invalidInput("canny_plz: blur_ksize_px must be odd (or 0), got " + std::to_string(config_.blur_ksize));
    if (config_.canny_low > config_.canny_high)
      return Status::invalidInput("canny_plz: canny_low must not exceed canny_high");
    return Status::ok();
  }

  Status detect(const Frame& frame, ZoneList& zones) override {
    zones.clear();
    if (frame.image_bgr.empty()) return Status::invalidInput("canny_plz: frame has no image");
    if (frame.image_bgr.type() != CV_8UC3 && frame.image_bgr.type() != CV_8UC1)
      return Status::invalidInput("canny_plz: image must be CV_8UC3 (BGR) or CV_8UC1");
    if (!frame.intrinsics.isValid()) return Status::invalidInput("canny_plz: invalid camera intrinsics");
    const std::string mismatch =
        intrinsicsSizeMismatch(frame.intrinsics, frame.image_bgr.cols, frame.image_bgr.rows, "image");
    if (!mismatch.empty()) return Status::invalidInput("canny_plz: " + mismatch);
    const double height_m = frame.altitudeM();
    if (!std::isfinite(height_m) || height_m <= 0.0)
      return Status::invalidInput("canny_plz: no valid altitude (range finder or vehicle state), got " +
                                  std::to_string(height_m));
    const int w = frame.image_bgr.cols, h = frame.image_bgr.rows;
    if (w < 8 || h < 8) return Status::invalidInput("canny_plz: image smaller than 8x8");

    if (frame.image_bgr.channels() == 3) {
      cv::cvtColor(frame.image_bgr, gray_, cv::COLOR_BGR2GRAY);
    } else {
      frame.image_bgr.copyTo(gray_);
    }
    const double fx = frame.intrinsics.fx_px;
    const double m_per_px = height_m / fx;
    double scale = 1.0;
    if (ground_resolution_m_ > 0.0 && m_per_px < ground_resolution_m_) scale = m_per_px / ground_resolution_m_;
    scale = std::max(scale, 16.0 / std::min(w, h));  // keep at least 16 px on the short side
    const cv::Mat* work = &gray_;
    double sx = 1.0, sy = 1.0;
    if (scale < 1.0) {
      const int ww = std::max(1, static_cast<int>(std::lround(w * scale)));
      const int wh = std::max(1, static_cast<int>(std::lround(h * scale)));
      cv::resize(gray_, work_, cv::Size(ww, wh), 0, 0, cv::INTER_AREA);
      work = &work_;
      sx = static_cast<double>(ww) / w;
      sy = static_cast<double>(wh) / h;
    }
    const double s = 0.5 * (sx + sy);
    const double area_radius_in_px = std::sqrt(min_area_m2_ / kPi) / m_per_px;
    EngineConfig config = config_;
    const double margin_px = margin_m_ / m_per_px;
    // Input-image pixels: the guard is a working-pixel bound, and one working pixel is 1/s of them.
    const double guard_px = edge_guard_ ? edgeGuardWorkPx(config_.blur_ksize, config_.aperture, scale < 1.0) / s : 0.0;
    config.min_radius_px = (std::max(0.5 * cluster_px_, area_radius_in_px) + margin_px + guard_px) * s;
    // Working-image pixel centre -> input-image pixel centre.
    auto toInput = [sx, sy](double u_w, double v_w) { return Vec2{(u_w + 0.5) / sx - 0.5, (v_w + 0.5) / sy - 0.5}; };
    std::function<bool(double, double, double)> accept;
    if (depth_check_m_ > 0.0 && frame.hasDepth()) {
      // Depth the check cannot trust (not metres, another field of view) is refused, not ignored.
      if (Status st = depth::checkFrame(frame, "canny_plz"); !st.isOk()) return st;
      const depth::DepthCamera depth_camera = depth::DepthCamera::of(frame);
      const double dsx = depth_camera.sx, dsy = depth_camera.sy;
      // Gaps of missing depth wider than max_depth_gap_m, found once per frame (most frames have
      // none: the finder's quick exit), with an integral image for a quick test per zone.
      const double f_depth = std::min(fx * dsx, frame.intrinsics.fy_px * dsy);
      const bool gaps = gaps_.find(frame.depth_m, f_depth, height_m, max_gap_m_) > 0;
      if (gaps) cv::integral(gaps_.mask(), gap_integral_, CV_64F);  // sums of 255s: no int overflow on big images
      accept = [&, dsx, dsy, height_m, gaps](double u_w, double v_w, double r_w) {
        // Zone in depth pixels; about 400 samples on a grid inside the circle.
        const Vec2 p = toInput(u_w, v_w);
        const double u = (p.x + 0.5) * dsx - 0.5, v = (p.y + 0.5) * dsy - 0.5;
        const double r = r_w / s * dsx;
        if (gaps && circleTouchesGap(u, v, r)) return false;  // unobserved ground wide enough to hide an obstacle
        const std::optional<float> median = depth::medianInDisc(frame.depth_m, u, v, r, depth_samples_, 10);
        if (!median) return true;  // no depth there: the image decides alone
        // The median surface must lie within depth_check_m of the ground plane. The median is
        // robust to stereo-like depth noise (sigma grows with z^2); it catches zones lying mostly
        // on a roof or a crown, not a zone that only grazes one (a lower quantile would, but
        // rejects flat ground once the noise exceeds the threshold, e.g. at 40 m in the simulator).
        return height_m - *median <= depth_check_m_;
      };
    }
    engine_.run(*work, config, work_zones_, accept);

    const CameraModel camera(frame.intrinsics);
    for (const WorkZone& z : work_zones_) {
      LandingZone zone;
      zone.center_px = toInput(z.u, z.v);
      zone.radius_px = z.radius / s - margin_px - guard_px;
      if (zone.radius_px < 0.5 * cluster_px_ - 1e-9) continue;  // narrower than a cluster gap
      zone.diameter_m = 2.0 * zone.radius_px * m_per_px;
      zone.area_m2 = kPi * 0.25 * zone.diameter_m * zone.diameter_m;
      if (zone.area_m2 < min_area_m2_) continue;
      zone.center_ground_m = camera.pixelToGround(zone.center_px, height_m, frame.vehicle);
      zone.score = zone.area_m2;
      zones.push_back(zone);
    }
    std::stable_sort(zones.begin(), zones.end(),
                     [](const LandingZone& a, const LandingZone& b) { return a.score > b.score; });
    for (size_t i = 0; i < zones.size(); ++i) zones[i].id = static_cast<int>(i) + 1;
    return Status::ok();
  }

 private:
  EngineConfig config_;
  double cluster_px_ = 30.0;
  double min_area_m2_ = 3.0;
  double ground_resolution_m_ = 0.0;
  double margin_m_ = 0.0;
  bool edge_guard_ = true;
  double depth_check_m_ = 0.5;
  double max_gap_m_ = 0.5;
  std::vector<float> depth_samples_;
  DepthGapFinder gaps_;
  cv::Mat gap_integral_;

  // Whether a circle (depth pixels) holds a pixel of the wide gaps: the integral image rejects a
  // clean bounding box at once; otherwise the pixels of the box are tested against the circle.
  bool circleTouchesGap(double u, double v, double r) const {
    const cv::Mat& mask = gaps_.mask();
    const int x0 = std::max(0, static_cast<int>(std::floor(u - r))), x1 = std::min(mask.cols - 1, static_cast<int>(std::ceil(u + r)));
    const int y0 = std::max(0, static_cast<int>(std::floor(v - r))), y1 = std::min(mask.rows - 1, static_cast<int>(std::ceil(v + r)));
    if (x0 > x1 || y0 > y1) return false;
    const double sum = gap_integral_.at<double>(y1 + 1, x1 + 1) - gap_integral_.at<double>(y0, x1 + 1) -
                       gap_integral_.at<double>(y1 + 1, x0) + gap_integral_.at<double>(y0, x0);
    if (sum < 0.5) return false;
    for (int y = y0; y <= y1; ++y) {
      const std::uint8_t* row = mask.ptr<std::uint8_t>(y);
      for (int x = x0; x <= x1; ++x)
        if (row[x] && (x - u) * (x - u) + (y - v) * (y - v) <= r * r) return true;
    }
    return false;
  }
  cv::Mat gray_, work_;
  PlzEngine engine_;
  std::vector<WorkZone> work_zones_;
};

}  // namespace
}  // namespace safeland::plugins

SAFELAND_PLUGIN(safeland::plugins::CannyPlz)
