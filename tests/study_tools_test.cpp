// safeland::study (sdk/study) and the studies of eval-zones and eval-tracker table2 end to end:
// shards 1/3, 2/3, 3/3 merged by `safeland eval merge`, and a run killed mid-way then resumed, give
// byte for byte the CSV, journal, settings and tables (stdout) of one run of the whole study; a
// resume or a merge across studies is refused naming the setting. (eval-mission's own test is
// eval_study_test.) A tool that is not built skips its test.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <safeland/study.hpp>
#include <safeland/study_testing.hpp>

namespace fs = std::filesystem;
namespace study = safeland::study;
using safeland::study::testing::lineCount;
using safeland::study::testing::shellExitCode;
using safeland::study::testing::slurp;

namespace {

fs::path freshDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / (name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

/// Run `command` (a shell line) in `dir`, stdout into `out`, stderr into err.log; its exit code.
int run(const fs::path& dir, const std::string& command, const std::string& out) {
  return shellExitCode("cd '" + dir.string() + "' && " + command + " > '" + out + "' 2> err.log");
}

/// Start `command` in `dir`, kill it (SIGKILL) once `journal` holds `lines` whole lines; false when
/// it ended first.
bool runAndKill(const fs::path& dir, const std::string& command, const fs::path& journal, std::size_t lines) {
  return study::testing::runAndKill("cd '" + dir.string() + "' && exec " + command + " > /dev/null 2> killed.log", journal, lines);
}

/// The study checks every tool must pass: `tool` and `study_args` describe a study with at least 3
/// units; `other_args` another study. The single run's exit code may be 0 or 1 (a missed target).
void checkStudy(const std::string& name, const std::string& tool, const std::string& study_args, const std::string& other_args,
                const std::string& differing_setting) {
  const fs::path dir = freshDir(name);
  const std::string merge = std::string("'") + SAFELAND_EVAL_TOOL + "' merge";
  const std::string cmd = "'" + tool + "' " + study_args;
  ASSERT_LE(run(dir, cmd + " --csv all.csv", "all.txt"), 1) << slurp(dir / "err.log");
  const std::size_t units = lineCount(dir / "all.csv.units.jsonl");
  ASSERT_GE(units, 3u);

  // Shards, given in any order, merge into the single run.
  for (int k = 1; k <= 3; ++k)
    ASSERT_LE(run(dir, cmd + " --shard " + std::to_string(k) + "/3 --csv s" + std::to_string(k) + ".csv", "s.txt"), 1)
        << slurp(dir / "err.log");
  EXPECT_EQ(lineCount(dir / "s2.csv.units.jsonl"), (units + 1) / 3);
  ASSERT_LE(run(dir, merge + " s3.csv s1.csv s2.csv --csv merged.csv", "merged.txt"), 1) << slurp(dir / "err.log");
  for (const char* suffix : {"", ".units.jsonl", ".settings.json"})
    EXPECT_EQ(slurp(dir / ("merged.csv" + std::string(suffix))), slurp(dir / ("all.csv" + std::string(suffix)))) << suffix;
  EXPECT_EQ(slurp(dir / "merged.txt"), slurp(dir / "all.txt"));

  // Killed after its first unit: the journal keeps whole lines. Cut it to one unit and half a line
  // (a kill while writing), so that the state is mid-way however fast the machine is.
  EXPECT_TRUE(runAndKill(dir, cmd + " --csv k.csv", dir / "k.csv.units.jsonl", 1)) << "the run ended before it was killed";
  {
    std::istringstream lines(slurp(dir / "k.csv.units.jsonl"));
    std::string first;
    std::getline(lines, first);
    std::ofstream(dir / "k.csv.units.jsonl", std::ios::trunc) << first << "\n" << first.substr(0, first.size() / 2);
  }
  EXPECT_EQ(run(dir, cmd + " --csv k.csv", "k.txt"), 2);  // an existing output is never overwritten
  EXPECT_NE(slurp(dir / "err.log").find("pass --resume"), std::string::npos) << slurp(dir / "err.log");
  ASSERT_LE(run(dir, cmd + " --csv k.csv --resume", "k.txt"), 1) << slurp(dir / "err.log");
  EXPECT_NE(slurp(dir / "err.log").find("unfinished last line"), std::string::npos) << slurp(dir / "err.log");
  for (const char* suffix : {"", ".units.jsonl", ".settings.json"})
    EXPECT_EQ(slurp(dir / ("k.csv" + std::string(suffix))), slurp(dir / ("all.csv" + std::string(suffix)))) << suffix;
  EXPECT_EQ(slurp(dir / "k.txt"), slurp(dir / "all.txt"));

  // Another study: its resume of this output and a merge with this study's shards are refused.
  const std::string other = "'" + tool + "' " + other_args;
  EXPECT_EQ(run(dir, other + " --csv k.csv --resume", "o.txt"), 2);
  EXPECT_NE(slurp(dir / "err.log").find("another study"), std::string::npos) << slurp(dir / "err.log");
  EXPECT_NE(slurp(dir / "err.log").find(differing_setting), std::string::npos) << slurp(dir / "err.log");
  EXPECT_EQ(slurp(dir / "k.csv"), slurp(dir / "all.csv"));  // untouched
  ASSERT_LE(run(dir, other + " --shard 2/3 --csv other.csv", "o.txt"), 1) << slurp(dir / "err.log");
  EXPECT_NE(run(dir, merge + " s1.csv other.csv s3.csv --csv bad.csv", "bad.txt"), 0);
  EXPECT_NE(slurp(dir / "err.log").find(differing_setting), std::string::npos) << slurp(dir / "err.log");
  EXPECT_FALSE(fs::exists(dir / "bad.csv"));
  fs::remove_all(dir);
}

}  // namespace

TEST(StudyLibrary, UnitListsShardsSettingsAndJournal) {
  EXPECT_EQ(study::parseUnitList("5,1-3"), (std::vector<int>{1, 2, 3, 5}));
  EXPECT_EQ(study::unitListText({1, 2, 3, 5, 7, 8}), "1-3,5,7-8");
  EXPECT_THROW(study::parseUnitList("1-3,2"), std::invalid_argument);
  EXPECT_THROW(study::parseUnitList("3-1"), std::invalid_argument);
  EXPECT_THROW(study::parseShard("4/3"), std::invalid_argument);
  EXPECT_EQ(study::shardOf(std::vector<int>{10, 11, 12, 13, 14, 15, 16}, 2, 3), (std::vector<int>{11, 14}));
  EXPECT_EQ(study::differingSetting({{"a", 1}, {"shard", "1/2"}}, {{"a", 1}, {"shard", "2/2"}}), "");
  EXPECT_NE(study::differingSetting({{"a", 1}}, {{"a", 2}}).find("'a' is 1 in one and 2 in the other"), std::string::npos);

  const fs::path dir = freshDir("safeland_study_library");
  const std::string csv = (dir / "out.csv").string();
  const nlohmann::json settings = {{"tool", "t"}, {"n", 3}, {"shard", "1/2"}};
  {
    study::Journal journal(csv, settings, false);
    EXPECT_TRUE(journal.done().empty());
    journal.append("u:1", {{"x", 0.1}});
    journal.append("u:3", {{"x", 1e-300}});
  }
  EXPECT_THROW(study::Journal(csv, settings, false), std::runtime_error);  // exists, no --resume
  nlohmann::json other = settings;
  other["n"] = 4;
  try {
    study::Journal(csv, other, true);
    ADD_FAILURE() << "another study was resumed";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("'n' is 4 in one and 3 in the other"), std::string::npos) << e.what();
  }
  other = settings;
  other["shard"] = "2/2";
  EXPECT_THROW(study::Journal(csv, other, true), std::runtime_error);  // the same study, another shard
  std::ofstream(study::journalPathFor(csv), std::ios::app) << "{\"unit\": \"u:5\", \"rec";  // killed while writing
  study::Journal resumed(csv, settings, true);
  ASSERT_EQ(resumed.done().size(), 2u);
  EXPECT_EQ(resumed.done().at("u:1").at("x").get<double>(), 0.1);  // doubles round-trip exactly
  EXPECT_EQ(resumed.done().at("u:3").at("x").get<double>(), 1e-300);
  EXPECT_EQ(lineCount(study::journalPathFor(csv)), 2u);  // the cut line is gone before new ones come
  fs::remove_all(dir);
}

TEST(StudyTools, EvalZonesShardsMergedAndAResumedRunEqualTheSingleRun) {
#ifndef SAFELAND_EVAL_ZONES_TOOL
  GTEST_SKIP() << "safeland-eval-zones is not built";
#else
  // 14 Table I rows and 4 random scenes (milliseconds each).
  checkStudy("safeland_study_zones", SAFELAND_EVAL_ZONES_TOOL, "--random 4", "--random 4 --set margin_m=0.2", "margin_m");
#endif
}

TEST(StudyTools, EvalTrackerTable2ShardsMergedAndAResumedRunEqualTheSingleRun) {
#ifndef SAFELAND_EVAL_TRACKER_TOOL
  GTEST_SKIP() << "safeland-eval-tracker is not built";
#else
  // The three car crossings of the hovering drone (the shortest: about 2 s each).
  checkStudy("safeland_study_tracker", SAFELAND_EVAL_TRACKER_TOOL, "table2 --cases 6-8", "table2 --cases 6-8 --settle-frames 10",
             "settle_frames");
#endif
}
