// Every validation error, with its line and column.
#include <algorithm>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <memory>
#include <sstream>

#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include "test_util.hpp"

using namespace safeland;
using ::testing::HasSubstr;

namespace {

std::vector<std::string> validate(const std::string& yaml, std::vector<std::string> overrides = {}) {
  std::vector<ConfigError> errors;
  LoadOptions options = test::testLoadOptions(std::move(overrides));
  options.construct_stages = false;
  auto pipeline = Pipeline::loadFromString(yaml, "test.yaml", options, errors);
  EXPECT_EQ(pipeline == nullptr, !errors.empty());
  return test::formatted(errors);
}

const char* kGood = R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_counter
    params: {frames: 3}
  zones:
    plugin: safeland.detector.test_constant
    inputs: {frame: camera.frame}
)";

}  // namespace

TEST(ConfigValidation, GoodPipelineHasNoErrors) { EXPECT_THAT(validate(kGood), ::testing::IsEmpty()); }

TEST(ConfigValidation, UnknownTopLevelKeyWithSuggestion) {
  const auto errors = validate(std::string(kGood) + "stagse: {}\n");
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0], "test.yaml:9:1: unknown key 'stagse' in the pipeline file (did you mean 'stages'?)");
}

TEST(ConfigValidation, UnknownStageKey) {
  const auto errors = validate(R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_counter
    parms: {frames: 3}
)");
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0], "test.yaml:5:5: unknown key 'parms' in stage 'camera' (did you mean 'params'?)");
}

TEST(ConfigValidation, WrongTypeOutOfRangeUnknownParameterAndBadChoiceAllReportedAtOnce) {
  const auto errors = validate(R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_counter
    params: {frames: many, altitude_m: -4}
  zones:
    plugin: safeland.detector.test_constant
    inputs: {frame: camera.frame}
    params:
      radius_pxx: 3
      mode: slow
)");
  ASSERT_EQ(errors.size(), 4u);
  EXPECT_EQ(errors[0], "test.yaml:5:14: stage 'camera': parameter 'frames' [frames]: 'many' is not a valid int");
  EXPECT_EQ(errors[1], "test.yaml:5:28: stage 'camera': parameter 'altitude_m' [m]: -4 m is below the minimum 0.1 m");
  EXPECT_EQ(errors[2],
            "test.yaml:10:7: stage 'zones': unknown parameter 'radius_pxx' for safeland.detector.test_constant (did you mean 'radius_px'?)");
  EXPECT_EQ(errors[3], "test.yaml:11:7: stage 'zones': parameter 'mode': 'slow' is not one of: fast, exact");
}

TEST(ConfigValidation, UnknownPluginWithSuggestion) {
  const auto errors = validate(R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_countr
)");
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_THAT(errors[0], HasSubstr("test.yaml:4:13: stage 'camera': unknown plugin 'safeland.source.test_countr' "
                                   "(did you mean 'safeland.source.test_counter'?)"));
}

TEST(ConfigValidation, UnconnectedInput) {
  const auto errors = validate(R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_counter
  zones:
    plugin: safeland.detector.test_constant
)");
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0], "test.yaml:5:3: stage 'zones' (safeland.detector.test_constant): input 'frame' (frame) is not connected");
}

TEST(ConfigValidation, UnknownStreamAndPortTypeMismatch) {
  const auto errors = validate(R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_counter
  zones:
    plugin: safeland.detector.test_constant
    inputs: {frame: camera.frme}
  decide:
    plugin: safeland.decision.test_eager
    inputs: {frame: camera.frame, zones: camera.frame}
)");
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_EQ(errors[0], "test.yaml:7:21: stage 'zones': input 'frame' names stream 'camera.frme', which no stage produces (did you mean 'camera.frame'?)");
  EXPECT_EQ(errors[1], "test.yaml:10:42: stage 'decide': input 'zones' expects zones, but stream 'camera.frame' carries frame");
}

TEST(ConfigValidation, TwoProducersForOneStream) {
  const auto errors = validate(R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_counter
  a:
    plugin: safeland.detector.test_constant
    inputs: {frame: camera.frame}
    outputs: {zones: zones}
  b:
    plugin: safeland.detector.test_constant
    inputs: {frame: camera.frame}
    outputs: {zones: zones}
)");
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0], "test.yaml:12:22: stream 'zones' has two producers: stage 'a' and stage 'b'");
}

