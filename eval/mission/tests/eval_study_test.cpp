// Studies of `safeland eval-mission`: the row format and seed lists (mission_rows), and end to end
// that two shards merged by `safeland eval merge` and a resumed interrupted run give exactly the CSV
// and table of one run of the whole study. Skips when the simulator or the paper's plugins are absent.
#include <sys/stat.h>
#include <sys/wait.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include <safeland/study_testing.hpp>
#include <safeland/testing/stage_harness.hpp>

#include <fmt/format.h>

#include "mission_rows.hpp"
#include "sweep.hpp"

namespace fs = std::filesystem;
using namespace safeland;
using safeland::study::testing::slurp;

namespace {

int run(const std::string& tool, const std::string& args, const fs::path& dir) {
  return safeland::study::testing::shellExitCode("cd '" + dir.string() + "' && '" + tool + "' " + args + " > out.log 2>&1");
}

}  // namespace

TEST(MissionRows, SeedListsShardsAndRowsRoundTrip) {
  EXPECT_EQ(eval::parseSeedList("1-3,7,5"), (std::vector<int>{1, 2, 3, 5, 7}));
  EXPECT_EQ(eval::seedListText({1, 2, 3, 5, 7}), "1-3,5,7");
  EXPECT_EQ(eval::describeSeeds({4, 5, 6}), "4..6");
  EXPECT_EQ(eval::describeSeeds({4}), "4..4");  // as the tables said for -n 1
  EXPECT_THROW(eval::parseSeedList("1-3,2"), std::invalid_argument);
  EXPECT_THROW(eval::parseSeedList("3-1"), std::invalid_argument);
  EXPECT_THROW(eval::parseSeedList("x"), std::invalid_argument);
  EXPECT_THROW(eval::parseShard("3/2"), std::invalid_argument);
  EXPECT_THROW(eval::parseShard("0/2"), std::invalid_argument);
  EXPECT_EQ(eval::parseShard("2/5"), (std::pair<int, int>{2, 5}));

  eval::StudySettings s;
  s.seeds = eval::parseSeedList("1-7");
  s.shard_index = 2;
  s.shard_count = 3;
  EXPECT_EQ(s.shardSeeds(), (std::vector<int>{2, 5}));
  std::string why;
  eval::StudySettings t = eval::StudySettings::fromJson(s.toJson());
  EXPECT_EQ(t.shardSeeds(), s.shardSeeds());
  t.fps = 10;
  EXPECT_FALSE(s.sameStudy(t, why));
  EXPECT_NE(why.find("fps"), std::string::npos) << why;

  eval::MissionRow row;
  row.pipeline = "paper";
  row.seed = 12;
  row.outcome = "unsafe";
  row.time_to_land_s = 31.256;
  row.closest_final_m = std::numeric_limits<double>::infinity();
  row.unsafe_why = "moving object 0.89 m, from the drone";  // a comma inside a quoted field
  row.frames = 450;
  std::string error;
  const auto back = eval::parseCsvLine(eval::toCsvLine(row), error);
  ASSERT_TRUE(back) << error;
  EXPECT_EQ(back->unsafe_why, row.unsafe_why);
  EXPECT_DOUBLE_EQ(back->time_to_land_s, 31.26);  // two decimals, as the CSV has always held
  EXPECT_TRUE(std::isinf(back->closest_final_m));
  EXPECT_EQ(eval::toCsvLine(*back), eval::toCsvLine(row));
  EXPECT_FALSE(eval::parseCsvLine("paper,12,landed,1,2,3,4,5,6,\"\",\"\",,0,0,0,0,0", error));
  EXPECT_NE(error.find("landed"), std::string::npos) << error;
  EXPECT_FALSE(eval::parseCsvLine("paper,x", error));
}

