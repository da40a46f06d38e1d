// The decision plugins' parameter tables: every schema row reaches its own struct member.
#include <gtest/gtest.h>

#include "decision_params.hpp"

namespace safeland::decision {
namespace {

/// A value of `spec`'s type, in range and different from its default (for an optional parameter,
/// which has none: the middle of its range, never an old unset spelling).
ParamValue otherValue(const ParamSpec& spec) {
  if (!spec.hasDefault()) {
    const double lo = spec.min.value_or(0.0), hi = spec.max.value_or(lo + 2.0), mid = (lo + hi) / 2;
    if (spec.type == ParamType::kInt) return static_cast<long long>(mid);
    return mid;
  }
  switch (spec.type) {
    case ParamType::kBool: return !std::get<bool>(spec.default_value);
    case ParamType::kInt: {
      const long long d = std::get<long long>(spec.default_value);
      return spec.max && d + 1 > *spec.max ? d - 1 : d + 1;
    }
    case ParamType::kDouble: {
      const double d = std::get<double>(spec.default_value);
      const double lo = spec.min.value_or(d - 1), hi = spec.max.value_or(d + 1);
      return d < hi ? (d + hi) / 2 : (d + lo) / 2;
    }
    default:
      for (const auto& c : spec.choices)
        if (c != std::get<std::string>(spec.default_value)) return c;
  }
  throw std::logic_error("no other value for " + spec.name);
}

/// Setting one parameter changes that parameter's value in the struct (as written back) and no
/// other: each name is bound to its own member, with the member's type and the schema's default.
template <class C>
void expectEachParameterReachesOneMember(const ParamTable<C>& table) {
  const std::vector<ParamSpec>& specs = table.specs();
  const Params defaults = Params::defaults(specs, "mission");
  const Params unchanged = table.write(table.read(defaults));
  EXPECT_EQ(unchanged.values(), defaults.values()) << "defaults do not survive read then write";
  for (const ParamSpec& spec : specs) {
    SCOPED_TRACE("parameter '" + spec.name + "'");
    ASSERT_EQ(checkParamValue(spec, otherValue(spec)), "");
    Params p = defaults;
    p.set(spec.name, otherValue(spec));
    const Params back = table.write(table.read(p));
    for (const ParamSpec& other : specs) {
      if (other.name != spec.name && !defaults.has(other.name)) {  // an optional parameter stays unset
        EXPECT_FALSE(back.has(other.name)) << "parameter '" << other.name << "'";
        continue;
      }
      ASSERT_TRUE(back.has(other.name)) << "parameter '" << other.name << "'";
      const ParamValue expected = other.name == spec.name ? otherValue(spec) : defaults.values().at(other.name);
      EXPECT_EQ(back.values().at(other.name), expected) << "parameter '" << other.name << "'";
    }
  }
}

TEST(DecisionParams, EtaGapEachParameterReachesItsMember) { expectEachParameterReachesOneMember(etaGapParamTable()); }
TEST(DecisionParams, OccupancyIntervalEachParameterReachesItsMember) {
  expectEachParameterReachesOneMember(occupancyIntervalParamTable());
}
TEST(DecisionParams, ReactiveEachParameterReachesItsMember) { expectEachParameterReachesOneMember(reactiveParamTable()); }

TEST(DecisionParams, NamedValuesLandInTheNamedMembers) {
  Params p = Params::defaults(reactiveParamTable().specs(), "mission");
  p.set("cruise_speed_mps", 4.5);
  p.set("confirm_frames", 9LL);
  p.set("on_timeout", std::string("abort"));
  p.set("timeout_s", 12.0);
  const ReactiveConfig c = reactiveParamTable().read(p);
  EXPECT_EQ(c.mission.drone.cruise_speed_mps, 4.5);
  EXPECT_EQ(c.mission.confirm_frames, 9);
  EXPECT_TRUE(c.mission.give_up_aborts);
  EXPECT_EQ(c.rule.timeout_s, 12.0);
  const EtaGapConfig e = etaGapParamTable().read([] {
    Params q = Params::defaults(etaGapParamTable().specs(), "mission");
    q.set("distance_to", std::string("centre"));
    return q;
  }());
  EXPECT_FALSE(e.rule.distance_to_edge);
}

TEST(DecisionParams, DefaultsAreTheStructsInitialValues) {
  const EtaGapConfig c = etaGapParamTable().read(Params::defaults(etaGapParamTable().specs(), "mission"));
  const MissionParams m;
  EXPECT_EQ(c.mission.drone.descent_speed_mps, m.drone.descent_speed_mps);
  EXPECT_EQ(c.mission.lane_memory_s, m.lane_memory_s);
  EXPECT_EQ(c.mission.require_occupancy, m.require_occupancy);
  EXPECT_EQ(c.rule.clearance_s, EtaGapParams{}.clearance_s);
  EXPECT_EQ(c.rule.distance_to_edge, EtaGapParams{}.distance_to_edge);
  EXPECT_EQ(etaGapParamTable().specs().size(), 54u);  // 52 mission + 2 rule parameters
}

}  // namespace
}  // namespace safeland::decision
