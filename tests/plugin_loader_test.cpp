#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <safeland/camera_model.hpp>
#include <safeland/framework/plugin_loader.hpp>

#include "test_util.hpp"

using namespace safeland;
using ::testing::HasSubstr;

TEST(PluginLoader, MissingLibraryIsAnErrorNamingTheFile) {
  PluginLoader loader;
  const Status status = loader.loadLibrary("/nonexistent/libsafeland_plugin_nothing.so");
  EXPECT_FALSE(status.isOk());
  EXPECT_THAT(status.message(), HasSubstr("/nonexistent/libsafeland_plugin_nothing.so"));
  EXPECT_THAT(status.message(), HasSubstr("no such file"));
}

TEST(PluginLoader, NotAPluginIsRefused) {
  PluginLoader loader;
  // The framework library itself is a shared library without the plugin exports.
  const Status status = loader.loadLibrary(defaultPluginDirectory() + "/../../libsafeland_framework.so");
  EXPECT_FALSE(status.isOk());
  EXPECT_THAT(status.message(), HasSubstr("not a safeland plugin"));
}

TEST(PluginLoader, WrongAbiStampIsRefusedWithBothVersions) {
  PluginLoader loader;
  const Status status = loader.loadLibrary(std::string(SAFELAND_BAD_PLUGIN_DIR) + "/libsafeland_plugin_test_wrong_abi.so");
  ASSERT_FALSE(status.isOk());
  EXPECT_THAT(status.message(), HasSubstr("ABI 999"));
  EXPECT_THAT(status.message(), HasSubstr("this host has ABI " + std::to_string(kAbiVersion)));
  EXPECT_EQ(loader.find("safeland.detector.test_wrong_abi"), nullptr);
}

TEST(PluginLoader, DirectoryScanLoadsGoodPluginsAndReportsBadOnes) {
  PluginLoader loader;
  loader.loadDirectories({SAFELAND_TEST_PLUGIN_DIR, SAFELAND_BAD_PLUGIN_DIR});
  EXPECT_NE(loader.find("safeland.source.test_counter"), nullptr);
  EXPECT_NE(loader.find("safeland.detector.test_constant"), nullptr);
  // The wrong-ABI library has no manifest (none can be made for it); `safeland plugins` still opens
  // it to say why it is refused.
  ASSERT_EQ(loader.warnings().size(), 2u);
  EXPECT_THAT(loader.warnings()[0], HasSubstr("libsafeland_plugin_test_wrong_abi.so has no manifest"));
  EXPECT_THAT(loader.warnings()[1], HasSubstr("refused: built against safeland ABI 999"));
}

TEST(PluginLoader, StageKeepsItsLibraryAliveAfterTheLoaderIsGone) {
  std::shared_ptr<Stage> stage;
  std::vector<ParamSpec> schema;  // a copy: the descriptor lives in the loader
  {
    PluginLoader loader;
    ASSERT_TRUE(loader.loadLibrary(std::string(SAFELAND_TEST_PLUGIN_DIR) + "/libsafeland_plugin_test_stages.so").isOk());
    stage = loader.create("safeland.detector.test_constant");
    schema = loader.find("safeland.detector.test_constant")->descriptor.params;
  }
  ASSERT_NE(stage, nullptr);
  // Calling into the plugin after the loader died must work: the deleter holds the library.
  EXPECT_TRUE(stage->configure(Params::defaults(schema)).isOk());
  Frame frame;
  frame.intrinsics = makeIntrinsics(8, 8, 10.0);
  frame.rangefinder_altitude_m = 10.0;
  ZoneList zones;
  EXPECT_TRUE(static_cast<DetectorStage&>(*stage).detect(frame, zones).isOk());
  ASSERT_EQ(zones.size(), 1u);
  EXPECT_DOUBLE_EQ(zones[0].diameter_m, 4.0);  // 2 * 2 px * 10 m / 10 px
}

TEST(PluginLoader, SearchPathOrder) {
  ::setenv("SAFELAND_PLUGIN_PATH", "/env/one:/env/two", 1);
  const auto path = pluginSearchPath({"/cli"}, {"/yaml"});
  ::unsetenv("SAFELAND_PLUGIN_PATH");
  ASSERT_EQ(path.size(), 5u);
  EXPECT_EQ(path[0], "/cli");
  EXPECT_EQ(path[1], "/yaml");
  EXPECT_EQ(path[2], "/env/one");
  EXPECT_EQ(path[3], "/env/two");
  EXPECT_EQ(path[4], defaultPluginDirectory());
}

TEST(PluginLoader, SameFolderNamedTwiceIsSearchedOnce) {
  PluginLoader loader;
  loader.loadDirectories({SAFELAND_TEST_PLUGIN_DIR, std::string(SAFELAND_TEST_PLUGIN_DIR) + "/../plugins"});
  EXPECT_EQ(loader.searchedDirectories().size(), 1u);
  EXPECT_TRUE(loader.warnings().empty()) << loader.warnings().front();
}

namespace {
/// Implements the detector interface but describes itself as a tracker.
class MisdeclaredStage final : public DetectorStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kTracker, "safeland.tracker.misdeclared", "kind given twice, differently", {});
  }
  Status configure(const Params&) override { return Status::ok(); }
  Status detect(const Frame&, ZoneList&) override { return Status::ok(); }
};
}  // namespace

TEST(PluginRegistry, KindComesFromTheTypeAndAMismatchedDescriptorIsRefused) {
  PluginRegistry registry;
  try {
    registry.add<MisdeclaredStage>();
    FAIL() << "a descriptor naming another kind than the class implements was accepted";
  } catch (const std::logic_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("safeland.tracker.misdeclared: describe() says tracker but the class implements detector"));
  }
  EXPECT_TRUE(registry.entries().empty());
}
