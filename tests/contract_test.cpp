// Contract suite: runs over EVERY plugin type the loader finds (the build's plugin folder through
// SAFELAND_PLUGIN_PATH, then the installed ones) and checks what each kind promises. The rules and
// why they are what they are: docs/writing-a-plugin.md, "The contract suite".
//
// Inputs are small (160x120) and synthetic so that the whole suite runs in seconds.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <iomanip>
#include <limits>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "safeland/camera_model.hpp"
#include "safeland/framework/pipeline.hpp"
#include "safeland/framework/plugin_loader.hpp"
#include "safeland/testing/stage_harness.hpp"

namespace {

namespace fs = std::filesystem;
using safeland::Frame;
using safeland::ParamSpec;
using safeland::Stage;
using safeland::StageDescriptor;
using safeland::StageKind;
using safeland::Status;
using safeland::testing::StageHarness;

constexpr int kWidthPx = 160;
constexpr int kHeightPx = 120;
constexpr double kFxPx = 120.0;
constexpr double kHeightM = 10.0;
constexpr double kFrameDtS = 0.1;

// ---- which types ------------------------------------------------------------------------------

std::vector<std::string> typesOfKind(std::initializer_list<StageKind> kinds) {
  std::vector<std::string> out;
  for (const auto& id : StageHarness::availableTypes()) {
    const StageKind kind = StageHarness::describe(id).kind;
    if (std::find(kinds.begin(), kinds.end(), kind) != kinds.end()) out.push_back(id);
  }
  return out;
}

std::string testName(const ::testing::TestParamInfo<std::string>& info) {
  std::string name = info.param;
  for (char& c : name)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return name;
}

/// Create and configure with the schema defaults. Returns null and sets `problem` when configure
/// is rejected or anything throws.
std::shared_ptr<Stage> createWithDefaults(const std::string& type_id, std::string& problem,
                                          const std::map<std::string, safeland::ParamValue>& overrides = {}) {
  try {
    return StageHarness::createStage(type_id, overrides);
  } catch (const std::exception& e) {
    problem = e.what();
    return nullptr;
  }
}

/// Overrides for the sink runs from the environment: SAFELAND_CONTRACT_SET holds
/// "TYPE.PARAM=VALUE" entries separated by ';', applied to TYPE only. A plugin whose defaults would
/// reach outside the test (the MAVLink sink's default endpoint sends to a ground station's port) asks
/// for a harmless value in its own CMakeLists (property SAFELAND_CONTRACT_SET); the suite itself knows
/// no plugin. A value is read as the parameter's type; a malformed entry throws, naming it.
std::map<std::string, safeland::ParamValue> environmentOverrides(const std::string& type_id) {
  std::map<std::string, safeland::ParamValue> out;
  const char* text = std::getenv("SAFELAND_CONTRACT_SET");
  if (!text) return out;
  std::stringstream entries(text);
  std::string entry;
  while (std::getline(entries, entry, ';')) {
    if (entry.empty()) continue;
    const auto equals = entry.find('=');
    const auto dot = entry.rfind('.', equals);
    if (equals == std::string::npos || dot == std::string::npos || dot == 0)
      throw std::runtime_error("SAFELAND_CONTRACT_SET: '" + entry + "' is not TYPE.PARAM=VALUE");
    if (entry.substr(0, dot) != type_id) continue;
    const std::string name = entry.substr(dot + 1, equals - dot - 1);
    const std::string value = entry.substr(equals + 1);
    const StageDescriptor d = StageHarness::describe(type_id);
    const auto spec = std::find_if(d.params.begin(), d.params.end(), [&](const ParamSpec& s) { return s.name == name; });
    if (spec == d.params.end()) throw std::runtime_error("SAFELAND_CONTRACT_SET: " + type_id + " has no parameter '" + name + "'");
    switch (spec->type) {
      case safeland::ParamType::kBool: out[name] = value == "true"; break;
      case safeland::ParamType::kInt: out[name] = std::stoll(value); break;
      case safeland::ParamType::kDouble: out[name] = std::stod(value); break;
      default: out[name] = value; break;
    }
  }
  return out;
}

/// Sources that need a file: a kPath parameter whose default is empty.
std::vector<std::string> emptyDefaultPathParams(const StageDescriptor& d) {
  std::vector<std::string> names;
  for (const auto& p : d.params)
    if (p.type == safeland::ParamType::kPath && std::get<std::string>(p.default_value).empty()) names.push_back(p.name);
  return names;
}

// ---- synthetic inputs ---------------------------------------------------------------------------

/// A 160x120 scene seen from 10 m: textured ground, a smooth patch, a 2 m tall box (in the image
/// and in the depth), and a dark object that moves 3 px per frame (for trackers).
Frame makeFrame(int index, bool with_depth = true) {
  Frame frame;
  frame.sequence = index;
  frame.time_s = index * kFrameDtS;
  frame.image_bgr.create(kHeightPx, kWidthPx, CV_8UC3);
  cv::RNG rng(1234);  // the ground texture is the same in every frame
  rng.fill(frame.image_bgr, cv::RNG::UNIFORM, 60, 200);
  cv::GaussianBlur(frame.image_bgr, frame.image_bgr, cv::Size(3, 3), 0);
  cv::rectangle(frame.image_bgr, cv::Rect(90, 20, 55, 55), cv::Scalar(60, 150, 60), cv::FILLED);   // lawn
  cv::rectangle(frame.image_bgr, cv::Rect(20, 70, 30, 30), cv::Scalar(200, 200, 210), cv::FILLED);  // box roof
  cv::rectangle(frame.image_bgr, cv::Rect(10 + 3 * index, 30, 12, 12), cv::Scalar(20, 20, 20), cv::FILLED);
  if (with_depth) {
    frame.depth_m.create(kHeightPx, kWidthPx, CV_32FC1);
    frame.depth_m.setTo(kHeightM);
    frame.depth_m(cv::Rect(20, 70, 30, 30)).setTo(kHeightM - 2.0);
  }
  frame.rangefinder_altitude_m = kHeightM;
  frame.intrinsics = safeland::makeIntrinsics(kWidthPx, kHeightPx, kFxPx);
  frame.vehicle.valid = true;
  frame.vehicle.position_m = {0.0, 0.0, kHeightM};
  return frame;
}

// ---- calling a frame stage (detector, tracker, occupancy) -------------------------------------------

struct FrameOutput {
  Status status;
  std::string thrown;  ///< what() of an exception that escaped the stage
  safeland::ZoneList zones;
  safeland::ZoneList vetoed;  ///< zone filters
  safeland::TrackList tracks;
  safeland::OccupancyResult occupancy;
  Frame frame;  ///< frame filters
};

/// What a zone filter is given: three zones of the 160x120 scene (on the lawn, on the box roof, on
/// the textured ground), sized as a detector would from kHeightM and kFxPx.
safeland::ZoneList contractZones() {
  safeland::ZoneList zones;
  const std::pair<safeland::Vec2, double> circles[] = {{{117, 47}, 20}, {{35, 85}, 12}, {{80, 100}, 10}};
  for (const auto& [centre, radius_px] : circles) {
    safeland::LandingZone z;
    z.id = static_cast<int>(zones.size()) + 1;
    z.center_px = centre;
    z.radius_px = radius_px;
    z.diameter_m = 2 * radius_px * kHeightM / kFxPx;
    z.area_m2 = M_PI * z.diameter_m * z.diameter_m / 4;
    z.score = z.area_m2;
    zones.push_back(z);
  }
  return zones;
}

FrameOutput runFrameStage(Stage& stage, StageKind kind, const Frame& frame) {
  FrameOutput out;
  try {
    switch (kind) {
      case StageKind::kDetector: out.status = static_cast<safeland::DetectorStage&>(stage).detect(frame, out.zones); break;
      case StageKind::kTracker: out.status = static_cast<safeland::TrackerStage&>(stage).track(frame, out.tracks); break;
      case StageKind::kOccupancy:
        out.status = static_cast<safeland::OccupancyStage&>(stage).evaluate(frame, nullptr, out.occupancy);
        break;
      case StageKind::kFrameFilter: out.status = static_cast<safeland::FrameFilterStage&>(stage).filter(frame, out.frame); break;
      case StageKind::kZoneFilter:
        out.status = static_cast<safeland::ZoneFilterStage&>(stage).filter(frame, contractZones(), out.zones, out.vetoed);
        break;
      default: out.status = Status::error("not a frame stage");
    }
  } catch (const std::exception& e) {
    out.thrown = e.what();
  } catch (...) {
    out.thrown = "unknown exception";
  }
  return out;
}

bool near(double a, double b) {
  if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
  return std::abs(a - b) <= 1e-9 * std::max(1.0, std::max(std::abs(a), std::abs(b)));
}
bool near(const safeland::Vec2& a, const safeland::Vec2& b) { return near(a.x, b.x) && near(a.y, b.y); }

/// Empty when equal; else what differs. Same code, same input, one thread: equal to 1e-9 relative.
std::string diff(const FrameOutput& a, const FrameOutput& b) {
  std::ostringstream d;
  if (a.status.code() != b.status.code()) d << "status " << a.status.codeName() << " vs " << b.status.codeName() << "; ";
  if (a.zones.size() != b.zones.size()) d << a.zones.size() << " vs " << b.zones.size() << " zones; ";
  else
    for (std::size_t i = 0; i < a.zones.size(); ++i) {
      const auto &x = a.zones[i], &y = b.zones[i];
      if (x.id != y.id || !near(x.center_px, y.center_px) || !near(x.radius_px, y.radius_px) ||
          !near(x.center_ground_m, y.center_ground_m) || !near(x.diameter_m, y.diameter_m) || !near(x.score, y.score))
        d << "zone " << i << " differs; ";
    }
  if (a.vetoed.size() != b.vetoed.size()) d << a.vetoed.size() << " vs " << b.vetoed.size() << " vetoed zones; ";
  if (a.frame.image_bgr.size() != b.frame.image_bgr.size() ||
      (!a.frame.image_bgr.empty() && cv::norm(a.frame.image_bgr, b.frame.image_bgr, cv::NORM_INF) != 0))
    d << "filtered image differs; ";
  if (a.tracks.size() != b.tracks.size()) d << a.tracks.size() << " vs " << b.tracks.size() << " tracks; ";
  else
    for (std::size_t i = 0; i < a.tracks.size(); ++i) {
      const auto &x = a.tracks[i], &y = b.tracks[i];
      if (x.id != y.id || x.confirmed != y.confirmed || x.age_frames != y.age_frames || !near(x.center_px, y.center_px) ||
          !near(x.velocity_px_per_s, y.velocity_px_per_s) || !near(x.velocity_mps, y.velocity_mps))
        d << "track " << i << " differs; ";
    }
  const auto &p = a.occupancy, &q = b.occupancy;
  if (p.valid != q.valid || p.rows != q.rows || p.cols != q.cols || p.cells.size() != q.cells.size() ||
      p.freest_cell != q.freest_cell || p.below != q.below || !near(p.steer_direction_ground, q.steer_direction_ground) ||
      !near(p.steer_magnitude, q.steer_magnitude))
    d << "occupancy differs; ";
  else
    for (std::size_t i = 0; i < p.cells.size(); ++i)
      if (p.cells[i].state != q.cells[i].state || !near(p.cells[i].obstacle_fraction, q.cells[i].obstacle_fraction))
        d << "occupancy cell " << i << " differs; ";
  return d.str();
}

/// Nothing in `out` is a claim: no zone, no track, no free cell and nothing free below.
bool claimsNothing(const FrameOutput& out) {
  if (!out.zones.empty() || !out.tracks.empty()) return false;
  if (out.occupancy.below == safeland::CellState::kFree) return false;
  return std::none_of(out.occupancy.cells.begin(), out.occupancy.cells.end(),
                      [](const safeland::OccupancyCell& c) { return c.state == safeland::CellState::kFree; });
}

// ---- the validator (Pipeline::loadFromString + --set) ------------------------------------------

std::string formatNumber(double value, safeland::ParamType type) {
  if (type == safeland::ParamType::kInt) return std::to_string(static_cast<long long>(value));
  std::ostringstream s;
  s << std::setprecision(17) << value;
  return s.str();
}

/// Validation errors of a one-stage pipeline of `type_id` with `--set` overrides (param, value). The
/// graph errors of a lone stage (unconnected inputs, no source) are there too: callers look for the
/// parameter. Every override is checked in the same pass, so one call covers many parameters.
std::vector<safeland::ConfigError> validate(const std::string& type_id,
                                            const std::vector<std::pair<std::string, std::string>>& values) {
  const std::string yaml = "schema_version: 1\nstages:\n  s:\n    plugin: " + type_id + "\n";
  safeland::LoadOptions options;
  options.construct_stages = false;
  for (const auto& [param, value] : values) options.overrides.push_back("s." + param + "=" + value);
  std::vector<safeland::ConfigError> errors;
  safeland::Pipeline::loadFromString(yaml, "contract.yaml", options, errors);
  return errors;
}

std::string errorNaming(const std::vector<safeland::ConfigError>& errors, const std::string& param) {
  for (const auto& e : errors)
    if (e.message.find("parameter '" + param + "'") != std::string::npos) return e.format();
  return {};
}

// =================================================================================================
// Every type
// =================================================================================================

class TypeContract : public ::testing::TestWithParam<std::string> {
 protected:
  StageDescriptor d_ = StageHarness::describe(GetParam());
};

TEST_P(TypeContract, TypeIdNamesItsKind) {
  static const std::regex kPattern("safeland\\.(source|detector|tracker|occupancy|decision|sink|filter)\\.[a-z][a-z0-9_]*");
  std::smatch match;
  ASSERT_TRUE(std::regex_match(d_.type_id, match, kPattern)) << d_.type_id << " is not safeland.<kind>.<name> (lower case)";
  EXPECT_EQ(match[1].str(), safeland::typeIdSegment(d_.kind)) << d_.type_id << " is declared as a " << safeland::toString(d_.kind);
  EXPECT_FALSE(d_.summary.empty());
}

TEST_P(TypeContract, HasTheStandardPortsOfItsKind) {
  const StageDescriptor standard = StageDescriptor::forKind(d_.kind, d_.type_id, "", {});
  for (const auto& port : standard.outputs) {
    auto it = std::find_if(d_.outputs.begin(), d_.outputs.end(), [&](const auto& p) { return p.name == port.name; });
    ASSERT_NE(it, d_.outputs.end()) << "no standard output '" << port.name << "'";
    EXPECT_EQ(it->type, port.type) << "output '" << port.name << "'";
  }
  for (const auto& port : standard.inputs) {
    auto it = std::find_if(d_.inputs.begin(), d_.inputs.end(), [&](const auto& p) { return p.name == port.name; });
    if (it != d_.inputs.end()) { EXPECT_EQ(it->type, port.type) << "input '" << port.name << "'"; }
  }
  std::set<std::string> names;
  for (const auto& p : d_.inputs) { EXPECT_TRUE(names.insert("in:" + p.name).second) << "input '" << p.name << "' twice"; }
  for (const auto& p : d_.outputs) { EXPECT_TRUE(names.insert("out:" + p.name).second) << "output '" << p.name << "' twice"; }
}

TEST_P(TypeContract, ParameterDefaultsPassTheirOwnChecks) {
  std::set<std::string> names;
  for (const auto& p : d_.params) {
    SCOPED_TRACE("parameter '" + p.name + "'");
    EXPECT_TRUE(names.insert(p.name).second) << "declared twice";
    EXPECT_FALSE(p.doc.empty()) << "no doc";
    if (!p.hasDefault()) {  // an optional parameter: no default to check, only its range
      if (p.min && p.max) { EXPECT_LE(*p.min, *p.max); }
      continue;
    }
    const bool type_ok = (p.type == safeland::ParamType::kBool && std::holds_alternative<bool>(p.default_value)) ||
                         (p.type == safeland::ParamType::kInt && std::holds_alternative<long long>(p.default_value)) ||
                         (p.type == safeland::ParamType::kDouble && std::holds_alternative<double>(p.default_value)) ||
                         ((p.type == safeland::ParamType::kString || p.type == safeland::ParamType::kPath) &&
                          std::holds_alternative<std::string>(p.default_value));
    EXPECT_TRUE(type_ok) << "default " << safeland::formatParamValue(p.default_value) << " is not a " << safeland::toString(p.type);
    if (p.min && p.max) { EXPECT_LE(*p.min, *p.max); }
    if (type_ok) { EXPECT_EQ(safeland::checkParamValue(p, p.default_value), ""); }
  }
}

// A plain default survives the text round trip through --set and the validator.
TEST_P(TypeContract, ValidatorAcceptsTheDefaults) {
  std::vector<std::pair<std::string, std::string>> values;
  for (const auto& p : d_.params) {
    if (!p.hasDefault()) continue;  // optional: nothing to write back
    const std::string text = safeland::formatParamValue(p.default_value);
    if (p.type == safeland::ParamType::kString || p.type == safeland::ParamType::kPath) {
      // Only texts that YAML reads back as the same plain scalar.
      static const std::regex kPlain("[A-Za-z0-9_./-]+");
      if (!std::regex_match(text, kPlain) || text == "true" || text == "false" || text == "null" || text == "~") continue;
    }
    values.emplace_back(p.name, text);
  }
  const auto errors = validate(d_.type_id, values);
  for (const auto& [name, text] : values) {
    EXPECT_EQ(errorNaming(errors, name), "") << "the default " << name << "=" << text << " is rejected";
  }
}

// An optional parameter's old unset spelling (ParamSpec::deprecatedUnset, e.g. -1) is still accepted.
TEST_P(TypeContract, ValidatorAcceptsOldUnsetSpellings) {
  std::vector<std::pair<std::string, std::string>> values;
  for (const auto& p : d_.params)
    for (double spelling : p.deprecatedUnsetSpellings()) values.emplace_back(p.name, formatNumber(spelling, p.type));
  if (values.empty()) return;
  const auto errors = validate(d_.type_id, values);
  for (const auto& [name, text] : values) {
    EXPECT_EQ(errorNaming(errors, name), "") << "the old spelling " << name << "=" << text << " is rejected";
  }
}

// Every numeric parameter below its minimum and above its maximum, a non-number, a non-bool, a
// string outside its choices: each rejected by the validator with a message naming the parameter.
TEST_P(TypeContract, ValidatorRejectsBadValuesNamingTheParameter) {
  std::vector<std::vector<std::pair<std::string, std::string>>> rounds;  // round k: the k-th bad value of each
  for (const auto& p : d_.params) {
    std::vector<std::string> bad;
    if (p.type == safeland::ParamType::kInt || p.type == safeland::ParamType::kDouble) {
      const bool is_int = p.type == safeland::ParamType::kInt;
      if (p.min && std::isfinite(*p.min)) {
        double below = is_int ? std::ceil(*p.min) - 1 : *p.min - 1.0 - 0.1 * std::abs(*p.min);
        // An old unset spelling (ParamSpec::deprecatedUnset) below the range is accepted, as unset.
        while (p.isDeprecatedUnset(below)) below -= 1.0;
        bad.push_back(formatNumber(below, p.type));
      }
      if (p.max && std::isfinite(*p.max))
        bad.push_back(formatNumber(is_int ? std::floor(*p.max) + 1 : *p.max + 1.0 + 0.1 * std::abs(*p.max), p.type));
      bad.push_back("not_a_number");
    } else if (p.type == safeland::ParamType::kBool) {
      bad.push_back("not_a_bool");
    } else if (!p.choices.empty()) {
      bad.push_back("zz_not_a_choice");
    }
    for (std::size_t k = 0; k < bad.size(); ++k) {
      if (rounds.size() <= k) rounds.resize(k + 1);
      rounds[k].emplace_back(p.name, bad[k]);
    }
  }
  int checked = 0;
  for (const auto& round : rounds) {
    const auto errors = validate(d_.type_id, round);
    for (const auto& [name, value] : round) {
      EXPECT_NE(errorNaming(errors, name), "") << "'" << name << "=" << value << "' was not rejected by name";
      ++checked;
    }
  }
  RecordProperty("bad_values_checked", checked);
}

// Configure with the defaults works. The one exception: a stage with a path parameter whose default
// is empty (a source that reads a file) may reject it, with a Status whose message names that
// parameter (e.g. "parameter 'input' is required ...").
TEST_P(TypeContract, ConfiguresWithDefaultsOrNamesTheMissingFile) {
  std::string problem;
  auto stage = createWithDefaults(d_.type_id, problem);
  if (stage) return;
  const auto required = emptyDefaultPathParams(d_);
  ASSERT_FALSE(required.empty()) << "configure with the defaults failed: " << problem;
  ASSERT_NE(problem.find("configure failed: "), std::string::npos) << "configure threw instead of returning a Status: " << problem;
  EXPECT_TRUE(std::any_of(required.begin(), required.end(), [&](const std::string& name) {
    return problem.find("'" + name + "'") != std::string::npos;
  })) << "the message does not name the missing path parameter: " << problem;
}

TEST(PluginFolder, EveryLibraryLoads) {
  // Each folder once: SAFELAND_PLUGIN_PATH may name the default folder again.
  std::vector<std::string> folders;
  std::set<std::string> seen;
  for (const auto& folder : safeland::pluginSearchPath({}, {})) {
    std::error_code ec;
    const fs::path canonical = fs::weakly_canonical(folder, ec);
    if (seen.insert(ec ? folder : canonical.string()).second) folders.push_back(folder);
  }
  safeland::PluginLoader loader;
  loader.loadDirectories(folders);
  for (const auto& w : loader.warnings()) ADD_FAILURE() << w;
  EXPECT_FALSE(loader.typeIds().empty()) << "no plugin found";
}

INSTANTIATE_TEST_SUITE_P(All, TypeContract, ::testing::ValuesIn(StageHarness::availableTypes()), testName);

// =================================================================================================
// Detectors, trackers, occupancy: bad frames, reset, determinism
// =================================================================================================

class FrameStageContract : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    kind_ = StageHarness::describe(GetParam()).kind;
    std::string problem;
    stage_ = createWithDefaults(GetParam(), problem);
    ASSERT_TRUE(stage_) << problem;
  }
  std::shared_ptr<Stage> fresh() {
    std::string problem;
    auto stage = createWithDefaults(GetParam(), problem);
    EXPECT_TRUE(stage) << problem;
    return stage;
  }
  std::vector<FrameOutput> runSequence(Stage& stage, int frames = 6) {
    std::vector<FrameOutput> outs;
    for (int i = 0; i < frames; ++i) outs.push_back(runFrameStage(stage, kind_, makeFrame(i)));
    return outs;
  }
  /// The stage rejects `frame` with a Status (no exception, no crash).
  void expectRejected(const Frame& frame, const std::string& what) {
    const FrameOutput out = runFrameStage(*stage_, kind_, frame);
    ASSERT_EQ(out.thrown, "") << what << ": threw instead of returning a Status";
    EXPECT_FALSE(out.status.isOk()) << what << ": accepted";
    if (!out.status.isOk()) { EXPECT_FALSE(out.status.message().empty()) << what << ": no message"; }
  }

  StageKind kind_ = StageKind::kDetector;
  std::shared_ptr<Stage> stage_;
};

