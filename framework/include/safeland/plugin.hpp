#pragma once
/// What a plugin library exports: an ABI stamp the loader checks first, and one registration
/// function that adds the library's stage types to the host's registry.
///
///   // in one .cpp of the plugin library
///   #include <safeland/plugin.hpp>
///   SAFELAND_PLUGIN(MyDetector, MyOtherDetector)
///
/// Each type T derives from one stage interface (SourceStage, DetectorStage, ...), has
/// `static StageDescriptor describe();` and a default constructor. The kind comes from the type
/// (`T::kKind`): a descriptor that names another kind is refused at registration.
#include <cstdint>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "safeland/stage.hpp"
#include "safeland/version.hpp"

namespace safeland {

inline constexpr std::uint32_t kPluginMagic = 0x534c4e44;  // "SLND"

/// Plain C layout so that the loader can read it from any library before trusting anything else.
/// The first two fields never change.
struct PluginAbiStamp {
  std::uint32_t magic;
  std::uint32_t abi_version;
  const char* safeland_version;
  const char* compiler;
  std::uint32_t cxx11_string_abi;
  std::uint32_t sizeof_frame;
  std::uint32_t sizeof_zone;
  std::uint32_t sizeof_track;
  std::uint32_t sizeof_occupancy;
  std::uint32_t sizeof_decision;
  std::uint32_t sizeof_descriptor;
};

/// The stamp of the code being compiled now (host or plugin).
#ifndef SAFELAND_PLUGIN_ABI_VERSION
#define SAFELAND_PLUGIN_ABI_VERSION ::safeland::kAbiVersion
#endif
#define SAFELAND_STRINGIFY_IMPL(x) #x
#define SAFELAND_STRINGIFY(x) SAFELAND_STRINGIFY_IMPL(x)
#if defined(__clang__)
#define SAFELAND_COMPILER_ID "clang " __clang_version__
#elif defined(__GNUC__)
#define SAFELAND_COMPILER_ID "gcc " SAFELAND_STRINGIFY(__GNUC__) "." SAFELAND_STRINGIFY(__GNUC_MINOR__)
#else
#define SAFELAND_COMPILER_ID "unknown"
#endif
#define SAFELAND_ABI_STAMP_VALUE                                                                  \
  ::safeland::PluginAbiStamp {                                                                   \
    ::safeland::kPluginMagic, SAFELAND_PLUGIN_ABI_VERSION, ::safeland::kVersion, SAFELAND_COMPILER_ID, \
        static_cast<std::uint32_t>(_GLIBCXX_USE_CXX11_ABI),                                       \
        static_cast<std::uint32_t>(sizeof(::safeland::Frame)),                                    \
        static_cast<std::uint32_t>(sizeof(::safeland::LandingZone)),                              \
        static_cast<std::uint32_t>(sizeof(::safeland::Track)),                                    \
        static_cast<std::uint32_t>(sizeof(::safeland::OccupancyResult)),                          \
        static_cast<std::uint32_t>(sizeof(::safeland::Decision)),                                 \
        static_cast<std::uint32_t>(sizeof(::safeland::StageDescriptor))                           \
  }

/// Creates a stage; the object is deleted by the host through its virtual destructor while the
/// library that made it stays loaded.
using StageFactory = Stage* (*)();

struct PluginTypeEntry {
  StageDescriptor descriptor;
  StageFactory create = nullptr;
};

class PluginRegistry {
 public:
  template <typename T>
  void add() {
    static_assert(std::is_base_of_v<Stage, T> && !std::is_abstract_v<T>,
                  "a plugin type derives from one stage interface and implements it");
    StageDescriptor descriptor = T::describe();
    if (descriptor.kind != T::kKind)
      throw std::logic_error(descriptor.type_id + ": describe() says " + toString(descriptor.kind) +
                             " but the class implements " + toString(T::kKind));
    entries_.push_back({std::move(descriptor), []() -> Stage* { return new T(); }});
  }
  template <typename... T>
  void addAll() {
    (add<T>(), ...);
  }
  const std::vector<PluginTypeEntry>& entries() const { return entries_; }

 private:
  std::vector<PluginTypeEntry> entries_;
};

}  // namespace safeland

#define SAFELAND_PLUGIN_EXPORT __attribute__((visibility("default")))

/// Exports the ABI stamp and the registration function of a plugin library. Use once per library.
#define SAFELAND_PLUGIN(...)                                                                     \
  extern "C" SAFELAND_PLUGIN_EXPORT const ::safeland::PluginAbiStamp safeland_plugin_abi =       \
      SAFELAND_ABI_STAMP_VALUE;                                                                  \
  extern "C" SAFELAND_PLUGIN_EXPORT void safeland_plugin_register(::safeland::PluginRegistry& registry) { \
    registry.addAll<__VA_ARGS__>();                                                              \
  }
