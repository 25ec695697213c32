// scripts/reproduce.sh: Table 4 in quick mode on one tier (the navigation tier, small settings),
// then Table 3 from the same run cache (nothing retrained); figures 4 and 3 on driving with the
// smallest settings, every process through a recording CPO_LAUNCHER that hands it to GNU
// parallel on localhost (scripts/parallel_launcher.sh); docs/results.md's generator; usage errors.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "core/fs.hpp"
#include "core/json.hpp"
#include "run_binary.hpp"

namespace {

using cpo::json;
namespace fs = std::filesystem;

std::string reproduce(const std::string& args) {
  return "CPO_BUILD_DIR=" + fs::path(CPO_BIN_DIR).parent_path().string() +
         " SHIFT_SEEDS='1 2' SHIFT_STEPS=8192 SHIFT_EPISODES=2 SHIFT_CONDITIONS='train lighting_variance' " +
         std::string(CPO_SOURCE_DIR) + "/scripts/reproduce.sh " + args;
}

TEST(Reproduce, Table4QuickOnOneTierThenTable3FromTheSameRuns) {
  const fs::path out = cpo::e2e::scratch_path("reproduce", "quick");
  const cpo::e2e::BinaryRun table4 = cpo::e2e::run_command(reproduce("table4 --quick --tiers navigation --out " + out.string()));
  ASSERT_EQ(table4.exit_code, 0) << table4.err;
  const json t4 = json::parse(cpo::read_file(out / "table4.json"));
  EXPECT_EQ(t4.at("mode"), "quick");
  for (const char* method : {"cpo", "ppo", "ppo_shap", "ppo_lime"}) {
    const json& row = t4.at("methods").at(method).at("per_tier").at("navigation");
    EXPECT_EQ(row.at("return").at("n"), 2) << method;
    EXPECT_EQ(row.at("stability").at("n"), 2) << method;
    EXPECT_FALSE(t4.at("methods").at(method).at("aggregate").is_null()) << method;
  }
  // The navigation tier has no DAC config: not available, never a made-up row.
  EXPECT_TRUE(t4.at("methods").at("dac").at("per_tier").at("navigation").is_null());
  EXPECT_TRUE(t4.at("methods").at("dac").at("aggregate").is_null());
  const std::string md4 = cpo::read_file(out / "table4.md");
  EXPECT_NE(md4.find("| dac | navigation | not available |"), std::string::npos) << md4;
  EXPECT_NE(md4.find("| cpo (paper) | aggregate | 9.72 |"), std::string::npos) << md4;
  EXPECT_NE(md4.find("quick run"), std::string::npos) << md4;
  EXPECT_TRUE(fs::exists(out / "table4.csv"));
  // Four methods: one-way ANOVA with Tukey HSD across them (cpo-compare), carried into Table 4.
  const json& anova = t4.at("anova").at("navigation").at("return");
  EXPECT_EQ(anova.at("methods").size(), 4u);
  EXPECT_EQ(anova.at("tukey").size(), 6u);
  EXPECT_EQ(anova.at("df_between"), 3);
  EXPECT_NE(md4.find("| navigation | ppo, cpo, ppo_shap, ppo_lime | F = "), std::string::npos) << md4;
  EXPECT_NE(cpo::read_file(out / "navigation" / "table.md").find("Tukey HSD"), std::string::npos);

  // Table 3 reuses the run cache: the same CPO runs, nothing trained again.
  const auto trained_at = fs::last_write_time(out / "navigation" / "cpo-seed1.train.json");
  const cpo::e2e::BinaryRun table3 = cpo::e2e::run_command(reproduce("table3 --quick --tiers navigation --out " + out.string()));
  ASSERT_EQ(table3.exit_code, 0) << table3.err;
  EXPECT_EQ(fs::last_write_time(out / "navigation" / "cpo-seed1.train.json"), trained_at);
  const json t3 = json::parse(cpo::read_file(out / "table3.json"));
  const json& nav = t3.at("tiers").at("navigation");
  EXPECT_EQ(nav.at("cfs").at("n"), 2);
  EXPECT_EQ(nav.at("met").at("cfs").get<bool>(), nav.at("cfs").at("mean").get<double>() >= 0.75);
  EXPECT_EQ(nav.at("met").at("collision_rate").get<bool>(), nav.at("collision_rate").at("mean").get<double>() <= 0.10);
  EXPECT_EQ(nav.at("paper").at("column"), "TurtleBot3 (Real)");
  const std::string md3 = cpo::read_file(out / "table3.md");
  EXPECT_NE(md3.find("| CFS | >= 0.75 |"), std::string::npos) << md3;
  EXPECT_NE(md3.find("TurtleBot3 (Real) (paper)"), std::string::npos) << md3;
  fs::remove_all(out.parent_path());
}

/// The lines of a text file.
std::vector<std::string> lines_of(const fs::path& file) {
  std::vector<std::string> lines;
  std::ifstream in(file);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

TEST(Reproduce, Figures4And3QuickOnDrivingThroughALauncher) {
  const fs::path out = cpo::e2e::scratch_path("reproduce", "figures");
  const fs::path results = out.parent_path() / "docs";
  fs::create_directories(out);
  // The recording launcher: one line per process, then GNU parallel on localhost runs it.
  const fs::path launcher = out.parent_path() / "launcher.sh";
  const fs::path calls = out.parent_path() / "calls.txt";
  {
    std::ofstream script(launcher);
    script << "#!/bin/sh\necho \"$*\" >>'" << calls.string() << "'\nexec '" << CPO_SOURCE_DIR
           << "/scripts/parallel_launcher.sh' \"$@\"\n";
  }
  fs::permissions(launcher, fs::perms::owner_all);
  const std::string env = "CPO_LAUNCHER='" + launcher.string() + "' CPO_RESULTS_DIR='" + results.string() +
                          "' FIGURE4_LAMBDAS=2 FIGURE3_STRENGTHS='0 1' ";
  // Driving at 8,192 steps: one rollout of 8 x 1024 steps per run.
  const cpo::e2e::BinaryRun figure4 =
      cpo::e2e::run_command(env + reproduce("figure4 --quick --out " + out.string()));
  ASSERT_EQ(figure4.exit_code, 0) << figure4.err;
  const json f4 = json::parse(cpo::read_file(out / "figure4.json"));
  EXPECT_EQ(f4.at("mode"), "quick");
  const double star = f4.at("lambda_star").get<double>();
  EXPECT_EQ(star, json::parse(cpo::read_file(fs::path(CPO_SOURCE_DIR) / "configs" / "driving_cpo.json"))
                      .at("cpo").at("lambda").get<double>());
  ASSERT_EQ(f4.at("points").size(), 3u);  // 0 (PPO), 2, and lambda* always in the grid
  std::vector<std::string> methods;
  int stars = 0, pareto = 0;
  for (const json& p : f4.at("points")) {
    methods.push_back(p.at("method"));
    stars += p.at("lambda_star").get<bool>();
    pareto += p.at("pareto").get<bool>();
    EXPECT_EQ(p.at("cfs").at("n"), 2) << p.dump();
    EXPECT_TRUE(p.at("latency_mean_ms").at("mean").is_number());
  }
  EXPECT_EQ(methods, (std::vector<std::string>{"ppo", "cpo", "cpo_lambda2"}));  // sorted by lambda
  EXPECT_EQ(stars, 1);
  EXPECT_GE(pareto, 1);
  EXPECT_TRUE(f4.at("points")[0].at("lambda") == 0 && f4.at("points")[1].at("lambda_star").get<bool>());
  // Three methods: the table has the ANOVA and Tukey pairs across the lambda values.
  EXPECT_EQ(f4.at("anova").at("return").at("methods").size(), 3u);
  EXPECT_EQ(f4.at("anova").at("return").at("tukey").size(), 3u);
  const std::vector<std::string> csv = lines_of(out / "figure4.csv");
  ASSERT_EQ(csv.size(), 4u);
  EXPECT_EQ(csv[0].rfind("lambda,method,lambda_star,pareto,n,cfs_mean", 0), 0u) << csv[0];
  EXPECT_TRUE(fs::exists(out / "driving" / "cpo_lambda2-seed2.train.json"));
  EXPECT_TRUE(fs::exists(out / "figure4" / "configs" / "driving_cpo_lambda2.json"));
  if (!cpo::e2e::run_command("command -v gnuplot").out.empty()) {
    EXPECT_TRUE(fs::exists(out / "figure4.png"));
  }

  // Figure 3 from the same cache: the ppo and cpo runs are figure 4's, evaluated at each strength.
  const auto trained_at = fs::last_write_time(out / "driving" / "cpo-seed1.train.json");
  const cpo::e2e::BinaryRun figure3 =
      cpo::e2e::run_command(env + reproduce("figure3 --quick --tiers driving --out " + out.string()));
  ASSERT_EQ(figure3.exit_code, 0) << figure3.err;
  EXPECT_EQ(fs::last_write_time(out / "driving" / "cpo-seed1.train.json"), trained_at);
  const json f3 = json::parse(cpo::read_file(out / "figure3.json"));
  ASSERT_EQ(f3.at("points").size(), 4u);  // 2 methods x 2 strengths
  for (const json& p : f3.at("points")) {
    EXPECT_EQ(p.at("option"), "rain_intensity");
    EXPECT_EQ(p.at("episodes"), 4) << p.dump();  // 2 seeds x 2 episodes (SHIFT_EPISODES), pooled
    EXPECT_EQ(p.at("runs"), 2);
    EXPECT_LE(p.at("return_ci95_lo").get<double>(), p.at("return_mean").get<double>());
    EXPECT_GE(p.at("return_ci95_hi").get<double>(), p.at("return_mean").get<double>());
  }
  EXPECT_TRUE(fs::exists(out / "driving" / "cpo-seed2" / "eval-train@rain_intensity=1.json"));
  const json wet = json::parse(cpo::read_file(out / "driving" / "cpo-seed2" / "eval-train@rain_intensity=1.json"));
  EXPECT_EQ(wet.at("env_options").at("rain_intensity"), 1);
  const std::string md3 = cpo::read_file(out / "figure3.md");
  EXPECT_NE(md3.find("| navigation | | | | | | not in this run (--tiers) |"), std::string::npos) << md3;

  // Every cpo-train and cpo-eval went through the launcher: 6 trainings (3 lambdas x 2 seeds),
  // 6 evaluations on train (figure 4's; figure 3 reuses them), 8 at the strengths (2 methods x
  // 2 seeds x 2 strengths).
  std::multiset<std::string> trained, evaluated;
  for (const std::string& line : lines_of(calls)) {
    std::istringstream words(line);
    std::string program, word, previous;
    words >> program;
    std::string target;
    while (words >> word) {
      if ((previous == "--out" || previous == "--resume") && target.empty()) target = word;
      previous = word;
    }
    if (program.ends_with("/cpo-train")) trained.insert(fs::path(target).filename().string());
    if (program.ends_with("/cpo-eval")) evaluated.insert(fs::path(target).filename().string());
  }
  EXPECT_EQ(trained, (std::multiset<std::string>{"cpo-seed1", "cpo-seed2", "cpo_lambda2-seed1", "cpo_lambda2-seed2",
                                                 "ppo-seed1", "ppo-seed2"}));
  EXPECT_EQ(evaluated.size(), 14u);
  EXPECT_EQ(evaluated.count("eval-train@rain_intensity=0.json.tmp"), 4u);
  EXPECT_EQ(evaluated.count("eval-train.json.tmp"), 6u);
  // Quick runs are never recorded in docs/results.md.
  EXPECT_FALSE(fs::exists(results / "results.md"));
  fs::remove_all(out.parent_path());
}

TEST(Reproduce, ResultsPageMarksWhatWasNotRunInFull) {
  const fs::path dir = cpo::e2e::scratch_path("reproduce", "results");
  const std::string root = CPO_SOURCE_DIR;
  // A recorded full table3 (the recorder of a full run, fed a small table), nothing else.
  fs::create_directories(dir);
  cpo::write_file_atomic(dir / "table3.md", "| metric | threshold |\n|---|---|\n| CFS | >= 0.75 |\n");
  cpo::write_file_atomic(dir / "table3.csv", "tier,metric\n");
  const cpo::e2e::BinaryRun recorded = cpo::e2e::run_command(
      "bash -c 'root=" + root + "; source " + root + "/scripts/results_md.sh; record_result " + dir.string() +
      " table3 42 \"scripts/reproduce.sh table3\" \"driving navigation\" 3600 20 " + (dir / "table3.md").string() + " " +
      (dir / "table3.csv").string() + "'");
  ASSERT_EQ(recorded.exit_code, 0) << recorded.err;
  const cpo::e2e::BinaryRun run =
      cpo::e2e::run_command("CPO_RESULTS_DIR=" + dir.string() + " " + reproduce("results"));
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const std::string md = cpo::read_file(dir / "results.md");
  const json record = json::parse(cpo::read_file(dir / "results" / "table3.run.json"));
  EXPECT_EQ(record.at("wall_seconds"), 42);
  EXPECT_GE(record.at("machine").at("nproc").get<int>(), 1);
  EXPECT_NE(md.find("## table3\n\nFull run: `scripts/reproduce.sh table3` (tiers: driving, navigation); wall time 42 s (the 20 trained runs it read from the run cache had taken 3600 s of training"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| CFS | >= 0.75 |"), std::string::npos) << md;
  EXPECT_NE(md.find("[table3.csv](results/table3.csv)"), std::string::npos) << md;
  for (const char* target : {"table4", "table5", "figure2", "figure3", "figure4"}) {
    EXPECT_NE(md.find(std::string("## ") + target + "\n\n**Not run in full yet.**"), std::string::npos) << target;
  }
  EXPECT_EQ(md.find("## table3\n\n**Not run in full yet.**"), std::string::npos);
  fs::remove_all(dir.parent_path());
}

TEST(Reproduce, BadUsageExitsTwo) {
  const std::string out = " --out " + cpo::e2e::scratch_path("reproduce", "usage").string();
  for (const auto& [args, message] : std::vector<std::pair<std::string, std::string>>{
           {"table9", "usage"},
           {"table3 --tiers carla", "unknown tier 'carla'"},
           {"table3 --jobs 0", "--jobs expects an integer >= 1"},
       }) {
    const cpo::e2e::BinaryRun run = cpo::e2e::run_command(reproduce(args));
    EXPECT_EQ(run.exit_code, 2) << args;
    EXPECT_NE(run.err.find(message), std::string::npos) << args << ": " << run.err;
  }
  for (const auto& [env, message] : std::vector<std::pair<std::string, std::string>>{
           {"FIGURE4_LAMBDAS=-1 ", "FIGURE4_LAMBDAS: '-1' is not a number >= 0"},
           {"FIGURE4_TUNING=/nonexistent.json ", "FIGURE4_TUNING: /nonexistent.json has no number at /lambda"},
       }) {
    const cpo::e2e::BinaryRun run = cpo::e2e::run_command(env + reproduce("figure4 --quick" + out));
    EXPECT_EQ(run.exit_code, 2) << env;
    EXPECT_NE(run.err.find(message), std::string::npos) << env << ": " << run.err;
  }
  // Neither trained anything before refusing.
  EXPECT_FALSE(fs::exists(fs::path(out.substr(7)) / "driving"));
  fs::remove_all(fs::path(out.substr(7)).parent_path());
}

}  // namespace