TEST(EvalStudy, ShardsMergedAndAResumedRunEqualOneRunOfTheWholeStudy) {
  for (const char* type : {"safeland.source.sim_scene", "safeland.detector.canny_plz", "safeland.decision.eta_gap"}) {
    const auto types = safeland::testing::StageHarness::availableTypes();
    if (std::find(types.begin(), types.end(), type) == types.end()) GTEST_SKIP() << type << " is not built";
  }
  const fs::path dir = fs::temp_directory_path() / ("safeland_eval_study_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string mission = SAFELAND_EVAL_MISSION_TOOL, merge = SAFELAND_EVAL_TOOL;
  // Small and quick: one pipeline, three seeds, quarter-size frames at 10 fps.
  const std::string study = std::string("'") + SAFELAND_CONFIG_DIR + "/paper.yaml' -n 3 --render-scale 0.25 --fps 10 -q -j 1";
  ASSERT_EQ(run(mission, study + " --csv all.csv --markdown all.md", dir), 0) << slurp(dir / "out.log");
  const auto all = eval::readMissionCsv((dir / "all.csv").string());
  ASSERT_EQ(all.size(), 3u);
  EXPECT_EQ(all[0].seed, 1);
  EXPECT_EQ(all[2].seed, 3);

  ASSERT_EQ(run(mission, study + " --shard 2/2 --csv b.csv", dir), 0) << slurp(dir / "out.log");
  ASSERT_EQ(run(mission, study + " --shard 1/2 --csv a.csv", dir), 0) << slurp(dir / "out.log");
  EXPECT_EQ(eval::readMissionCsv((dir / "b.csv").string()).size(), 1u);  // seed 2 only
  ASSERT_EQ(run(merge, "merge b.csv a.csv --csv merged.csv --markdown merged.md", dir), 0) << slurp(dir / "out.log");
  EXPECT_EQ(slurp(dir / "merged.csv"), slurp(dir / "all.csv"));
  EXPECT_EQ(slurp(dir / "merged.md"), slurp(dir / "all.md"));
  EXPECT_EQ(slurp(dir / "merged.csv.settings.json"), slurp(dir / "all.csv.settings.json"));

  // An interrupted run keeps its first row; --resume flies only the other two.
  {
    std::ofstream cut(dir / "resumed.csv");
    cut << eval::kMissionCsvHeader << "\n" << eval::toCsvLine(all[1]) << "\n";
  }
  fs::copy_file(dir / "all.csv.settings.json", dir / "resumed.csv.settings.json");
  EXPECT_EQ(run(mission, study + " --csv resumed.csv", dir), 2);  // never overwritten without --resume
  EXPECT_NE(slurp(dir / "out.log").find("pass --resume"), std::string::npos) << slurp(dir / "out.log");
  ASSERT_EQ(run(mission, study + " --csv resumed.csv --resume --markdown resumed.md", dir), 0) << slurp(dir / "out.log");
  EXPECT_NE(slurp(dir / "out.log").find("1 missions done, 2 to fly"), std::string::npos) << slurp(dir / "out.log");
  EXPECT_EQ(slurp(dir / "resumed.csv"), slurp(dir / "all.csv"));
  EXPECT_EQ(slurp(dir / "resumed.md"), slurp(dir / "all.md"));

  // Another study's CSV is not resumed, and shards of different studies are not merged.
  EXPECT_EQ(run(mission, study + " --safety-radius 3 --csv resumed.csv --resume", dir), 2);
  EXPECT_NE(slurp(dir / "out.log").find("another study"), std::string::npos) << slurp(dir / "out.log");
  ASSERT_EQ(run(mission, study + " --max-sim-s 200 --shard 2/2 --csv other.csv", dir), 0) << slurp(dir / "out.log");
  EXPECT_EQ(run(merge, "merge a.csv other.csv", dir), 2);
  EXPECT_NE(slurp(dir / "out.log").find("max_sim_s"), std::string::npos) << slurp(dir / "out.log");
  fs::remove_all(dir);
}

namespace {

std::string writeStudy(const fs::path& dir, const std::string& name, const std::string& text) {
  fs::create_directories(dir);
  std::ofstream(dir / name) << text;
  return (dir / name).string();
}

}  // namespace

TEST(SweepStudy, GridExpandsLikeNestedLoopsAndBadFilesNameTheLine) {
  const fs::path dir = fs::temp_directory_path() / ("safeland_sweep_parse_" + std::to_string(::getpid()));
  const std::string good = writeStudy(dir, "good.yaml",
                                      "pipelines: [p.yaml]\nseeds: 1-3\nargs: [--fps, '10']\n"
                                      "grid:\n  mission.clearance_s: [10, 20]\n  mission.descent_speed_mps: [0.5, 1, 2]\n");
  const eval::SweepStudy study = eval::readSweepStudy(good);
  EXPECT_EQ(study.pipelines, std::vector<std::string>{(dir / "p.yaml").string()});  // relative to the study file
  const auto points = eval::expandGrid(study);
  ASSERT_EQ(points.size(), 6u);
  EXPECT_EQ(points[0], (eval::SweepPoint{{"mission.clearance_s", "10"}, {"mission.descent_speed_mps", "0.5"}}));
  EXPECT_EQ(points[1], (eval::SweepPoint{{"mission.clearance_s", "10"}, {"mission.descent_speed_mps", "1"}}));
  EXPECT_EQ(points[5], (eval::SweepPoint{{"mission.clearance_s", "20"}, {"mission.descent_speed_mps", "2"}}));
  const auto args = eval::pointArguments(study, points[4], 4, "out");
  EXPECT_NE(std::find(args.begin(), args.end(), "mission.descent_speed_mps=1"), args.end());
  EXPECT_EQ(args[args.size() - 3], (fs::path("out") / "point-4.csv").string());

  auto expectError = [&](const std::string& text, const std::string& needle) {
    const std::string path = writeStudy(dir, "bad.yaml", text);
    try {
      eval::readSweepStudy(path);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("bad.yaml"), std::string::npos) << e.what();
    }
  };
  expectError("pipelines: [p.yaml]\nseeds: 1-3\ngrid:\n  clearance_s: [10]\n", "bad.yaml:4:3: grid key 'clearance_s' is not stage.param");
  expectError("pipelines: [p.yaml]\nseeds: 1-3\ngrid: {a.b: [1]}\ngrid: {a.b: [2]}\n", "bad.yaml:4:1: duplicate key 'grid'");
  expectError("pipelines: [p.yaml]\nseeds: 1-3\nargs: [--csv, x]\ngrid: {a.b: [1]}\n", "'--csv' in args is set by the sweep");
  expectError("pipelines: [p.yaml]\nseeds: 3-1\ngrid: {a.b: [1]}\n", "seed list '3-1'");
  expectError("pipelines: [p.yaml]\nseed: 1-3\ngrid: {a.b: [1]}\n", "unknown key 'seed'");
  expectError("pipelines: [p.yaml]\nseeds: 1-3\ngrid: {a.b: []}\n", "'grid.a.b' must be a non-empty list");
  fs::remove_all(dir);
}