TEST(ConfigValidation, CycleIsRejectedButSourceFeedbackIsAllowed) {
  // A decision fed back to the source is a delayed edge: allowed.
  EXPECT_THAT(validate(R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_counter
    inputs: {feedback: decide.decision}
  zones:
    plugin: safeland.detector.test_constant
    inputs: {frame: camera.frame}
  decide:
    plugin: safeland.decision.test_eager
    inputs: {frame: camera.frame, zones: zones.zones}
)"),
              ::testing::IsEmpty());
  // Two trackers whose extra "hint" inputs read each other's tracks form a real cycle.
  const auto errors = validate(R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_counter
  a:
    plugin: safeland.tracker.test_hinted
    inputs: {frame: camera.frame, hint: b.tracks}
  b:
    plugin: safeland.tracker.test_hinted
    inputs: {frame: camera.frame, hint: a.tracks}
)");
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0], "test.yaml:3:3: the stages a, b form a cycle (only a source's 'feedback' input may close a loop)");
}

TEST(ConfigValidation, MissingSchemaVersionAndYamlSyntaxError) {
  auto errors = validate("stages:\n  camera:\n    plugin: safeland.source.test_counter\n");
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0], "test.yaml:1:1: missing 'schema_version' (add 'schema_version: 1')");
  errors = validate("schema_version: 1\nstages:\n  camera: {plugin: [unclosed\n");
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_THAT(errors[0], HasSubstr("test.yaml:"));
  EXPECT_THAT(errors[0], HasSubstr("YAML syntax error"));
}

TEST(ConfigValidation, CommandLineOverridesAreCheckedToo) {
  EXPECT_THAT(validate(kGood, {"camera.frames=7"}), ::testing::IsEmpty());
  const auto errors = validate(kGood, {"camra.frames=7", "camera.frames=-3", "camera.nope=1"});
  ASSERT_EQ(errors.size(), 3u);
  EXPECT_EQ(errors[0], "--set camra.frames=7: no stage named 'camra' (did you mean 'camera'?)");
  EXPECT_EQ(errors[1], "--set camera.frames=-3: stage 'camera': parameter 'frames' [frames]: -3 frames is below the minimum 0 frames");
  EXPECT_THAT(errors[2], HasSubstr("unknown parameter 'nope'"));
}

TEST(ConfigValidation, ExactlyOneSource) {
  const auto errors = validate(R"(schema_version: 1
stages:
  left:
    plugin: safeland.source.test_counter
  right:
    plugin: safeland.source.test_counter
)");
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0], "test.yaml: a pipeline needs exactly one source stage, found 2");
}

TEST(ConfigValidation, DuplicateKeysAnywhereAreErrorsNamingBothLines) {
  const auto errors = validate(R"(schema_version: 1
stages:
  camera:
    plugin: safeland.source.test_counter
    params: {frames: 3, frames: 0}
  zones:
    plugin: safeland.detector.test_constant
    inputs: {frame: camera.frame}
    plugin: safeland.detector.test_constant
)");
  EXPECT_THAT(errors, ::testing::Contains(HasSubstr("test.yaml:5:25: duplicate key 'frames' (first given on line 5")));
  EXPECT_THAT(errors, ::testing::Contains(HasSubstr("test.yaml:9:5: duplicate key 'plugin' (first given on line 7")));
  EXPECT_THAT(validate(std::string(kGood) + "stages: {}\n"), ::testing::Contains(HasSubstr("duplicate key 'stages' (first given on line 2")));
}

TEST(ConfigValidation, DeeplyNestedYamlIsRefusedNotRecursedInto) {
  std::string deep = "[";
  for (int i = 0; i < 200; ++i) deep += "[";
  deep += std::string(201, ']');
  const auto errors = validate(std::string(kGood) + "description: " + deep + "\n");
  EXPECT_THAT(errors, ::testing::Contains(HasSubstr("YAML nested deeper than 64 levels")));
}

// Aliases of aliases: 8 anchors of ten uses each are 10^8 nodes in 500 bytes; every walk over the
// tree (the structure check first) ran for minutes. Refused at the node budget, naming the line.
TEST(ConfigValidation, AliasesThatMultiplyTheTreeAreRefusedAtTheNodeBudget) {
  std::string bomb = "bomb:\n  x0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n";
  for (int i = 1; i < 8; ++i) {
    bomb += "  x" + std::to_string(i) + ": &a" + std::to_string(i) + " [";
    for (int k = 0; k < 10; ++k) bomb += (k ? ", *a" : "*a") + std::to_string(i - 1);
    bomb += "]\n";
  }
  EXPECT_THAT(validate(std::string(kGood) + bomb), ::testing::Contains(HasSubstr("YAML expands to more than 100000 nodes")));
}

