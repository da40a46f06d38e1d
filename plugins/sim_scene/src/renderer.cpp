#include "renderer.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define SAFELAND_SIM_HAVE_AVX2_PATH 1
#endif

#include <opencv2/imgproc.hpp>
#include <safeland/image_io.hpp>

namespace safeland::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kShift = 8;  // sub-pixel bits for cv::fillConvexPoly
constexpr double kShiftScale = 1 << kShift;
constexpr double kMaxCoordPx = 1e5;  // keeps fixed-point coordinates inside int range
constexpr double kDashLengthM = 3.0;  // road centre-line dashes: 3 m long, one every 6 m
constexpr double kDashPeriodM = 6.0;

/// The parameter range [u0, u1] of the segment p + u (q - p), u in [0, 1], inside the box
/// [x0, x1] x [y0, y1] (Liang-Barsky); false when the segment misses the box.
bool clipSegment(cv::Point2d p, cv::Point2d q, double x0, double y0, double x1, double y1, double& u0, double& u1) {
  u0 = 0.0, u1 = 1.0;
  const double dx = q.x - p.x, dy = q.y - p.y;
  const double pk[4] = {-dx, dx, -dy, dy}, qk[4] = {p.x - x0, x1 - p.x, p.y - y0, y1 - p.y};
  for (int k = 0; k < 4; ++k) {
    if (pk[k] == 0) {
      if (qk[k] < 0) return false;
      continue;
    }
    const double u = qk[k] / pk[k];
    if (pk[k] < 0) u0 = std::max(u0, u);
    else u1 = std::min(u1, u);
  }
  return u0 <= u1;
}

cv::Point toFixed(cv::Point2d p) {
  const double x = std::clamp(p.x, -kMaxCoordPx, kMaxCoordPx);
  const double y = std::clamp(p.y, -kMaxCoordPx, kMaxCoordPx);
  return {static_cast<int>(std::lround(x * kShiftScale)), static_cast<int>(std::lround(y * kShiftScale))};
}

/// Smooth value noise on a regular grid (cell size in the caller's units), values in [-1, 1].
class NoiseGrid {
 public:
  NoiseGrid(int w, int h, cv::RNG& rng) : w_(w + 2), h_(h + 2), v_(static_cast<size_t>(w_) * h_) {
    for (float& x : v_) x = static_cast<float>(rng.uniform(-1.0, 1.0));
  }
  float sample(double x, double y) const {
    x = std::clamp(x, 0.0, w_ - 1.001);
    y = std::clamp(y, 0.0, h_ - 1.001);
    const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
    double fx = x - x0, fy = y - y0;
    fx = fx * fx * (3 - 2 * fx);
    fy = fy * fy * (3 - 2 * fy);
    const float* r0 = &v_[static_cast<size_t>(y0) * w_ + x0];
    const float* r1 = r0 + w_;
    const double top = r0[0] + fx * (r0[1] - r0[0]);
    const double bot = r1[0] + fx * (r1[1] - r1[0]);
    return static_cast<float>(top + fy * (bot - top));
  }

 private:
  int w_, h_;
  std::vector<float> v_;
};

struct MaterialLook {
  cv::Vec3f bgr;
  float amplitude;      ///< DN, luminance noise
  cv::Vec3f variation;  ///< DN per unit of the low-frequency colour field
  float speck_density;  ///< share of texels that are a blade, pebble or crack
  float speck_dn;       ///< their contrast (DN, either sign): the weak edges Canny finds in grass
};

MaterialLook look(Material m) {
  switch (m) {
    case Material::kGrass: return {{62, 128, 88}, 11, {-8, 10, 14}, 0.12f, 30};
    case Material::kSoil: return {{72, 102, 128}, 10, {-6, -4, 8}, 0.06f, 22};
    case Material::kAsphalt: return {{84, 84, 86}, 5, {2, 2, 2}, 0.02f, 14};
    case Material::kGravel: return {{132, 138, 144}, 13, {-4, -2, 4}, 0.25f, 30};
    case Material::kConcrete: return {{168, 170, 168}, 5, {-3, -3, -3}, 0.01f, 12};
    case Material::kMarking: return {{232, 235, 236}, 3, {0, 0, 0}, 0.0f, 0};
    default: return {{128, 128, 128}, 0, {0, 0, 0}, 0.0f, 0};
  }
}

/// Integer box that contains every point (cv::boundingRect takes no double points).
cv::Rect boundingBox(const std::vector<cv::Point2d>& pts) {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& p : pts) {
    x0 = std::min(x0, p.x), y0 = std::min(y0, p.y), x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
  }
  if (pts.empty()) return {};
  const auto clampi = [](double v) { return static_cast<int>(std::clamp(v, -kMaxCoordPx, kMaxCoordPx)); };
  const int ix0 = clampi(std::floor(x0)), iy0 = clampi(std::floor(y0));
  return {ix0, iy0, clampi(std::ceil(x1)) - ix0 + 1, clampi(std::ceil(y1)) - iy0 + 1};
}