// A FIFO or /dev/zero given as a study, a CSV or a pipeline would be read for ever: each is refused
// by kind before a byte is read, naming the file.
TEST(EvalStudy, InputsThatAreNotRegularFilesAreRefusedBeforeReading) {
  const fs::path dir = fs::temp_directory_path() / ("safeland_eval_inputs_" + std::to_string(::getpid()));
  fs::create_directories(dir / "folder.yaml");
  ASSERT_EQ(::mkfifo((dir / "fifo.csv").c_str(), 0600), 0);  // opening it to read would block for ever
  const auto expectRefused = [](const auto& read, const std::string& path) {
    try {
      read(path);
      ADD_FAILURE() << "accepted " << path;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(path + ": not a regular file"), std::string::npos) << e.what();
    }
  };
  expectRefused([](const std::string& p) { eval::readSweepStudy(p); }, "/dev/zero");
  expectRefused([](const std::string& p) { eval::readSweepStudy(p); }, (dir / "folder.yaml").string());
  expectRefused([](const std::string& p) { eval::readMissionCsv(p); }, "/dev/zero");
  expectRefused([](const std::string& p) { eval::readMissionCsv(p); }, (dir / "fifo.csv").string());
  expectRefused([](const std::string& p) { eval::readMissionCsv(p); }, (dir / "folder.yaml").string());