TEST_P(FrameStageContract, AcceptsWellFormedFrames) {
  const auto outs = runSequence(*stage_);
  for (std::size_t i = 0; i < outs.size(); ++i) {
    EXPECT_EQ(outs[i].thrown, "") << "frame " << i;
    EXPECT_TRUE(outs[i].status.isOk()) << "frame " << i << ": " << outs[i].status.message();
  }
}

TEST_P(FrameStageContract, RejectsAnEmptyFrame) {
  expectRejected(Frame{}, "default Frame{}");
  // Intrinsics and state but neither image nor depth: nothing to look at. (A depth-only stage may
  // accept a frame without an image, and an image-only stage one without depth.)
  Frame no_pixels = makeFrame(0, false);
  no_pixels.image_bgr.release();
  expectRejected(no_pixels, "frame without image and depth");
}

// Malformed depth (an aspect ratio no scaling maps onto the image, or not CV_32FC1): a stage that
// reads depth rejects it; a stage that does not read depth may ignore it, which shows as the same
// output as for the frame without depth. (A lower-resolution depth of the image's field of view is
// well formed: the one size rule of safeland/depth.hpp, which every depth stage uses.)
TEST_P(FrameStageContract, MalformedDepthIsRejectedOrIgnored) {
  auto reference_stage = fresh();
  ASSERT_TRUE(reference_stage);
  const FrameOutput without_depth = runFrameStage(*reference_stage, kind_, makeFrame(0, false));
  Frame odd_size = makeFrame(0);
  odd_size.depth_m = cv::Mat(30, 100, CV_32FC1, cv::Scalar(kHeightM));
  Frame wrong_type = makeFrame(0);
  wrong_type.depth_m = cv::Mat(kHeightPx, kWidthPx, CV_8UC1, cv::Scalar(10));
  for (const auto& [what, frame] : {std::pair<const char*, Frame>{"depth 100x30 with a 160x120 image", odd_size},
                                    std::pair<const char*, Frame>{"8-bit depth", wrong_type}}) {
    auto stage = fresh();
    ASSERT_TRUE(stage);
    const FrameOutput out = runFrameStage(*stage, kind_, frame);
    ASSERT_EQ(out.thrown, "") << what << ": threw instead of returning a Status";
    if (!out.status.isOk()) {
      EXPECT_FALSE(out.status.message().empty()) << what << ": no message";
      continue;
    }
    EXPECT_TRUE(without_depth.status.isOk() && diff(out, without_depth).empty())
        << what << ": accepted, and the output is not that of the frame without depth: " << diff(out, without_depth);
  }
}