/// Horizontal linear resampling of one BGR row: out[u] = src[x0] * (256 - w) + src[x0 + 1] * w,
/// rounded to 8 bits (x0 = xofs[u] / 3, w = xw[u] in 0..256).
SAFELAND_SIM_CLONES void resampleRow(const std::uint8_t* src, const int* xofs, const int* xw, int w,
                                     std::uint8_t* out) {
  for (int u = 0; u < w; ++u) {
    const std::uint8_t* p = src + xofs[u];
    const unsigned wt = static_cast<unsigned>(xw[u]), iw = 256u - wt;
    out[3 * u] = static_cast<std::uint8_t>((p[0] * iw + p[3] * wt + 128u) >> 8);
    out[3 * u + 1] = static_cast<std::uint8_t>((p[1] * iw + p[4] * wt + 128u) >> 8);
    out[3 * u + 2] = static_cast<std::uint8_t>((p[2] * iw + p[5] * wt + 128u) >> 8);
  }
}

#ifdef SAFELAND_SIM_HAVE_AVX2_PATH
/// AVX2 version of resampleRow: gathers 8 pixels (4 bytes each, the 4th byte unused) per step.
/// Reads up to one byte past the source row's last pixel: the mosaic keeps a spare row for that.
/// `out` needs 4 bytes of slack after w * 3.
__attribute__((target("avx2"))) void resampleRowAvx2(const std::uint8_t* src, const int* xofs, const int* xw, int w,
                                                      std::uint8_t* out) {
  const __m256i zero = _mm256_setzero_si256();
  const __m256i w256 = _mm256_set1_epi32(256);
  const __m256i round = _mm256_set1_epi16(128);
  const __m256i drop_x = _mm256_setr_epi8(0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1,  //
                                          0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1);
  const int* base = reinterpret_cast<const int*>(src);
  const int* base3 = reinterpret_cast<const int*>(src + 3);
  int u = 0;
  for (; u + 8 <= w; u += 8) {
    const __m256i idx = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(xofs + u));
    const __m256i p0 = _mm256_i32gather_epi32(base, idx, 1);
    const __m256i p1 = _mm256_i32gather_epi32(base3, idx, 1);
    const __m256i wt = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(xw + u));
    const __m256i iw = _mm256_sub_epi32(w256, wt);
    // Each 32-bit weight to two 16-bit copies, then per pixel four (the byte unpack's layout).
    const __m256i wt2 = _mm256_or_si256(wt, _mm256_slli_epi32(wt, 16));
    const __m256i iw2 = _mm256_or_si256(iw, _mm256_slli_epi32(iw, 16));
    const __m256i wlo = _mm256_unpacklo_epi32(wt2, wt2), whi = _mm256_unpackhi_epi32(wt2, wt2);
    const __m256i ilo = _mm256_unpacklo_epi32(iw2, iw2), ihi = _mm256_unpackhi_epi32(iw2, iw2);
    const __m256i a_lo = _mm256_unpacklo_epi8(p0, zero), a_hi = _mm256_unpackhi_epi8(p0, zero);
    const __m256i b_lo = _mm256_unpacklo_epi8(p1, zero), b_hi = _mm256_unpackhi_epi8(p1, zero);
    const __m256i r_lo = _mm256_srli_epi16(
        _mm256_add_epi16(_mm256_add_epi16(_mm256_mullo_epi16(a_lo, ilo), _mm256_mullo_epi16(b_lo, wlo)), round), 8);
    const __m256i r_hi = _mm256_srli_epi16(
        _mm256_add_epi16(_mm256_add_epi16(_mm256_mullo_epi16(a_hi, ihi), _mm256_mullo_epi16(b_hi, whi)), round), 8);
    const __m256i packed = _mm256_shuffle_epi8(_mm256_packus_epi16(r_lo, r_hi), drop_x);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + 3 * u), _mm256_castsi256_si128(packed));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + 3 * u + 12), _mm256_extracti128_si256(packed, 1));
  }
  if (u < w) resampleRow(src, xofs + u, xw + u, w - u, out + 3 * u);
}

bool cpuHasAvx2() {
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
}
#endif

void resampleRowBest(bool avx2, const std::uint8_t* src, const int* xofs, const int* xw, int w, std::uint8_t* out) {
#ifdef SAFELAND_SIM_HAVE_AVX2_PATH
  if (avx2) return resampleRowAvx2(src, xofs, xw, w, out);
#endif
  (void)avx2;
  resampleRow(src, xofs, xw, w, out);
}

/// Vertical blend of two resampled rows in 16-bit arithmetic (255 * 256 + 128 < 2^16), which
/// the vectoriser turns into packed multiplies.
SAFELAND_SIM_CLONES void blendRows(const std::uint8_t* a, const std::uint8_t* b, int wy, std::uint8_t* d, int n) {
  const std::uint16_t w1 = static_cast<std::uint16_t>(wy), w0 = static_cast<std::uint16_t>(256 - wy);
  for (int i = 0; i < n; ++i)
    d[i] = static_cast<std::uint8_t>(static_cast<std::uint16_t>(a[i] * w0 + b[i] * w1 + 128u) >> 8);
}

Vec2 rotate(Vec2 v, double yaw) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {c * v.x - s * v.y, s * v.x + c * v.y};
}

}  // namespace

