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
  if (!safeland::sim::scenarioDocumentFromText(text, "fuzz.yaml", doc).isOk()) return 0;  // as the plugin loads a file
  if (!doc || doc.IsNull()) doc = YAML::Node(YAML::NodeType::Map);
  if (!doc.IsMap()) return 0;
  if (!safeland::sim::applyOverrides(doc, overrides).isOk()) return 0;
  safeland::sim::Scenario scenario;
  if (!safeland::sim::parseScenario(doc, "/nonexistent-safeland-fuzz", "/nonexistent-safeland-fuzz", scenario).isOk()) return 0;
  safeland::sim::GroundMosaic mosaic;
  (void)mosaic.build(scenario, scenario.seed, scenario.ground_m_per_px, scenario.start_yaw_rad, 65536.0);
  return 0;
}