TEST_P(FrameStageContract, RejectsInvalidIntrinsics) {
  Frame zero_fx = makeFrame(0);
  zero_fx.intrinsics.fx_px = 0.0;
  expectRejected(zero_fx, "fx_px = 0");
  Frame nan_cx = makeFrame(0);
  nan_cx.intrinsics.cx_px = std::numeric_limits<double>::quiet_NaN();
  expectRejected(nan_cx, "cx_px = NaN");
}

// All-NaN depth: either a non-ok Status, or an output that claims nothing from the depth: the same
// as for the frame without depth (a stage that does not read depth), or empty (no zone, no track,
// nothing free). Never a free area below made out of invalid depth.
TEST_P(FrameStageContract, NanDepthClaimsNothing) {
  Frame nan_depth = makeFrame(0);
  nan_depth.depth_m.setTo(std::numeric_limits<float>::quiet_NaN());
  const FrameOutput out = runFrameStage(*stage_, kind_, nan_depth);
  ASSERT_EQ(out.thrown, "") << "threw instead of returning a Status";
  if (!out.status.isOk()) {
    EXPECT_FALSE(out.status.message().empty());
    return;
  }
  auto other = fresh();
  ASSERT_TRUE(other);
  const FrameOutput without_depth = runFrameStage(*other, kind_, makeFrame(0, false));
  const bool same_as_without_depth = without_depth.status.isOk() && diff(out, without_depth).empty();
  EXPECT_TRUE(same_as_without_depth || claimsNothing(out))
      << "ok on all-NaN depth with an output that differs from the no-depth output: " << diff(out, without_depth);
  EXPECT_NE(out.occupancy.below, safeland::CellState::kFree) << "free below from all-NaN depth";
}

