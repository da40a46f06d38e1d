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
// One loader for the test process: the search path's manifests are read once, on first use, and a
// library is opened when a test first asks for one of its types (as `safeland run` does).
std::mutex g_loader_mutex;
PluginLoader& loader() {
  static PluginLoader instance;
  static std::once_flag once;
  std::call_once(once, [] { instance.scanDirectories(pluginSearchPath({}, {})); });
  return instance;
}

const PluginLoader::LoadedType& loadedType(const std::string& type_id) {
  std::lock_guard<std::mutex> lock(g_loader_mutex);
  PluginLoader& l = loader();
  if (const auto* type = l.find(type_id)) return *type;
  const auto failed = l.loadTypes({type_id});
  if (const auto* type = l.find(type_id)) return *type;
  std::string why = failed.count(type_id) ? failed.at(type_id) : std::string();
  if (why.empty()) {
    why = fmt::format("plugin type {} not found; searched {}", type_id, fmt::join(l.searchedDirectories(), ":"));
    for (const auto& problem : l.problems()) why += "; " + problem.message;
  }
  throw std::runtime_error(why);
}
}  // namespace

StageDescriptor StageHarness::describe(const std::string& type_id) { return loadedType(type_id).descriptor; }

std::vector<std::string> StageHarness::availableTypes() {
  std::lock_guard<std::mutex> lock(g_loader_mutex);
  return loader().offeredTypeIds();
}

std::shared_ptr<Stage> StageHarness::createStage(const std::string& type_id,
                                                 const std::map<std::string, ParamValue>& overrides) {
  const StageDescriptor descriptor = describe(type_id);
  Params params = Params::defaults(descriptor.params, type_id);
  for (const auto& override_entry : overrides) {
    const std::string& name = override_entry.first;  // not a structured binding: clang 14 cannot capture one
    const ParamValue& value = override_entry.second;
    auto spec = std::find_if(descriptor.params.begin(), descriptor.params.end(),
                             [&](const ParamSpec& s) { return s.name == name; });
    if (spec == descriptor.params.end()) throw std::runtime_error(fmt::format("{}: unknown parameter '{}'", type_id, name));
    ParamValue v = value;
    // Let tests write integers for doubles.
    if (spec->type == ParamType::kDouble)
      if (const long long* i = std::get_if<long long>(&v)) v = static_cast<double>(*i);
    // An old sentinel spelling of unset is dropped as the pipeline validator drops it (a test's
    // own value: no deprecation warning here).
    if (spec->isDeprecatedUnset(v)) continue;
    if (const std::string problem = checkParamValue(*spec, v); !problem.empty())
      throw std::runtime_error(fmt::format("{}: parameter '{}': {}", type_id, name, problem));
    params.set(name, v);
  }
  std::shared_ptr<Stage> stage;
  {
    std::lock_guard<std::mutex> lock(g_loader_mutex);
    stage = loader().create(type_id);
  }
  const Status status = stage->configure(params);
  if (!status.isOk()) throw std::runtime_error(fmt::format("{}: configure failed: {}", type_id, status.message()));
  return stage;
}

std::string dataDir() { return sharedDataDir(); }

}  // namespace safeland::testing
