#pragma once
#include <string>
#include <vector>

#include <safeland/framework/pipeline.hpp>

namespace safeland::test {

/// Load options that find the test plugins and the built-in plugins of this build.
inline LoadOptions testLoadOptions(std::vector<std::string> overrides = {}) {
  LoadOptions options;
  options.plugin_paths = {SAFELAND_TEST_PLUGIN_DIR, SAFELAND_BUILTIN_PLUGIN_DIR};
  options.overrides = std::move(overrides);
  return options;
}

inline std::vector<std::string> formatted(const std::vector<ConfigError>& errors) {
  std::vector<std::string> out;
  for (const auto& e : errors) out.push_back(e.format());
  return out;
}

}  // namespace safeland::test
