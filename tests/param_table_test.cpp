// ParamTable: one declaration per parameter gives both the schema and the filled config struct.
#include <gtest/gtest.h>

#include <safeland/params.hpp>

using namespace safeland;

namespace {

enum class Mode { kFast, kExact };

struct Lens {
  double k1 = 0.1;
};

struct Config {
  double diameter_m = 5.0;
  int max_zones = 8;
  bool draw = true;
  std::string label = "zone";
  std::string calibration;
  Mode mode = Mode::kExact;
  std::optional<double> fps_hz;
  std::optional<int> depth;
  Lens lens;
};

const ParamTable<Lens>& lensTable() {
  static const ParamTable<Lens> table = [] {
    ParamTable<Lens> t;
    t.add(&Lens::k1, "k1", "", "first radial coefficient").range(-1, 1);
    return t;
  }();
  return table;
}

const ParamTable<Config>& table() {
  static const ParamTable<Config> table = [] {
    ParamTable<Config> t;
    t.add(&Config::diameter_m, "diameter_m", "m", "zone diameter").range(0.1, 100);
    t.add(&Config::max_zones, "max_zones", "zones", "most zones reported").atLeast(1);
    t.add(&Config::draw, "draw", "", "draw the zones");
    t.add(&Config::label, "label", "", "text on each zone");
    t.path(&Config::calibration, "calibration", "calibration file");
    t.choice(&Config::mode, "mode", {{"fast", Mode::kFast}, {"exact", Mode::kExact}}, "which search");
    t.add(&Config::fps_hz, "fps", "Hz", "frame rate; unset = the camera's").range(1, 1000);
    t.optional(&Config::depth, "depth", -1, "", "1 on, 0 off; unset = scenario").range(-1, 1);
    t.include(&Config::lens, lensTable());
    return t;
  }();
  return table;
}

const ParamSpec& spec(const std::string& name) {
  for (const auto& s : table().specs())
    if (s.name == name) return s;
  throw std::runtime_error("no spec " + name);
}

}  // namespace

TEST(ParamTable, SchemaRowsCarryTypeDefaultRangeUnitAndDocFromOneLine) {
  ASSERT_EQ(table().specs().size(), 9u);
  const ParamSpec& d = spec("diameter_m");
  EXPECT_EQ(d.type, ParamType::kDouble);
  EXPECT_EQ(std::get<double>(d.default_value), 5.0);  // from Config{}
  EXPECT_EQ(d.min, 0.1);
  EXPECT_EQ(d.max, 100.0);
  EXPECT_EQ(d.unit, "m");
  EXPECT_EQ(d.doc, "zone diameter");
  EXPECT_EQ(spec("max_zones").type, ParamType::kInt);
  EXPECT_EQ(std::get<long long>(spec("max_zones").default_value), 8);
  EXPECT_EQ(spec("draw").type, ParamType::kBool);
  EXPECT_EQ(spec("label").type, ParamType::kString);
  EXPECT_EQ(spec("calibration").type, ParamType::kPath);
  const ParamSpec& mode = spec("mode");
  EXPECT_EQ(mode.type, ParamType::kString);
  EXPECT_EQ(mode.choices, (std::vector<std::string>{"fast", "exact"}));
  EXPECT_EQ(std::get<std::string>(mode.default_value), "exact");
  EXPECT_FALSE(spec("fps").hasDefault());
  EXPECT_EQ(spec("fps").type, ParamType::kDouble);
  EXPECT_FALSE(spec("depth").hasDefault());
  EXPECT_EQ(spec("depth").type, ParamType::kInt);
  EXPECT_EQ(std::get<double>(spec("k1").default_value), 0.1);
  for (const auto& s : table().specs())
    if (s.hasDefault()) { EXPECT_EQ(checkParamValue(s, s.default_value), "") << s.name; }
}

TEST(ParamTable, DefaultsReadBackAsTheDefaultStruct) {
  const Params p = Params::defaults(table().specs(), "camera");
  EXPECT_FALSE(p.has("fps"));  // optional: absent unless set
  const Config c = table().read(p);
  EXPECT_EQ(c.diameter_m, 5.0);
  EXPECT_EQ(c.max_zones, 8);
  EXPECT_TRUE(c.draw);
  EXPECT_EQ(c.label, "zone");
  EXPECT_EQ(c.mode, Mode::kExact);
  EXPECT_FALSE(c.fps_hz.has_value());
  EXPECT_FALSE(c.depth.has_value());
  EXPECT_EQ(c.lens.k1, 0.1);
}

