#include "safeland/framework/plugin_loader.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <stdexcept>
#include <type_traits>
#include <variant>

#include <dlfcn.h>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <boost/dll/shared_library.hpp>

namespace safeland {

namespace fs = std::filesystem;

namespace {

constexpr const char* kLibraryPrefix = "libsafeland_plugin_";
constexpr const char* kManifestSuffix = ".manifest.json";
constexpr std::uintmax_t kMaxManifestBytes = 1 << 20;  // a manifest is a few hundred bytes

bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}
bool isLibraryName(const std::string& name) { return name.rfind(kLibraryPrefix, 0) == 0 && endsWith(name, ".so"); }
bool isManifestName(const std::string& name) {
  return name.rfind(kLibraryPrefix, 0) == 0 && endsWith(name, std::string(".so") + kManifestSuffix);
}

/// The enum value among `values` whose toString is `text`.
template <class Enum, std::size_t N>
bool enumFromString(const std::string& text, const Enum (&values)[N], Enum& out) {
  for (Enum value : values)
    if (text == toString(value)) {
      out = value;
      return true;
    }
  return false;
}
constexpr StageKind kKinds[] = {StageKind::kSource, StageKind::kDetector,    StageKind::kTracker,
                                StageKind::kOccupancy, StageKind::kDecision, StageKind::kSink,
                                StageKind::kFrameFilter, StageKind::kZoneFilter};
constexpr StreamType kStreamTypes[] = {StreamType::kFrame,  StreamType::kGroundTruth, StreamType::kZones,
                                       StreamType::kTracks, StreamType::kOccupancy,   StreamType::kDecision};
constexpr ParamType kParamTypes[] = {ParamType::kBool, ParamType::kInt, ParamType::kDouble, ParamType::kString,
                                     ParamType::kPath};

using nlohmann::json;

// A descriptor in the manifest, written so that it reads back exactly (a default keeps its C++ type:
// bool, integer, floating-point or string; an optional parameter's empty-string marker stays one).
json finiteNumber(double value, const std::string& what) {
  if (!std::isfinite(value))
    throw std::invalid_argument(fmt::format("{} is {}: a manifest holds finite numbers only", what, value));
  return value;
}
json portJson(const PortSpec& p) {
  return {{"name", p.name}, {"type", toString(p.type)}, {"optional", p.optional}, {"delayed", p.delayed}, {"doc", p.doc}};
}
json paramJson(const ParamSpec& p, const std::string& type_id) {
  const std::string what = fmt::format("{} parameter '{}'", type_id, p.name);
  const json default_value = std::visit(
      [&](const auto& v) -> json {
        if constexpr (std::is_same_v<std::decay_t<decltype(v)>, double>) return finiteNumber(v, what + " default");
        else return v;
      },
      p.default_value);
  return {{"name", p.name},
          {"type", toString(p.type)},
          {"default", default_value},
          {"min", p.min ? finiteNumber(*p.min, what + " min") : json(nullptr)},
          {"max", p.max ? finiteNumber(*p.max, what + " max") : json(nullptr)},
          {"choices", p.choices},
          {"unit", p.unit},
          {"doc", p.doc}};
}
json descriptorJson(const StageDescriptor& d) {
  json inputs = json::array(), outputs = json::array(), params = json::array();
  for (const auto& p : d.inputs) inputs.push_back(portJson(p));
  for (const auto& p : d.outputs) outputs.push_back(portJson(p));
  for (const auto& p : d.params) params.push_back(paramJson(p, d.type_id));
  return {{"type_id", d.type_id}, {"kind", toString(d.kind)}, {"summary", d.summary},
          {"inputs", inputs},     {"outputs", outputs},       {"params", params}};
}

bool textField(const json& j, const char* key, std::string& value) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_string()) return false;
  value = it->get<std::string>();
  return true;
}
bool flagField(const json& j, const char* key, bool& value) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_boolean()) return false;
  value = it->get<bool>();
  return true;
}
/// A number or null (unset).
bool optionalNumberField(const json& j, const char* key, std::optional<double>& value) {
  const auto it = j.find(key);
  if (it == j.end() || !(it->is_null() || it->is_number())) return false;
  value = it->is_null() ? std::nullopt : std::optional<double>(it->get<double>());
  return true;
}