// An alias inside its own anchor is a cycle, and the walk met the anchor's nodes again at every
// turn until its node budget ran out: a fuzzed 550-byte file of this shape (pipeline_yaml_fuzz,
// 0.8) printed 34,251 lines, the same six errors about 6,000 times each. The cycle is named once
// and not walked into, and every other problem is reported once.
TEST(ConfigValidation, AnAliasInsideItsOwnAnchorReportsEachProblemOnce) {
  const auto errors = validate(R"(schema_version: 1
stages:
  camera: &src
    plugin: safeland.source.test_counter
    plugin: safeland.source.test_counter
    more:
      <<: *src
)");
  EXPECT_EQ(std::count_if(errors.begin(), errors.end(), [](const std::string& e) { return e.find("test.yaml:5:5: duplicate key 'plugin'") != std::string::npos; }), 1)
      << ::testing::PrintToString(errors);
  EXPECT_EQ(std::count_if(errors.begin(), errors.end(), [](const std::string& e) { return e.find("test.yaml:7:7: YAML alias inside its own anchor (line 3)") != std::string::npos; }), 1)
      << ::testing::PrintToString(errors);
  EXPECT_EQ(errors.size(), 2u) << ::testing::PrintToString(errors);
  // An anchor (no cycle) holding a duplicate key, used twice: one report, at the anchor.
  const auto twice = validate(std::string(kGood) + "description: [&d {a: 1, a: 2}, *d, *d]\n");
  EXPECT_EQ(std::count_if(twice.begin(), twice.end(), [](const std::string& e) { return e.find("duplicate key 'a'") != std::string::npos; }), 1)
      << ::testing::PrintToString(twice);
  // An alias inside its own anchor as a sequence item: named at the sequence.
  const auto in_list = validate(std::string(kGood) + "description: &s [1, *s]\n");
  EXPECT_EQ(std::count_if(in_list.begin(), in_list.end(), [](const std::string& e) { return e.find("YAML alias inside its own anchor") != std::string::npos; }), 1)
      << ::testing::PrintToString(in_list);
}

// Two sinks writing one file would overwrite or truncate each other's output: refused at
// validation, before any sink is constructed, naming both stages, both parameters and the line of
// the first. Output names are parameters whose unit is "output file" or "output folder"
// (safeland/output_paths.hpp).
TEST(ConfigValidation, TwoSinksWritingOneFileAreRefusedNamingBothStagesAndParameters) {
  const std::string base = std::string(kGood) + "  log:\n    plugin: safeland.sink.jsonl\n";
  EXPECT_THAT(validate(base), ::testing::IsEmpty());
  // Both with the default frames.jsonl.
  const auto same = validate(base + "  log2:\n    plugin: safeland.sink.jsonl\n    params: {summary_file: other.json}\n");
  ASSERT_EQ(same.size(), 1u) << ::testing::PrintToString(same);
  EXPECT_THAT(same[0], HasSubstr("test.yaml:11:"));  // the stage: the default is in no line
  EXPECT_THAT(same[0], HasSubstr("stage 'log2': parameter 'frames_file' ('frames.jsonl') names the same output file as "
                                 "stage 'log' parameter 'frames_file' ('frames.jsonl', line 9)"));
  // Spelled differently, still one file.
  const auto spelled = validate(base + "  log2:\n    plugin: safeland.sink.jsonl\n"
                                       "    params: {frames_file: ./logs/../frames.jsonl, summary_file: other.json}\n");
  ASSERT_EQ(spelled.size(), 1u) << ::testing::PrintToString(spelled);
  EXPECT_THAT(spelled[0], HasSubstr("test.yaml:13:"));  // at the parameter's own line
  EXPECT_THAT(spelled[0], HasSubstr("names the same output file as stage 'log' parameter 'frames_file'"));
  // One file inside another sink's file (it can only fail, or replace the file with a folder).
  const auto inside = validate(base + "  log2:\n    plugin: safeland.sink.jsonl\n"
                                      "    params: {frames_file: summary.json/frames.jsonl, summary_file: s2.json}\n");
  ASSERT_EQ(inside.size(), 1u) << ::testing::PrintToString(inside);
  EXPECT_THAT(inside[0], HasSubstr("parameter 'frames_file' ('summary.json/frames.jsonl') names a path inside the output "
                                   "file of stage 'log' parameter 'summary_file'"));
  // One stage, two of its parameters.
  const auto one = validate(std::string(kGood) + "  log:\n    plugin: safeland.sink.jsonl\n"
                                                 "    params: {frames_file: x.json, summary_file: x.json}\n");
  ASSERT_EQ(one.size(), 1u) << ::testing::PrintToString(one);
  EXPECT_THAT(one[0], HasSubstr("stage 'log': parameter 'summary_file' ('x.json') names the same output file as stage 'log' "
                                "parameter 'frames_file'"));
  // Distinct names are fine.
  EXPECT_THAT(validate(base + "  log2:\n    plugin: safeland.sink.jsonl\n"
                              "    params: {frames_file: b/frames.jsonl, summary_file: b/summary.json}\n"),
              ::testing::IsEmpty());
}

