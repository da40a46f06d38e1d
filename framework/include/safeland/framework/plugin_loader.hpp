#pragma once
/// Finds, checks and loads plugin libraries (Boost.DLL). Load everything at start-up on one thread.
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "safeland/plugin.hpp"
#include "safeland/status.hpp"

namespace safeland {

class PluginLoader {
 public:
  struct LoadedType {
    StageDescriptor descriptor;
    StageFactory factory = nullptr;
    std::string library_path;
    std::shared_ptr<void> library;  ///< keeps the library loaded
  };

  PluginLoader();
  ~PluginLoader();

  /// Load every `libsafeland_plugin_*.so` in `directories`, in order. A type id found twice keeps
  /// the first one (a warning is recorded). Problems are collected in warnings().
  void loadDirectories(const std::vector<std::string>& directories);
  /// Load one library. Fails, with a message naming the file, when it is missing, not a safeland
  /// plugin, or built with another ABI stamp (both versions in the message).
  Status loadLibrary(const std::string& path);

  const LoadedType* find(const std::string& type_id) const;
  std::vector<std::string> typeIds() const;  ///< sorted
  /// A new stage whose deleter keeps its library loaded as long as the stage lives.
  std::shared_ptr<Stage> create(const std::string& type_id) const;

  const std::vector<std::string>& searchedDirectories() const { return searched_; }
  const std::vector<std::string>& warnings() const { return warnings_; }

 private:
  std::map<std::string, LoadedType> types_;
  std::vector<std::string> searched_;
  std::vector<std::string> searched_canonical_;
  std::vector<std::string> warnings_;
};

/// Compare a plugin's stamp with the host's; empty when compatible, else a message with both.
std::string checkAbiStamp(const PluginAbiStamp& plugin);

}  // namespace safeland
