#include "safeland/testing/stage_harness.hpp"

#include "safeland/data_dir.hpp"

#include <mutex>
#include <stdexcept>

#include <fmt/format.h>

#include "safeland/framework/pipeline.hpp"
#include "safeland/framework/plugin_loader.hpp"

#ifndef SAFELAND_DEFAULT_DATA_DIR
#define SAFELAND_DEFAULT_DATA_DIR "../shared/data"
#endif

namespace safeland::testing {

namespace {
// One loader for the test process: plugins are loaded once, on first use.
PluginLoader& loader() {
  static PluginLoader instance;
  static std::once_flag once;
  std::call_once(once, [] { instance.loadDirectories(pluginSearchPath({}, {})); });
  return instance;
}
}  // namespace

StageDescriptor StageHarness::describe(const std::string& type_id) {
  const auto* type = loader().find(type_id);
  if (!type)
    throw std::runtime_error(fmt::format("plugin type {} not found; searched {}", type_id,
                                         fmt::join(loader().searchedDirectories(), ":")));
  return type->descriptor;
}

std::vector<std::string> StageHarness::availableTypes() { return loader().typeIds(); }

std::shared_ptr<Stage> StageHarness::createStage(const std::string& type_id,
                                                 const std::map<std::string, ParamValue>& overrides) {
  const StageDescriptor descriptor = describe(type_id);
  Params params = Params::defaults(descriptor.params, type_id);
  for (const auto& [name, value] : overrides) {
    auto spec = std::find_if(descriptor.params.begin(), descriptor.params.end(),
                             [&](const ParamSpec& s) { return s.name == name; });
    if (spec == descriptor.params.end()) throw std::runtime_error(fmt::format("{}: unknown parameter '{}'", type_id, name));
    ParamValue v = value;
    // Let tests write integers for doubles.
    if (spec->type == ParamType::kDouble)
      if (const long long* i = std::get_if<long long>(&v)) v = static_cast<double>(*i);
    if (const std::string problem = checkParamValue(*spec, v); !problem.empty())
      throw std::runtime_error(fmt::format("{}: parameter '{}': {}", type_id, name, problem));
    params.set(name, v);
  }
  std::shared_ptr<Stage> stage = loader().create(type_id);
  const Status status = stage->configure(params);
  if (!status.isOk()) throw std::runtime_error(fmt::format("{}: configure failed: {}", type_id, status.message()));
  return stage;
}

std::string dataDir() { return sharedDataDir(); }

}  // namespace safeland::testing