namespace {

/// Everything logged through spdlog's default logger while it lives (the framework's warnings).
class CapturedLog {
 public:
  CapturedLog() : previous_(spdlog::default_logger()) {
    auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(text_);
    sink->set_pattern("%l: %v");
    spdlog::set_default_logger(std::make_shared<spdlog::logger>("captured", sink));
  }
  ~CapturedLog() { spdlog::set_default_logger(previous_); }
  std::string text() const { return text_.str(); }

 private:
  std::shared_ptr<spdlog::logger> previous_;
  std::ostringstream text_;
};

std::string counterWith(const std::string& params) {
  return "schema_version: 1\nstages:\n  camera:\n    plugin: safeland.source.test_counter\n    params: {" + params + "}\n";
}

}  // namespace

// Optional parameters (std::optional members of a ParamTable; test_counter's fail_at,
// not_ready_from, capture_age_s): absent is no error and no value; a present value is checked like
// any other, naming file, line, stage and parameter.
TEST(ConfigValidation, OptionalParameterAbsentPresentWrongTypeOutOfRange) {
  const CapturedLog log;
  EXPECT_THAT(validate(counterWith("frames: 3")), ::testing::IsEmpty());
  EXPECT_THAT(validate(counterWith("fail_at: 2, capture_age_s: 0.5")), ::testing::IsEmpty());
  const auto errors = validate(counterWith("fail_at: soon, capture_age_s: -0.5, not_ready_from: 1.5"));
  ASSERT_EQ(errors.size(), 3u);
  EXPECT_EQ(errors[0], "test.yaml:5:14: stage 'camera': parameter 'fail_at' [frames]: 'soon' is not a valid int");
  EXPECT_EQ(errors[1], "test.yaml:5:29: stage 'camera': parameter 'capture_age_s' [s]: -0.5 s is below the minimum 0 s");
  EXPECT_EQ(errors[2], "test.yaml:5:50: stage 'camera': parameter 'not_ready_from' [frames]: '1.5' is not a valid int");
  EXPECT_EQ(log.text(), "");  // none of these is an old spelling
}

// The old sentinel spelling (-1 = unset) still validates, as unset, with a deprecation warning
// (spdlog) naming the file, line and column, the stage and the parameter; also from --set, and
// also where the spelling lies outside the parameter's range (capture_age_s >= 0).
TEST(ConfigValidation, OldSentinelSpellingIsUnsetWithADeprecationWarning) {
  const CapturedLog log;
  EXPECT_THAT(validate(counterWith("fail_at: -1, capture_age_s: -1")), ::testing::IsEmpty());
  EXPECT_THAT(log.text(), HasSubstr("warning: test.yaml:5:14: stage 'camera': parameter 'fail_at': -1 is deprecated, read as "
                                    "unset; leave 'fail_at' out instead (frame index that fails; unset = none)\n"));
  EXPECT_THAT(log.text(), HasSubstr("warning: test.yaml:5:27: stage 'camera': parameter 'capture_age_s': -1 is deprecated"));
  const CapturedLog from_set;
  EXPECT_THAT(validate(kGood, {"camera.not_ready_from=-1"}), ::testing::IsEmpty());
  EXPECT_THAT(from_set.text(), HasSubstr("warning: --set camera.not_ready_from=-1: stage 'camera': parameter 'not_ready_from': -1 is deprecated"));
  // Loaded again (the evaluation tools load a pipeline per mission): said once per process.
  const CapturedLog again;
  EXPECT_THAT(validate(counterWith("fail_at: -1, capture_age_s: -1")), ::testing::IsEmpty());
  EXPECT_EQ(again.text(), "");
  // -2 is no old spelling: refused by the range.
  const auto errors = validate(counterWith("fail_at: -2"));
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0], "test.yaml:5:14: stage 'camera': parameter 'fail_at' [frames]: -2 frames is below the minimum 0 frames");
}
