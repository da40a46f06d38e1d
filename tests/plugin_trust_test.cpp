// Trusted plugin loading (docs/reliability.md, "Plugin loading and trust"): manifests instead of
// opening every library, only the libraries a pipeline names are opened, refused files named,
// world-writable folders and files refused, plugin_paths kept inside the pipeline file's tree.
#include <sys/stat.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <safeland/framework/pipeline.hpp>
#include <safeland/framework/plugin_loader.hpp>

#include "test_util.hpp"

using namespace safeland;
using ::testing::HasSubstr;
using ::testing::Not;
namespace fs = std::filesystem;

namespace {

const std::string kLibrary = "libsafeland_plugin_test_stages.so";

const char* kPipeline = R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_counter
    params: {frames: 2}
  zones:
    plugin: safeland.detector.test_constant
    inputs: {frame: camera.frame}
)";

/// A fresh folder (mode 0755) under the test's temporary folder.
fs::path freshFolder(const std::string& name) {
  const fs::path folder = fs::path(::testing::TempDir()) / "plugin_trust" / name;
  fs::remove_all(folder);
  fs::create_directories(folder);
  fs::permissions(folder, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec | fs::perms::others_read |
                              fs::perms::others_exec);
  fs::permissions(folder.parent_path(), fs::perms::others_write, fs::perm_options::remove);
  return folder;
}

/// A plugin folder holding a copy of the test plugin library, with its manifest unless told not to.
fs::path pluginFolder(const std::string& name, bool with_manifest = true) {
  const fs::path folder = freshFolder(name);
  fs::copy_file(fs::path(SAFELAND_TEST_PLUGIN_DIR) / kLibrary, folder / kLibrary);
  if (with_manifest) fs::copy_file(fs::path(SAFELAND_TEST_PLUGIN_DIR) / (kLibrary + ".manifest.json"), folder / (kLibrary + ".manifest.json"));
  return folder;
}