cv::Point2d CameraPose::project(Vec2 p, double z_m) const {
  const Vec2 d = rotate({p.x - position_m.x, p.y - position_m.y}, -yaw_rad);
  const double range = std::max(height_m - z_m, 1e-3);
  return {cx_px + fx_px * d.x / range, cy_px + fx_px * d.y / range};
}

Vec2 CameraPose::rayGround(double u_px, double v_px) const {
  return rotate({(u_px - cx_px) / fx_px, (v_px - cy_px) / fx_px}, yaw_rad);
}

std::vector<Vec2> footprintPolygon(const PrismShape& shape, Vec2 c, double yaw) {
  std::vector<Vec2> out;
  if (shape.round) {
    const int n = shape.size_m.x < 1.0 ? 12 : 20;
    for (int i = 0; i < n; ++i) {
      const double a = 2 * kPi * i / n;
      out.push_back({c.x + 0.5 * shape.size_m.x * std::cos(a), c.y + 0.5 * shape.size_m.x * std::sin(a)});
    }
  } else {
    const double hx = 0.5 * shape.size_m.x, hy = 0.5 * shape.size_m.y;
    for (Vec2 v : {Vec2{-hx, -hy}, Vec2{hx, -hy}, Vec2{hx, hy}, Vec2{-hx, hy}}) {
      const Vec2 r = rotate(v, yaw);
      out.push_back({c.x + r.x, c.y + r.y});
    }
  }
  return out;
}

bool pointInConvexPolygon(const std::vector<Vec2>& poly, Vec2 p) {
  int sign = 0;
  for (size_t i = 0; i < poly.size(); ++i) {
    const Vec2 a = poly[i], b = poly[(i + 1) % poly.size()];
    const double cr = (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x);
    const int s = cr > 0 ? 1 : (cr < 0 ? -1 : 0);
    if (s == 0) continue;
    if (sign == 0) sign = s;
    else if (s != sign) return false;
  }
  return true;
}

double distanceToPolygon(const std::vector<Vec2>& poly, Vec2 p) {
  if (pointInConvexPolygon(poly, p)) return 0.0;
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < poly.size(); ++i) {
    const Vec2 a = poly[i], b = poly[(i + 1) % poly.size()];
    const double ex = b.x - a.x, ey = b.y - a.y;
    const double len2 = ex * ex + ey * ey;
    const double t = len2 > 0 ? std::clamp(((p.x - a.x) * ex + (p.y - a.y) * ey) / len2, 0.0, 1.0) : 0.0;
    best = std::min(best, std::hypot(p.x - (a.x + t * ex), p.y - (a.y + t * ey)));
  }
  return best;
}

// -----------------------------------------------------------------------------------------------
// Ground mosaic

cv::Point2d GroundMosaic::toMosaicPx(Vec2 g) const {
  const Vec2 q = rotate(g, -yaw_rad_);
  return {(q.x - a0_) / m_per_px_, (q.y - b0_) / m_per_px_};
}