/// Empty when `j` is a port, else what is wrong with it.
std::string parsePort(const json& j, PortSpec& out) {
  std::string type;
  if (!j.is_object() || !textField(j, "name", out.name)) return "a port without a string 'name'";
  if (!textField(j, "type", type) || !enumFromString(type, kStreamTypes, out.type))
    return fmt::format("port '{}' without a known stream 'type'", out.name);
  if (!flagField(j, "optional", out.optional) || !flagField(j, "delayed", out.delayed) || !textField(j, "doc", out.doc))
    return fmt::format("port '{}' without boolean 'optional' and 'delayed' and a string 'doc'", out.name);
  return {};
}

/// Empty when `j` is a parameter, else what is wrong with it.
std::string parseParam(const json& j, ParamSpec& out) {
  std::string type;
  if (!j.is_object() || !textField(j, "name", out.name)) return "a parameter without a string 'name'";
  if (!textField(j, "type", type) || !enumFromString(type, kParamTypes, out.type))
    return fmt::format("parameter '{}' without a known 'type'", out.name);
  const auto value = j.find("default");
  if (value == j.end()) return fmt::format("parameter '{}' without a 'default'", out.name);
  if (value->is_boolean()) out.default_value = value->get<bool>();
  else if (value->is_number_integer() && value->is_number_unsigned() && value->get<std::uint64_t>() > std::uint64_t(LLONG_MAX))
    return fmt::format("parameter '{}' with a default out of range", out.name);
  else if (value->is_number_integer()) out.default_value = value->get<long long>();
  else if (value->is_number_float()) out.default_value = value->get<double>();
  else if (value->is_string()) out.default_value = value->get<std::string>();
  else return fmt::format("parameter '{}' with a 'default' that is no bool, number or string", out.name);
  if (!optionalNumberField(j, "min", out.min) || !optionalNumberField(j, "max", out.max))
    return fmt::format("parameter '{}' without a number or null 'min' and 'max'", out.name);
  const auto choices = j.find("choices");
  if (choices == j.end() || !choices->is_array()) return fmt::format("parameter '{}' without a 'choices' list", out.name);
  for (const auto& c : *choices) {
    if (!c.is_string()) return fmt::format("parameter '{}' with a choice that is no string", out.name);
    out.choices.push_back(c.get<std::string>());
  }
  if (!textField(j, "unit", out.unit) || !textField(j, "doc", out.doc))
    return fmt::format("parameter '{}' without a string 'unit' and 'doc'", out.name);
  return {};
}

/// Empty when `j` is a descriptor, else what is wrong with it.
std::string parseDescriptor(const json& j, StageDescriptor& out) {
  std::string kind;
  if (!j.is_object() || !textField(j, "type_id", out.type_id) || !textField(j, "kind", kind))
    return "has a 'types' entry without a string 'type_id' and 'kind'";
  if (!enumFromString(kind, kKinds, out.kind)) return fmt::format("gives {} the unknown kind '{}'", out.type_id, kind);
  if (!textField(j, "summary", out.summary)) return fmt::format("describes {} without a string 'summary'", out.type_id);
  for (auto [key, ports] : {std::pair{"inputs", &out.inputs}, std::pair{"outputs", &out.outputs}}) {
    const auto list = j.find(key);
    if (list == j.end() || !list->is_array()) return fmt::format("describes {} without an '{}' list", out.type_id, key);
    for (const auto& p : *list) {
      PortSpec port;
      if (const std::string problem = parsePort(p, port); !problem.empty())
        return fmt::format("describes {} with {} in '{}'", out.type_id, problem, key);
      ports->push_back(std::move(port));
    }
  }
  const auto params = j.find("params");
  if (params == j.end() || !params->is_array()) return fmt::format("describes {} without a 'params' list", out.type_id);
  for (const auto& p : *params) {
    ParamSpec spec;
    if (const std::string problem = parseParam(p, spec); !problem.empty())
      return fmt::format("describes {} with {}", out.type_id, problem);
    out.params.push_back(std::move(spec));
  }
  return {};
}

