#pragma once
// What lies on the ground, per pixel, from colour and texture at a fixed ground resolution: the cues
// of safeland.filter.terrain (README.md gives each rule, its physics and its parameters).
#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

namespace safeland::terrain {

/// Band order of a 3-channel image as OpenCV holds it (channel 0, 1, 2). kNirRedGreen: channel 2 =
/// near-infrared, 1 = red, 0 = green (ISPRS false colour). kGray: no colour, the three bands equal (a
/// monochrome or thermal camera, a grey image): vegetation, pavement and vivid colour are unknown.
enum class Bands { kBgr, kNirRedGreen, kGray };

/// Hazard classes, in the order they are tested (the first that holds names the pixel).
enum class Hazard : std::uint8_t {
  kNone = 0,
  kCanopy = 1,
  kDeepShadow = 2,
  kDarkFeatureless = 3,
  kBrightFeatureless = 4,
  kVividColour = 5,
  kObjectOnPavement = 6,
};
const char* describe(Hazard hazard);  ///< "tree canopy", "deep shadow", ... (the README's names)

struct CueParams {
  double working_resolution_m = 0.25;  ///< analysis ground resolution (never finer than the image)
  double vegetation_min = 0.06;        ///< vegetation index above which a pixel is vegetation
  double canopy_contrast_min = 0.10;   ///< crown-scale contrast: std of the 1 m mean over 3 m / its 3 m mean
  double deep_shadow_ratio = 0.45;     ///< luminance below this share of the scene median: deep shadow
  double dark_ratio = 0.80;            ///< dark-featureless: luminance below this share of the scene median ...
  double featureless_ratio = 0.55;     ///< ... and 1 m texture below this share of the scene's median texture
  double bright_ratio = 1.8;           ///< bright-featureless: luminance above this share of the scene median, and smooth
  double vivid_saturation_min = 0.4;   ///< vivid colour (true colour only): blue-to-violet with (max - min) / max above this
  double paved_saturation_max = 0.12;  ///< paved: grey ((max - min) / max below this), not vegetation, no hazard
  double object_on_pavement_max_m2 = 30.0;  ///< a non-paved patch this small, ringed by pavement, is an object on it
  double min_region_m = 1.0;           ///< hazard specks narrower than this are dropped (morphological opening)
  // Zones on a surface that casts a shadow (roofs, vehicles): README "Shadow casters".
  double cast_shadow_ratio = 0.75;          ///< cast shadow: not vegetation, darker than this share of the scene median (0: rule off)
  double shadow_direction_min = 0.25;       ///< mean resultant length of the crowns' shadow directions needed to trust their mean
  double shadow_direction_evidence_m2 = 2.0;  ///< ... and the least crown-edge area with shadow in that direction
  double same_surface_tolerance = 20.0;     ///< a walk stays on the zone's surface while each band of the 1 m mean is this close
  double caster_walk_max_m = 20.0;          ///< walks from a zone look this far for a shadow
  double caster_vegetation_max = 0.2;       ///< zones whose mean vegetation index is above this (lawns, fields) are ground
};

/// Scene statistics and per-pixel maps at the working resolution. Buffers are reused across frames.
struct CueMaps {
  double metres_per_px = 0.0;  ///< of the working image
  double scale = 1.0;          ///< working / input pixels
  double median_luminance = 0.0;
  double median_texture = 0.0;
  double shadow_direction_deg = -1.0;  ///< image direction shadows fall in (0 = +x, 90 = +y); -1 when not found
  cv::Mat hazard;            ///< CV_8UC1, Hazard per working pixel
  cv::Mat paved;             ///< CV_8UC1, 1 where the ground is grey pavement (asphalt, concrete), else 0
  // work buffers, reused across frames
  cv::Mat small, gray, vegetation, vegetation_mean, vivid, vivid_mean, paved_mean, patches, patch_stats, patch_centroids, mean1, sq1, texture1, mean3, sq3, crown, any_hazard, free_mask;
  cv::Mat cast_shadow;  ///< CV_8UC1, 1 where cast shadow falls (non-vegetation darker than cast_shadow_ratio of the median)
  cv::Mat colour1;      ///< CV_8UC3, the working image's 1 m mean colour (filled only when a shadow direction is found)
  cv::Mat near_shadow;  ///< CV_8UC1 work buffer: within 3 m of a cast shadow
};

/// Walks from a zone towards and away from the sun, over its own surface, and whether they reach shadow.
struct ShadowContacts {
  int walks = 0;        ///< 0 when the scene has no shadow direction
  int shadow_side = 0;  ///< walks in the direction shadows fall that reach a shadow
  int sun_side = 0;     ///< walks towards the sun that reach a shadow
  bool onCaster() const { return walks > 0 && 2 * shadow_side > walks && sun_side <= walks / 5; }
};

/// Bands of an image whose order is not given: near-infrared false colour shows vegetation in
/// magenta-red and almost nothing green-dominant; a true-colour scene of natural ground has green.
/// kNirRedGreen when fewer than 0.5 % of the pixels are green-dominant and more than 20 % red-dominant.
Bands guessBands(const cv::Mat& bgr);

/// Fill `maps` for an 8-bit 3-channel image seen at `metres_per_px` (input image).
void computeCues(const cv::Mat& image, double metres_per_px, Bands bands, const CueParams& params, CueMaps& maps);

/// Share of the disc of `radius_px` around working pixel (u, v) that is paved (0 when it holds no pixel).
double pavedShare(const CueMaps& maps, double u, double v, double radius_px);

/// Distance in metres from working pixel (u, v) to the nearest hazard pixel centre, searched out to
/// `max_m`; infinity when none is that close. It is the value a Euclidean distance transform of the
/// hazard map holds at that pixel, computed only where a zone asks (a few per frame) rather than for
/// every pixel: the transform was a fifth of the filter's time. `nearest`, when given, receives the
/// class of that hazard pixel (kNone when there is none).
double hazardDistanceM(const CueMaps& maps, int u, int v, double max_m, Hazard* nearest = nullptr);

/// Shadow contacts of the zone of `radius_px` around working pixel (u, v): five parallel walks from
/// its centre line, each ending at a shadow (a contact), at the image border, past `caster_walk_max_m`
/// or after more than 1 m off the zone's own surface (the colour of the disc's mean, within
/// `same_surface_tolerance`; a rim or gutter in between is allowed). No walks (walks == 0) when the
/// scene has no shadow direction or the zone is vegetation (`caster_vegetation_max`).
ShadowContacts shadowContacts(const CueMaps& maps, const CueParams& params, double u, double v, double radius_px);

}  // namespace safeland::terrain
