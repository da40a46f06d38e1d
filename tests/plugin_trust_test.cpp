// Trusted plugin loading (docs/reliability.md, "Plugin loading and trust"): manifests instead of
// opening every library, only the libraries a pipeline names are opened, refused files named,
// world-writable folders and files refused, plugin_paths kept inside the pipeline file's tree.
#include <sys/stat.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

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

/// Load kPipeline (or `yaml`) with only `folder` (and the default folder) searched; the stages are
/// constructed (so their libraries opened) only when asked.
std::vector<std::string> loadErrors(const fs::path& folder, const std::string& yaml = kPipeline, bool construct = false) {
  LoadOptions options;
  options.plugin_paths = {folder.string()};
  options.construct_stages = construct;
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
  writeText(manifest, R"({"safeland_plugin_manifest": 2, "library": ")" + kLibrary + R"(", "abi_version": 2})");
  EXPECT_THAT(joined(loadErrors(folder)), HasSubstr(manifest.string() + " has no 'safeland_version'"));
  // A manifest of the first format (type ids and kinds only) cannot describe a stage: rebuild.
  writeText(manifest, R"({"safeland_plugin_manifest": 1, "library": ")" + kLibrary + R"(", "abi_version": 2})");
  EXPECT_THAT(joined(loadErrors(folder)),
              HasSubstr(manifest.string() + " has manifest version 1 (this safeland reads 2): rebuild " + kLibrary));
  // A descriptor with a parameter cut short.
  fs::copy_file(fs::path(SAFELAND_TEST_PLUGIN_DIR) / (kLibrary + ".manifest.json"), manifest, fs::copy_options::overwrite_existing);
  replaceInFile(manifest, "\"unit\": \"frames\"", "\"unit\": 3");
  EXPECT_THAT(joined(loadErrors(folder)),
              HasSubstr(manifest.string() + " describes safeland.source.test_counter with parameter 'frames' without a string "
                                            "'unit' and 'doc'"));
  // A manifest copied from another library.
  fs::copy_file(fs::path(SAFELAND_TEST_PLUGIN_DIR) / "libsafeland_plugin_test_marker.so.manifest.json", manifest,
                fs::copy_options::overwrite_existing);
  EXPECT_THAT(joined(loadErrors(folder)), HasSubstr("describes library 'libsafeland_plugin_test_marker.so', not " + kLibrary));
}

