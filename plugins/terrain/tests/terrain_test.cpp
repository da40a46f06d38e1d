// safeland.filter.terrain: the cues on synthetic ground with exact geometry, the band guess, the
// zone rules (keep, cut, veto with a reason), and what it removes on real labelled images.
#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/testing/stage_harness.hpp>

#include "terrain_cues.hpp"
#include "terrain_scene.hpp"

namespace {

using namespace safeland;
using ::testing::HasSubstr;

using namespace safeland::terrain_test;

Frame frameOf(const cv::Mat& image) {
  Frame frame;
  frame.image_bgr = image;
  frame.intrinsics = makeIntrinsics(image.cols, image.rows, kFxPx);
  frame.rangefinder_altitude_m = kHeightM;
  frame.vehicle.valid = true;
  frame.vehicle.position_m = {0, 0, kHeightM};
  return frame;
}

LandingZone zoneAt(double x_m, double y_m, double radius_m, int id) {
  LandingZone z;
  z.id = id;
  z.center_px = {x_m / kMpp, y_m / kMpp};
  z.radius_px = radius_m / kMpp;
  z.diameter_m = 2 * radius_m;
  z.area_m2 = M_PI * radius_m * radius_m;
  z.score = z.area_m2;
  return z;
}

struct Filtered {
  Status status;
  ZoneList kept, vetoed;
};

Filtered runFilter(const Frame& frame, const ZoneList& zones, const std::map<std::string, ParamValue>& params = {}) {
  auto filter = safeland::testing::StageHarness::create<ZoneFilterStage>("safeland.filter.terrain", params);
  Filtered out;
  out.status = filter->filter(frame, zones, out.kept, out.vetoed);
  return out;
}

const LandingZone* byId(const ZoneList& zones, int id) {
  for (const auto& z : zones)
    if (z.id == id) return &z;
  return nullptr;
}

}  // namespace

TEST(TerrainCues, GroveIsCanopyAndOpenLawnIsNot) {
  cv::Mat image = lawn();
  grove(image, 6, 6, 3, 3);  // crowns centred 6..15 m, 4 m across: the grove spans 4..17 m
  terrain::CueMaps maps;
  terrain::computeCues(image, kMpp, terrain::Bands::kBgr, terrain::CueParams{}, maps);
  EXPECT_DOUBLE_EQ(maps.metres_per_px, 0.25);
  const auto hazardAt = [&](double x_m, double y_m) {
    return static_cast<terrain::Hazard>(maps.hazard.at<std::uint8_t>(static_cast<int>(y_m / 0.25), static_cast<int>(x_m / 0.25)));
  };
  EXPECT_EQ(hazardAt(10.5, 10.5), terrain::Hazard::kCanopy);
  EXPECT_EQ(hazardAt(35, 25), terrain::Hazard::kNone);
  // Open lawn: no hazard anywhere farther than 3 m from the grove.
  cv::Mat far = cv::Mat::ones(maps.hazard.size(), CV_8UC1);
  cv::rectangle(far, cv::Rect(0, 0, static_cast<int>(20 / 0.25), static_cast<int>(20 / 0.25)), 0, cv::FILLED);
  EXPECT_EQ(cv::countNonZero(maps.hazard & far), 0);
}

