#pragma once
/// Small helpers on ground-frame vectors that the mission's parts share.
#include <cmath>

#include <safeland/types.hpp>

namespace safeland::decision {

inline bool finite2(Vec2 v) { return std::isfinite(v.x) && std::isfinite(v.y); }
inline bool finite3(const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

/// v shortened to max_length when longer.
inline Vec2 clampLength(Vec2 v, double max_length) {
  const double length = std::hypot(v.x, v.y);
  if (length <= max_length || length <= 0.0) return v;
  return {v.x * max_length / length, v.y * max_length / length};
}

}  // namespace safeland::decision
