#pragma once
/// Single-stage test harness for plugin authors: load one plugin type through the real loader,
/// configure it from a parameter map, and call it directly.
///
///   auto detector = safeland::testing::StageHarness::create<safeland::DetectorStage>(
///       "safeland.detector.canny_plz", {{"min_area_m2", 3.0}});
///   safeland::ZoneList zones;
///   ASSERT_TRUE(detector->detect(frame, zones).isOk());
///
/// Plugins are found on SAFELAND_PLUGIN_PATH (set by safeland_add_plugin_test) and then in the
/// default location next to the framework library.
#include <filesystem>
#include <map>
#include <stdexcept>
#include <memory>
#include <string>

#include "safeland/params.hpp"
#include "safeland/stage.hpp"

namespace safeland::testing {

class StageHarness {
 public:
  /// Create and configure a stage of type `type_id` with `overrides` on top of the schema
  /// defaults. Throws std::runtime_error with the loader's or the validator's message on failure.
  template <typename StageT>
  static std::shared_ptr<StageT> create(const std::string& type_id,
                                        const std::map<std::string, ParamValue>& overrides = {}) {
    std::shared_ptr<Stage> stage = createStage(type_id, overrides);
    if (describe(type_id).kind != StageT::kKind)
      throw std::runtime_error(type_id + " is a " + toString(describe(type_id).kind) + ", not a " +
                               toString(StageT::kKind));
    return std::static_pointer_cast<StageT>(stage);
  }
  /// Same, untyped. The stage keeps its library loaded.
  static std::shared_ptr<Stage> createStage(const std::string& type_id,
                                            const std::map<std::string, ParamValue>& overrides = {});
  /// The descriptor of a loaded type (throws when unknown).
  static StageDescriptor describe(const std::string& type_id);
  /// Every type id the loader found.
  static std::vector<std::string> availableTypes();
};

/// Folder of the shared real data: $SAFELAND_DATA_DIR, else ../shared/data beside the source tree.
std::string dataDir();

}  // namespace safeland::testing

/// GTEST_SKIP with a clear message when a shared data file is missing.
#define SAFELAND_REQUIRE_DATA(relative_path)                                                  \
  do {                                                                                        \
    const std::string safeland_data_path_ = ::safeland::testing::dataDir() + "/" + (relative_path); \
    if (!std::filesystem::exists(safeland_data_path_))                                        \
      GTEST_SKIP() << "shared data not found: " << safeland_data_path_                        \
                   << " (set SAFELAND_DATA_DIR to the folder that holds it)";                 \
  } while (0)
