// Fuzz target: a simulator scenario file, as safeland.source.sim_scene reads it in configure():
// YAML text -> structure checks -> the random generator (random: {generate: true}) -> the `set`
// overrides (a line "#set <overrides>" in the input, a YAML comment, so seeds stay valid scenarios)
// -> parseScenario -> the ground mosaic (materials, roads, markings, texture). The mosaic is built
// with a budget of 2^16 pixels instead of the plugin's 24e6 so that one input takes milliseconds;
// the work that does not scale with pixels (road markings, polygons) is the same.
#include <cstddef>
#include <cstdint>
#include <string>

#include <yaml-cpp/yaml.h>

#include <safeland/yaml_checks.hpp>

#include "../src/renderer.hpp"
#include "../src/scenario.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::string overrides;
  for (std::size_t at = 0; at < text.size();) {
    const std::size_t end = std::min(text.find('\n', at), text.size());
    if (text.compare(at, 5, "#set ") == 0) overrides = text.substr(at + 5, end - at - 5);
    at = end + 1;
  }
  YAML::Node doc;
  try {
    doc = YAML::Load(text);
  } catch (const YAML::Exception&) {
    return 0;  // the plugin reports a syntax error
  }
  bool structure_ok = true;
  safeland::checkYamlStructure(doc, [&](const YAML::Node&, const std::string&) { structure_ok = false; });
  if (!structure_ok) return 0;
  if (doc.IsMap() && doc["random"] && !doc["random"].IsMap()) return 0;  // the plugin refuses it, naming the line
  if (doc.IsMap() && doc["random"] && doc["random"]["generate"] && doc["random"]["generate"].as<bool>(false)) {
    const auto seed = static_cast<std::uint32_t>(doc["seed"] ? doc["seed"].as<long long>(0) : 0);
    YAML::Node generated;
    if (!safeland::sim::randomScenarioDocument(seed, doc["random"], generated).isOk()) return 0;
    doc = generated;
  }
  if (!doc || doc.IsNull()) doc = YAML::Node(YAML::NodeType::Map);
  if (!doc.IsMap()) return 0;
  if (!safeland::sim::applyOverrides(doc, overrides).isOk()) return 0;
  safeland::sim::Scenario scenario;
  if (!safeland::sim::parseScenario(doc, "/nonexistent-safeland-fuzz", "/nonexistent-safeland-fuzz", scenario).isOk()) return 0;
  safeland::sim::GroundMosaic mosaic;
  (void)mosaic.build(scenario, scenario.seed, scenario.ground_m_per_px, scenario.start_yaw_rad, 65536.0);
  return 0;
}
