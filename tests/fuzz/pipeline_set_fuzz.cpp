// Fuzz target: `--set stage.param=value` overrides (one per input line) applied to the main job's
// pipeline, configs/paper.yaml, through the loader and validator as `safeland validate --set` does.
#include <cstddef>
#include <cstdint>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "safeland/testing/fuzz_check.hpp"
#include "safeland/framework/pipeline.hpp"
#include "safeland/framework/plugin_loader.hpp"

namespace {

const std::string kPipelineFile = SAFELAND_SOURCE_DIR "/configs/paper.yaml";

const std::string& pipelineText() {
  static const std::string text = [] {
    std::ifstream in(kPipelineFile);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }();
  return text;
}

const safeland::PluginLoader& keepPluginsOpen() {
  static auto* loader = [] {
    auto* l = new safeland::PluginLoader;
    l->loadDirectories({safeland::defaultPluginDirectory()});
    return l;
  }();
  return *loader;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  SAFELAND_FUZZ_CHECK(!pipelineText().empty(), "configs/paper.yaml is readable");
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  keepPluginsOpen();
  safeland::LoadOptions options;
  options.construct_stages = false;
  std::istringstream lines(std::string(reinterpret_cast<const char*>(data), size));
  for (std::string line; std::getline(lines, line);) options.overrides.push_back(line);
  std::vector<safeland::ConfigError> errors;
  auto pipeline = safeland::Pipeline::loadFromString(pipelineText(), kPipelineFile, options, errors);
  SAFELAND_FUZZ_CHECK(pipeline || !errors.empty(), "a refused pipeline must say why");
  return 0;
}