#ifdef SAFELAND_EVAL_MISSION_TOOL
  EXPECT_EQ(run(SAFELAND_EVAL_MISSION_TOOL, "/dev/zero -n 1 --csv out.csv", dir), 2);
  EXPECT_NE(slurp(dir / "out.log").find("/dev/zero: not a regular file (a character device)"), std::string::npos)
      << slurp(dir / "out.log");
  EXPECT_FALSE(fs::exists(dir / "out.csv"));
#endif
  fs::remove_all(dir);
}

TEST(SweepStudy, EveryPointIsAStudyAndTheReportSumsItsRows) {
  for (const char* type : {"safeland.source.sim_scene", "safeland.detector.canny_plz", "safeland.decision.eta_gap"}) {
    const auto types = safeland::testing::StageHarness::availableTypes();
    if (std::find(types.begin(), types.end(), type) == types.end()) GTEST_SKIP() << type << " is not built";
  }
  const fs::path dir = fs::temp_directory_path() / ("safeland_sweep_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const std::string study = writeStudy(dir, "study.yaml",
                                       std::string("pipelines: ['") + SAFELAND_CONFIG_DIR + "/paper.yaml']\nseeds: 1-2\n"
                                       "args: [--render-scale, '0.25', --fps, '10']\ngrid:\n  mission.clearance_s: [5, 30]\n");
  ASSERT_EQ(run(SAFELAND_EVAL_TOOL, "sweep study.yaml --out out -j 1", dir), 0) << slurp(dir / "out.log");
  std::ifstream csv(dir / "out" / "sweep.csv");
  std::string header, line;
  std::getline(csv, header);
  EXPECT_EQ(header, "point,mission.clearance_s,pipeline,scenarios,safe,safe_pct,unsafe,aborts,not_landed,errors,"
                    "mean_time_to_land_s,median_time_to_land_s");
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(std::getline(csv, line));
    const auto rows = eval::readMissionCsv((dir / "out" / fmt::format("point-{}.csv", i)).string());
    ASSERT_EQ(rows.size(), 2u);
    const auto s = eval::summarize(rows, "paper");
    EXPECT_EQ(line, fmt::format("{},{},paper,2,{},{:.1f},{},{},{},{},{:.2f},{:.2f}", i, i == 0 ? 5 : 30, s.safe, s.safePercent(), s.unsafe,
                                s.aborts, s.not_landed, s.errors, s.mean_time_s, s.median_time_s));
    // Each point is an ordinary study with its own --set.
    EXPECT_NE(slurp(dir / "out" / fmt::format("point-{}.csv.settings.json", i)).find(fmt::format("mission.clearance_s={}", i == 0 ? 5 : 30)),
              std::string::npos);
  }
  EXPECT_NE(slurp(dir / "out" / "sweep.html").find("<svg"), std::string::npos);
  // Run again: every point is resumed with nothing left to fly, and the report is the same.
  const std::string before = slurp(dir / "out" / "sweep.csv");
  ASSERT_EQ(run(SAFELAND_EVAL_TOOL, "sweep study.yaml --out out -j 1", dir), 0) << slurp(dir / "out.log");
  EXPECT_EQ(slurp(dir / "out" / "sweep.csv"), before);
  EXPECT_NE(slurp(dir / "out.log").find("resuming"), std::string::npos) << slurp(dir / "out.log");
  fs::remove_all(dir);
}