// Manifests are parsed once per process and kept with their text (loads per mission or per fuzz
// input); a manifest rewritten in place, at the same size and with its old modification time,
// must still be read again.
TEST(PluginTrust, ManifestRewrittenInPlaceIsReadAgain) {
  const fs::path folder = pluginFolder("rewritten_manifest");
  const fs::path manifest = folder / (kLibrary + ".manifest.json");
  ASSERT_EQ(joined(loadErrors(folder)), "");
  const auto size = fs::file_size(manifest);
  const auto modified = fs::last_write_time(manifest);
  replaceInFile(manifest, "safeland.detector.test_constant", "safeland.detector.test_constanX");
  fs::last_write_time(manifest, modified);  // the same size and the same time: only the text tells
  ASSERT_EQ(fs::file_size(manifest), size);
  EXPECT_THAT(joined(loadErrors(folder)), HasSubstr("safeland.detector.test_constant"));
  replaceInFile(manifest, "safeland.detector.test_constanX", "safeland.detector.test_constant");
  EXPECT_EQ(joined(loadErrors(folder)), "");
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
    const std::string errors = joined(loadErrors(folder, kPipeline, /*construct=*/true));
    EXPECT_THAT(errors, HasSubstr("trust.yaml:7:13: stage 'zones': plugin 'safeland.detector.test_constant' cannot be loaded: "
                                  "plugin library " + (folder / kLibrary).string() + " refused: it disagrees with its manifest"));
    EXPECT_THAT(errors, HasSubstr("type safeland.detector.test_constant is a tracker in the manifest but a detector in the library"));
  }
  {
    const fs::path folder = pluginFolder("type_missing");
    replaceInFile(folder / (kLibrary + ".manifest.json"), "safeland.tracker.test_empty", "safeland.tracker.test_ghost");
    const std::string errors = joined(loadErrors(folder, kPipeline, /*construct=*/true));
    EXPECT_THAT(errors, HasSubstr("type safeland.tracker.test_ghost is in the manifest but the library does not register it"));
    EXPECT_THAT(errors, HasSubstr("the library registers safeland.tracker.test_empty, which the manifest does not list"));
  }
  {
    const fs::path folder = pluginFolder("wrong_abi");
    replaceInFile(folder / (kLibrary + ".manifest.json"), "\"abi_version\": " + std::to_string(kAbiVersion), "\"abi_version\": 1");
    EXPECT_THAT(joined(loadErrors(folder, kPipeline, /*construct=*/true)),
                HasSubstr("the manifest says ABI 1, the library is stamped ABI " + std::to_string(kAbiVersion)));
  }
  {  // A stale manifest: a parameter's range and a summary no longer what the library says.
    const fs::path folder = pluginFolder("stale_descriptor");
    replaceInFile(folder / (kLibrary + ".manifest.json"), "\"max\": 2000000000.0", "\"max\": 5.0");
    replaceInFile(folder / (kLibrary + ".manifest.json"), "\"summary\": \"one fixed zone\"", "\"summary\": \"two zones\"");
    const std::string errors = joined(loadErrors(folder, kPipeline, /*construct=*/true));
    EXPECT_THAT(errors, HasSubstr("refused: it disagrees with its manifest"));
    EXPECT_THAT(errors, HasSubstr("type safeland.source.test_counter differs from its manifest in its parameters (frames)"));
    EXPECT_THAT(errors, HasSubstr("type safeland.detector.test_constant differs from its manifest in its summary"));
  }
}

// Without construction no library is opened: a stage is checked against its manifest's descriptor,
// which is therefore the library's own, type by type (every test and built-in plugin).
TEST(PluginTrust, ManifestDescribesEveryTypeAsItsLibraryDoes) {
  PluginLoader loader;
  loader.scanDirectories({SAFELAND_TEST_PLUGIN_DIR, SAFELAND_BUILTIN_PLUGIN_DIR});
  ASSERT_TRUE(loader.problems().empty()) << loader.problems().front().message;
  std::map<std::string, StageDescriptor> described;
  for (const auto& id : loader.offeredTypeIds()) {
    ASSERT_NE(loader.describe(id), nullptr) << id;
    described[id] = *loader.describe(id);
  }
  EXPECT_TRUE(loader.typeIds().empty());  // still nothing opened
  ASSERT_GE(described.size(), 20u);
  const auto failed = loader.loadTypes(loader.offeredTypeIds());
  ASSERT_TRUE(failed.empty()) << failed.begin()->first << ": " << failed.begin()->second;
  const auto samePorts = [](const std::vector<PortSpec>& a, const std::vector<PortSpec>& b, const std::string& where) {
    ASSERT_EQ(a.size(), b.size()) << where;
    for (std::size_t i = 0; i < a.size(); ++i) {
      EXPECT_EQ(a[i].name, b[i].name) << where;
      EXPECT_EQ(a[i].type, b[i].type) << where << " " << a[i].name;
      EXPECT_EQ(a[i].optional, b[i].optional) << where << " " << a[i].name;
      EXPECT_EQ(a[i].delayed, b[i].delayed) << where << " " << a[i].name;
      EXPECT_EQ(a[i].doc, b[i].doc) << where << " " << a[i].name;
    }
  };
  std::size_t params = 0;
  for (const auto& [id, manifest] : described) {
    ASSERT_NE(loader.find(id), nullptr) << id;
    const StageDescriptor& library = loader.find(id)->descriptor;
    EXPECT_EQ(manifest.type_id, library.type_id);
    EXPECT_EQ(manifest.kind, library.kind) << id;
    EXPECT_EQ(manifest.summary, library.summary) << id;
    samePorts(manifest.inputs, library.inputs, id + " inputs");
    samePorts(manifest.outputs, library.outputs, id + " outputs");
    ASSERT_EQ(manifest.params.size(), library.params.size()) << id;
    for (std::size_t i = 0; i < library.params.size(); ++i, ++params) {
      const ParamSpec& m = manifest.params[i];
      const ParamSpec& l = library.params[i];
      const std::string where = id + " parameter " + l.name;
      EXPECT_EQ(m.name, l.name) << where;
      EXPECT_EQ(m.type, l.type) << where;
      EXPECT_EQ(m.default_value, l.default_value) << where;  // same alternative, same value (exact)
      EXPECT_EQ(m.hasDefault(), l.hasDefault()) << where;
      EXPECT_EQ(m.min, l.min) << where;
      EXPECT_EQ(m.max, l.max) << where;
      EXPECT_EQ(m.choices, l.choices) << where;
      EXPECT_EQ(m.unit, l.unit) << where;
      EXPECT_EQ(m.doc, l.doc) << where;
    }
  }
  EXPECT_GE(params, 100u);  // the built-in plugins' schemas, not only the test stages'
}