Status GroundMosaic::build(const Scenario& s, std::uint32_t seed, double m_per_px, double yaw_rad, double max_pixels) {
  yaw_rad_ = yaw_rad;
  dashes_drawn_ = 0;
#ifdef SAFELAND_SIM_HAVE_AVX2_PATH
  // SAFELAND_SIM_NO_AVX2 forces the scalar path (to test that both give the same image).
  use_avx2_ = cpuHasAvx2() && std::getenv("SAFELAND_SIM_NO_AVX2") == nullptr;
#endif
  double qx0 = 1e300, qy0 = 1e300, qx1 = -1e300, qy1 = -1e300;
  for (Vec2 c : {Vec2{s.extent_m[0], s.extent_m[1]}, Vec2{s.extent_m[2], s.extent_m[1]},
                 Vec2{s.extent_m[2], s.extent_m[3]}, Vec2{s.extent_m[0], s.extent_m[3]}}) {
    const Vec2 q = rotate(c, -yaw_rad);
    qx0 = std::min(qx0, q.x), qy0 = std::min(qy0, q.y), qx1 = std::max(qx1, q.x), qy1 = std::max(qy1, q.y);
  }
  const double area = (qx1 - qx0) * (qy1 - qy0);
  m_per_px_ = std::max(m_per_px, std::sqrt(area / max_pixels));
  a0_ = qx0;
  b0_ = qy0;
  const int w = static_cast<int>(std::ceil((qx1 - qx0) / m_per_px_)) + 1;
  const int h = static_cast<int>(std::ceil((qy1 - qy0) / m_per_px_)) + 1;
  if (w < 2 || h < 2) return Status::invalidInput("sim_scene: ground extent too small");

  // Material map.
  cv::Mat mat(h, w, CV_8UC1, cv::Scalar(static_cast<int>(s.ground_material)));
  cv::Mat flat(h, w, CV_8UC3, cv::Scalar(0, 0, 0));
  std::vector<cv::Point> poly;
  for (const GroundPatch& p : s.patches) {
    PrismShape shape;
    shape.round = p.round;
    shape.size_m = p.size_m;
    poly.clear();
    for (Vec2 v : footprintPolygon(shape, p.center_m, p.yaw_rad)) poly.push_back(toFixed(toMosaicPx(v)));
    cv::fillConvexPoly(mat, poly, cv::Scalar(static_cast<int>(p.material)), cv::LINE_8, kShift);
    if (p.material == Material::kFlat) cv::fillConvexPoly(flat, poly, p.color_bgr, cv::LINE_8, kShift);
  }
  for (const Road& r : s.roads) {
    const int thick = static_cast<int>(std::lround(std::clamp(r.width_m / m_per_px_, 1.0, static_cast<double>(w + h))));
    const double margin_px = thick + 2.0;
    for (size_t i = 1; i < r.points_m.size(); ++i) {
      cv::Point2d p = toMosaicPx(r.points_m[i - 1]), q = toMosaicPx(r.points_m[i]);
      // An end far outside the mosaic would be clamped by toFixed and turn the line: clip it first.
      if (std::max({std::fabs(p.x), std::fabs(p.y), std::fabs(q.x), std::fabs(q.y)}) > kMaxCoordPx) {
        double u0 = 0, u1 = 1;
        if (!clipSegment(p, q, -margin_px, -margin_px, w + margin_px, h + margin_px, u0, u1)) continue;
        const cv::Point2d pq = q - p;
        q = p + pq * u1;
        p = p + pq * u0;
      }
      cv::line(mat, toFixed(p), toFixed(q), cv::Scalar(static_cast<int>(Material::kAsphalt)), thick, cv::LINE_8, kShift);
    }
    // A dash shorter than a mosaic pixel is not drawn: it would be a dot every pixel or two, and
    // drawing them cost time by the metre (600 roads across 200 km: 20 million dashes, 17.8 s in
    // scenario_fuzz). So a segment draws at most half its clipped length in pixels, plus two.
    if (!r.markings || kDashLengthM < m_per_px_) continue;
    const int mthick = static_cast<int>(std::lround(std::clamp(0.15 / m_per_px_, 1.0, static_cast<double>(w + h))));
    const double mmargin_px = mthick + 2.0;
    for (size_t i = 1; i < r.points_m.size(); ++i) {
      const Vec2 a = r.points_m[i - 1], b = r.points_m[i];
      const double len = std::hypot(b.x - a.x, b.y - a.y);
      // Dashes of 3 m every 6 m from a; only those that can touch the mosaic are drawn (the others
      // were clipped by cv::line anyway), so a road far longer than the ground costs no time.
      double u0 = 0, u1 = 1;
      if (!(len > 0) || !clipSegment(toMosaicPx(a), toMosaicPx(b), -mmargin_px, -mmargin_px, w + mmargin_px, h + mmargin_px, u0, u1))
        continue;
      const double first = std::max(0.0, std::ceil((u0 * len - kDashLengthM) / kDashPeriodM));
      for (double d = kDashPeriodM * first; d + kDashLengthM <= len && d <= u1 * len; d += kDashPeriodM) {
        const Vec2 p0{a.x + (b.x - a.x) * d / len, a.y + (b.y - a.y) * d / len};
        const Vec2 p1{a.x + (b.x - a.x) * (d + kDashLengthM) / len, a.y + (b.y - a.y) * (d + kDashLengthM) / len};
        cv::line(mat, toFixed(toMosaicPx(p0)), toFixed(toMosaicPx(p1)), cv::Scalar(static_cast<int>(Material::kMarking)),
                 mthick, cv::LINE_8, kShift);
        ++dashes_drawn_;
      }
    }
  }

  // Texture: materials coloured with multi-octave value noise (weak edges like real grass).
  cv::RNG rng(0x9E3779B9u ^ (seed * 747796405u + 2891336453u));
  const double ext_w = w * m_per_px_, ext_h = h * m_per_px_;
  struct Octave {
    double cell_m;
    float weight;
  };
  const Octave octaves[] = {{6.0, 0.45f}, {1.5, 0.35f}, {0.35, 0.3f}};
  // A noise cell is never finer than a mosaic pixel, so each grid has at most the mosaic's pixel
  // count (the budget): a 200 km ground in 6 m cells wanted 4.4 GB, in 0.35 m cells 1.3 TB (an
  // out-of-memory in scenario_fuzz). Finer cells than a pixel only alias; at the shipped scenes'
  // resolutions (pixels of 2-7 cm) every cell keeps its size, so their images are unchanged.
  Octave octaves_used[3];
  for (int o = 0; o < 3; ++o) octaves_used[o] = {std::max(octaves[o].cell_m, m_per_px_), octaves[o].weight};
  std::vector<NoiseGrid> grids;
  for (const Octave& o : octaves_used)
    grids.emplace_back(static_cast<int>(ext_w / o.cell_m) + 1, static_cast<int>(ext_h / o.cell_m) + 1, rng);
  const double colour_cell_m = std::max(12.0, m_per_px_);
  NoiseGrid colour_grid(static_cast<int>(ext_w / colour_cell_m) + 1, static_cast<int>(ext_h / colour_cell_m) + 1, rng);
  MaterialLook looks[8];
  for (int m = 0; m < 8; ++m) looks[m] = look(static_cast<Material>(m));
  const float contrast = static_cast<float>(s.contrast);
  std::uint32_t state = static_cast<std::uint32_t>(rng.next()) | 1u;
  cv::Mat mosaic(h, w, CV_8UC3);
  std::vector<float> oct_row[3];
  for (auto& r : oct_row) r.resize(w);
  std::vector<float> colour_row(w);
  for (int j = 0; j < h; ++j) {
    const double y_m = j * m_per_px_;
    for (int o = 0; o < 3; ++o)
      for (int i = 0; i < w; ++i) oct_row[o][i] = grids[o].sample(i * m_per_px_ / octaves_used[o].cell_m, y_m / octaves_used[o].cell_m);
    for (int i = 0; i < w; ++i) colour_row[i] = colour_grid.sample(i * m_per_px_ / colour_cell_m, y_m / colour_cell_m);
    const std::uint8_t* mrow = mat.ptr<std::uint8_t>(j);
    const cv::Vec3b* frow = flat.ptr<cv::Vec3b>(j);
    cv::Vec3b* out = mosaic.ptr<cv::Vec3b>(j);
    for (int i = 0; i < w; ++i) {
      const int m = mrow[i];
      if (m == static_cast<int>(Material::kFlat)) {
        out[i] = frow[i];
        continue;
      }
      state ^= state << 13, state ^= state >> 17, state ^= state << 5;
      const float pixel_noise = static_cast<float>(state & 0xffff) / 32767.5f - 1.0f;
      const MaterialLook& L = looks[m];
      const float n = octaves[0].weight * oct_row[0][i] + octaves[1].weight * oct_row[1][i] +
                      octaves[2].weight * oct_row[2][i] + 0.35f * pixel_noise;
      state ^= state << 13, state ^= state >> 17, state ^= state << 5;
      const float speck_u = static_cast<float>(state & 0xffff) / 65536.0f;
      const float speck = speck_u < L.speck_density
                              ? (speck_u < 0.5f * L.speck_density ? L.speck_dn : -L.speck_dn)
                              : 0.0f;
      const float lum = contrast * (L.amplitude * n * 1.6f + speck);
      const float cv = colour_row[i] * contrast;
      for (int c = 0; c < 3; ++c) out[i][c] = cv::saturate_cast<std::uint8_t>(L.bgr[c] + lum + L.variation[c] * cv);
    }
  }

  if (!s.orthophoto.path.empty()) {
    cv::Mat photo;
    if (const Status read = readImage(s.orthophoto.path, ImageReadMode::kColor, photo); !read.isOk())
      return Status::invalidInput("sim_scene: cannot read orthophoto: " + read.message());
    // Mosaic pixel (i, j) -> ground p = R(yaw) (a0 + i r, b0 + j r) -> photo (p - origin) / photo_m_per_px.
    const double c = std::cos(yaw_rad), sn = std::sin(yaw_rad), k = 1.0 / s.orthophoto.m_per_px, r = m_per_px_;
    cv::Mat M = (cv::Mat_<double>(2, 3) << c * r * k, -sn * r * k, (c * a0_ - sn * b0_ - s.orthophoto.origin_m.x) * k,
                 sn * r * k, c * r * k, (sn * a0_ + c * b0_ - s.orthophoto.origin_m.y) * k);
    const int interp = s.orthophoto.m_per_px < m_per_px_ ? cv::INTER_AREA : cv::INTER_LINEAR;
    cv::warpAffine(photo, mosaic, M, mosaic.size(), (interp == cv::INTER_AREA ? cv::INTER_LINEAR : interp) | cv::WARP_INVERSE_MAP,
                   cv::BORDER_TRANSPARENT);
  }
  drawShadows(s, mosaic);

  // Every level keeps one spare row below its last so that the vector resampler may read a byte
  // past the end of the last row.
  levels_.clear();
  {
    cv::Mat buf(mosaic.rows + 1, mosaic.cols, CV_8UC3, cv::Scalar(0, 0, 0));
    cv::Mat level = buf.rowRange(0, mosaic.rows);
    mosaic.copyTo(level);
    levels_.push_back(level);
  }
  mosaic.release();
  while (levels_.back().cols >= 64 && levels_.back().rows >= 64 && levels_.size() < 10) {
    const cv::Size size((levels_.back().cols + 1) / 2, (levels_.back().rows + 1) / 2);
    cv::Mat buf(size.height + 1, size.width, CV_8UC3, cv::Scalar(0, 0, 0));
    cv::Mat next = buf.rowRange(0, size.height);
    cv::pyrDown(levels_.back(), next, size);
    levels_.push_back(next);
  }
  return Status::ok();
}