TEST_P(FrameStageContract, ResetGivesTheSameOutputAgain) {
  const auto first = runSequence(*stage_);
  stage_->reset();
  const auto again = runSequence(*stage_);
  for (std::size_t i = 0; i < first.size(); ++i) { EXPECT_EQ(diff(first[i], again[i]), "") << "frame " << i << " after reset"; }
}

TEST_P(FrameStageContract, SameInputGivesTheSameOutput) {
  const auto a = runSequence(*stage_);
  auto other = fresh();
  ASSERT_TRUE(other);
  const auto b = runSequence(*other);
  for (std::size_t i = 0; i < a.size(); ++i) { EXPECT_EQ(diff(a[i], b[i]), "") << "frame " << i; }
}

GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(FrameStageContract);
INSTANTIATE_TEST_SUITE_P(All, FrameStageContract,
                         ::testing::ValuesIn(typesOfKind({StageKind::kDetector, StageKind::kTracker, StageKind::kOccupancy,
                                                          StageKind::kFrameFilter, StageKind::kZoneFilter})),
                         testName);

// =================================================================================================
// Zone filters: every zone accounted for once, none raised, every veto with a reason
// =================================================================================================

class ZoneFilterContract : public ::testing::TestWithParam<std::string> {};

TEST_P(ZoneFilterContract, KeepsOrVetoesEachZoneOnceNeverRaisingOne) {
  std::string problem;
  auto stage = createWithDefaults(GetParam(), problem);
  ASSERT_TRUE(stage) << problem;
  const safeland::ZoneList in = contractZones();
  const FrameOutput out = runFrameStage(*stage, StageKind::kZoneFilter, makeFrame(0));
  ASSERT_EQ(out.thrown, "");
  ASSERT_TRUE(out.status.isOk()) << out.status.message();
  EXPECT_EQ(out.zones.size() + out.vetoed.size(), in.size());
  for (const auto& z : in) {
    const auto same = [&](const safeland::LandingZone& o) { return o.id == z.id; };
    const auto kept = std::count_if(out.zones.begin(), out.zones.end(), same);
    const auto vetoed = std::count_if(out.vetoed.begin(), out.vetoed.end(), same);
    EXPECT_EQ(kept + vetoed, 1) << "zone " << z.id << " kept " << kept << " and vetoed " << vetoed << " times";
  }
  for (const auto& k : out.zones) {
    const auto& z = *std::find_if(in.begin(), in.end(), [&](const auto& o) { return o.id == k.id; });
    EXPECT_LE(k.score, z.score) << "zone " << k.id << " raised";
    EXPECT_LE(k.radius_px, z.radius_px) << "zone " << k.id << " grew";
    EXPECT_LE(k.area_m2, z.area_m2) << "zone " << k.id << " grew";
  }
  for (std::size_t i = 1; i < out.zones.size(); ++i) { EXPECT_GE(out.zones[i - 1].score, out.zones[i].score) << "not best first"; }
  for (const auto& v : out.vetoed) { EXPECT_FALSE(v.reason.empty()) << "zone " << v.id << " vetoed without a reason"; }
}

GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(ZoneFilterContract);
INSTANTIATE_TEST_SUITE_P(All, ZoneFilterContract, ::testing::ValuesIn(typesOfKind({StageKind::kZoneFilter})), testName);

// =================================================================================================
// Sources: frames are well formed; reset replays; same parameters give the same frames
// =================================================================================================

struct SourceOutput {
  Status status;
  Frame frame;
};

std::vector<SourceOutput> readFrames(safeland::SourceStage& source, int n) {
  std::vector<SourceOutput> out;
  for (int i = 0; i < n; ++i) {
    SourceOutput o;
    safeland::GroundTruth truth;
    o.status = source.read(o.frame, truth);
    // Deep copies: a source may reuse its buffers.
    o.frame.image_bgr = o.frame.image_bgr.clone();
    o.frame.depth_m = o.frame.depth_m.clone();
    out.push_back(o);
    if (!o.status.isOk()) break;
  }
  return out;
}

bool sameMat(const cv::Mat& a, const cv::Mat& b) {
  if (a.empty() || b.empty()) return a.empty() && b.empty();
  if (a.size() != b.size() || a.type() != b.type()) return false;
  if (a.depth() == CV_32F) {
    cv::Mat nan_a = a != a, nan_b = b != b;  // NaN != NaN
    if (cv::countNonZero(nan_a != nan_b) != 0) return false;
    cv::Mat diff_mask;
    cv::compare(a, b, diff_mask, cv::CMP_NE);
    diff_mask &= ~nan_a;
    return cv::countNonZero(diff_mask) == 0;
  }
  return cv::norm(a, b, cv::NORM_INF) == 0.0;
}