/// Where the library's descriptor of a type differs from its manifest's, or empty.
std::string descriptorDifferences(const StageDescriptor& library, const StageDescriptor& manifest) {
  json a, b;
  try {
    a = descriptorJson(library);
    b = descriptorJson(manifest);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  std::vector<std::string> parts;
  for (const char* key : {"summary", "inputs", "outputs"})
    if (a[key] != b[key]) parts.push_back(key);
  if (a["params"] != b["params"]) {
    std::vector<std::string> names;
    const std::size_t n = std::max(library.params.size(), manifest.params.size());
    for (std::size_t i = 0; i < n; ++i)
      if (i >= a["params"].size() || i >= b["params"].size() || a["params"][i] != b["params"][i])
        names.push_back(i < library.params.size() ? library.params[i].name : manifest.params[i].name);
    parts.push_back(fmt::format("parameters ({})", fmt::join(names, ", ")));
  }
  if (parts.empty()) return {};
  return fmt::format("type {} differs from its manifest in its {}", library.type_id, fmt::join(parts, ", "));
}

/// An opened library: its handle, stamp and registered types (nothing added to a loader yet).
struct OpenedLibrary {
  std::shared_ptr<boost::dll::shared_library> handle;
  PluginAbiStamp stamp{};
  std::vector<PluginTypeEntry> entries;
};

Status openLibrary(const std::string& path, OpenedLibrary& out) {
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
  out.handle = library;
  out.stamp = stamp;
  out.entries = registry.entries();
  return Status::ok();
}

/// Empty when the opened library is what its manifest says, else every difference.
std::string compareWithManifest(const OpenedLibrary& lib, const PluginManifest& manifest) {
  std::vector<std::string> differences;
  if (manifest.abi_version != lib.stamp.abi_version)
    differences.push_back(fmt::format("the manifest says ABI {}, the library is stamped ABI {}", manifest.abi_version,
                                      lib.stamp.abi_version));
  const std::string stamped_version = lib.stamp.safeland_version ? lib.stamp.safeland_version : "";
  if (manifest.safeland_version != stamped_version)
    differences.push_back(fmt::format("the manifest says safeland {}, the library is stamped safeland {}",
                                      manifest.safeland_version, stamped_version));
  if (manifest.cxx11_string_abi != lib.stamp.cxx11_string_abi)
    differences.push_back(fmt::format("the manifest says _GLIBCXX_USE_CXX11_ABI={}, the library {}",
                                      manifest.cxx11_string_abi, lib.stamp.cxx11_string_abi));
  for (const auto& type : manifest.types) {
    auto it = std::find_if(lib.entries.begin(), lib.entries.end(),
                           [&](const PluginTypeEntry& e) { return e.descriptor.type_id == type.type_id; });
    if (it == lib.entries.end())
      differences.push_back(fmt::format("type {} is in the manifest but the library does not register it", type.type_id));
    else if (it->descriptor.kind != type.kind)
      differences.push_back(fmt::format("type {} is a {} in the manifest but a {} in the library", type.type_id,
                                        toString(type.kind), toString(it->descriptor.kind)));
    else if (const std::string stale = descriptorDifferences(it->descriptor, type); !stale.empty())
      differences.push_back(stale);
  }
  for (const auto& e : lib.entries)
    if (std::none_of(manifest.types.begin(), manifest.types.end(),
                     [&](const StageDescriptor& t) { return t.type_id == e.descriptor.type_id; }))
      differences.push_back(fmt::format("the library registers {}, which the manifest does not list", e.descriptor.type_id));
  return differences.empty() ? std::string() : fmt::format("{}", fmt::join(differences, "; "));
}

}  // namespace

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

std::string manifestPathFor(const std::string& library_path) { return library_path + kManifestSuffix; }

std::string manifestJson(const PluginManifest& manifest) {
  json types = json::array();
  for (const auto& d : manifest.types) types.push_back(descriptorJson(d));
  const json j = {{"safeland_plugin_manifest", manifest.manifest_version},
                  {"library", manifest.library},
                  {"abi_version", manifest.abi_version},
                  {"safeland_version", manifest.safeland_version},
                  {"cxx11_string_abi", manifest.cxx11_string_abi},
                  {"types", types}};
  return j.dump(2) + "\n";
}

