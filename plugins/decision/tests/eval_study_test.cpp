// Studies of `safeland eval-mission`: the row format and seed lists (mission_rows), and end to end
// that two shards merged by `safeland eval merge` and a resumed interrupted run give exactly the CSV
// and table of one run of the whole study. Skips when the simulator or the paper's plugins are absent.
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

#include <safeland/testing/stage_harness.hpp>

#include "mission_rows.hpp"

namespace fs = std::filesystem;
using namespace safeland;

namespace {

int run(const std::string& tool, const std::string& args, const fs::path& dir) {
  const std::string cmd = "cd '" + dir.string() + "' && '" + tool + "' " + args + " > out.log 2>&1";
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string slurp(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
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
  const std::string study = std::string("'") + SAFELAND_DECISION_CONFIG_DIR + "/paper.yaml' -n 3 --render-scale 0.25 --fps 10 -q -j 1";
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