std::string diff(const std::vector<SourceOutput>& a, const std::vector<SourceOutput>& b) {
  if (a.size() != b.size()) return std::to_string(a.size()) + " vs " + std::to_string(b.size()) + " reads";
  for (std::size_t i = 0; i < a.size(); ++i) {
    const Frame &x = a[i].frame, &y = b[i].frame;
    if (a[i].status.code() != b[i].status.code()) return "read " + std::to_string(i) + ": status differs";
    if (!a[i].status.isOk()) continue;
    if (x.sequence != y.sequence || !near(x.time_s, y.time_s)) return "read " + std::to_string(i) + ": sequence/time differ";
    if (!sameMat(x.image_bgr, y.image_bgr)) return "read " + std::to_string(i) + ": image differs";
    if (!sameMat(x.depth_m, y.depth_m)) return "read " + std::to_string(i) + ": depth differs";
    if (!near(x.altitudeM(), y.altitudeM())) return "read " + std::to_string(i) + ": altitude differs";
  }
  return {};
}

class SourceContract : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    std::string problem;
    stage_ = createWithDefaults(GetParam(), problem);
    // Covered by TypeContract.ConfiguresWithDefaultsOrNamesTheMissingFile.
    if (!stage_) GTEST_SKIP() << "needs a file to read (defaults rejected): " << problem;
  }
  safeland::SourceStage& source() { return static_cast<safeland::SourceStage&>(*stage_); }
  std::shared_ptr<Stage> stage_;
};

// One test, two instances: configuring a source can be expensive (the simulator builds its scene).
TEST_P(SourceContract, FramesAreWellFormedResetReplaysAndRepeat) {
  const auto reads = readFrames(source(), 3);
  ASSERT_FALSE(reads.empty());
  std::int64_t last_sequence = std::numeric_limits<std::int64_t>::min();
  double last_time_s = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < reads.size(); ++i) {
    SCOPED_TRACE("read " + std::to_string(i));
    if (reads[i].status.isEndOfStream()) break;
    ASSERT_TRUE(reads[i].status.isOk()) << reads[i].status.message();
    const Frame& f = reads[i].frame;
    ASSERT_FALSE(f.image_bgr.empty());
    EXPECT_EQ(f.image_bgr.type(), CV_8UC3);
    EXPECT_TRUE(f.intrinsics.isValid());
    EXPECT_EQ(f.intrinsics.width_px, f.image_bgr.cols);
    EXPECT_EQ(f.intrinsics.height_px, f.image_bgr.rows);
    if (f.hasDepth()) {
      EXPECT_EQ(f.depth_m.type(), CV_32FC1);
      EXPECT_EQ(f.depth_m.size(), f.image_bgr.size());
    }
    EXPECT_GT(f.sequence, last_sequence);
    EXPECT_GE(f.time_s, last_time_s) << "time goes backwards";
    last_sequence = f.sequence;
    last_time_s = f.time_s;
  }

  stage_->reset();
  EXPECT_EQ(diff(reads, readFrames(source(), 3)), "") << "after reset()";

  std::string problem;
  auto other = createWithDefaults(GetParam(), problem);
  ASSERT_TRUE(other) << problem;
  EXPECT_EQ(diff(reads, readFrames(static_cast<safeland::SourceStage&>(*other), 3)), "") << "second instance";
}

GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(SourceContract);
INSTANTIATE_TEST_SUITE_P(All, SourceContract, ::testing::ValuesIn(typesOfKind({StageKind::kSource})), testName);

// =================================================================================================
// Decision stages: never a landing state on faulty input; reset; determinism
// =================================================================================================

/// A minimal closed loop: a 10 m zone right below the vehicle, free occupancy, no tracks; the
/// vehicle follows the decision's setpoint (position: 0.5 m per step at most; velocity: integrated).
class DecisionLoop {
 public:
  explicit DecisionLoop(safeland::DecisionStage& stage) : stage_(stage) { vehicle_.valid = true; vehicle_.position_m = {0, 0, 20}; }

  /// One step; `fault` non-empty: the zones input "failed" (null pointer, fault described).
  Status step(safeland::Decision& decision, const std::string& fault = {}, bool null_everything = false) {
    frame_ = makeFrame(step_, false);
    frame_.sequence = step_;
    frame_.time_s = step_ * kFrameDtS;
    frame_.vehicle = vehicle_;
    frame_.rangefinder_altitude_m = vehicle_.position_m.z;
    ++step_;
    const double z = std::max(vehicle_.position_m.z, 0.1);
    const safeland::CameraModel camera(frame_.intrinsics);
    safeland::LandingZone zone;
    zone.id = 1;
    zone.center_ground_m = {0.0, 0.0};
    zone.center_px = camera.groundToPixel(zone.center_ground_m, z, vehicle_);
    zone.diameter_m = 10.0;
    zone.radius_px = 5.0 / camera.metresPerPixel(z);
    zone.area_m2 = M_PI * 25.0;
    zone.score = 1.0;
    zones_ = {zone};
    occupancy_ = {};
    occupancy_.valid = true;
    occupancy_.rows = occupancy_.cols = 2;
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 2; ++c) {
        safeland::OccupancyCell cell;
        cell.row = r;
        cell.col = c;
        cell.mean_depth_m = cell.expected_depth_m = z;
        cell.valid_pixels = 1000;
        cell.state = safeland::CellState::kFree;
        occupancy_.cells.push_back(cell);
      }
    occupancy_.freest_cell = 0;
    occupancy_.below = safeland::CellState::kFree;
    occupancy_.rangefinder_disagreement_m = 0.0;

    safeland::DecisionInputs in;
    if (!null_everything) {
      in.frame = &frame_;
      in.zones = fault.empty() ? &zones_ : nullptr;
      in.tracks = &tracks_;
      in.occupancy = &occupancy_;
    }
    in.input_fault = fault;
    decision = {};
    const Status status = stage_.decide(in, decision);
    follow(decision);
    return status;
  }

 private:
  void follow(const safeland::Decision& d) {
    auto& p = vehicle_.position_m;
    if (d.setpoint.mode == safeland::SetpointMode::kPosition) {
      const double dx = d.setpoint.position_m.x - p.x, dy = d.setpoint.position_m.y - p.y, dz = d.setpoint.position_m.z - p.z;
      const double dist = std::sqrt(dx * dx + dy * dy + dz * dz);
      const double k = dist > 0.5 ? 0.5 / dist : 1.0;
      p.x += k * dx, p.y += k * dy, p.z += k * dz;
    } else if (d.setpoint.mode == safeland::SetpointMode::kVelocity) {
      p.x += d.setpoint.velocity_mps.x * kFrameDtS;
      p.y += d.setpoint.velocity_mps.y * kFrameDtS;
      p.z += d.setpoint.velocity_mps.z * kFrameDtS;
    }
    p.z = std::max(p.z, 0.0);
  }

  safeland::DecisionStage& stage_;
  safeland::VehicleState vehicle_;
  int step_ = 0;
  Frame frame_;
  safeland::ZoneList zones_;
  safeland::TrackList tracks_;
  safeland::OccupancyResult occupancy_;
};

struct DecisionStep {
  Status status;
  safeland::Decision decision;
};

class DecisionContract : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    std::string problem;
    stage_ = createWithDefaults(GetParam(), problem);
    ASSERT_TRUE(stage_) << problem;
  }
  safeland::DecisionStage& decision() { return static_cast<safeland::DecisionStage&>(*stage_); }
  static std::vector<DecisionStep> run(safeland::DecisionStage& stage, int steps) {
    DecisionLoop loop(stage);
    std::vector<DecisionStep> out(steps);
    for (auto& s : out) s.status = loop.step(s.decision);
    return out;
  }
  static std::string diff(const std::vector<DecisionStep>& a, const std::vector<DecisionStep>& b) {
    for (std::size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
      const auto &x = a[i].decision, &y = b[i].decision;
      if (a[i].status.code() != b[i].status.code() || x.state != y.state || x.has_target != y.has_target ||
          x.setpoint.mode != y.setpoint.mode || !near(x.setpoint.position_m.x, y.setpoint.position_m.x) ||
          !near(x.setpoint.position_m.y, y.setpoint.position_m.y) || !near(x.setpoint.position_m.z, y.setpoint.position_m.z) ||
          !near(x.setpoint.velocity_mps.z, y.setpoint.velocity_mps.z))
        return "step " + std::to_string(i) + ": " + safeland::toString(x.state) + " vs " + safeland::toString(y.state);
    }
    return {};
  }
  std::shared_ptr<Stage> stage_;
};

