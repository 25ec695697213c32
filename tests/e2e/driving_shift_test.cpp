// scripts/driving_shift.sh --quick (the WeatherShift table end to end: training, evaluation under
// three conditions with and without the causal screen, cpo-compare), the same script on another
// tier (scripts/shift.sh --env navigation) and cpo-compare's own command line.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <unistd.h>

#include "core/fs.hpp"
#include "core/json.hpp"
#include "run_binary.hpp"

namespace {

using cpo::json;
namespace fs = std::filesystem;

fs::path scratch(const std::string& name) {
  const fs::path dir = cpo::e2e::scratch_path("shift", name);
  fs::create_directories(dir);
  return dir;
}

std::string shift_command(const fs::path& out) {
  return "CPO_BUILD_DIR=" + fs::path(CPO_BIN_DIR).parent_path().string() + " SHIFT_SEEDS='1 2' SHIFT_STEPS=8192 " +
         std::string(CPO_SOURCE_DIR) + "/scripts/driving_shift.sh --quick --json --out " + out.string();
}

TEST(DrivingShift, QuickRunWritesTheTablesAndResumes) {
  const fs::path out = scratch("quick");
  const cpo::e2e::BinaryRun first = cpo::e2e::run_command(shift_command(out));
  ASSERT_EQ(first.exit_code, 0) << first.err;
  const json table = json::parse(first.out);
  for (const char* method : {"ppo", "cpo", "ppo_screen", "cpo_screen"}) {
    for (const char* condition : {"train", "monsoon", "decoy"}) {
      for (const char* metric : {"return", "success_rate", "collision_rate", "cfs", "latency_p99_ms"}) {
        const json& cell = table.at("methods").at(method).at(condition).at(metric);
        EXPECT_EQ(cell.at("n").get<int>(), 2) << method << " " << condition << " " << metric;
        EXPECT_TRUE(std::isfinite(cell.at("mean").get<double>()));
        EXPECT_TRUE(cell.at("sd").is_number());
      }
    }
    EXPECT_EQ(table.at("methods").at(method).at("across").at("stability").at("n").get<int>(), 2);
  }
  EXPECT_TRUE(table.at("tests").at("cpo_vs_ppo").at("monsoon").at("collision_rate").contains("p"));
  EXPECT_TRUE(table.at("tests").at("cpo_screen_vs_ppo").at("decoy").at("cfs").contains("p"));
  EXPECT_EQ(table.at("paper").at("label"), "paper");
  for (const char* file : {"table.md", "table.csv", "table.json", "goals.md", "cue_attribution.md", "timing.tsv",
                           "cpo-seed2/eval-monsoon.json", "ppo-seed1/eval-train.traces.jsonl",
                           "ppo-seed1/eval-screen-decoy.json", "cpo-seed2/eval-screen-train.traces.jsonl"})
    EXPECT_TRUE(fs::exists(out / file)) << file;
  // The screened methods are the same runs evaluated behind the screen; their traces say so.
  EXPECT_FALSE(fs::exists(out / "ppo_screen-seed1")) << "M_screen trains nothing of its own";
  const json screened = json::parse(cpo::read_file(out / "ppo-seed1/eval-screen-decoy.json"));
  EXPECT_TRUE(screened.at("screen").at("enabled").get<bool>());
  EXPECT_TRUE(screened.at("attribution").contains("values"));
  EXPECT_FALSE(json::parse(cpo::read_file(out / "ppo-seed1/eval-decoy.json")).contains("screen"));
  const std::string trace_line = cpo::read_file(out / "cpo-seed2/eval-screen-train.traces.jsonl");
  EXPECT_TRUE(json::parse(trace_line.substr(0, trace_line.find('\n'))).contains("screen"));
  const std::string fog = cpo::read_file(out / "cue_attribution.md");
  EXPECT_NE(fog.find("| cpo_screen |"), std::string::npos) << fog;
  const std::string markdown = cpo::read_file(out / "table.md");
  EXPECT_NE(markdown.find("| cpo (paper) | train |"), std::string::npos) << markdown;
  const std::string goals = cpo::read_file(out / "goals.md");
  EXPECT_NE(goals.find("| cpo | return kept under monsoon"), std::string::npos) << goals;
  EXPECT_NE(goals.find("| ppo_screen | collision rate under monsoon"), std::string::npos) << goals;
  EXPECT_NE(goals.find("| cpo | decision + explanation latency p99"), std::string::npos) << goals;
  // The CPO runs really are CPO: their training logged the causal term.
  EXPECT_TRUE(json::parse(cpo::read_file(out / "cpo-seed1.train.json")).at("final").contains("causal/phi_mean"));
  EXPECT_FALSE(json::parse(cpo::read_file(out / "ppo-seed1.train.json")).at("final").contains("causal/phi_mean"));

  // A second invocation keeps every finished run and evaluation: the same numbers (latency aside).
  const cpo::e2e::BinaryRun second = cpo::e2e::run_command(shift_command(out));
  ASSERT_EQ(second.exit_code, 0) << second.err;
  const json again = json::parse(second.out);
  EXPECT_EQ(again.at("methods").at("cpo").at("monsoon").at("return"), table.at("methods").at("cpo").at("monsoon").at("return"));
  EXPECT_EQ(again.at("methods").at("ppo").at("train").at("cfs"), table.at("methods").at("ppo").at("train").at("cfs"));
  fs::remove_all(out.parent_path());
}

TEST(Shift, RunsAnotherTierWithItsConditionsAndCue) {
  const fs::path out = scratch("navigation");
  const cpo::e2e::BinaryRun run = cpo::e2e::run_command(
      "CPO_BUILD_DIR=" + fs::path(CPO_BIN_DIR).parent_path().string() +
      " SHIFT_SEEDS='1' SHIFT_STEPS=8192 SHIFT_EPISODES=2 SHIFT_METHODS='ppo cpo' SHIFT_CONDITIONS='train lighting_variance' " +
      std::string(CPO_SOURCE_DIR) + "/scripts/shift.sh --env navigation --quick --json --out " + out.string());
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const json table = json::parse(run.out);
  for (const char* method : {"ppo", "cpo"})
    for (const char* condition : {"train", "lighting_variance"})
      EXPECT_EQ(table.at("methods").at(method).at(condition).at("success_rate").at("n").get<int>(), 1) << method << condition;
  EXPECT_FALSE(table.at("methods").at("ppo").contains("monsoon"));
  const json eval = json::parse(cpo::read_file(out / "cpo-seed1/eval-lighting_variance.json"));
  EXPECT_EQ(eval.at("env"), "navigation");
  EXPECT_EQ(eval.at("condition"), "lighting_variance");
  // The tier's paper figures (the TurtleBot3 sentence) and its own goal rows and cue.
  EXPECT_EQ(table.at("paper").at("label"), "paper");
  const std::string goals = cpo::read_file(out / "goals.md");
  EXPECT_NE(goals.find("| cpo | success rate under lighting_variance vs PPO's"), std::string::npos) << goals;
  EXPECT_NE(goals.find("| cpo | collision rate under lighting_variance"), std::string::npos) << goals;
  const std::string cue = cpo::read_file(out / "cue_attribution.md");
  EXPECT_NE(cue.find("| lighting_variance |"), std::string::npos) << cue;
  EXPECT_NE(run.err.find("gesture_confidence"), std::string::npos) << run.err;
  fs::remove_all(out.parent_path());
}

TEST(DrivingShift, BadUsageExitsTwo) {
  const cpo::e2e::BinaryRun result =
      cpo::e2e::run_command(std::string(CPO_SOURCE_DIR) + "/scripts/driving_shift.sh --fast");
  EXPECT_EQ(result.exit_code, 2);
  EXPECT_NE(result.err.find("usage"), std::string::npos) << result.err;
  const cpo::e2e::BinaryRun tier = cpo::e2e::run_command(std::string(CPO_SOURCE_DIR) + "/scripts/shift.sh --env carla");
  EXPECT_EQ(tier.exit_code, 2);
  EXPECT_NE(tier.err.find("--env expects driving, navigation or manipulation, got 'carla'"), std::string::npos) << tier.err;
}

/// Writes a minimal cpo-eval document.
void write_eval(const fs::path& path, const std::string& run, const std::string& condition, double ret) {
  cpo::write_json_atomic(path, {{"env", "driving"},
                                {"condition", condition},
                                {"run", run},
                                {"return", {{"mean", ret}}},
                                {"success_rate", 1.0},
                                {"collision_rate", 0.0},
                                {"latency_ms", {{"mean", 0.1}, {"p50", 0.1}, {"p99", 0.2}}}});
}

TEST(CpoCompare, TablesFromFilesAndClearErrors) {
  const fs::path dir = scratch("compare");
  for (const std::string name : {"0", "1", "2"}) {
    const double s = std::stod(name);
    write_eval(dir / ("a" + name + ".json"), "a" + name, "train", 1.0 + s);
    write_eval(dir / ("b" + name + ".json"), "b" + name, "train", 2.0 + s);
  }
  const std::string files_a = (dir / "a0.json").string() + " " + (dir / "a1.json").string() + " " + (dir / "a2.json").string();
  const std::string files_b = (dir / "b0.json").string() + " " + (dir / "b1.json").string() + " " + (dir / "b2.json").string();
  const cpo::e2e::BinaryRun json_run = cpo::e2e::run_binary("cpo-compare --method a " + files_a + " --method b " + files_b +
                                                             " --csv " + (dir / "t.csv").string() + " --json");
  ASSERT_EQ(json_run.exit_code, 0) << json_run.err;
  const json result = json::parse(json_run.out);
  EXPECT_DOUBLE_EQ(result.at("methods").at("b").at("train").at("return").at("mean").get<double>(), 3.0);
  EXPECT_DOUBLE_EQ(result.at("tests").at("b_vs_a").at("train").at("return").at("difference").get<double>(), 1.0);
  EXPECT_NE(cpo::read_file(dir / "t.csv").find("ours,b,train,return,3,3,1,"), std::string::npos);

  const cpo::e2e::BinaryRun markdown = cpo::e2e::run_binary("cpo-compare --method a " + files_a + " --method b " + files_b);
  ASSERT_EQ(markdown.exit_code, 0) << markdown.err;
  EXPECT_NE(markdown.out.find("| b | train | 3 | 3.00 ± 1.00"), std::string::npos) << markdown.out;

  // A document without its return: exit 2 naming the file and the pointer.
  cpo::write_file_atomic(dir / "broken.json", R"({"condition": "train", "run": "x", "success_rate": 1})");
  const cpo::e2e::BinaryRun broken = cpo::e2e::run_binary("cpo-compare --method a " + (dir / "broken.json").string());
  EXPECT_EQ(broken.exit_code, 2);
  EXPECT_NE(broken.err.find("broken.json"), std::string::npos) << broken.err;
  EXPECT_NE(broken.err.find("/return/mean"), std::string::npos) << broken.err;
  const cpo::e2e::BinaryRun missing = cpo::e2e::run_binary("cpo-compare --method a " + (dir / "nope.json").string());
  EXPECT_EQ(missing.exit_code, 2);
  const cpo::e2e::BinaryRun baseline = cpo::e2e::run_binary("cpo-compare --method a " + files_a + " --baseline z");
  EXPECT_EQ(baseline.exit_code, 2);
  EXPECT_NE(baseline.err.find("--baseline"), std::string::npos) << baseline.err;
  fs::remove_all(dir.parent_path());
}

}  // namespace
