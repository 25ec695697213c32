/// End-to-end tests of `cpo-train --tune-lambda`: a tiny tuning on the driving env (2048-step
/// trials, 2 evaluation episodes), its table and result, continuation after an interruption, and
/// the final run with λ*.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "core/fs.hpp"
#include "core/json.hpp"
#include "run_binary.hpp"

namespace {

using cpo::json;
namespace fs = std::filesystem;
using Result = cpo::e2e::BinaryRun;
constexpr auto& run = cpo::e2e::run_binary;

fs::path scratch(const std::string& name) {
  return cpo::e2e::scratch_path("tune", name);
}

const std::string kCpoConfig = std::string(CPO_SOURCE_DIR) + "/configs/driving_cpo.json";
const std::string kTiny = " --set /train/num_envs=4 --set /ppo/num_steps=256 --set /train/total_steps=2048"
                          " --set /tune/steps=2048 --set /tune/episodes=2 --set /tune/initial_points=2"
                          " --log-level warn --json --tune-lambda";

std::string tune_command(const fs::path& out, const std::string& extra) {
  return "cpo-train --config " + kCpoConfig + kTiny + " --out " + out.string() + " " + extra;
}

/// The lines of a file (without their newlines).
std::vector<std::string> lines_of(const fs::path& path) {
  std::istringstream in(cpo::read_file(path));
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::vector<double> cells_of(const std::string& line) {
  std::vector<double> cells;
  std::istringstream in(line);
  for (std::string cell; std::getline(in, cell, ',');) cells.push_back(std::stod(cell));
  return cells;
}

TEST(TuneLambda, WritesTheTrialsTableContinuesAndTrainsTheFinalRunWithTheBestLambda) {
  const fs::path out = scratch("drv");
  const fs::path table = out / "tuning" / "trials.csv";

  // Two trials, then a budget of three on the same --out: the first two rows are reused as they are.
  const Result two = run(tune_command(out, "--tune-budget 2 --tune-only"));
  ASSERT_EQ(two.exit_code, 0) << two.err;
  const std::vector<std::string> first = lines_of(table);
  ASSERT_EQ(first.size(), 3u);
  EXPECT_FALSE(fs::exists(out / "config.json")) << "--tune-only trains no final run";
  const Result three = run(tune_command(out, "--tune-budget 3 --tune-only"));
  ASSERT_EQ(three.exit_code, 0) << three.err;
  const std::vector<std::string> rows = lines_of(table);
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[0], "k,lambda,return,return_sd,normalized_return,success_rate,collision_rate,cfs,latency_p50_ms,"
                     "latency_p99_ms,objective,seconds");
  EXPECT_EQ(rows[1], first[1]);
  EXPECT_EQ(rows[2], first[2]);

  const json tuning = json::parse(three.out).at("tuning");
  EXPECT_EQ(tuning["reused_trials"], 2);
  EXPECT_EQ(tuning["budget"], 3);
  EXPECT_EQ(tuning["completed_trials"], 3);
  EXPECT_GT(tuning["reference_return"].get<double>(), tuning["random_return"].get<double>());
  EXPECT_EQ(json::parse(cpo::read_file(out / "tuning" / "result.json")), tuning);

  double best_objective = INFINITY, best_lambda = -1.0;
  for (std::size_t r = 1; r < rows.size(); ++r) {
    const std::vector<double> cells = cells_of(rows[r]);
    ASSERT_EQ(cells.size(), 12u);
    for (const double cell : cells) EXPECT_TRUE(std::isfinite(cell)) << rows[r];
    EXPECT_EQ(cells[0], static_cast<double>(r));
    EXPECT_GE(cells[1], 0.0);
    EXPECT_LE(cells[1], 2.0);
    // objective = −normalized return + γ·(1 − CFS), γ = 1
    EXPECT_NEAR(cells[10], -cells[4] + (1.0 - cells[7]), 1e-12);
    EXPECT_TRUE(fs::exists(out / "tuning" / ("trial-" + std::to_string(r)) / "eval.json"));
    if (cells[10] < best_objective) {
      best_objective = cells[10];
      best_lambda = cells[1];
    }
  }
  EXPECT_EQ(cells_of(rows[1])[1], 0.0);  // the initial design: lambda_min, lambda_max
  EXPECT_EQ(cells_of(rows[2])[1], 2.0);
  EXPECT_EQ(tuning["lambda"].get<double>(), best_lambda);

  // A kill during trial 3: its row is missing and its run directory is left half-written. The
  // same command re-runs it, proposes the same λ (trials are deterministic) and then trains the
  // final run with λ*.
  const std::vector<double> third = cells_of(rows[3]);
  cpo::write_file_atomic(table, rows[0] + "\n" + rows[1] + "\n" + rows[2] + "\n");
  fs::remove(out / "tuning" / "trial-3" / "checkpoint.bin");
  const Result resumed = run(tune_command(out, "--tune-budget 3"));
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  const std::vector<double> rerun = cells_of(lines_of(table).at(3));
  EXPECT_EQ(rerun[1], third[1]);  // λ
  EXPECT_EQ(rerun[2], third[2]);  // return
  EXPECT_EQ(rerun[7], third[7]);  // CFS
  const json result = json::parse(resumed.out);
  EXPECT_EQ(result["tuning"]["lambda"].get<double>(), best_lambda);
  EXPECT_EQ(result["completed"], true);
  EXPECT_EQ(json::parse(cpo::read_file(out / "config.json"))["cpo"]["lambda"].get<double>(), best_lambda);

  // Once more: nothing is re-run, the finished final run is reopened as it is.
  const Result again = run(tune_command(out, "--tune-budget 3"));
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(json::parse(again.out)["tuning"]["reused_trials"], 3);
  EXPECT_EQ(json::parse(again.out)["global_step"], result["global_step"]);

  // A different config on the same --out is refused, naming what changed.
  const Result changed = run(tune_command(out, "--tune-only --set /tune/gamma=0.5"));
  EXPECT_EQ(changed.exit_code, 2);
  EXPECT_NE(changed.err.find("/tune/gamma"), std::string::npos) << changed.err;
  fs::remove_all(out.parent_path());
}

TEST(TuneLambda, RejectsEnvsWithoutAnScmAndBadTuneValues) {
  const fs::path out = scratch("bad");
  const Result cartpole = run("cpo-train --config " + std::string(CPO_SOURCE_DIR) +
                              "/configs/cartpole_ppo.json --tune-lambda --tune-only --out " + out.string());
  EXPECT_EQ(cartpole.exit_code, 2);
  EXPECT_NE(cartpole.err.find("/env/name"), std::string::npos) << cartpole.err;
  EXPECT_NE(cartpole.err.find("cartpole"), std::string::npos) << cartpole.err;

  const auto rejected = [&](const std::string& extra, const std::string& pointer) {
    const Result bad = run(tune_command(out, "--tune-only " + extra));
    EXPECT_EQ(bad.exit_code, 2) << extra;
    EXPECT_NE(bad.err.find(pointer), std::string::npos) << extra << ": " << bad.err;
  };
  rejected("--set /tune/lambda_min=1 --set /tune/lambda_max=0.5", "/tune/lambda_max");
  rejected("--set /tune/initial_points=4 --tune-budget 3", "/tune/trials");
  rejected("--set /tune/steps=512", "/tune/steps");
  rejected("--set /tune/gamma=-1", "/tune/gamma");
  rejected("--tune-budget 1", "--tune-budget");
  EXPECT_FALSE(fs::exists(out)) << "a rejected tuning leaves nothing behind";

  EXPECT_EQ(run("cpo-train --config " + kCpoConfig + " --tune-only").exit_code, 2);  // needs --tune-lambda
  EXPECT_EQ(run("cpo-train --resume " + out.string() + " --tune-lambda").exit_code, 2);
  fs::remove_all(out.parent_path());
}

}  // namespace