TEST_P(DecisionContract, FaultyInputNeverGivesALandingState) {
  DecisionLoop loop(decision());
  safeland::Decision d;
  int landing_before_fault = 0;
  // Good input first (the mission may well be descending by then), then faults.
  for (int i = 0; i < 80; ++i) {
    const Status s = loop.step(d);
    ASSERT_TRUE(s.isOk()) << "step " << i << " on good input: " << s.message();
    landing_before_fault += safeland::isLandingState(d.state) ? 1 : 0;
  }
  RecordProperty("landing_steps_before_fault", landing_before_fault);
  for (int i = 0; i < 20; ++i) {
    const Status s = loop.step(d, "zones: stage 'zones' failed: contract test fault", i % 5 == 4);
    EXPECT_FALSE(s.isOk() && safeland::isLandingState(d.state))
        << "fault step " << i << ": " << safeland::toString(d.state) << " (" << d.reason << ")";
    if (s.isOk()) { EXPECT_FALSE(d.reason.empty()) << "fault step " << i << ": no reason"; }
  }
}

TEST_P(DecisionContract, FaultFromTheStartNeverGivesALandingState) {
  DecisionLoop loop(decision());
  safeland::Decision d;
  for (int i = 0; i < 30; ++i) {
    const Status s = loop.step(d, "frame: source failed: contract test fault", i % 2 == 1);
    EXPECT_FALSE(s.isOk() && safeland::isLandingState(d.state)) << "step " << i << ": " << safeland::toString(d.state);
  }
}

TEST_P(DecisionContract, ResetGivesTheSameDecisionsAgain) {
  const auto first = run(decision(), 60);
  stage_->reset();
  EXPECT_EQ(diff(first, run(decision(), 60)), "");
}

TEST_P(DecisionContract, SameInputGivesTheSameDecisions) {
  std::string problem;
  auto other = createWithDefaults(GetParam(), problem);
  ASSERT_TRUE(other) << problem;
  EXPECT_EQ(diff(run(decision(), 60), run(static_cast<safeland::DecisionStage&>(*other), 60)), "");
}

GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(DecisionContract);
INSTANTIATE_TEST_SUITE_P(All, DecisionContract, ::testing::ValuesIn(typesOfKind({StageKind::kDecision})), testName);

// =================================================================================================
// Sinks: open, write, close in a temporary folder
// =================================================================================================

class SinkContract : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    std::string problem;
    stage_ = createWithDefaults(GetParam(), problem, environmentOverrides(GetParam()));
    ASSERT_TRUE(stage_) << problem;
    dir_ = fs::path(::testing::TempDir()) / ("safeland_contract_" + testName({GetParam(), 0}) + "_" +
                                             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  safeland::SinkStage& sink() { return static_cast<safeland::SinkStage&>(*stage_); }

  /// A record like the runner's: every stream kind, `valid` or all failed.
  safeland::FrameRecord record(int index, bool valid) {
    frame_ = makeFrame(index);
    zones_ = {safeland::LandingZone{1, {120, 45}, 20, {3.0, -1.0}, 3.3, 8.6, 1.0, ""}};
    tracks_.assign(1, safeland::Track{});
    tracks_[0].id = 1;
    tracks_[0].box_px = {10.0 + 3 * index, 30, 12, 12};
    occupancy_ = {};
    occupancy_.valid = true;
    occupancy_.rows = occupancy_.cols = 1;
    occupancy_.cells.resize(1);
    decision_ = {};
    decision_.reason = "contract test";
    truth_ = {};
    safeland::FrameRecord r;
    r.sequence = index;
    r.time_s = index * kFrameDtS;
    auto add = [&](const char* name, safeland::StreamType type, const void* value) {
      safeland::StreamView v;
      v.name = name;
      v.type = type;
      v.valid = valid;
      v.value = valid ? value : nullptr;
      if (!valid) v.error = "stage failed: contract test";
      r.streams.push_back(v);
    };
    add("camera.frame", safeland::StreamType::kFrame, &frame_);
    add("camera.truth", safeland::StreamType::kGroundTruth, &truth_);
    add("zones.zones", safeland::StreamType::kZones, &zones_);
    add("movers.tracks", safeland::StreamType::kTracks, &tracks_);
    add("below.occupancy", safeland::StreamType::kOccupancy, &occupancy_);
    add("mission.decision", safeland::StreamType::kDecision, &decision_);
    for (const char* stage : {"camera", "zones", "movers", "below", "mission"})
      r.timings.push_back({stage, 1.0, valid ? Status::ok() : Status::error("contract test")});
    return r;
  }
  safeland::RunSummary summary(int frames) {
    safeland::RunSummary s;
    s.frames = frames;
    s.stop_reason = "end of stream";
    s.stage_names = {"camera", "zones", "movers", "below", "mission"};
    s.stage_mean_ms.assign(5, 1.0);
    s.stage_max_ms.assign(5, 2.0);
    s.stage_failures.assign(5, 0);
    return s;
  }

  std::shared_ptr<Stage> stage_;
  fs::path dir_;
  Frame frame_;
  safeland::ZoneList zones_;
  safeland::TrackList tracks_;
  safeland::OccupancyResult occupancy_;
  safeland::Decision decision_;
  safeland::GroundTruth truth_;
};

TEST_P(SinkContract, OpenWriteCloseWritesIntoTheOutputFolder) {
  ASSERT_TRUE(sink().open({"contract.yaml", dir_.string()}).isOk());
  for (int i = 0; i < 4; ++i) {
    const Status s = sink().write(record(i, i != 2));  // frame 2: every stream failed
    EXPECT_TRUE(s.isOk()) << "frame " << i << ": " << s.message();
  }
  const Status closed = sink().close(summary(4));
  ASSERT_TRUE(closed.isOk()) << closed.message();
  std::uintmax_t bytes = 0;
  for (const auto& entry : fs::recursive_directory_iterator(dir_))
    if (entry.is_regular_file()) bytes += entry.file_size();
  EXPECT_GT(bytes, 0u) << "nothing written into " << dir_;
}

TEST_P(SinkContract, CloseWithoutFramesWorks) {
  ASSERT_TRUE(sink().open({"contract.yaml", dir_.string()}).isOk());
  EXPECT_TRUE(sink().close(summary(0)).isOk());
}

GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(SinkContract);
INSTANTIATE_TEST_SUITE_P(All, SinkContract, ::testing::ValuesIn(typesOfKind({StageKind::kSink})), testName);

}  // namespace