void GroundMosaic::drawShadows(const Scenario& s, cv::Mat& mosaic) const {
  PrismPainter painter;
  painter.setSun(s.sun_azimuth_rad, s.sun_elevation_rad, s.shadow_strength);
  const float keep = static_cast<float>(1.0 - s.shadow_strength);
  cv::Mat mask;
  std::vector<cv::Point> pts;
  for (const Obstacle& o : s.obstacles) {
    if (!o.draw_image) continue;
    PrismInstance inst;
    inst.shape = &o.shape;
    inst.footprint = footprintPolygon(o.shape, o.center_m, o.yaw_rad);
    inst.height_m = o.shape.height_m;
    pts.clear();
    std::vector<cv::Point2d> px;
    for (Vec2 v : painter.shadowPolygon(inst)) {
      px.push_back(toMosaicPx(v));
      pts.push_back(toFixed(px.back()));
    }
    cv::Rect box = boundingBox(px) & cv::Rect(0, 0, mosaic.cols, mosaic.rows);
    box = cv::Rect(box.x - 1, box.y - 1, box.width + 3, box.height + 3) & cv::Rect(0, 0, mosaic.cols, mosaic.rows);
    if (box.empty()) continue;
    mask.create(box.size(), CV_8UC1);
    mask.setTo(0);
    for (auto& p : pts) p -= cv::Point(box.x << kShift, box.y << kShift);
    cv::fillConvexPoly(mask, pts, cv::Scalar(255), cv::LINE_8, kShift);
    for (int y = 0; y < box.height; ++y) {
      const std::uint8_t* m = mask.ptr<std::uint8_t>(y);
      cv::Vec3b* row = mosaic.ptr<cv::Vec3b>(box.y + y) + box.x;
      for (int x = 0; x < box.width; ++x)
        if (m[x])
          for (int c = 0; c < 3; ++c) row[x][c] = static_cast<std::uint8_t>(row[x][c] * keep);
    }
  }
}

