#pragma once
/// Rendering of the simulated nadir camera: a precomputed ground mosaic (procedural texture or
/// orthophoto, with static shadows baked in) resampled per frame, and vertical prisms (obstacles,
/// moving objects) drawn in perspective into the image, the depth image and the free mask.
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include <safeland/status.hpp>

#include "scenario.hpp"

/// Hot per-pixel loops get an AVX2 clone next to the baseline one, picked at load time (GCC ifunc).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && !defined(__SANITIZE_ADDRESS__)
#define SAFELAND_SIM_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define SAFELAND_SIM_CLONES
#endif

namespace safeland::sim {

/// Nadir pinhole camera pose and intrinsics for one frame.
struct CameraPose {
  double fx_px = 1000.0;  ///< fx = fy
  double cx_px = 0.0;
  double cy_px = 0.0;
  int width_px = 0;
  int height_px = 0;
  Vec2 position_m;        ///< ground-frame position of the point below the camera
  double height_m = 1.0;  ///< camera height above the ground plane
  double yaw_rad = 0.0;

  /// Pixel of a ground-frame point at height z_m above the ground.
  cv::Point2d project(Vec2 p, double z_m) const;
  /// Ground-frame direction (per metre of depth) of the ray through pixel (u, v).
  Vec2 rayGround(double u_px, double v_px) const;
};

/// A footprint polygon in ground-frame metres (convex, counter-clockwise about its centroid).
std::vector<Vec2> footprintPolygon(const PrismShape& shape, Vec2 center_m, double yaw_rad);
bool pointInConvexPolygon(const std::vector<Vec2>& poly, Vec2 p);
/// Distance from p to the polygon (0 inside).
double distanceToPolygon(const std::vector<Vec2>& poly, Vec2 p);

/// The ground texture, precomputed once in "camera axes" (rotated by the fixed camera yaw) so that
/// each frame is an axis-aligned scale and shift of it: resampled with a separable bilinear filter
/// from the pyramid level closest to the frame's ground resolution.
class GroundMosaic {
 public:
  /// Build from the scenario (textures seeded by `seed`). `m_per_px` is the level-0 resolution
  /// (coarsened when the mosaic would exceed `max_pixels`).
  Status build(const Scenario& scenario, std::uint32_t seed, double m_per_px, double yaw_rad,
               double max_pixels = 24e6);
  /// Ground as seen by `cam` (its yaw must equal the build yaw) into dst (CV_8UC3, cam size).
  void render(const CameraPose& cam, cv::Mat& dst);
  double metresPerPixel() const { return m_per_px_; }
  const cv::Mat& level(int k) const { return levels_[k]; }
  /// Road-marking dashes the last build drew: none when a dash (3 m) is shorter than a mosaic
  /// pixel, else at most half of each segment's length inside the mosaic, in pixels, plus two.
  std::size_t dashesDrawn() const { return dashes_drawn_; }

 private:
  void drawShadows(const Scenario& s, cv::Mat& mosaic) const;
  cv::Point2d toMosaicPx(Vec2 ground_m) const;

  double yaw_rad_ = 0.0;
  bool use_avx2_ = false;
  double m_per_px_ = 0.02;
  double a0_ = 0.0, b0_ = 0.0;  ///< rotated-frame coordinates of level-0 pixel (0,0)
  std::vector<cv::Mat> levels_;
  std::size_t dashes_drawn_ = 0;
  // Per-frame scratch (reused).
  std::vector<int> xofs_;
  std::vector<int> xw_;
  std::vector<std::uint8_t> row_a_, row_b_;
};

/// One prism to draw this frame.
struct PrismInstance {
  const PrismShape* shape = nullptr;
  std::vector<Vec2> footprint;  ///< ground-frame polygon
  double height_m = 0.0;
  int object_index = -1;  ///< index into the object list, -1 for a static obstacle
  bool draw_image = true;  ///< false: depth and free mask only (the orthophoto already shows it)
};

/// Draws prisms (painter's order by top height) into the image, depth (optional) and free mask.
class PrismPainter {
 public:
  void setSun(double azimuth_rad, double elevation_rad, double shadow_strength);
  /// Gravel, vents and patches on building roofs: `marks_per_m2` marks fixed on the roof (0: flat).
  void setRoofTexture(double marks_per_m2) { roof_marks_per_m2_ = marks_per_m2; }
  /// Darken the ground where `instance` casts its shadow (moving objects; static ones are baked).
  void drawShadow(const CameraPose& cam, const PrismInstance& instance, cv::Mat& image);
  /// Draw one prism. Returns the bounding box of its silhouette, clipped to the image.
  cv::Rect draw(const CameraPose& cam, const PrismInstance& instance, cv::Mat& image, cv::Mat* depth,
                cv::Mat& free_mask);
  /// Shadow polygon on the ground (ground frame) of a prism.
  std::vector<Vec2> shadowPolygon(const PrismInstance& instance) const;

 private:
  Vec2 shadow_dir_{0.0, 0.0};  ///< ground displacement of a shadow per metre of height
  Vec2 sun_dir_{0.0, 0.0};     ///< horizontal unit vector towards the sun
  double shadow_strength_ = 0.45;
  double roof_marks_per_m2_ = 0.0;
  cv::Mat scratch_;  ///< CV_8UC1 polygon mask, reused
  std::vector<cv::Point> pts_;
};

}  // namespace safeland::sim