TEST(PluginTrust, ManifestRefusesANumberJsonCannotHold) {
  PluginManifest manifest;
  manifest.library = "libsafeland_plugin_x.so";
  manifest.types.push_back(StageDescriptor::forKind(
      StageKind::kDetector, "safeland.detector.x", "x",
      {ParamSpec::real("limit_m", std::numeric_limits<double>::infinity(), "m", "no limit")}));
  try {
    manifestJson(manifest);
    ADD_FAILURE() << "an infinite default was written";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("safeland.detector.x parameter 'limit_m' default is inf"));
  }
}

// `safeland detect` constructs frame filters, detectors and zone filters only: the tracker of
// libsafeland_plugin_test_marker.so is checked against its manifest, and the library (whose
// constructor writes the marker file) is not opened; its parameter errors read as validate's.
TEST(PluginTrust, DetectDoesNotOpenTheLibrariesOfStagesItDoesNotBuild) {
  const fs::path dir = freshFolder("detect_marker");
  const fs::path marker = dir / "opened.txt";
  const fs::path image = dir / "image.png";
  cv::Mat textured(48, 64, CV_8UC3);
  cv::RNG(3).fill(textured, cv::RNG::UNIFORM, 0, 256);
  ASSERT_TRUE(cv::imwrite(image.string(), textured));
  const std::string env = "SAFELAND_TEST_MARKER_FILE=" + marker.string();
  const std::string plugins = std::string(" --plugin-path ") + SAFELAND_TEST_PLUGIN_DIR;
  const std::string detect_args = " --image " + image.string() + " --altitude-m 20 --fx-px 100 --json" + plugins;
  const auto pipeline = [&](const std::string& name, const std::string& tracker_params) {
    const fs::path file = dir / name;
    writeText(file, std::string(kPipeline) + "  moving:\n    plugin: safeland.tracker.test_marker\n    params: " +
                        tracker_params + "\n    inputs: {frame: camera.frame}\n");
    return file.string();
  };

  const std::string good = pipeline("good.yaml", "{gate_m: 3}");
  const Result detected = runCli(env, "detect " + good + detect_args);
  ASSERT_EQ(detected.exit_code, 0) << detected.output;
  EXPECT_FALSE(fs::exists(marker)) << "detect opened the library of a tracker it does not build";
  const auto zones = nlohmann::json::parse(detected.output.substr(detected.output.find('[')));
  ASSERT_EQ(zones.size(), 1u);  // test_constant's one zone, radius 2 px
  EXPECT_EQ(zones[0]["detector"], "zones");
  EXPECT_DOUBLE_EQ(zones[0]["radius_px"].get<double>(), 2.0);

  // A wrong value and a misspelt name in the tracker's parameters: the same errors, with file, line,
  // column, stage and parameter, whether they come from the manifest (detect) or the library (validate).
  const std::string bad = pipeline("bad.yaml", "{gate_m: 11, gate: 1}");
  const Result bad_detect = runCli(env, "detect " + bad + detect_args);
  EXPECT_EQ(bad_detect.exit_code, 2) << bad_detect.output;
  EXPECT_FALSE(fs::exists(marker)) << "detect opened the library to report a parameter error";
  EXPECT_THAT(bad_detect.output, HasSubstr(bad + ":11:14: stage 'moving': parameter 'gate_m' [m]: 11 m is above the maximum 10 m"));
  EXPECT_THAT(bad_detect.output, HasSubstr(bad + ":11:26: stage 'moving': unknown parameter 'gate' for safeland.tracker.test_marker "
                                                 "(did you mean 'gate_m'?)"));
  const Result bad_validate = runCli(env, "validate " + bad + plugins);
  EXPECT_EQ(bad_validate.exit_code, 2) << bad_validate.output;
  EXPECT_EQ(bad_validate.output, bad_detect.output);
  // Controls: validate and run construct every stage, so they open it (and check it against its manifest).
  EXPECT_EQ(readText(marker), "opened\n");
  fs::remove(marker);
  const Result validated = runCli(env, "validate " + good + plugins);
  EXPECT_EQ(validated.exit_code, 0) << validated.output;
  EXPECT_EQ(readText(marker), "opened\n");
}