std::string parseManifest(const std::string& text, PluginManifest& out) {
  const json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return "is not valid JSON";
  if (!j.is_object()) return "is not a JSON object";
  const auto version = j.find("safeland_plugin_manifest");
  if (version == j.end() || !version->is_number_integer()) return "has no 'safeland_plugin_manifest' version";
  if (*version != kPluginManifestVersion)
    return fmt::format("has manifest version {} (this safeland reads {})", version->dump(), kPluginManifestVersion);
  PluginManifest m;
  auto number_field = [&](const char* key, std::uint32_t& value) {
    const auto it = j.find(key);
    if (it == j.end() || !it->is_number_unsigned() || it->get<std::uint64_t>() > UINT32_MAX) return false;
    value = it->get<std::uint32_t>();
    return true;
  };
  if (!textField(j, "library", m.library)) return "has no 'library' file name";
  if (!number_field("abi_version", m.abi_version)) return "has no 'abi_version'";
  if (!textField(j, "safeland_version", m.safeland_version)) return "has no 'safeland_version'";
  if (!number_field("cxx11_string_abi", m.cxx11_string_abi)) return "has no 'cxx11_string_abi'";
  const auto types = j.find("types");
  if (types == j.end() || !types->is_array()) return "has no 'types' list";
  for (const auto& t : *types) {
    StageDescriptor d;
    if (const std::string problem = parseDescriptor(t, d); !problem.empty()) return problem;
    m.types.push_back(std::move(d));
  }
  out = std::move(m);
  return {};
}

std::string untrustedPathProblem(const std::string& path, const char* what) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return {};  // a missing path is reported elsewhere
  if (st.st_mode & S_IWOTH)
    return fmt::format("{} {} refused: it is writable by every user (mode {:04o}), so anyone on this machine could put code "
                       "into safeland; remove that permission (chmod o-w {})",
                       what, path, st.st_mode & 07777, path);
  return {};
}

