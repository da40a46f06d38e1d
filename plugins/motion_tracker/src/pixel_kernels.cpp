#include "pixel_kernels.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/core/hal/intrin.hpp>

namespace safeland::motion {
namespace {

#if CV_SIMD128
// 16 bytes -> four vectors of four floats (pixels x..x+3, x+4..x+7, ...).
void expandToFloat(const cv::v_uint8x16& v, cv::v_float32x4 out[4]) {
  cv::v_uint16x8 lo, hi;
  cv::v_expand(v, lo, hi);
  cv::v_uint32x4 a, b, c, d;
  cv::v_expand(lo, a, b);
  cv::v_expand(hi, c, d);
  out[0] = cv::v_cvt_f32(cv::v_reinterpret_as_s32(a));
  out[1] = cv::v_cvt_f32(cv::v_reinterpret_as_s32(b));
  out[2] = cv::v_cvt_f32(cv::v_reinterpret_as_s32(c));
  out[3] = cv::v_cvt_f32(cv::v_reinterpret_as_s32(d));
}

// Sixteen BGR pixels as three planes of four float vectors each.
struct BgrFloat16 {
  cv::v_float32x4 b[4], g[4], r[4];
  explicit BgrFloat16(const cv::Vec3b* px) {
    cv::v_uint8x16 c0, c1, c2;
    cv::v_load_deinterleave(px[0].val, c0, c1, c2);
    expandToFloat(c0, b);
    expandToFloat(c1, g);
    expandToFloat(c2, r);
  }
};
#endif

}  // namespace

void changeRow(const cv::Vec3b* cur, cv::Vec3f* bg, const unsigned char* grad, float* diff, unsigned char* fg,
               int width, float thr, float gw, bool vectorized) {
  int x = 0;
#if CV_SIMD128
  if (vectorized) {
    const cv::v_float32x4 v_thr = cv::v_setall_f32(thr), v_gw = cv::v_setall_f32(gw);
    const cv::v_float32x4 v_outside = cv::v_setall_f32(-1.0f), v_zero = cv::v_setzero_f32();
    for (; x + 16 <= width; x += 16) {
      const BgrFloat16 c(cur + x);
      cv::v_float32x4 g[4];
      expandToFloat(cv::v_load(grad + x), g);
      cv::v_int32x4 is_fg[4];
      for (int k = 0; k < 4; ++k) {
        float* bp = bg[x + 4 * k].val;
        cv::v_float32x4 b0, b1, b2;
        cv::v_load_deinterleave(bp, b0, b1, b2);
        const cv::v_float32x4 outside = b0 < v_outside;
        const cv::v_float32x4 dm =
            cv::v_max(cv::v_abs(c.b[k] - b0), cv::v_max(cv::v_abs(c.g[k] - b1), cv::v_abs(c.r[k] - b2)));
        cv::v_store_interleave(bp, cv::v_select(outside, c.b[k], b0), cv::v_select(outside, c.g[k], b1),
                               cv::v_select(outside, c.r[k], b2));
        cv::v_store(diff + x + 4 * k, cv::v_select(outside, v_zero, dm));
        is_fg[k] = cv::v_reinterpret_as_s32((dm > v_thr + v_gw * g[k]) & ~outside);
      }
      const cv::v_int8x16 mask = cv::v_pack(cv::v_pack(is_fg[0], is_fg[1]), cv::v_pack(is_fg[2], is_fg[3]));
      cv::v_store(fg + x, cv::v_reinterpret_as_u8(mask));  // all ones = 255
    }
  }
#endif
  for (; x < width; ++x) {
    if (bg[x][0] < -1.0f) {
      bg[x] = cv::Vec3f(cur[x][0], cur[x][1], cur[x][2]);
      diff[x] = 0.0f;
      fg[x] = 0;
      continue;
    }
    const float d0 = std::abs(cur[x][0] - bg[x][0]);
    const float d1 = std::abs(cur[x][1] - bg[x][1]);
    const float d2 = std::abs(cur[x][2] - bg[x][2]);
    const float dm = std::max(d0, std::max(d1, d2));
    diff[x] = dm;
    fg[x] = dm > thr + gw * grad[x] ? 255 : 0;
  }
}

void updateRow(const cv::Vec3b* cur, cv::Vec3f* bg, const unsigned char* fg, int width, float a_fg, float a_bg,
               bool vectorized) {
  int x = 0;
#if CV_SIMD128
  if (vectorized) {
    const cv::v_float32x4 v_a_fg = cv::v_setall_f32(a_fg), v_a_bg = cv::v_setall_f32(a_bg);
    const cv::v_float32x4 v_zero = cv::v_setzero_f32();
    for (; x + 16 <= width; x += 16) {
      const BgrFloat16 c(cur + x);
      cv::v_float32x4 f[4];
      expandToFloat(cv::v_load(fg + x), f);
      for (int k = 0; k < 4; ++k) {
        float* bp = bg[x + 4 * k].val;
        const cv::v_float32x4 a = cv::v_select(f[k] > v_zero, v_a_fg, v_a_bg);
        cv::v_float32x4 b0, b1, b2;
        cv::v_load_deinterleave(bp, b0, b1, b2);
        cv::v_store_interleave(bp, b0 + a * (c.b[k] - b0), b1 + a * (c.g[k] - b1), b2 + a * (c.r[k] - b2));
      }
    }
  }
#endif
  for (; x < width; ++x) {
    const float a = fg[x] ? a_fg : a_bg;
    bg[x][0] += a * (cur[x][0] - bg[x][0]);
    bg[x][1] += a * (cur[x][1] - bg[x][1]);
    bg[x][2] += a * (cur[x][2] - bg[x][2]);
  }
}

}  // namespace safeland::motion