// A source's manifest, not its library, is what detect reads: a manifest whose schema no longer
// matches its library is used as it stands by a load that does not construct the source, and the
// library is refused whole once a load opens it. (The detector comes from another library.)
TEST(PluginTrust, StageNotBuiltIsCheckedAgainstItsManifestOnly) {
  const fs::path folder = pluginFolder("not_built");
  const std::string marker_library = "libsafeland_plugin_test_marker.so";
  for (const std::string& file : {marker_library, marker_library + ".manifest.json"})
    fs::copy_file(fs::path(SAFELAND_TEST_PLUGIN_DIR) / file, folder / file);
  // test_counter's frames: at most 2e9 in the library, 5 in its manifest now.
  replaceInFile(folder / (kLibrary + ".manifest.json"), "\"max\": 2000000000.0", "\"max\": 5.0");
  const std::string yaml = R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_counter
    params: {frames: 10}
  zones:
    plugin: safeland.detector.test_marker
    inputs: {frame: camera.frame}
)";
  LoadOptions detect;
  detect.plugin_paths = {folder.string()};
  detect.construct_only = {StageKind::kFrameFilter, StageKind::kDetector, StageKind::kZoneFilter};
  std::vector<ConfigError> errors;
  EXPECT_EQ(Pipeline::loadFromString(yaml, "trust.yaml", detect, errors), nullptr);
  EXPECT_EQ(joined(test::formatted(errors)),
            "trust.yaml:5:14: stage 'camera': parameter 'frames' [frames]: 10 frames is above the maximum 5 frames\n");
  // Validation only opens nothing either; construction opens the source's library and refuses it.
  EXPECT_EQ(joined(loadErrors(folder, yaml)),
            "trust.yaml:5:14: stage 'camera': parameter 'frames' [frames]: 10 frames is above the maximum 5 frames\n");
  const std::string constructed = joined(loadErrors(folder, yaml, /*construct=*/true));
  EXPECT_THAT(constructed, HasSubstr("trust.yaml:4:13: stage 'camera': plugin 'safeland.source.test_counter' cannot be loaded: "
                                     "plugin library " + (folder / kLibrary).string() + " refused: it disagrees with its manifest"));
  EXPECT_THAT(constructed, HasSubstr("type safeland.source.test_counter differs from its manifest in its parameters (frames)"));
}