void GroundMosaic::render(const CameraPose& cam, cv::Mat& dst) {
  dst.create(cam.height_px, cam.width_px, CV_8UC3);
  const double s = cam.height_m / cam.fx_px;  // ground metres per image pixel
  int k = static_cast<int>(std::lround(std::log2(std::max(s / m_per_px_, 1e-9))));
  k = std::clamp(k, 0, static_cast<int>(levels_.size()) - 1);
  const cv::Mat& src = levels_[k];
  const double rk = m_per_px_ * std::ldexp(1.0, k);
  const Vec2 q = rotate(cam.position_m, -yaw_rad_);
  const double alpha = s / rk;
  const double bx = (q.x - cam.cx_px * s - a0_) / rk;
  const double by = (q.y - cam.cy_px * s - b0_) / rk;
  const int W = src.cols, H = src.rows;
  const int w = cam.width_px;
  xofs_.resize(w);
  xw_.resize(w);
  for (int u = 0; u < w; ++u) {
    const double sx = std::clamp(alpha * u + bx, 0.0, W - 1.0);
    int x0 = std::min(static_cast<int>(sx), W - 2);
    int wt = static_cast<int>(std::lround((sx - x0) * 256.0));
    xofs_[u] = x0 * 3;
    xw_[u] = wt;
  }
  row_a_.resize(static_cast<size_t>(w) * 3 + 32);  // slack for the vector stores
  row_b_.resize(static_cast<size_t>(w) * 3 + 32);
  std::uint8_t* ra = row_a_.data();
  std::uint8_t* rb = row_b_.data();
  int ya = -1, yb = -1;
  const int n = w * 3;
  for (int v = 0; v < cam.height_px; ++v) {
    const double sy = std::clamp(alpha * v + by, 0.0, H - 1.0);
    const int y0 = std::min(static_cast<int>(sy), H - 2);
    const int wy = static_cast<int>(std::lround((sy - y0) * 256.0));
    if (y0 != ya) {
      if (y0 == yb) {
        std::swap(ra, rb);
        ya = yb;
        yb = -1;
      } else {
        resampleRowBest(use_avx2_, src.ptr<std::uint8_t>(y0), xofs_.data(), xw_.data(), w, ra);
        ya = y0;
      }
    }
    if (y0 + 1 != yb) {
      resampleRowBest(use_avx2_, src.ptr<std::uint8_t>(y0 + 1), xofs_.data(), xw_.data(), w, rb);
      yb = y0 + 1;
    }
    blendRows(ra, rb, wy, dst.ptr<std::uint8_t>(v), n);
  }
}

// -----------------------------------------------------------------------------------------------
// Prisms

void PrismPainter::setSun(double azimuth_rad, double elevation_rad, double strength) {
  sun_dir_ = {std::cos(azimuth_rad), std::sin(azimuth_rad)};
  const double k = 1.0 / std::tan(elevation_rad);
  shadow_dir_ = {-sun_dir_.x * k, -sun_dir_.y * k};
  shadow_strength_ = strength;
}

std::vector<Vec2> PrismPainter::shadowPolygon(const PrismInstance& inst) const {
  std::vector<cv::Point2f> pts;
  for (Vec2 v : inst.footprint) {
    pts.emplace_back(static_cast<float>(v.x), static_cast<float>(v.y));
    pts.emplace_back(static_cast<float>(v.x + shadow_dir_.x * inst.height_m),
                     static_cast<float>(v.y + shadow_dir_.y * inst.height_m));
  }
  std::vector<cv::Point2f> hull;
  cv::convexHull(pts, hull);
  std::vector<Vec2> out;
  for (const auto& p : hull) out.push_back({p.x, p.y});
  return out;
}

