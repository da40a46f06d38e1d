// Fuzz target: a pipeline file's text through the loader and validator, exactly as
// `safeland validate` reads it (Pipeline::loadFromString without constructing stages), against the
// plugins of this build (their parameter schemas, ports and kinds).
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "safeland/testing/fuzz_check.hpp"
#include "safeland/framework/pipeline.hpp"
#include "safeland/framework/plugin_loader.hpp"

namespace {

// Every plugin library stays open for the whole process: each load opens the libraries it needs
// again, and keeping one reference means their constructors run once, not once per input.
const safeland::PluginLoader& keepPluginsOpen() {
  static auto* loader = [] {
    auto* l = new safeland::PluginLoader;
    l->loadDirectories({safeland::defaultPluginDirectory()});
    return l;
  }();
  return *loader;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  keepPluginsOpen();
  const std::string text(reinterpret_cast<const char*>(data), size);
  safeland::LoadOptions options;
  options.construct_stages = false;
  std::vector<safeland::ConfigError> errors;
  // A folder that does not exist: plugin_paths in the input resolve below it and find nothing.
  auto pipeline = safeland::Pipeline::loadFromString(text, "/nonexistent-safeland-fuzz/pipeline.yaml", options, errors);
  SAFELAND_FUZZ_CHECK(pipeline || !errors.empty(), "a refused pipeline must say why");
  for (const auto& e : errors) SAFELAND_FUZZ_CHECK(!e.format().empty(), "every error has a message");
  return 0;
}