namespace {

// Manifests already parsed by this process, by path, with the text they were parsed from.
// Processes that load pipelines many times (the evaluation tools load one per mission, the fuzz
// targets one per input) parsed every manifest again on each load: four fifths of a 2.1 ms load of
// configs/paper.yaml. Reading the file again is cheap; only a text that differs from the one
// parsed is parsed again (file times are too coarse to tell a rewrite apart). One entry per
// manifest path the process has read: a few kilobytes each.
struct ParsedManifest {
  std::string text;
  std::string problem;
  PluginManifest manifest;
};

// The manifest of `library` (a file name) at `path` into `out`, or what is wrong with it.
std::string readManifest(const std::string& path, const std::string& library, PluginManifest& out) {
  std::error_code size_error;
  const auto size = fs::file_size(path, size_error);
  std::ifstream in(path, std::ios::binary);
  if (size_error || !in) return fmt::format("plugin manifest {}: cannot be read", path);
  if (size > kMaxManifestBytes)
    return fmt::format("plugin manifest {}: {} bytes, more than a manifest can be ({})", path, size, kMaxManifestBytes);
  std::string text(static_cast<std::size_t>(size), '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<std::size_t>(in.gcount()));

  static std::mutex mutex;
  static std::map<std::string, ParsedManifest> parsed;
  const std::lock_guard<std::mutex> lock(mutex);
  auto it = parsed.find(path);
  if (it == parsed.end() || it->second.text != text) {
    // Parsed aside and stored only when done, so that an exception leaves no half-made entry.
    ParsedManifest entry;
    if (const std::string problem = parseManifest(text, entry.manifest); !problem.empty())
      entry.problem = fmt::format("plugin manifest {} {}: rebuild {}", path, problem, library);
    else if (entry.manifest.library != library)
      entry.problem = fmt::format("plugin manifest {} describes library '{}', not {}", path, entry.manifest.library, library);
    entry.text = std::move(text);
    it = parsed.insert_or_assign(path, std::move(entry)).first;
  }
  if (it->second.problem.empty()) out = it->second.manifest;
  return it->second.problem;
}

}  // namespace

PluginLoader::PluginLoader() = default;
PluginLoader::~PluginLoader() = default;

void PluginLoader::addProblem(std::size_t folder, const std::string& file, const std::string& message) {
  problems_.push_back({folder, file, message});
  warnings_.push_back(message);
}

void PluginLoader::scanDirectories(const std::vector<std::string>& directories) {
  for (std::size_t index = 0; index < directories.size(); ++index) {
    const std::string& directory = directories[index];
    std::error_code ec;
    // The same folder named twice (e.g. $SAFELAND_PLUGIN_PATH = the default folder) is searched once.
    const std::string canonical = fs::weakly_canonical(directory, ec).string();
    if (std::find(searched_canonical_.begin(), searched_canonical_.end(), canonical) != searched_canonical_.end()) continue;
    searched_canonical_.push_back(canonical);
    searched_.push_back(directory);
    if (!fs::is_directory(directory, ec)) continue;
    if (const std::string problem = untrustedPathProblem(directory, "plugin folder"); !problem.empty()) {
      addProblem(index, directory, problem);
      continue;
    }
    std::vector<fs::path> libraries;
    std::set<std::string> manifests;
    for (const auto& entry : fs::directory_iterator(directory, ec)) {
      const std::string name = entry.path().filename().string();
      if (isLibraryName(name)) libraries.push_back(entry.path());
      else if (isManifestName(name)) manifests.insert(entry.path().string());
    }
    std::sort(libraries.begin(), libraries.end());
    for (const auto& library : libraries) {
      LibraryRecord record;
      record.path = library.string();
      record.folder = index;
      const std::string manifest_path = manifestPathFor(record.path);
      const bool has_manifest = manifests.erase(manifest_path) > 0;
      if (const std::string problem = untrustedPathProblem(record.path, "plugin library"); !problem.empty()) {
        record.problem = problem;
        record.untrusted = true;
      } else if (!has_manifest) {
        record.problem = fmt::format("plugin library {} has no manifest ({} is missing): rebuild it with "
                                     "safeland_add_plugin, which writes one, or write one with `safeland manifest {}`",
                                     record.path, fs::path(manifest_path).filename().string(), record.path);
      } else if (const std::string problem = untrustedPathProblem(manifest_path, "plugin manifest"); !problem.empty()) {
        record.problem = problem;
        record.untrusted = true;
      } else {
        PluginManifest manifest;
        if (std::string problem = readManifest(manifest_path, library.filename().string(), manifest); !problem.empty()) {
          record.problem = std::move(problem);
        } else {
          record.manifest_path = manifest_path;
          record.manifest = std::move(manifest);
        }
      }
      const std::size_t at = libraries_.size();
      if (!record.problem.empty()) {
        addProblem(index, record.path, record.problem);
      } else {
        for (const auto& type : record.manifest.types) {
          const std::string& id = type.type_id;
          if (auto it = offered_.find(id); it != offered_.end()) {
            warnings_.push_back(fmt::format("plugin type {} in {} ignored: already offered by {}", id, record.path,
                                            libraries_[it->second].path));
            continue;
          }
          offered_[id] = at;
        }
      }
      libraries_.push_back(std::move(record));
    }
    for (const auto& orphan : manifests) {
      const std::string library = orphan.substr(0, orphan.size() - std::string(kManifestSuffix).size());
      addProblem(index, orphan,
                 fmt::format("plugin manifest {} has no library beside it ({} is missing)", orphan,
                             fs::path(library).filename().string()));
    }
  }
}

Status PluginLoader::openRecord(LibraryRecord& record, bool require_manifest) {
  if (record.opened) return Status::ok();
  if (!record.problem.empty() && (require_manifest || record.untrusted))
    return Status::error(record.problem);
  OpenedLibrary lib;
  const Status status = openLibrary(record.path, lib);
  if (!status.isOk()) {
    record.problem = status.message();
    return status;
  }
  if (!record.manifest_path.empty()) {
    if (const std::string differences = compareWithManifest(lib, record.manifest); !differences.empty()) {
      record.problem = fmt::format("plugin library {} refused: it disagrees with its manifest {}: {}", record.path,
                                   record.manifest_path, differences);
      return Status::error(record.problem);
    }
  }
  record.opened = true;
  std::shared_ptr<void> handle = lib.handle;
  for (const auto& entry : lib.entries) {
    const std::string& id = entry.descriptor.type_id;
    if (auto it = types_.find(id); it != types_.end()) {
      warnings_.push_back(fmt::format("plugin type {} in {} ignored: already loaded from {}", id, record.path,
                                      it->second.library_path));
      continue;
    }
    // Loading by manifest: a type another library's manifest offers first stays that library's.
    // (Opening everything, for a listing, the first library opened keeps it, as the search order says.)
    if (auto it = offered_.find(id); require_manifest && it != offered_.end() && libraries_[it->second].path != record.path)
      continue;
    types_[id] = LoadedType{entry.descriptor, entry.create, record.path, handle};
  }
  return Status::ok();
}

std::map<std::string, std::string> PluginLoader::loadTypes(const std::vector<std::string>& type_ids) {
  std::map<std::string, std::string> failed;
  for (const auto& id : type_ids) {
    if (types_.count(id) || failed.count(id)) continue;
    auto offered = offered_.find(id);
    if (offered == offered_.end()) {
      failed[id] = "";
      continue;
    }
    LibraryRecord& record = libraries_[offered->second];
    const bool had_problem = !record.problem.empty();
    const Status status = openRecord(record, /*require_manifest=*/true);
    if (!status.isOk()) {
      failed[id] = status.message();
      if (!had_problem) problems_.push_back({record.folder, record.path, status.message()});
    } else if (!types_.count(id)) {
      failed[id] = fmt::format("plugin library {} did not register {}", record.path, id);
    }
  }
  return failed;
}

void PluginLoader::loadDirectories(const std::vector<std::string>& directories) {
  const std::size_t first = libraries_.size();
  scanDirectories(directories);
  for (std::size_t i = first; i < libraries_.size(); ++i) {
    LibraryRecord& record = libraries_[i];
    const std::string earlier_problem = record.problem;
    const Status status = openRecord(record, /*require_manifest=*/false);
    if (!status.isOk() && earlier_problem.empty()) addProblem(record.folder, record.path, status.message());
    else if (!status.isOk() && status.message() != earlier_problem) warnings_.push_back(status.message());
  }
}

Status PluginLoader::loadLibrary(const std::string& path) {
  OpenedLibrary lib;
  if (Status status = openLibrary(path, lib); !status.isOk()) return status;
  std::shared_ptr<void> handle = lib.handle;
  for (const auto& entry : lib.entries) {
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

Status PluginLoader::describeLibrary(const std::string& path, PluginManifest& manifest) {
  OpenedLibrary lib;
  if (Status status = openLibrary(path, lib); !status.isOk()) return status;
  PluginManifest m;
  m.library = fs::path(path).filename().string();
  m.abi_version = lib.stamp.abi_version;
  m.safeland_version = lib.stamp.safeland_version ? lib.stamp.safeland_version : "";
  m.cxx11_string_abi = lib.stamp.cxx11_string_abi;
  for (const auto& entry : lib.entries) m.types.push_back(entry.descriptor);
  manifest = std::move(m);
  return Status::ok();
}

const PluginLoader::LoadedType* PluginLoader::find(const std::string& type_id) const {
  auto it = types_.find(type_id);
  return it == types_.end() ? nullptr : &it->second;
}

const StageDescriptor* PluginLoader::describe(const std::string& type_id) const {
  if (const LoadedType* type = find(type_id)) return &type->descriptor;
  const auto offered = offered_.find(type_id);
  if (offered == offered_.end()) return nullptr;
  // Even when the library was refused once opened (for another stage), its manifest still says what
  // the type is, so that a stage not constructed is not reported as an unknown plugin.
  for (const auto& d : libraries_[offered->second].manifest.types)
    if (d.type_id == type_id) return &d;
  return nullptr;
}

std::vector<std::string> PluginLoader::typeIds() const {
  std::vector<std::string> ids;
  for (const auto& [id, type] : types_) ids.push_back(id);
  return ids;
}

std::vector<std::string> PluginLoader::offeredTypeIds() const {
  std::vector<std::string> ids;
  for (const auto& [id, index] : offered_) ids.push_back(id);
  return ids;
}

std::shared_ptr<Stage> PluginLoader::create(const std::string& type_id) const {
  const LoadedType* type = find(type_id);
  if (!type) return nullptr;
  Stage* stage = type->factory();
  // The deleter owns a reference to the library: its code stays mapped while the stage lives.
  std::shared_ptr<void> handle = type->library;
  return std::shared_ptr<Stage>(stage, [handle](Stage* s) { delete s; });
}

}  // namespace safeland