void PrismPainter::drawShadow(const CameraPose& cam, const PrismInstance& inst, cv::Mat& image) {
  std::vector<cv::Point2d> px;
  pts_.clear();
  for (Vec2 v : shadowPolygon(inst)) {
    px.push_back(cam.project(v, 0.0));
    pts_.push_back(toFixed(px.back()));
  }
  const cv::Rect img(0, 0, image.cols, image.rows);
  cv::Rect box = boundingBox(px);
  box = cv::Rect(box.x - 1, box.y - 1, box.width + 3, box.height + 3) & img;
  if (box.empty()) return;
  if (scratch_.rows < image.rows || scratch_.cols < image.cols) scratch_.create(image.size(), CV_8UC1);
  cv::Mat mask = scratch_(cv::Rect(0, 0, box.width, box.height));
  mask.setTo(0);
  for (auto& p : pts_) p -= cv::Point(box.x << kShift, box.y << kShift);
  cv::fillConvexPoly(mask, pts_, cv::Scalar(255), cv::LINE_8, kShift);
  const int keep = static_cast<int>(std::lround((1.0 - shadow_strength_) * 256));
  for (int y = 0; y < box.height; ++y) {
    const std::uint8_t* m = mask.ptr<std::uint8_t>(y);
    std::uint8_t* row = image.ptr<std::uint8_t>(box.y + y) + 3 * box.x;
    for (int x = 0; x < box.width; ++x)
      if (m[x])
        for (int c = 0; c < 3; ++c) row[3 * x + c] = static_cast<std::uint8_t>((row[3 * x + c] * keep) >> 8);
  }
}

