#include "safeland/framework/plugin_loader.hpp"

#include <algorithm>
#include <filesystem>

#include <dlfcn.h>

#include <fmt/format.h>


#include <boost/dll/shared_library.hpp>

namespace safeland {

namespace fs = std::filesystem;

std::string checkAbiStamp(const PluginAbiStamp& plugin) {
  const PluginAbiStamp host = SAFELAND_ABI_STAMP_VALUE;
  if (plugin.magic != host.magic) return "not a safeland plugin stamp";
  if (plugin.abi_version != host.abi_version)
    return fmt::format("built against safeland ABI {} (safeland {}), but this host has ABI {} (safeland {})",
                       plugin.abi_version, plugin.safeland_version ? plugin.safeland_version : "?",
                       host.abi_version, host.safeland_version);
  if (plugin.cxx11_string_abi != host.cxx11_string_abi)
    return fmt::format("built with _GLIBCXX_USE_CXX11_ABI={}, host uses {}", plugin.cxx11_string_abi,
                       host.cxx11_string_abi);
  const std::pair<const char*, std::pair<std::uint32_t, std::uint32_t>> sizes[] = {
      {"Frame", {plugin.sizeof_frame, host.sizeof_frame}},
      {"LandingZone", {plugin.sizeof_zone, host.sizeof_zone}},
      {"Track", {plugin.sizeof_track, host.sizeof_track}},
      {"OccupancyResult", {plugin.sizeof_occupancy, host.sizeof_occupancy}},
      {"Decision", {plugin.sizeof_decision, host.sizeof_decision}},
      {"StageDescriptor", {plugin.sizeof_descriptor, host.sizeof_descriptor}}};
  for (const auto& [name, size] : sizes)
    if (size.first != size.second)
      return fmt::format("sizeof({}) is {} in the plugin but {} in the host (compiler {} vs {})", name,
                         size.first, size.second, plugin.compiler ? plugin.compiler : "?", host.compiler);
  return {};
}

PluginLoader::PluginLoader() = default;
PluginLoader::~PluginLoader() = default;

void PluginLoader::loadDirectories(const std::vector<std::string>& directories) {
  for (const auto& directory : directories) {
    std::error_code ec;
    // The same folder named twice (e.g. $SAFELAND_PLUGIN_PATH = the default folder) is searched once.
    const std::string canonical = fs::weakly_canonical(directory, ec).string();
    if (std::find(searched_canonical_.begin(), searched_canonical_.end(), canonical) != searched_canonical_.end()) continue;
    searched_canonical_.push_back(canonical);
    searched_.push_back(directory);
    if (!fs::is_directory(directory, ec)) continue;
    std::vector<fs::path> libraries;
    for (const auto& entry : fs::directory_iterator(directory, ec)) {
      const std::string name = entry.path().filename().string();
      if (name.rfind("libsafeland_plugin_", 0) == 0 && entry.path().extension() == ".so")
        libraries.push_back(entry.path());
    }
    std::sort(libraries.begin(), libraries.end());
    for (const auto& library : libraries) {
      const Status status = loadLibrary(library.string());
      if (!status.isOk()) warnings_.push_back(status.message());
    }
  }
}

Status PluginLoader::loadLibrary(const std::string& path) {
  std::error_code exists_error;
  if (!fs::exists(path, exists_error)) return Status::error(fmt::format("plugin library {}: no such file", path));
  auto library = std::make_shared<boost::dll::shared_library>();
  std::error_code ec;
  // RTLD_NODELETE: a plugin's code stays mapped until the process ends, even after the last
  // object and handle are gone, so late destructors (static data, exception objects) and leak
  // reports can still reach it.
  const auto mode = static_cast<boost::dll::load_mode::type>(RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
  library->load(path, mode, ec);
  if (ec) return Status::error(fmt::format("plugin library {}: cannot be loaded: {}", path, ec.message()));
  if (!library->has("safeland_plugin_abi") || !library->has("safeland_plugin_register"))
    return Status::error(fmt::format("plugin library {}: not a safeland plugin (no SAFELAND_PLUGIN export)", path));
  const auto& stamp = library->get<const PluginAbiStamp>("safeland_plugin_abi");
  if (const std::string problem = checkAbiStamp(stamp); !problem.empty())
    return Status::error(fmt::format("plugin library {} refused: {}", path, problem));

  PluginRegistry registry;
  try {
    library->get<void(PluginRegistry&)>("safeland_plugin_register")(registry);
  } catch (const std::exception& e) {
    return Status::error(fmt::format("plugin library {}: registration threw: {}", path, e.what()));
  }
  std::shared_ptr<void> handle = library;
  for (const auto& entry : registry.entries()) {
    const std::string& id = entry.descriptor.type_id;
    if (auto it = types_.find(id); it != types_.end()) {
      warnings_.push_back(fmt::format("plugin type {} in {} ignored: already loaded from {}", id, path,
                                      it->second.library_path));
      continue;
    }
    types_[id] = LoadedType{entry.descriptor, entry.create, path, handle};
  }
  return Status::ok();
}

const PluginLoader::LoadedType* PluginLoader::find(const std::string& type_id) const {
  auto it = types_.find(type_id);
  return it == types_.end() ? nullptr : &it->second;
}

std::vector<std::string> PluginLoader::typeIds() const {
  std::vector<std::string> ids;
  for (const auto& [id, type] : types_) ids.push_back(id);
  return ids;
}

std::shared_ptr<Stage> PluginLoader::create(const std::string& type_id) const {
  const LoadedType* type = find(type_id);
  if (!type) return nullptr;
  Stage* stage = type->factory();
  // The deleter owns a reference to the library: its code stays mapped while the stage lives.
  std::shared_ptr<void> library = type->library;
  return std::shared_ptr<Stage>(stage, [library](Stage* s) { delete s; });
}

}  // namespace safeland