std::string readText(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void writeText(const fs::path& path, const std::string& text) { std::ofstream(path, std::ios::trunc) << text; }

void replaceInFile(const fs::path& path, const std::string& from, const std::string& to) {
  std::string text = readText(path);
  const auto at = text.find(from);
  ASSERT_NE(at, std::string::npos) << from << " not in " << path;
  text.replace(at, from.size(), to);
  writeText(path, text);
}

/// Load kPipeline (or `yaml`) with only `folder` (and the default folder) searched.
std::vector<std::string> loadErrors(const fs::path& folder, const std::string& yaml = kPipeline) {
  LoadOptions options;
  options.plugin_paths = {folder.string()};
  options.construct_stages = false;
  std::vector<ConfigError> errors;
  auto pipeline = Pipeline::loadFromString(yaml, "trust.yaml", options, errors);
  EXPECT_EQ(pipeline == nullptr, !errors.empty());
  return test::formatted(errors);
}

std::string joined(const std::vector<std::string>& lines) {
  std::string out;
  for (const auto& l : lines) out += l + "\n";
  return out;
}

struct Result {
  int exit_code = -1;
  std::string output;
};

/// The `safeland` command with an environment prefix (e.g. "SAFELAND_TEST_MARKER_FILE=/x").
Result runCli(const std::string& env, const std::string& args) {
  const std::string command = "env " + env + " " + SAFELAND_CLI + " " + args + " 2>&1";
  Result result;
  FILE* pipe = popen(command.c_str(), "r");
  std::array<char, 4096> buffer;
  while (std::fgets(buffer.data(), buffer.size(), pipe)) result.output += buffer.data();
  const int status = pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

}  // namespace

// The proof that validate and run open only what the pipeline names: libsafeland_plugin_test_marker.so
// lies in the searched folder and writes a marker file from its static constructor when opened.
// Each command is a process of its own, so nothing was loaded before.
TEST(PluginTrust, LibraryThePipelineDoesNotNameIsNeverOpened) {
  const fs::path dir = freshFolder("marker");
  const fs::path marker = dir / "opened.txt";
  const fs::path pipeline = dir / "pipeline.yaml";
  writeText(pipeline, kPipeline);
  const std::string env = "SAFELAND_TEST_MARKER_FILE=" + marker.string();
  const std::string plugins = std::string(" --plugin-path ") + SAFELAND_TEST_PLUGIN_DIR;

  const Result validate = runCli(env, "validate " + pipeline.string() + plugins);
  EXPECT_EQ(validate.exit_code, 0) << validate.output;
  EXPECT_FALSE(fs::exists(marker)) << "validate opened a library the pipeline does not name";
  const Result run = runCli(env, "run " + pipeline.string() + plugins + " --out " + (dir / "out").string() + " --quiet");
  EXPECT_EQ(run.exit_code, 0) << run.output;
  EXPECT_FALSE(fs::exists(marker)) << "run opened a library the pipeline does not name";

  // Controls: the marker works. A pipeline that names the type opens its library; so does
  // `safeland plugins`, which lists everything.
  std::string naming = kPipeline;
  naming += "  marked:\n    plugin: safeland.detector.test_marker\n    inputs: {frame: camera.frame}\n";
  writeText(dir / "naming.yaml", naming);
  const Result named = runCli(env, "validate " + (dir / "naming.yaml").string() + plugins);
  EXPECT_EQ(named.exit_code, 0) << named.output;
  EXPECT_EQ(readText(marker), "opened\n");
  fs::remove(marker);
  const Result listed = runCli(env, "plugins" + plugins);
  EXPECT_EQ(listed.exit_code, 0) << listed.output;
  EXPECT_EQ(readText(marker), "opened\n");
}

TEST(PluginTrust, ScanReadsManifestsAndOpensNothing) {
  PluginLoader loader;
  loader.scanDirectories({SAFELAND_TEST_PLUGIN_DIR});
  EXPECT_TRUE(loader.problems().empty()) << loader.problems().front().message;
  EXPECT_TRUE(loader.typeIds().empty());  // nothing loaded
  const auto offered = loader.offeredTypeIds();
  EXPECT_THAT(offered, ::testing::Contains("safeland.detector.test_marker"));
  EXPECT_THAT(offered, ::testing::Contains("safeland.source.test_counter"));
  const auto failed = loader.loadTypes({"safeland.source.test_counter"});
  EXPECT_TRUE(failed.empty());
  ASSERT_NE(loader.find("safeland.source.test_counter"), nullptr);
  EXPECT_NE(loader.find("safeland.detector.test_constant"), nullptr);  // same library
  EXPECT_EQ(loader.find("safeland.detector.test_marker"), nullptr);     // another library: not opened
  for (const auto& record : loader.libraries())
    EXPECT_EQ(record.opened, record.path.find("test_stages") != std::string::npos) << record.path;
}

TEST(PluginTrust, LibraryWithoutManifestIsAnErrorNamingTheFile) {
  const fs::path folder = pluginFolder("no_manifest", /*with_manifest=*/false);
  const std::string errors = joined(loadErrors(folder));
  EXPECT_THAT(errors, HasSubstr("trust.yaml: plugin library " + (folder / kLibrary).string() + " has no manifest"));
  EXPECT_THAT(errors, HasSubstr("safeland manifest"));
}

TEST(PluginTrust, CorruptOrIncompleteManifestIsAnErrorNamingTheFile) {
  const fs::path folder = pluginFolder("corrupt_manifest");
  const fs::path manifest = folder / (kLibrary + ".manifest.json");
  writeText(manifest, "{\"safeland_plugin_manifest\": 1, \"library\": ");
  EXPECT_THAT(joined(loadErrors(folder)), HasSubstr("plugin manifest " + manifest.string() + " is not valid JSON"));
  writeText(manifest, R"({"safeland_plugin_manifest": 1, "library": ")" + kLibrary + R"(", "abi_version": 2})");
  EXPECT_THAT(joined(loadErrors(folder)), HasSubstr(manifest.string() + " has no 'safeland_version'"));
  // A manifest copied from another library.
  fs::copy_file(fs::path(SAFELAND_TEST_PLUGIN_DIR) / "libsafeland_plugin_test_marker.so.manifest.json", manifest,
                fs::copy_options::overwrite_existing);
  EXPECT_THAT(joined(loadErrors(folder)), HasSubstr("describes library 'libsafeland_plugin_test_marker.so', not " + kLibrary));
}

TEST(PluginTrust, ManifestWithoutItsLibraryIsAnErrorNamingTheFile) {
  const fs::path folder = pluginFolder("orphan_manifest");
  fs::remove(folder / kLibrary);
  const std::string errors = joined(loadErrors(folder));
  EXPECT_THAT(errors, HasSubstr("plugin manifest " + (folder / (kLibrary + ".manifest.json")).string() +
                                " has no library beside it (" + kLibrary + " is missing)"));
}

TEST(PluginTrust, ManifestThatDisagreesWithTheOpenedLibraryRefusesIt) {
  {
    const fs::path folder = pluginFolder("wrong_kind");
    replaceInFile(folder / (kLibrary + ".manifest.json"), "\"kind\": \"detector\"", "\"kind\": \"tracker\"");
    const std::string errors = joined(loadErrors(folder));
    EXPECT_THAT(errors, HasSubstr("trust.yaml:7:13: stage 'zones': plugin 'safeland.detector.test_constant' cannot be loaded: "
                                  "plugin library " + (folder / kLibrary).string() + " refused: it disagrees with its manifest"));
    EXPECT_THAT(errors, HasSubstr("type safeland.detector.test_constant is a tracker in the manifest but a detector in the library"));
  }
  {
    const fs::path folder = pluginFolder("type_missing");
    replaceInFile(folder / (kLibrary + ".manifest.json"), "safeland.tracker.test_empty", "safeland.tracker.test_ghost");
    const std::string errors = joined(loadErrors(folder));
    EXPECT_THAT(errors, HasSubstr("type safeland.tracker.test_ghost is in the manifest but the library does not register it"));
    EXPECT_THAT(errors, HasSubstr("the library registers safeland.tracker.test_empty, which the manifest does not list"));
  }
  {
    const fs::path folder = pluginFolder("wrong_abi");
    replaceInFile(folder / (kLibrary + ".manifest.json"), "\"abi_version\": " + std::to_string(kAbiVersion), "\"abi_version\": 1");
    EXPECT_THAT(joined(loadErrors(folder)),
                HasSubstr("the manifest says ABI 1, the library is stamped ABI " + std::to_string(kAbiVersion)));
  }
}

TEST(PluginTrust, WorldWritableFolderLibraryOrManifestIsRefused) {
  {
    const fs::path folder = pluginFolder("writable_folder");
    fs::permissions(folder, fs::perms::others_write, fs::perm_options::add);
    const std::string errors = joined(loadErrors(folder));
    EXPECT_THAT(errors, HasSubstr("plugin folder " + folder.string() + " refused: it is writable by every user (mode 0757)"));
    EXPECT_THAT(errors, HasSubstr("chmod o-w"));
    PluginLoader loader;  // `safeland plugins` refuses to open it too
    loader.loadDirectories({folder.string()});
    EXPECT_TRUE(loader.typeIds().empty());
    ASSERT_EQ(loader.warnings().size(), 1u);
    EXPECT_THAT(loader.warnings()[0], HasSubstr("writable by every user"));
  }
  {
    const fs::path folder = pluginFolder("writable_library");
    fs::permissions(folder / kLibrary, fs::perms::others_write, fs::perm_options::add);
    EXPECT_THAT(joined(loadErrors(folder)), HasSubstr("plugin library " + (folder / kLibrary).string() + " refused: it is writable by every user"));
    PluginLoader loader;
    loader.loadDirectories({folder.string()});
    EXPECT_TRUE(loader.typeIds().empty());
  }
  {
    const fs::path folder = pluginFolder("writable_manifest");
    const fs::path manifest = folder / (kLibrary + ".manifest.json");
    fs::permissions(manifest, fs::perms::others_write, fs::perm_options::add);
    EXPECT_THAT(joined(loadErrors(folder)), HasSubstr("plugin manifest " + manifest.string() + " refused: it is writable by every user"));
  }
}

TEST(PluginTrust, PluginPathsOutsideThePipelineFilesTreeAreRefusedUnlessAllowed) {
  const fs::path root = freshFolder("plugin_paths");
  const fs::path outside = root / "elsewhere";
  fs::create_directories(root / "configs" / "local");
  fs::copy(pluginFolder("plugin_paths_source"), outside);
  fs::copy(outside, root / "configs" / "local" / "plugins");
  fs::create_directory_symlink(outside, root / "configs" / "link");
  const auto load = [&](const std::string& plugin_paths, std::vector<std::string> allowed) {
    const fs::path file = root / "configs" / "pipeline.yaml";
    writeText(file, std::string("plugin_paths: ") + plugin_paths + "\n" + kPipeline);
    LoadOptions options;
    options.allowed_plugin_paths = std::move(allowed);
    options.construct_stages = false;
    std::vector<ConfigError> errors;
    Pipeline::load(file.string(), options, errors);
    return joined(test::formatted(errors));
  };
  const std::string pipeline = (root / "configs" / "pipeline.yaml").string();
  EXPECT_EQ(load("[local/plugins]", {}), "");  // inside the file's own tree
  const std::string refused = load("[local/plugins, ../elsewhere]", {});
  EXPECT_THAT(refused, HasSubstr(pipeline + ":1:31: plugin_paths entry '../elsewhere' (" + outside.string() +
                                 ") lies outside the pipeline file's folder " + (root / "configs").string()));
  EXPECT_THAT(refused, HasSubstr("allow this one with --allow-plugin-path " + outside.string()));
  EXPECT_THAT(load("[/etc]", {}), HasSubstr("plugin_paths entry '/etc' (/etc) lies outside"));
  // A symbolic link inside the tree that leads out of it is outside.
  EXPECT_THAT(load("[link]", {}), HasSubstr("plugin_paths entry 'link' (" + outside.string() + ") lies outside"));
  // Allowed on the command line: that folder, or one above it.
  EXPECT_EQ(load("[../elsewhere]", {outside.string()}), "");
  EXPECT_EQ(load("[link]", {root.string()}), "");
  EXPECT_THAT(load("[../elsewhere]", {(root / "configs").string()}), HasSubstr("lies outside"));
}

TEST(PluginTrust, AllowPluginPathOnTheCommandLine) {
  const fs::path root = freshFolder("allow_cli");
  fs::copy(pluginFolder("allow_cli_source"), root / "plugins");
  fs::create_directories(root / "configs");
  const fs::path file = root / "configs" / "pipeline.yaml";
  writeText(file, std::string("plugin_paths: [../plugins]\n") + kPipeline);
  const Result refused = runCli("", "validate " + file.string());
  EXPECT_EQ(refused.exit_code, 2) << refused.output;
  EXPECT_THAT(refused.output, HasSubstr(file.string() + ":1:16: plugin_paths entry '../plugins'"));
  const std::string allow = " --allow-plugin-path " + (root / "plugins").string();
  const Result validated = runCli("", "validate " + file.string() + allow);
  EXPECT_EQ(validated.exit_code, 0) << validated.output;
  const Result ran = runCli("", "run " + file.string() + allow + " --out " + (root / "out").string() + " --quiet");
  EXPECT_EQ(ran.exit_code, 0) << ran.output;
}

TEST(PluginTrust, PluginsCommandShowsWhereEachLibraryCameFrom) {
  const fs::path folder = pluginFolder("listing", /*with_manifest=*/false);
  const Result r = runCli("", "plugins --plugin-path " + folder.string() + " --plugin-path " + SAFELAND_TEST_PLUGIN_DIR);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("warning: plugin library " + (folder / kLibrary).string() + " has no manifest"));
  EXPECT_THAT(r.output, HasSubstr("from:    folder " + folder.string() + " (--plugin-path), no manifest"));
  EXPECT_THAT(r.output, HasSubstr("from:    folder " + std::string(SAFELAND_TEST_PLUGIN_DIR) +
                                  " (--plugin-path), manifest libsafeland_plugin_test_marker.so.manifest.json"));
  EXPECT_THAT(r.output, HasSubstr("(default), manifest libsafeland_plugin_jsonl_sink.so.manifest.json"));
}

