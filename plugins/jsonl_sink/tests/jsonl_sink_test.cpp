// safeland.sink.jsonl: output names stay inside the output directory, the summary is all or nothing,
// and a planted symbolic link is refused.
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <safeland/json.hpp>
#include <safeland/testing/stage_harness.hpp>

namespace {

using namespace safeland;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

std::shared_ptr<SinkStage> sink(const std::map<std::string, ParamValue>& params = {}) {
  return safeland::testing::StageHarness::create<SinkStage>("safeland.sink.jsonl", params);
}

std::string configureError(const std::map<std::string, ParamValue>& params) {
  try {
    sink(params);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

fs::path freshDir(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

}  // namespace

TEST(JsonlSink, RefusesFileNamesOutsideTheOutputDirectoryAndOneFileForBoth) {
  EXPECT_THAT(configureError({{"frames_file", std::string("../frames.jsonl")}}), HasSubstr("frames_file '../frames.jsonl' leaves the output directory"));
  EXPECT_THAT(configureError({{"summary_file", std::string("/tmp/summary.json")}}), HasSubstr("summary_file '/tmp/summary.json' is an absolute path"));
  EXPECT_THAT(configureError({{"summary_file", std::string("./frames.jsonl")}}), HasSubstr("are the same file"));
  EXPECT_EQ(configureError({{"frames_file", std::string("logs/frames.jsonl")}}), "");
}

TEST(JsonlSink, WritesTheSummaryWholeAndReportsAFailedOneWithoutLeavingAnEmptyFile) {
  const fs::path dir = freshDir("jsonl_sink_summary");
  auto good = sink();
  ASSERT_TRUE(good->open({"p.yaml", dir.string()}).isOk());
  RunSummary summary;
  summary.frames = 3;
  ASSERT_TRUE(good->close(summary).isOk());
  std::ifstream in(dir / "summary.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("frames").get<int>(), 3);
  EXPECT_FALSE(fs::exists(dir / "summary.json.partial"));

  // summary.json cannot be replaced (a directory holds its name): the error says so, no debris.
  const fs::path blocked = freshDir("jsonl_sink_blocked");
  fs::create_directories(blocked / "summary.json" / "x");
  auto bad = sink();
  ASSERT_TRUE(bad->open({"p.yaml", blocked.string()}).isOk());
  const Status closed = bad->close(summary);
  ASSERT_FALSE(closed.isOk());
  EXPECT_THAT(closed.message(), HasSubstr("cannot write " + (blocked / "summary.json").string()));
  EXPECT_FALSE(fs::exists(blocked / "summary.json.partial"));
  EXPECT_TRUE(fs::exists(blocked / "frames.jsonl"));
}

TEST(JsonlSink, RefusesToWriteThroughASymbolicLink) {
  const fs::path dir = freshDir("jsonl_sink_symlink");
  const fs::path victim = dir / "victim.txt";
  std::ofstream(victim) << "keep me\n";
  fs::create_symlink(victim, dir / "frames.jsonl");
  auto s = sink();
  const Status opened = s->open({"p.yaml", dir.string()});
  ASSERT_FALSE(opened.isOk());
  EXPECT_THAT(opened.message(), HasSubstr("symbolic link"));
  std::ifstream in(victim);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "keep me");
}