// The filter asks for the distance to the nearest hazard only at zone centres; it must be the value a
// Euclidean distance transform of the hazard map holds there, bit for bit (the zones it cuts, and
// their reasons, used to come from that transform).
TEST(TerrainCues, HazardDistanceEqualsTheDistanceTransformAtEveryPixel) {
  cv::Mat image = lawn();
  grove(image, 6, 6, 3, 3);
  grove(image, 40, 20, 1, 2);
  terrain::CueMaps maps;
  terrain::computeCues(image, kMpp, terrain::Bands::kBgr, terrain::CueParams{}, maps);
  ASSERT_GT(cv::countNonZero(maps.hazard), 100);
  cv::Mat distance_px, distance_m;
  cv::distanceTransform(maps.hazard == 0, distance_px, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  distance_px.convertTo(distance_m, CV_32FC1, maps.metres_per_px);
  constexpr double kSearchM = 6.0;
  int measured = 0, beyond = 0;
  for (int v = 0; v < maps.hazard.rows; ++v)
    for (int u = 0; u < maps.hazard.cols; ++u) {
      const double expected_m = distance_m.at<float>(v, u), got_m = terrain::hazardDistanceM(maps, u, v, kSearchM);
      if (expected_m <= kSearchM) {
        ASSERT_EQ(got_m, expected_m) << "at (" << u << ", " << v << ")";
        ++measured;
      } else {
        ASSERT_GT(got_m, kSearchM) << "at (" << u << ", " << v << "): a hazard " << expected_m << " m away must not be nearer";
        ++beyond;
      }
    }
  EXPECT_GT(measured, 1000);
  EXPECT_GT(beyond, 1000);
  // With no hazard at all the distance is infinite, never a fake nearby hazard.
  maps.hazard.setTo(0);
  terrain::Hazard nearest = terrain::Hazard::kCanopy;
  EXPECT_TRUE(std::isinf(terrain::hazardDistanceM(maps, 5, 5, 1e3, &nearest)));
  EXPECT_EQ(nearest, terrain::Hazard::kNone);
  // The class named is the nearest hazard's (the reason of a cut zone).
  maps.hazard.at<std::uint8_t>(5, 8) = static_cast<std::uint8_t>(terrain::Hazard::kDeepShadow);    // 3 px to the right
  maps.hazard.at<std::uint8_t>(10, 5) = static_cast<std::uint8_t>(terrain::Hazard::kVividColour);  // 5 px below
  EXPECT_EQ(terrain::hazardDistanceM(maps, 5, 5, 1e3, &nearest), 3.0f * static_cast<float>(maps.metres_per_px));
  EXPECT_EQ(nearest, terrain::Hazard::kDeepShadow);
  EXPECT_EQ(terrain::hazardDistanceM(maps, 5, 9, 1e3, &nearest), 1.0f * static_cast<float>(maps.metres_per_px));
  EXPECT_EQ(nearest, terrain::Hazard::kVividColour);
}

TEST(TerrainCues, BandOrderIsGuessedFromTheColours) {
  const cv::Mat true_colour = lawn();
  EXPECT_EQ(terrain::guessBands(true_colour), terrain::Bands::kBgr);
  // The same lawn in near-infrared false colour: high NIR shows red, the green band shows blue.
  cv::Mat false_colour(true_colour.size(), CV_8UC3, cv::Scalar(110, 70, 200));
  EXPECT_EQ(terrain::guessBands(false_colour), terrain::Bands::kNirRedGreen);
}

TEST(TerrainFilter, VetoesAZoneOnCanopyKeepsOneOnLawnAndCutsOneThatReachesTheTrees) {
  cv::Mat image = lawn();
  grove(image, 6, 6, 3, 3);
  const ZoneList zones = {zoneAt(10.5, 10.5, 3.0, 1),   // on the crowns
                          zoneAt(35, 25, 4.0, 2),       // open lawn, 17 m from the grove
                          zoneAt(22, 10.5, 6.0, 3)};    // its rim reaches into the grove (which ends at 17 m)
  const Filtered out = runFilter(frameOf(image), zones);
  ASSERT_TRUE(out.status.isOk()) << out.status.message();
  ASSERT_TRUE(byId(out.vetoed, 1));
  EXPECT_THAT(byId(out.vetoed, 1)->reason, HasSubstr("tree canopy"));
  ASSERT_TRUE(byId(out.kept, 2));
  EXPECT_DOUBLE_EQ(byId(out.kept, 2)->radius_px, zones[1].radius_px);
  EXPECT_TRUE(byId(out.kept, 2)->reason.empty());
  const LandingZone* cut = byId(out.kept, 3);
  ASSERT_TRUE(cut);
  EXPECT_THAT(cut->reason, HasSubstr("radius cut"));
  // The crowns end at 17 m; the canopy mask reaches up to half its 3 m contrast window (1.5 m)
  // beyond them, and the zone keeps 1 m of clearance: radius between 22 - 18.5 - 1 = 2.5 m and
  // 22 - 17 - 1 = 4 m.
  EXPECT_GE(cut->diameter_m / 2, 2.5);
  EXPECT_LE(cut->diameter_m / 2, 4.0);
  EXPECT_LT(cut->score, zones[2].score);
  EXPECT_NEAR(cut->area_m2, M_PI * cut->diameter_m * cut->diameter_m / 4, 1e-9);
}

// With clear_of_border the ground beyond the image counts as unseen: a zone keeps clearance_m from
// the border as from a hazard (cut, or vetoed when too little is left). Off (the default) the border
// is no hazard.
TEST(TerrainFilter, TheImageBorderIsKeptClearOfLikeAHazard) {
  const cv::Mat image = lawn();  // open lawn, no hazard anywhere
  const ZoneList zones = {zoneAt(4.0, 25, 3.5, 1),    // 4 m from the left border: radius cut to 4 - 1 = 3 m
                          zoneAt(1.2, 25, 1.0, 2),    // 1.2 m from it: 0.2 m left, vetoed
                          zoneAt(30, 25, 3.5, 3)};    // far from every border: unchanged
  const Filtered out = runFilter(frameOf(image), zones, {{"clear_of_border", true}});
  ASSERT_TRUE(out.status.isOk()) << out.status.message();
  const LandingZone* cut = byId(out.kept, 1);
  ASSERT_TRUE(cut);
  EXPECT_NEAR(cut->diameter_m / 2, 4.0 + 0.5 * kMpp - 1.0, 1e-9);  // the border is the pixel edge, half a pixel out
  EXPECT_THAT(cut->reason, HasSubstr("image border"));
  ASSERT_TRUE(byId(out.vetoed, 2));
  EXPECT_THAT(byId(out.vetoed, 2)->reason, HasSubstr("image border"));
  ASSERT_TRUE(byId(out.kept, 3));
  EXPECT_DOUBLE_EQ(byId(out.kept, 3)->radius_px, zones[2].radius_px);

  const Filtered off = runFilter(frameOf(image), zones);
  ASSERT_EQ(off.kept.size(), 3u);
  for (const auto& z : off.kept) EXPECT_TRUE(z.reason.empty()) << z.reason;
}

TEST(TerrainFilter, ACutZoneIsNeverRaisedWhateverTheDetectorPutInItsArea) {
  cv::Mat image = lawn();
  grove(image, 6, 6, 3, 3);
  LandingZone zone = zoneAt(22, 10.5, 6.0, 1);  // its rim reaches the grove: it is cut
  zone.area_m2 = 0.0;                            // a detector that leaves the area unset
  zone.score = 5.0;
  const Filtered out = runFilter(frameOf(image), {zone});
  ASSERT_EQ(out.kept.size(), 1u);
  EXPECT_THAT(out.kept[0].reason, HasSubstr("radius cut"));
  EXPECT_LT(out.kept[0].score, 5.0);
  EXPECT_NEAR(out.kept[0].score, 5.0 * std::pow(out.kept[0].diameter_m / 2 / 6.0, 2), 1e-9);
}

TEST(TerrainFilter, VetoesADarkFeaturelessPond) {
  cv::Mat image = lawn();
  cv::circle(image, px(30, 18), static_cast<int>(5 / kMpp), cv::Scalar(70, 75, 55), cv::FILLED);  // still water, darker than the lawn
  const Filtered out = runFilter(frameOf(image), {zoneAt(30, 18, 3.0, 1), zoneAt(8, 8, 3.0, 2)});
  ASSERT_TRUE(out.status.isOk());
  ASSERT_EQ(out.vetoed.size(), 1u);
  EXPECT_EQ(out.vetoed[0].id, 1);
  EXPECT_THAT(out.vetoed[0].reason, HasSubstr("dark featureless"));
  ASSERT_EQ(out.kept.size(), 1u);
}

// A white tarp or roof and a blue mat lying on the lawn: both edge-free to Canny, neither ground.
// The lawn zone and one on grey asphalt (smooth, slightly bluish, unsaturated) stay; the asphalt one
// ranks after the lawn (pavement carries traffic) with its score lowered by paved_score_factor.
namespace {
// The lawn with a white tarp (zone 1), a blue mat (zone 2), grey asphalt (zone 3) and open lawn (zone 4).
cv::Mat tarpMatAndAsphalt() {
  cv::Mat image = lawn();
  cv::rectangle(image, px(24, 4), px(32, 12), cv::Scalar(235, 238, 240), cv::FILLED);  // white tarp, 8 m square
  cv::rectangle(image, px(36, 22), px(43, 29), cv::Scalar(200, 110, 60), cv::FILLED);  // blue mat (BGR), 7 m square
  cv::Mat asphalt = image(cv::Rect(px(2, 20), px(14, 34)));
  cv::Mat grain(asphalt.size(), CV_8UC3);
  cv::randn(grain, cv::Scalar::all(0), cv::Scalar::all(4));
  asphalt.setTo(cv::Scalar(98, 92, 88));
  asphalt += grain;
  return image;
}
const ZoneList kTarpMatAsphaltLawnZones = {zoneAt(28, 8, 2.5, 1), zoneAt(39.5, 25.5, 2.0, 2), zoneAt(8, 27, 2.5, 3),
                                           zoneAt(16, 6, 2.5, 4)};
}  // namespace

TEST(TerrainFilter, VetoesBrightFeaturelessAndVividSurfacesKeepsLawnAndAsphalt) {
  const Filtered out = runFilter(frameOf(tarpMatAndAsphalt()), kTarpMatAsphaltLawnZones);
  ASSERT_TRUE(out.status.isOk()) << out.status.message();
  ASSERT_NE(byId(out.vetoed, 1), nullptr);
  EXPECT_THAT(byId(out.vetoed, 1)->reason, HasSubstr("bright featureless"));
  ASSERT_NE(byId(out.vetoed, 2), nullptr);
  EXPECT_THAT(byId(out.vetoed, 2)->reason, HasSubstr("vivid"));
  ASSERT_NE(byId(out.kept, 3), nullptr) << "asphalt is ground";
  EXPECT_THAT(byId(out.kept, 3)->reason, HasSubstr("paved"));
  EXPECT_NEAR(byId(out.kept, 3)->score, 0.01 * M_PI * 2.5 * 2.5, 1e-9);
  ASSERT_NE(byId(out.kept, 4), nullptr) << "open lawn";
  EXPECT_TRUE(byId(out.kept, 4)->reason.empty()) << byId(out.kept, 4)->reason;
  ASSERT_EQ(out.kept.size(), 2u);
  EXPECT_EQ(out.kept[0].id, 4) << "the lawn zone ranks first";
}

// The same scene from a monochrome camera (its three bands equal): the band guess says so, and the
// rules that need colour are off instead of reading every grey pixel as pavement. The white tarp is
// still vetoed (bright featureless is a luminance rule); the asphalt and lawn zones are kept with no
// claim of pavement (their scores as the detector gave them), and the blue mat, grey now, cannot be
// told from ground.
TEST(TerrainFilter, WithoutColourOnlyTheLuminanceRulesJudge) {
  cv::Mat image = tarpMatAndAsphalt();
  cv::Mat gray;
  cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  cv::cvtColor(gray, image, cv::COLOR_GRAY2BGR);
  EXPECT_EQ(terrain::guessBands(image), terrain::Bands::kGray);
  const ZoneList& zones = kTarpMatAsphaltLawnZones;
  for (const char* bands : {"auto", "gray"}) {
    const Filtered out = runFilter(frameOf(image), zones, {{"bands", std::string(bands)}});
    ASSERT_TRUE(out.status.isOk()) << out.status.message();
    ASSERT_NE(byId(out.vetoed, 1), nullptr) << bands;
    EXPECT_THAT(byId(out.vetoed, 1)->reason, HasSubstr("bright featureless"));
    for (int id : {2, 3, 4}) {
      const LandingZone* kept = byId(out.kept, id);
      ASSERT_NE(kept, nullptr) << bands << " zone " << id << " vetoed: " << (byId(out.vetoed, id) ? byId(out.vetoed, id)->reason : "");
      EXPECT_TRUE(kept->reason.empty()) << bands << " zone " << id << ": " << kept->reason;
      EXPECT_DOUBLE_EQ(kept->score, zones[id - 1].score);
    }
  }
  // Read as true colour (bands: bgr) the grey asphalt and lawn are both "paved".
  const Filtered as_colour = runFilter(frameOf(image), zones, {{"bands", std::string("bgr")}});
  ASSERT_NE(byId(as_colour.kept, 4), nullptr);
  EXPECT_THAT(byId(as_colour.kept, 4)->reason, HasSubstr("paved"));
}

// A brown 2 m x 4.5 m patch (a car, a manhole cover) on a 20 m square of asphalt is an object on the
// pavement, vetoed; a zone on the open lawn beside the asphalt is untouched.
TEST(TerrainFilter, VetoesAnObjectLyingOnPavementKeepsTheLawnBeside) {
  cv::Mat image = lawn();
  cv::Mat asphalt = image(cv::Rect(px(2, 2), px(22, 22)));
  cv::Mat grain(asphalt.size(), CV_8UC3);
  cv::randn(grain, cv::Scalar::all(0), cv::Scalar::all(4));
  asphalt.setTo(cv::Scalar(98, 92, 88));
  asphalt += grain;
  cv::rectangle(image, px(10, 9), px(12, 13.5), cv::Scalar(60, 80, 120), cv::FILLED);  // brown (BGR), 9 m^2
  const Filtered out = runFilter(frameOf(image), {zoneAt(11, 11.25, 1.0, 1), zoneAt(34, 12, 2.5, 2)});
  ASSERT_TRUE(out.status.isOk()) << out.status.message();
  ASSERT_NE(byId(out.vetoed, 1), nullptr);
  EXPECT_THAT(byId(out.vetoed, 1)->reason, HasSubstr("object on pavement"));
  ASSERT_NE(byId(out.kept, 2), nullptr);
  EXPECT_TRUE(byId(out.kept, 2)->reason.empty()) << byId(out.kept, 2)->reason;
  // With the rule off the object is ground like any other.
  const Filtered off = runFilter(frameOf(image), {zoneAt(11, 11.25, 1.0, 1)}, {{"object_on_pavement_max_m2", 0.0}});
  EXPECT_EQ(off.kept.size(), 1u);
}

// Shadow casters, seen straight down (no perspective lean) with shadows falling towards +y (90 degrees
// in the image): trees on a plaza show the direction; a flat brown roof with a light rim casts a 4 m
// shadow on its +y side. The roof zone is vetoed; asphalt zones beyond the shadow and beside the roof
// stay. A lawn beside a shadow is ground (caster_vegetation_max). Without the trees and the lawn (whose
// edge the canopy rule's 3 m window also takes for a crown) there is no direction and the rule says
// nothing.
TEST(TerrainCues, ShadowDirectionComesFromTheTreesShadows) {
  terrain::CueMaps maps;
  terrain::computeCues(plazaWithRoof(true), kMpp, terrain::Bands::kBgr, terrain::CueParams{}, maps);
  EXPECT_NEAR(maps.shadow_direction_deg, 90.0, 3.0) << "the mean direction of crown-to-shadow offsets, +y";
  terrain::computeCues(plazaWithRoof(false), kMpp, terrain::Bands::kBgr, terrain::CueParams{}, maps);
  EXPECT_DOUBLE_EQ(maps.shadow_direction_deg, -1.0) << "no vegetation: no direction";
}

TEST(TerrainFilter, VetoesAZoneOnARoofThatCastsAShadowKeepsTheGroundAroundIt) {
  const ZoneList zones = {zoneAt(27, 17, 2.5, 1), zoneAt(27, 31, 2.5, 2), zoneAt(12, 17, 2.5, 3), zoneAt(41, 17, 2.5, 4)};
  const Filtered out = runFilter(frameOf(plazaWithRoof(true)), zones);
  ASSERT_TRUE(out.status.isOk()) << out.status.message();
  ASSERT_EQ(out.vetoed.size(), 1u);
  EXPECT_EQ(out.vetoed[0].id, 1);
  EXPECT_THAT(out.vetoed[0].reason, HasSubstr("raised surface casting a shadow"));
  EXPECT_THAT(out.vetoed[0].reason, HasSubstr("5 of 5 walks"));
  EXPECT_THAT(out.vetoed[0].reason, HasSubstr("(90 deg in the image), 0 towards the sun"));
  for (const int id : {2, 3, 4}) {
    ASSERT_NE(byId(out.kept, id), nullptr) << "zone " << id;
    EXPECT_THAT(byId(out.kept, id)->reason, ::testing::Not(HasSubstr("shadow"))) << "zone " << id;
  }
  // The lawn is kept only as vegetation: tested like any surface, its walks reach the shadow beside it.
  const Filtered lawn_tested = runFilter(frameOf(plazaWithRoof(true)), {zoneAt(41, 17, 2.5, 4)}, {{"caster_vegetation_max", 2.0}});
  EXPECT_EQ(lawn_tested.vetoed.size(), 1u);
  // No trees, no direction: the roof zone stays (the rule never guesses).
  const Filtered no_trees = runFilter(frameOf(plazaWithRoof(false)), {zoneAt(27, 17, 2.5, 1)});
  EXPECT_EQ(no_trees.kept.size(), 1u);
  // Off.
  const Filtered off = runFilter(frameOf(plazaWithRoof(true)), {zoneAt(27, 17, 2.5, 1)}, {{"cast_shadow_ratio", 0.0}});
  EXPECT_EQ(off.kept.size(), 1u);
}

TEST(TerrainFilter, RejectsFramesItCannotMeasure) {
  Frame no_altitude = frameOf(lawn());
  no_altitude.rangefinder_altitude_m.reset();
  no_altitude.vehicle.valid = false;
  EXPECT_THAT(runFilter(no_altitude, {zoneAt(10, 10, 2, 1)}).status.message(), HasSubstr("no valid altitude"));
  Frame grey = frameOf(lawn());
  cv::cvtColor(grey.image_bgr, grey.image_bgr, cv::COLOR_BGR2GRAY);
  EXPECT_THAT(runFilter(grey, {zoneAt(10, 10, 2, 1)}).status.message(), HasSubstr("CV_8UC3"));
}

// ---- real labelled images -------------------------------------------------------------------

namespace {

struct LabelledImage {
  std::string image, labels;
  double metres_per_px;
  std::vector<int> hazard_ids;  ///< classes a zone must not cover (tree, forest, water)
};

/// Zones canny_plz (defaults) finds on `im`, and for each whether more than 2 % of its disc is a hazard class.
struct Scored {
  ZoneList zones;
  std::vector<bool> on_hazard;
};

/// 255 on the zone's disc in an image of `size` (centre and radius rounded to whole pixels).
cv::Mat discOf(const LandingZone& z, cv::Size size) {
  cv::Mat disc = cv::Mat::zeros(size, CV_8UC1);
  cv::circle(disc, cv::Point(static_cast<int>(std::lround(z.center_px.x)), static_cast<int>(std::lround(z.center_px.y))),
             std::max(1, static_cast<int>(std::lround(z.radius_px))), 255, cv::FILLED);
  return disc;
}

Scored scoreZones(const ZoneList& zones, const cv::Mat& labels, const std::vector<int>& hazard_ids) {
  Scored out;
  out.zones = zones;
  for (const auto& z : zones) {
    const cv::Mat disc = discOf(z, labels.size());
    int hazard = 0;
    for (int id : hazard_ids) hazard += cv::countNonZero(disc & (labels == id));
    out.on_hazard.push_back(hazard > 0.02 * std::max(1, cv::countNonZero(disc)));
  }
  return out;
}

}  // namespace

// What the filter removes on real nadir images whose labels mark trees, forest and water (ISPRS
// Vaihingen in false colour, DGM Vaihingen in false colour, three LoveDA tiles in true colour).
// Measured (0.8): 70 -> 8 zones on those classes (89 % removed), 190 -> 86
// others kept (45 %); 70 -> 14 and 190 -> 102 with the first three rules only (older). The bounds leave a margin for other OpenCV builds:
// at least 75 % removed, at least 40 % of the others kept.
TEST(TerrainFilterReal, RemovesMostZonesOnTreesAndWaterAndKeepsOthers) {
  SAFELAND_REQUIRE_DATA("aerial_labelled/loveda/0_image.png");
  const std::string dir = safeland::testing::dataDir() + "/aerial_labelled/";
  const std::vector<LabelledImage> images = {
      {"isprs_vaihingen/area1_crop_image.png", "isprs_vaihingen/area1_crop_labels.png", 0.09, {4}},
      {"dgm_vaihingen_rural/001_img.jpg", "dgm_vaihingen_rural/001_gt.bmp", 0.09, {4}},
      {"loveda/0_image.png", "loveda/0_labels.png", 0.3, {4, 6}},
      {"loveda/1_image.png", "loveda/1_labels.png", 0.3, {4, 6}},
      {"loveda/2_image.png", "loveda/2_labels.png", 0.3, {4, 6}}};
  auto detector = safeland::testing::StageHarness::create<DetectorStage>("safeland.detector.canny_plz");
  int hazard_before = 0, hazard_after = 0, other_before = 0, other_after = 0;
  for (const auto& li : images) {
    cv::Mat image = cv::imread(dir + li.image, cv::IMREAD_COLOR);
    cv::Mat labels = cv::imread(dir + li.labels, cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(image.empty() || labels.empty()) << li.image;
    Frame frame = frameOf(image);
    frame.intrinsics = makeIntrinsics(image.cols, image.rows, 1000.0);
    frame.rangefinder_altitude_m = li.metres_per_px * 1000.0;
    ZoneList zones;
    ASSERT_TRUE(detector->detect(frame, zones).isOk());
    const Filtered out = runFilter(frame, zones);
    ASSERT_TRUE(out.status.isOk()) << out.status.message();
    const Scored before = scoreZones(zones, labels, li.hazard_ids), after = scoreZones(out.kept, labels, li.hazard_ids);
    for (bool h : before.on_hazard) (h ? hazard_before : other_before) += 1;
    for (bool h : after.on_hazard) (h ? hazard_after : other_after) += 1;
    for (const auto& v : out.vetoed) EXPECT_FALSE(v.reason.empty());
  }
  RecordProperty("zones_on_hazard", std::to_string(hazard_before) + " -> " + std::to_string(hazard_after));
  RecordProperty("other_zones", std::to_string(other_before) + " -> " + std::to_string(other_after));
  std::cout << "zones on tree/forest/water: " << hazard_before << " -> " << hazard_after << "; other zones: " << other_before
            << " -> " << other_after << "\n";
  ASSERT_GT(hazard_before, 20) << "the images no longer give the detector's failure this test is about";
  EXPECT_LE(hazard_after, 0.25 * hazard_before);
  EXPECT_GE(other_after, 0.4 * other_before);
}

// The detector's best zone after the filter (what `safeland detect configs/paper.yaml` lists first)
// on the shared labelled sets that label every surface (LoveDA, ISPRS and DGM Vaihingen, TU Graz;
// the SDD set labels only road, sidewalk and greens), read through safeland.source.labelled with the
// project's class tables: never touching a moving object's box and never more than 2 % on ground the
// labels do not call free. canny_plz and the filter with their defaults, as configs/paper.yaml has
// them. Measured in 0.8: the best zone is safe in 9 of 9 images (before the shadow-caster rule it
// was on the Vaihingen roof), 19 of 200 zones unsafe by this test's rule (stricter than
// score-real-zones' 13 of those 200: whole boxes of people count, not their pixels, and so do
// unlabelled and boundary pixels, which the free mask leaves out). Bounds: every
// best zone safe; at most 12 % of all zones unsafe (9.5 % measured; other OpenCV builds may move a few).
TEST(TerrainFilterReal, BestZoneIsSafeOnEverySharedLabelledImage) {
  SAFELAND_REQUIRE_DATA("aerial_labelled/loveda/0_image.png");
  const auto types = safeland::testing::StageHarness::availableTypes();
  if (std::find(types.begin(), types.end(), "safeland.source.labelled") == types.end())
    GTEST_SKIP() << "safeland.source.labelled is not built";
  const std::string data = "${data_dir}/aerial_labelled/", classes = std::string(SAFELAND_SOURCE_DIR) + "/configs/classes/";
  struct Set {
    std::string images, labels, image_suffix, label_suffix, classes;
    double metres_per_px;
  };
  const std::vector<Set> sets = {
      {data + "loveda", "", "_image", "_labels", "loveda.yaml", 0.3},
      {data + "isprs_vaihingen", "", "_image", "_labels", "isprs_vaihingen.yaml", 0.09},
      {data + "dgm_vaihingen_rural", "", "_img", "_gt", "dgm_vaihingen.yaml", 0.09},
      {data + "tugraz_drone_5class/images", data + "tugraz_drone_5class/labels", "", "", "tugraz_5class.yaml", 0.06}};
  auto detector = safeland::testing::StageHarness::create<DetectorStage>("safeland.detector.canny_plz");
  int images = 0, zones = 0, unsafe = 0;
  std::vector<std::string> unsafe_best;
  for (const Set& set : sets) {
    std::map<std::string, ParamValue> params = {{"images", set.images}, {"image_suffix", set.image_suffix},
                                                {"label_suffix", set.label_suffix}, {"classes", classes + set.classes},
                                                {"metres_per_px", set.metres_per_px}};
    if (!set.labels.empty()) params["labels"] = set.labels;
    auto source = safeland::testing::StageHarness::create<SourceStage>("safeland.source.labelled", params);
    Frame frame;
    GroundTruth truth;
    for (Status s = source->read(frame, truth); !s.isEndOfStream(); s = source->read(frame, truth)) {
      ASSERT_TRUE(s.isOk()) << s.message();
      ZoneList found;
      ASSERT_TRUE(detector->detect(frame, found).isOk());
      const Filtered out = runFilter(frame, found);
      ASSERT_TRUE(out.status.isOk()) << out.status.message();
      ++images;
      for (std::size_t i = 0; i < out.kept.size(); ++i) {
        const LandingZone& z = out.kept[i];
        const cv::Mat disc = discOf(z, truth.free_mask.size());
        const int inside = std::max(1, cv::countNonZero(disc)), not_free = cv::countNonZero(disc & ~truth.free_mask);
        bool on_object = false;
        for (const auto& o : truth.objects) {
          const cv::Rect box(static_cast<int>(o.box_px.x_px), static_cast<int>(o.box_px.y_px), static_cast<int>(o.box_px.width_px),
                             static_cast<int>(o.box_px.height_px));
          on_object = on_object || cv::countNonZero(disc(box & cv::Rect(0, 0, disc.cols, disc.rows))) > 0;
        }
        const bool bad = on_object || not_free > 0.02 * inside;
        ++zones;
        unsafe += bad;
        if (i == 0 && bad) unsafe_best.push_back(set.images + " #" + std::to_string(frame.sequence));
      }
    }
  }
  std::cout << images << " images, " << zones << " zones, " << unsafe << " unsafe; best zone unsafe in " << unsafe_best.size()
            << "\n";
  ASSERT_EQ(images, 9) << "the shared labelled sets changed";
  EXPECT_TRUE(unsafe_best.empty()) << "best zone unsafe in: " << ::testing::PrintToString(unsafe_best);
  EXPECT_LE(unsafe, 0.12 * zones);
}