cv::Rect PrismPainter::draw(const CameraPose& cam, const PrismInstance& inst, cv::Mat& image, cv::Mat* depth,
                            cv::Mat& free_mask) {
  const auto& fp = inst.footprint;
  const size_t n = fp.size();
  const double H = cam.height_m;
  const double h = inst.height_m;
  const double h_top = std::min(h, H - 0.02);  // a top at or above the camera projects from just below it
  std::vector<cv::Point2d> base(n), top(n);
  for (size_t i = 0; i < n; ++i) {
    base[i] = cam.project(fp[i], 0.0);
    top[i] = cam.project(fp[i], h_top);
  }
  const cv::Rect img(0, 0, image.cols, image.rows);
  std::vector<cv::Point2d> all(base);
  all.insert(all.end(), top.begin(), top.end());
  for (auto& p : all) p = {std::clamp(p.x, -kMaxCoordPx, kMaxCoordPx), std::clamp(p.y, -kMaxCoordPx, kMaxCoordPx)};
  cv::Rect bbox = boundingBox(all);
  bbox = cv::Rect(bbox.x - 1, bbox.y - 1, bbox.width + 3, bbox.height + 3) & img;
  if (bbox.empty()) return {};
  if (scratch_.rows < image.rows || scratch_.cols < image.cols) scratch_.create(image.size(), CV_8UC1);

  Vec2 centroid{0, 0};
  for (Vec2 v : fp) centroid.x += v.x / n, centroid.y += v.y / n;

  // Ground footprint (hidden below the prism, but never free).
  pts_.clear();
  for (const auto& p : base) pts_.push_back(toFixed(p));
  cv::fillConvexPoly(free_mask, pts_, cv::Scalar(0), cv::LINE_8, kShift);

  const cv::Scalar wall = inst.shape->wall_bgr;
  const cv::Scalar topc = inst.shape->top_bgr;
  const double c = std::cos(cam.yaw_rad), s = std::sin(cam.yaw_rad);
  for (size_t i = 0; i < n; ++i) {
    const size_t j = (i + 1) % n;
    const Vec2 a = fp[i], b = fp[j];
    Vec2 nrm{b.y - a.y, -(b.x - a.x)};
    const double len = std::hypot(nrm.x, nrm.y);
    if (len <= 0) continue;
    nrm = {nrm.x / len, nrm.y / len};
    const Vec2 mid{0.5 * (a.x + b.x), 0.5 * (a.y + b.y)};
    if (nrm.x * (mid.x - centroid.x) + nrm.y * (mid.y - centroid.y) < 0) nrm = {-nrm.x, -nrm.y};
    const double facing = nrm.x * (cam.position_m.x - mid.x) + nrm.y * (cam.position_m.y - mid.y);
    if (facing <= 0) continue;  // back face
    const double shade = 0.6 + 0.4 * std::max(0.0, nrm.x * sun_dir_.x + nrm.y * sun_dir_.y);
    pts_.clear();
    std::vector<cv::Point2d> quad{base[i], base[j], top[j], top[i]};
    for (const auto& p : quad) pts_.push_back(toFixed(p));
    if (inst.draw_image) cv::fillConvexPoly(image, pts_, wall * shade, cv::LINE_8, kShift);
    cv::fillConvexPoly(free_mask, pts_, cv::Scalar(0), cv::LINE_8, kShift);
    if (!depth) continue;
    // Exact depth of the wall: the ray cam + t * ray(u, v) meets the plane n . p = n . mid.
    for (auto& p : quad) p = {std::clamp(p.x, -kMaxCoordPx, kMaxCoordPx), std::clamp(p.y, -kMaxCoordPx, kMaxCoordPx)};
    cv::Rect qb = boundingBox(quad);
    qb = cv::Rect(qb.x - 1, qb.y - 1, qb.width + 3, qb.height + 3) & img;
    if (qb.empty()) continue;
    cv::Mat mask = scratch_(cv::Rect(0, 0, qb.width, qb.height));
    mask.setTo(0);
    for (auto& p : pts_) p -= cv::Point(qb.x << kShift, qb.y << kShift);
    cv::fillConvexPoly(mask, pts_, cv::Scalar(255), cv::LINE_8, kShift);
    const double num = -facing;  // n . (mid - cam) < 0
    // n . ray(u, v) = nu * (u - cx) + nv * (v - cy)
    const double nu = (nrm.x * c + nrm.y * s) / cam.fx_px;
    const double nv = (-nrm.x * s + nrm.y * c) / cam.fx_px;
    const float zmin = static_cast<float>(std::max(H - h, 0.0)), zmax = static_cast<float>(H);
    for (int y = 0; y < qb.height; ++y) {
      const std::uint8_t* m = mask.ptr<std::uint8_t>(y);
      float* dr = depth->ptr<float>(qb.y + y) + qb.x;
      const double dv = nv * (qb.y + y - cam.cy_px);
      for (int x = 0; x < qb.width; ++x) {
        if (!m[x]) continue;
        const double den = nu * (qb.x + x - cam.cx_px) + dv;
        const float t = den < -1e-12 ? static_cast<float>(num / den) : zmax;
        dr[x] = std::clamp(t, zmin, zmax);
      }
    }
  }
  pts_.clear();
  for (const auto& p : top) pts_.push_back(toFixed(p));
  if (inst.draw_image) cv::fillConvexPoly(image, pts_, topc, cv::LINE_8, kShift);
  cv::fillConvexPoly(free_mask, pts_, cv::Scalar(0), cv::LINE_8, kShift);
  if (depth) cv::fillConvexPoly(*depth, pts_, cv::Scalar(std::max(H - h, 0.0)), cv::LINE_8, kShift);
  if (inst.draw_image) cv::polylines(image, pts_, true, topc * 0.55, 1, cv::LINE_8, kShift);
  // Texture marks are fixed in the object's own frame (seeded by its position), so that they move
  // with it and show the parallax of its top, not of the ground.
  std::uint32_t state = static_cast<std::uint32_t>(std::lround(centroid.x * 1000.0)) * 2654435761u ^
                        static_cast<std::uint32_t>(std::lround(centroid.y * 1000.0)) * 40503u ^ 0x5bd1e995u;
  auto next = [&state]() {
    state ^= state << 13, state ^= state >> 17, state ^= state << 5;
    return (state & 0xffffff) / 16777216.0;
  };
  const double px_per_m = cam.fx_px / std::max(H - h_top, 1e-3);
  if (inst.draw_image && roof_marks_per_m2_ > 0.0 && inst.shape->kind == "building" && n == 4) {
    // Roof texture: gravel clumps, vents and patches, lighter and darker than the roof, 0.15-0.5 m
    // across, spread over the (rectangular) roof.
    const Vec2 ex{fp[1].x - fp[0].x, fp[1].y - fp[0].y}, ey{fp[3].x - fp[0].x, fp[3].y - fp[0].y};
    const double area_m2 = std::fabs(ex.x * ey.y - ex.y * ey.x);
    const int marks = static_cast<int>(std::min(2000.0, area_m2 * roof_marks_per_m2_));
    const double side_x = std::hypot(ex.x, ex.y), side_y = std::hypot(ey.x, ey.y);
    for (int k = 0; k < marks; ++k) {
      const double r_m = std::min({0.15 + 0.35 * next(), 0.25 * side_x, 0.25 * side_y}), shade = 0.7 + 0.6 * next();
      // Centres at least a radius inside the roof's outline: no mark hangs over its edge.
      const double a = (r_m + (side_x - 2 * r_m) * next()) / side_x, b = (r_m + (side_y - 2 * r_m) * next()) / side_y;
      const cv::Point2d c = cam.project({fp[0].x + a * ex.x + b * ey.x, fp[0].y + a * ex.y + b * ey.y}, h_top);
      const double r_px = r_m * px_per_m;
      if (r_px < 0.5) continue;
      cv::circle(image, toFixed(c), static_cast<int>(std::lround(std::min(r_px, kMaxCoordPx) * kShiftScale)), topc * shade,
                 cv::FILLED, cv::LINE_8, kShift);
    }
  }
  if (inst.draw_image && inst.shape->kind == "tree") {
    // Crown texture: lighter and darker clumps, so that the crown has internal edges like foliage.
    const double radius_m = 0.5 * inst.shape->size_m.x;
    for (int k = 0; k < 14; ++k) {
      const double rho = 0.62 * std::sqrt(next()) * radius_m, ang = 2 * kPi * next();
      const double blob_m = (0.12 + 0.16 * next()) * radius_m;
      const double shade = 0.7 + 0.6 * next();
      const cv::Point2d c = cam.project({centroid.x + rho * std::cos(ang), centroid.y + rho * std::sin(ang)}, h_top);
      const double r_px = blob_m * px_per_m;
      if (r_px < 0.7) continue;
      cv::circle(image, toFixed(c), static_cast<int>(std::lround(std::min(r_px, kMaxCoordPx) * kShiftScale)),
                 topc * shade, cv::FILLED, cv::LINE_8, kShift);
    }
  }
  return bbox;
}

}  // namespace safeland::sim
