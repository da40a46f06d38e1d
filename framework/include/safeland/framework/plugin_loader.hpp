#pragma once
/// Finds, checks and loads plugin libraries (Boost.DLL). Load at start-up on one thread.
///
/// Each plugin library `libsafeland_plugin_<name>.so` has a manifest beside it,
/// `libsafeland_plugin_<name>.so.manifest.json`, written at build time by `safeland-manifest`
/// (safeland_add_plugin runs it after linking) from the library's own stamp and descriptors. The
/// loader reads the manifests of every search folder and opens only the libraries that provide the
/// types a pipeline names (scanDirectories + loadTypes), so a library the pipeline does not use never
/// runs any code. A manifest holds each type's whole descriptor (ports, parameter schema), so a stage
/// that a load does not construct (`safeland detect` builds only filters and detectors) is validated
/// from it (describe) without its library being opened either. loadDirectories opens everything
/// (`safeland plugins`, the contract suite).
/// See docs/reliability.md, "Plugin loading and trust".
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "safeland/plugin.hpp"
#include "safeland/status.hpp"

namespace safeland {

/// What a manifest says about its library.
struct PluginManifest {
  int manifest_version = 2;
  std::string library;  ///< file name of the library, no folder
  std::uint32_t abi_version = 0;
  std::string safeland_version;
  std::uint32_t cxx11_string_abi = 0;
  std::vector<StageDescriptor> types;  ///< each type's descriptor as the library registers it, in registration order
};

/// The manifest format this safeland writes and reads: 2 = whole descriptors (1 had type ids and kinds only).
inline constexpr int kPluginManifestVersion = 2;

/// `<library>.manifest.json`
std::string manifestPathFor(const std::string& library_path);
/// The manifest of an opened library, as JSON text. Throws std::invalid_argument when a descriptor
/// holds a number JSON cannot write exactly (a non-finite default, min or max).
std::string manifestJson(const PluginManifest& manifest);
/// Parse manifest text; empty when well formed, else what is wrong (no file name in it).
std::string parseManifest(const std::string& text, PluginManifest& out);
/// Why `path` (a plugin folder, library or manifest) is not trusted, or empty: it is writable by
/// every user (mode o+w), so anyone on the machine could put code into this process.
std::string untrustedPathProblem(const std::string& path, const char* what);

class PluginLoader {
 public:
  struct LoadedType {
    StageDescriptor descriptor;
    StageFactory factory = nullptr;
    std::string library_path;
    std::shared_ptr<void> library;  ///< keeps the library loaded
  };
  /// One plugin library found in a search folder (opened or not).
  struct LibraryRecord {
    std::string path;
    std::size_t folder = 0;     ///< index into the folders given to scanDirectories/loadDirectories
    std::string manifest_path;  ///< empty when the library has no (readable, well formed) manifest
    PluginManifest manifest;
    bool opened = false;
    std::string problem;  ///< why it was refused (empty = fine so far)
    bool untrusted = false;  ///< the library or its manifest is world-writable: never opened, not even to list it
  };
  /// A problem found while scanning or opening, naming the file; `folder` as in LibraryRecord.
  struct Problem {
    std::size_t folder = 0;
    std::string file;
    std::string message;  ///< complete, starts with the file name
  };

  PluginLoader();
  ~PluginLoader();

  /// Read the manifests of every `libsafeland_plugin_*.so` in `directories`, in order; opens no
  /// library. A folder, library or manifest writable by every user, a library without a manifest,
  /// a manifest without its library and an unreadable manifest are problems(); a type id offered
  /// by two libraries keeps the first (a warning).
  void scanDirectories(const std::vector<std::string>& directories);
  /// Open the libraries whose manifests offer `type_ids` (after scanDirectories), checking each
  /// against its manifest once opened (stamp, every type and its kind). Returns, per requested type
  /// that cannot be loaded, why (empty string for a type no manifest offers).
  std::map<std::string, std::string> loadTypes(const std::vector<std::string>& type_ids);
  /// scanDirectories, then open every library of those folders, with or without a manifest (so
  /// that `safeland plugins` can list it). Every problem is also a warning.
  void loadDirectories(const std::vector<std::string>& directories);
  /// Open one library, no manifest involved. Fails, with a message naming the file, when it is
  /// missing, not a safeland plugin, or built with another ABI stamp (both versions in the message).
  Status loadLibrary(const std::string& path);
  /// Open one library without registering its types anywhere and describe it as its manifest
  /// would (what `safeland-manifest` writes).
  static Status describeLibrary(const std::string& path, PluginManifest& manifest);

  const LoadedType* find(const std::string& type_id) const;
  /// The descriptor of `type_id`: the loaded library's when it is open, else what the manifest of the
  /// library that offers it says (that library not opened); null when no trusted manifest offers it.
  /// Valid until the next scanDirectories or loadDirectories.
  const StageDescriptor* describe(const std::string& type_id) const;
  std::vector<std::string> typeIds() const;  ///< loaded types, sorted
  /// Types the scanned manifests offer (loaded or not), sorted.
  std::vector<std::string> offeredTypeIds() const;
  /// A new stage whose deleter keeps its library loaded as long as the stage lives.
  std::shared_ptr<Stage> create(const std::string& type_id) const;

  const std::vector<std::string>& searchedDirectories() const { return searched_; }
  const std::vector<LibraryRecord>& libraries() const { return libraries_; }
  const std::vector<Problem>& problems() const { return problems_; }
  const std::vector<std::string>& warnings() const { return warnings_; }

 private:
  Status openRecord(LibraryRecord& record, bool require_manifest);
  void addProblem(std::size_t folder, const std::string& file, const std::string& message);

  std::map<std::string, LoadedType> types_;
  std::map<std::string, std::size_t> offered_;  ///< type id -> index into libraries_
  std::vector<LibraryRecord> libraries_;
  std::vector<Problem> problems_;
  std::vector<std::string> searched_;
  std::vector<std::string> searched_canonical_;
  std::vector<std::string> warnings_;
};

/// Compare a plugin's stamp with the host's; empty when compatible, else a message with both.
std::string checkAbiStamp(const PluginAbiStamp& plugin);

}  // namespace safeland