TEST(ParamTable, EachValueSetReachesItsMember) {
  Params p = Params::defaults(table().specs(), "camera");
  p.set("diameter_m", 7.5);
  p.set("max_zones", 3LL);
  p.set("draw", false);
  p.set("label", std::string("spot"));
  p.set("calibration", std::string("/tmp/cal.yaml"));
  p.set("mode", std::string("fast"));
  p.set("fps", 12LL);  // an integer for a double, as YAML may give it
  p.set("depth", 0LL);
  p.set("k1", -0.25);
  const Config c = table().read(p);
  EXPECT_EQ(c.diameter_m, 7.5);
  EXPECT_EQ(c.max_zones, 3);
  EXPECT_FALSE(c.draw);
  EXPECT_EQ(c.label, "spot");
  EXPECT_EQ(c.calibration, "/tmp/cal.yaml");
  EXPECT_EQ(c.mode, Mode::kFast);
  ASSERT_TRUE(c.fps_hz.has_value());
  EXPECT_EQ(*c.fps_hz, 12.0);
  ASSERT_TRUE(c.depth.has_value());
  EXPECT_EQ(*c.depth, 0);
  EXPECT_EQ(c.lens.k1, -0.25);
}

TEST(ParamTable, WriteThenReadIsTheSameStruct) {
  Config c;
  c.diameter_m = 2.0;
  c.mode = Mode::kFast;
  c.depth = 1;
  c.lens.k1 = 0.5;
  const Params p = table().write(c, "camera");
  EXPECT_FALSE(p.has("fps"));
  const Config back = table().read(p);
  EXPECT_EQ(back.diameter_m, 2.0);
  EXPECT_EQ(back.mode, Mode::kFast);
  EXPECT_EQ(back.depth, std::optional<int>(1));
  EXPECT_FALSE(back.fps_hz.has_value());
  EXPECT_EQ(back.lens.k1, 0.5);
}

TEST(ParamTable, OldSentinelIsRecordedInTheSpecAndReadAsUnset) {
  // The validator drops the old spelling with the warning (config_validation_test); the spec says
  // which spelling it is, and read() maps it to unset for Params built any other way.
  const ParamSpec& depth = spec("depth");
  EXPECT_EQ(depth.deprecatedUnsetSpellings(), std::vector<double>{-1.0});
  EXPECT_TRUE(depth.isDeprecatedUnset(ParamValue(-1LL)));
  EXPECT_TRUE(depth.isDeprecatedUnset(ParamValue(-1.0)));
  EXPECT_FALSE(depth.isDeprecatedUnset(ParamValue(0LL)));
  EXPECT_FALSE(depth.isDeprecatedUnset(ParamValue(std::string("-1"))));
  EXPECT_TRUE(spec("fps").deprecatedUnsetSpellings().empty());  // optional without an old spelling
  EXPECT_TRUE(spec("mode").deprecatedUnsetSpellings().empty());  // choices of a string are no spellings
  EXPECT_FALSE(spec("mode").isDeprecatedUnset(ParamValue(std::string("fast"))));
  Params p = Params::defaults(table().specs(), "camera");
  p.set("depth", -1LL);
  ::testing::internal::CaptureStderr();
  EXPECT_FALSE(table().read(p).depth.has_value());
  p.set("depth", 1LL);
  EXPECT_EQ(table().read(p).depth, std::optional<int>(1));
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");  // the warning is the validator's, with the file and line
  EXPECT_EQ(deprecatedUnsetMessage("camera", depth, ParamValue(-1LL)),
            "stage 'camera': parameter 'depth': -1 is deprecated, read as unset; leave 'depth' out instead (1 on, 0 off; unset = scenario)");
}

TEST(ParamTable, AnOptionalReadsAbsentAsUnsetAndAValueAsThatValue) {
  Params p = Params::defaults(table().specs(), "camera");
  EXPECT_FALSE(table().read(p).fps_hz.has_value());
  p.set("fps", 25.0);
  EXPECT_EQ(table().read(p).fps_hz, std::optional<double>(25.0));
  p.set("fps", true);  // a wrong type is a plugin bug: named
  try {
    (void)table().read(p);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'fps'"), std::string::npos) << e.what();
  }
}

TEST(ParamTable, OutOfRangeAndUnknownChoiceAreRefusedBySpecs) {
  EXPECT_NE(checkParamValue(spec("diameter_m"), 200.0).find("above the maximum 100"), std::string::npos);
  EXPECT_NE(checkParamValue(spec("mode"), std::string("slow")).find("'slow' is not one of: fast, exact"), std::string::npos);
  EXPECT_NE(checkParamValue(spec("fps"), 0.5).find("below the minimum 1"), std::string::npos);
}

TEST(ParamTable, AWrongTypeIsAPluginBugNamingTheParameter) {
  Params p = Params::defaults(table().specs(), "camera");
  p.set("max_zones", std::string("many"));
  try {
    (void)table().read(p);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'max_zones'"), std::string::npos) << e.what();
  }
}
