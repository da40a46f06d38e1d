// safeland.filter.terrain: a zone filter that looks at what lies under each zone (tree canopy,
// deep shadow, water-like dark featureless ground) and shrinks or vetoes it; it never raises one.
#include <algorithm>
#include <cmath>
#include <optional>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <safeland/plugin.hpp>

#include "terrain_cues.hpp"

namespace {

using namespace safeland;
using terrain::Bands;
using terrain::Hazard;

constexpr double kPi = 3.14159265358979323846;


/// The parameters, one line each (defaults: the members' initial values, the cues' in CueParams).
struct TerrainConfig {
  std::optional<Bands> bands;  ///< as the pipeline gives it; unset (auto): guessed per frame (terrain::guessBands)
  terrain::CueParams cues;
  double clearance_m = 1.0, min_area_m2 = 3.0, paved_share_min = 0.5, paved_score_factor = 0.01;
  bool clear_of_border = false;  // on: better single photos, far worse descents (README)
};

const ParamTable<TerrainConfig>& terrainParams() {
  using C = TerrainConfig;
  // The cue parameters live in CueParams; the table binds them through C& -> double& accessors.
  const auto cue = [](double terrain::CueParams::*field) { return [field](C& c) -> double& { return c.cues.*field; }; };
  static const ParamTable<C> table = [&] {
    ParamTable<C> t;
    t.choice(&C::bands, "bands",
             {{"auto", std::nullopt}, {"bgr", Bands::kBgr}, {"nrg", Bands::kNirRedGreen}, {"gray", Bands::kGray}},
             "band order of the image: bgr (true colour), nrg (near-infrared, red, green as OpenCV's channels 2, 1, 0), gray "
             "(no colour: a monochrome or thermal camera), auto (guessed per frame)");
    t.add(cue(&terrain::CueParams::working_resolution_m), "working_resolution_m", "m/px",
          "ground resolution the cues are computed at (never finer than the image)")
        .range(0.01, 10);
    t.add(&C::clearance_m, "clearance_m", "m",
          "a zone keeps this far from any hazard: its radius is cut to the distance from its centre to the nearest hazard minus this")
        .range(0, 100);
    t.add(&C::min_area_m2, "min_area_m2", "m^2", "a zone cut below this area is vetoed").range(0, 1e6);
    t.add(&C::clear_of_border, "clear_of_border", "",
          "the ground beyond the image border is unseen: zones keep clearance_m from the border as from a hazard; for single "
          "photos, not for descents, whose zones outgrow the shrinking view (README)");
    t.add(cue(&terrain::CueParams::vegetation_min), "vegetation_min", "",
          "vegetation index (the larger of excess green and (g - r)/(g + r) for bgr, NDVI for nrg) above which ground is vegetation")
        .range(-1, 2);
    t.add(cue(&terrain::CueParams::canopy_contrast_min), "canopy_contrast_min", "of the local 3 m mean luminance",
          "vegetation whose 1 m mean varies by more than this over 3 m (crowns and the gaps between them) is tree canopy")
        .range(0, 10);
    t.add(cue(&terrain::CueParams::deep_shadow_ratio), "deep_shadow_ratio", "of median luminance",
          "ground darker than this is deep shadow (cast by something tall, and too dark to see into)")
        .range(0, 1);
    t.add(cue(&terrain::CueParams::dark_ratio), "dark_ratio", "of median luminance", "dark featureless ground: darker than this ...")
        .range(0, 2);
    t.add(cue(&terrain::CueParams::featureless_ratio), "featureless_ratio", "of median 1 m texture",
          "... and smoother than this (water, or shadow)")
        .range(0, 10);
    t.add(cue(&terrain::CueParams::bright_ratio), "bright_ratio", "of median luminance",
          "bright featureless ground: brighter than this and smoother than featureless_ratio (roofs, tarps, glare)")
        .range(1, 100);
    t.add(cue(&terrain::CueParams::vivid_saturation_min), "vivid_saturation_min", "HSV saturation",
          "true colour: blue-to-violet ground with (max - min) / max above this is an artificial surface or water (1 turns the rule off)")
        .range(0, 1);
    t.add(cue(&terrain::CueParams::paved_saturation_max), "paved_saturation_max", "HSV saturation",
          "ground greyer than this that is not vegetation is pavement (asphalt, concrete)")
        .range(0, 1);
    t.add(&C::paved_share_min, "paved_share_min", "of the disc", "a zone whose disc is at least this share pavement is on a road or path")
        .range(0, 1);
    t.add(&C::paved_score_factor, "paved_score_factor", "",
          "score factor of a zone on pavement, where people and vehicles move: it ranks after zones on open ground up to 1/factor "
          "times smaller (1 turns it off)")
        .range(0, 1);
    t.add(cue(&terrain::CueParams::object_on_pavement_max_m2), "object_on_pavement_max_m2", "m^2",
          "a patch of non-paved ground up to this area, ringed by pavement, is an object on it (vehicle, cover, bench); 0 turns the rule off")
        .range(0, 1e6);
    t.add(cue(&terrain::CueParams::min_region_m), "min_region_m", "m", "hazard regions narrower than this are ignored (morphological opening)")
        .range(0, 100);
    t.add(cue(&terrain::CueParams::cast_shadow_ratio), "cast_shadow_ratio", "of median luminance",
          "shadow casters: ground that is not vegetation and darker than this is cast shadow (0 turns the rule off)")
        .range(0, 1);
    t.add(cue(&terrain::CueParams::shadow_direction_min), "shadow_direction_min", "mean resultant length",
          "shadow casters: the directions from tree crowns to cast shadow within 3 m, as unit vectors, must agree this well (the "
          "length of their mean: 0 shadows all round, 1 one direction) for their mean to be the scene's shadow direction")
        .range(0, 1);
    t.add(cue(&terrain::CueParams::shadow_direction_evidence_m2), "shadow_direction_evidence_m2", "m^2",
          "shadow casters: ... and their resultant must amount to at least this area of crown edge with its shadow that way")
        .range(0, 1e6);
    t.add(cue(&terrain::CueParams::same_surface_tolerance), "same_surface_tolerance", "grey levels",
          "shadow casters: a walk from a zone stays on its surface while every band of the 1 m mean colour is within this of the "
          "zone's mean")
        .range(0, 255);
    t.add(cue(&terrain::CueParams::caster_walk_max_m), "caster_walk_max_m", "m", "shadow casters: walks from a zone look this far for a shadow")
        .range(0, 1000);
    t.add(cue(&terrain::CueParams::caster_vegetation_max), "caster_vegetation_max", "index",
          "shadow casters: a zone whose mean vegetation index is above this (a lawn, a field) is ground and not tested")
        .range(-1, 2);
    return t;
  }();
  return table;
}

class TerrainFilter final : public ZoneFilterStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        kKind, "safeland.filter.terrain",
        "what lies under each zone, from colour and texture at a fixed ground resolution: shrinks or vetoes zones "
        "near tree canopy, deep shadow, dark or bright featureless ground (water, roofs, tarps) or vivid blue-violet surfaces",
        terrainParams().specs());
  }

  Status configure(const Params& p) override {
    c_ = terrainParams().read(p);
    return Status::ok();
  }

  Status filter(const Frame& frame, const ZoneList& in, ZoneList& kept, ZoneList& vetoed) override {
    if (frame.image_bgr.empty()) return Status::invalidInput("terrain: frame has no image");
    if (frame.image_bgr.type() != CV_8UC3) return Status::invalidInput("terrain: image must be CV_8UC3");
    if (!frame.intrinsics.isValid()) return Status::invalidInput("terrain: invalid camera intrinsics");
    const std::string mismatch = intrinsicsSizeMismatch(frame.intrinsics, frame.image_bgr.cols, frame.image_bgr.rows, "image");
    if (!mismatch.empty()) return Status::invalidInput("terrain: " + mismatch);
    const double height_m = frame.altitudeM();
    if (!std::isfinite(height_m) || height_m <= 0.0)
      return Status::invalidInput(fmt::format("terrain: no valid altitude (range finder or vehicle state), got {}", height_m));
    if (in.empty()) return Status::ok();

    const double input_mpp = height_m / frame.intrinsics.fx_px;
    const Bands bands = c_.bands ? *c_.bands : terrain::guessBands(frame.image_bgr);  // the guess only when asked
    if (bands == Bands::kGray && !warned_no_colour_) {
      warned_no_colour_ = true;  // once per stage: a monochrome camera gives every frame so
      spdlog::warn("terrain: frame {} is read without colour ({}): the tree canopy, pavement, object on pavement, vivid "
                   "colour and shadow-caster rules are off; only the shadow and featureless rules judge the zones",
                   frame.sequence, c_.bands ? "bands: gray" : "its three bands are equal");
    }
    terrain::computeCues(frame.image_bgr, input_mpp, bands, c_.cues, maps_);
    for (LandingZone zone : in) {
      // Zone centre in working pixels (pixel centres map as (u + 0.5) * s - 0.5).
      const double u = (zone.center_px.x + 0.5) * maps_.scale - 0.5, v = (zone.center_px.y + 0.5) * maps_.scale - 0.5;
      const int ui = std::clamp(static_cast<int>(std::lround(u)), 0, maps_.hazard.cols - 1);
      const int vi = std::clamp(static_cast<int>(std::lround(v)), 0, maps_.hazard.rows - 1);
      const double radius_m = zone.radius_px * input_mpp;
      // A zone whose own surface runs into a shadow on its shadow side, and not on its sun side, is
      // on the thing casting it: a roof or a vehicle, however flat and edge-free it looks.
      const terrain::ShadowContacts contacts = terrain::shadowContacts(maps_, c_.cues, u, v, radius_m / maps_.metres_per_px);
      if (contacts.onCaster()) {
        zone.reason = fmt::format("terrain: on a raised surface casting a shadow (roof or vehicle): {} of {} walks over its "
                                  "surface reach a shadow on the side shadows fall ({:.0f} deg in the image), {} towards the sun",
                                  contacts.shadow_side, contacts.walks, maps_.shadow_direction_deg, contacts.sun_side);
        vetoed.push_back(zone);
        continue;
      }
      terrain::Hazard nearest = terrain::Hazard::kNone;
      double hazard_m = terrain::hazardDistanceM(maps_, ui, vi, radius_m + c_.clearance_m, &nearest);
      // Unseen ground is never landable, so the image border counts as the nearest hazard when it is
      // nearer (pixel edges at -0.5 and size - 0.5).
      const double border_m = std::min({zone.center_px.x + 0.5, zone.center_px.y + 0.5, frame.image_bgr.cols - 0.5 - zone.center_px.x,
                                         frame.image_bgr.rows - 0.5 - zone.center_px.y}) * input_mpp;
      const bool by_border = c_.clear_of_border && border_m < hazard_m;
      if (by_border) hazard_m = border_m;
      const double allowed_m = hazard_m - c_.clearance_m;
      if (allowed_m >= radius_m) {
        lowerOnPavement(zone, u, v, input_mpp);
        kept.push_back(zone);
        continue;
      }
      const char* what = by_border ? "the image border (unseen ground beyond)" : terrain::describe(nearest);
      const double area_m2 = allowed_m > 0.0 ? kPi * allowed_m * allowed_m : 0.0;
      if (area_m2 < c_.min_area_m2) {
        zone.reason = fmt::format("terrain: {} {:.1f} m from the centre", what, hazard_m);
        vetoed.push_back(zone);
        continue;
      }
      // The score falls with the disc's area; the ratio comes from this filter's own radii (< 1 here),
      // not from the detector's area field, so a zone is never raised whatever the detector filled in.
      const double shrink = (allowed_m / radius_m) * (allowed_m / radius_m);
      zone.score *= shrink;
      zone.radius_px = allowed_m / input_mpp;
      zone.diameter_m = 2.0 * allowed_m;
      zone.area_m2 = area_m2;
      zone.reason = fmt::format("terrain: radius cut to {:.1f} m by {} {:.1f} m from the centre", allowed_m, what, hazard_m);
      lowerOnPavement(zone, u, v, input_mpp);
      kept.push_back(zone);
    }
    std::stable_sort(kept.begin(), kept.end(), [](const LandingZone& a, const LandingZone& b) { return a.score > b.score; });
    return Status::ok();
  }

 private:
  // Roads and paths are where people and vehicles move: a zone mostly on pavement ranks after zones
  // on open ground (its score falls by paved_score_factor), but stays a zone.
  void lowerOnPavement(LandingZone& zone, double u, double v, double input_mpp) const {
    if (c_.paved_score_factor >= 1.0) return;
    const double share = terrain::pavedShare(maps_, u, v, zone.radius_px * input_mpp / maps_.metres_per_px);
    if (share < c_.paved_share_min) return;
    zone.score *= c_.paved_score_factor;
    const std::string note = fmt::format("{:.0f} % paved (road or path), score x {:.2g}", 100.0 * share, c_.paved_score_factor);
    zone.reason = zone.reason.empty() ? "terrain: " + note : zone.reason + "; " + note;
  }

  TerrainConfig c_;
  terrain::CueMaps maps_;
  bool warned_no_colour_ = false;
};

}  // namespace

SAFELAND_PLUGIN(TerrainFilter)