TEST(PluginTrust, ManifestToolWritesWhatTheBuildWrites) {
  const fs::path folder = pluginFolder("manifest_tool", /*with_manifest=*/false);
  const std::string command = std::string(SAFELAND_MANIFEST_TOOL) + " " + (folder / kLibrary).string() + " 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0);
  EXPECT_EQ(readText(folder / (kLibrary + ".manifest.json")),
            readText(fs::path(SAFELAND_TEST_PLUGIN_DIR) / (kLibrary + ".manifest.json")));
  struct stat st {};
  ASSERT_EQ(::stat((folder / (kLibrary + ".manifest.json")).c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0644u);
  EXPECT_TRUE(loadErrors(folder).empty());
  // A library the loader refuses gets no manifest (and a stale one is removed).
  const fs::path bad = freshFolder("manifest_tool_bad");
  fs::copy_file(fs::path(SAFELAND_BAD_PLUGIN_DIR) / "libsafeland_plugin_test_wrong_abi.so", bad / "libsafeland_plugin_test_wrong_abi.so");
  writeText(bad / "libsafeland_plugin_test_wrong_abi.so.manifest.json", "stale");
  const Result r = runCli("", std::string("manifest ") + (bad / "libsafeland_plugin_test_wrong_abi.so").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.output, HasSubstr("refused: built against safeland ABI 999"));
  EXPECT_FALSE(fs::exists(bad / "libsafeland_plugin_test_wrong_abi.so.manifest.json"));
}
