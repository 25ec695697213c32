/// End-to-end tests of cpo-train and cpo-eval, run as a user would run them.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "core/fs.hpp"
#include "core/json.hpp"
#include "run_binary.hpp"
#include "core/run_dir.hpp"
#include "nn/archive.hpp"

namespace {

namespace fs = std::filesystem;

using Result = cpo::e2e::BinaryRun;

fs::path scratch(const std::string& name) {
  return cpo::e2e::scratch_path("ppo", name);
}

/// Runs build/bin/<app> with `args` (already shell-quoted where needed).
Result run(const std::string& app, const std::string& args) { return cpo::e2e::run_binary(app + " " + args); }

const std::string kCartpole = std::string(CPO_SOURCE_DIR) + "/configs/cartpole_ppo.json";

/// A small CartPole run: 8 iterations of 8 envs x 32 steps.
std::string short_cartpole(const fs::path& out, const std::string& extra = "") {
  return "--config " + kCartpole + " --set /train/total_steps=2048 --set /train/checkpoint_every=1024 --out " +
         out.string() + " " + extra;
}

/// The metrics table with its one wall-clock column (charts/sps) blanked.
cpo::MetricsTable metrics_without_timing(const fs::path& csv) {
  cpo::MetricsTable table = cpo::read_metrics(csv);
  for (std::size_t c = 0; c < table.columns.size(); ++c) {
    if (table.columns[c] != "charts/sps") continue;
    for (auto& row : table.rows) row[c] = 0.0;
  }
  return table;
}

void expect_same_table(const cpo::MetricsTable& a, const cpo::MetricsTable& b) {
  ASSERT_EQ(a.columns, b.columns);
  ASSERT_EQ(a.rows.size(), b.rows.size());
  for (std::size_t r = 0; r < a.rows.size(); ++r) {
    for (std::size_t c = 0; c < a.columns.size(); ++c) {
      if (std::isnan(a.rows[r][c])) {
        EXPECT_TRUE(std::isnan(b.rows[r][c])) << a.columns[c];
      } else {
        EXPECT_EQ(a.rows[r][c], b.rows[r][c]) << "row " << r << " " << a.columns[c];
      }
    }
  }
}

TEST(PpoApps, HelpExitsZeroAndExplainsTheOptions) {
  const Result train = run("cpo-train", "--help");
  EXPECT_EQ(train.exit_code, 0);
  for (const char* option : {"--config", "--out", "--seed", "--threads", "--set", "--resume", "--json"}) {
    EXPECT_NE(train.out.find(option), std::string::npos) << option;
  }
  const Result eval = run("cpo-eval", "--help");
  EXPECT_EQ(eval.exit_code, 0);
  for (const char* option : {"--run", "--episodes", "--condition", "--deterministic", "--json", "--env", "--policy"}) {
    EXPECT_NE(eval.out.find(option), std::string::npos) << option;
  }
  EXPECT_NE(eval.out.find("--shift is an alias"), std::string::npos) << eval.out;
  EXPECT_NE(eval.out.find("with --env 1"), std::string::npos) << eval.out;  // the default seed
  EXPECT_NE(eval.out.find("cartpole"), std::string::npos);  // the registered envs are listed
}

TEST(PpoApps, ConfigDocsMatchDocsConfigMd) {
  const Result docs = run("cpo-train", "--config-docs");
  ASSERT_EQ(docs.exit_code, 0);
  EXPECT_EQ(docs.out, cpo::read_file(fs::path(CPO_SOURCE_DIR) / "docs" / "config.md"))
      << "docs/config.md is stale: regenerate it with build/bin/cpo-train --config-docs > docs/config.md";
}

TEST(PpoApps, BadConfigsExitTwoNamingTheFileAndPointer) {
  const fs::path dir = fs::path(CPO_TEST_DATA_DIR) / "configs" / "bad";
  const cpo::json expected = cpo::read_json_file(dir / "expected.json");
  ASSERT_GE(expected.size(), 5u);
  for (const auto& [file, pointer] : expected.items()) {
    const fs::path config = dir / file;
    const Result result = run("cpo-train", "--config " + config.string() + " --out " + scratch("bad").string());
    EXPECT_EQ(result.exit_code, 2) << file << ": " << result.err;
    EXPECT_NE(result.err.find(config.string()), std::string::npos) << file << ": " << result.err;
    EXPECT_NE(result.err.find(pointer.get<std::string>()), std::string::npos) << file << ": " << result.err;
    EXPECT_FALSE(fs::exists(scratch("bad") / "config.json")) << file << ": a run directory was created";
  }
}

TEST(PpoApps, BadCommandLinesExitTwo) {
  const Result missing = run("cpo-eval", "--run /nonexistent/cpo_run --json");
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.err.find("/nonexistent/cpo_run"), std::string::npos) << missing.err;

  const Result no_reference = run("cpo-eval", "--env cartpole --policy reference");
  EXPECT_EQ(no_reference.exit_code, 2);
  EXPECT_NE(no_reference.err.find("reference controller"), std::string::npos) << no_reference.err;

  const Result unknown_env = run("cpo-eval", "--env cartpol --policy random");
  EXPECT_EQ(unknown_env.exit_code, 2);
  EXPECT_NE(unknown_env.err.find("pendulum"), std::string::npos) << unknown_env.err;  // lists known envs

  const Result bad_set = run("cpo-train", "--config " + kCartpole + " --set /ppo/gamma=2 --out " + scratch("x").string());
  EXPECT_EQ(bad_set.exit_code, 2);
  EXPECT_NE(bad_set.err.find("/ppo/gamma"), std::string::npos) << bad_set.err;
}

TEST(PpoApps, RandomPolicyEvalReportsEveryKey) {
  const Result random = run("cpo-eval", "--env cartpole --policy random --episodes 50 --seed 3 --json");
  ASSERT_EQ(random.exit_code, 0) << random.err;
  const cpo::json report = cpo::json::parse(random.out);
  for (const char* key : {"env", "condition", "episodes", "return", "success_rate", "collision_rate", "cost_rate",
                          "latency_ms"}) {
    EXPECT_TRUE(report.contains(key)) << key;
  }
  EXPECT_EQ(report["episodes"], 50);
  EXPECT_EQ(report["condition"], "default");
  // A uniform random policy balances CartPole for ~22 steps on average.
  EXPECT_GT(report["return"]["mean"].get<double>(), 12.0);
  EXPECT_LT(report["return"]["mean"].get<double>(), 40.0);
  EXPECT_LT(report["return"]["ci95"][0].get<double>(), report["return"]["mean"].get<double>());
  EXPECT_GE(report["latency_ms"]["p99"].get<double>(), report["latency_ms"]["p50"].get<double>());
}

TEST(PpoApps, ShortCartPoleTrainingClearlyBeatsRandom) {
  const fs::path out = scratch("learn");
  const Result train = run("cpo-train", "--config " + kCartpole + " --set /train/total_steps=50000 --out " +
                                            out.string() + " --threads 1 --json");
  ASSERT_EQ(train.exit_code, 0) << train.err;
  const cpo::json result = cpo::json::parse(train.out);
  EXPECT_TRUE(result["completed"].get<bool>());
  EXPECT_EQ(result["global_step"], 49920);  // whole iterations of 8 x 32
  for (const char* file : {"config.json", "checkpoint.bin", "checkpoint.json", "metrics.csv"}) {
    EXPECT_TRUE(fs::exists(out / file)) << file;
  }
  const cpo::json header = cpo::read_json_file(out / "checkpoint.json");
  EXPECT_EQ(header["format_version"], 2);
  EXPECT_EQ(header["spec"]["action_count"], 2);
  EXPECT_EQ(header["spec"]["observation"].size(), 4u);
  const cpo::MetricsTable metrics = cpo::read_metrics(out / "metrics.csv");
  for (const char* column : {"charts/episodic_return", "charts/sps", "losses/approx_kl", "losses/clipfrac",
                             "losses/value_loss", "losses/policy_loss", "losses/entropy", "charts/learning_rate"}) {
    EXPECT_NE(std::find(metrics.columns.begin(), metrics.columns.end(), column), metrics.columns.end()) << column;
  }

  const Result eval = run("cpo-eval", "--run " + out.string() + " --episodes 20 --json");
  ASSERT_EQ(eval.exit_code, 0) << eval.err;
  const cpo::json report = cpo::json::parse(eval.out);
  EXPECT_GT(report["return"]["mean"].get<double>(), 100.0) << "random is ~22";
  EXPECT_TRUE(fs::exists(out / "eval.json"));
  EXPECT_EQ(cpo::read_json_file(out / "eval.json")["return"], report["return"]);

  const Result shifted = run("cpo-eval", "--run " + out.string() + " --episodes 5 --condition long_pole --json");
  ASSERT_EQ(shifted.exit_code, 0) << shifted.err;
  EXPECT_EQ(cpo::json::parse(shifted.out)["condition"], "long_pole");
  // --shift, the old name, is an alias of --condition.
  const Result alias = run("cpo-eval", "--run " + out.string() + " --episodes 5 --shift long_pole --json");
  ASSERT_EQ(alias.exit_code, 0) << alias.err;
  EXPECT_EQ(cpo::json::parse(alias.out)["condition"], "long_pole");
  EXPECT_EQ(cpo::json::parse(alias.out)["return"], cpo::json::parse(shifted.out)["return"]);  // the same episodes
  const Result unknown_condition = run("cpo-eval", "--run " + out.string() + " --condition icy");
  EXPECT_EQ(unknown_condition.exit_code, 2);
  EXPECT_NE(unknown_condition.err.find("--condition"), std::string::npos) << unknown_condition.err;
  EXPECT_NE(unknown_condition.err.find("long_pole"), std::string::npos) << unknown_condition.err;

  // A checkpoint whose action spec differs from the env's is refused, naming the field (the header
  // that counts is the one inside checkpoint.bin; checkpoint.json is a copy for reading).
  const fs::path tampered = scratch("tampered");
  fs::copy(out, tampered, fs::copy_options::recursive);
  cpo::nn::TensorArchive archive = cpo::nn::load_archive(tampered / "checkpoint.bin");
  archive.meta["header"]["spec"]["action_count"] = 3;
  cpo::nn::save_archive(tampered / "checkpoint.bin", archive);
  const Result mismatch = run("cpo-eval", "--run " + tampered.string());
  EXPECT_EQ(mismatch.exit_code, 2);
  EXPECT_NE(mismatch.err.find("/spec/action_count"), std::string::npos) << mismatch.err;
}

TEST(PpoApps, SameSeedGivesIdenticalMetrics) {
  const fs::path a = scratch("determinism-a"), b = scratch("determinism-b");
  ASSERT_EQ(run("cpo-train", short_cartpole(a, "--seed 4")).exit_code, 0);
  ASSERT_EQ(run("cpo-train", short_cartpole(b, "--seed 4 --threads 2")).exit_code, 0);
  expect_same_table(metrics_without_timing(a / "metrics.csv"), metrics_without_timing(b / "metrics.csv"));
  EXPECT_EQ(cpo::read_file(a / "checkpoint.bin"), cpo::read_file(b / "checkpoint.bin"));
  const fs::path c = scratch("determinism-c");
  ASSERT_EQ(run("cpo-train", short_cartpole(c, "--seed 5")).exit_code, 0);
  EXPECT_NE(cpo::read_file(a / "checkpoint.bin"), cpo::read_file(c / "checkpoint.bin"));
}

TEST(PpoApps, ResumeAfterAnInterruptionEndsIdentically) {
  const fs::path whole = scratch("resume-whole"), split = scratch("resume-split");
  ASSERT_EQ(run("cpo-train", short_cartpole(whole)).exit_code, 0);
  const Result first = run("cpo-train", short_cartpole(split, "--stop-after 1024 --json"));
  ASSERT_EQ(first.exit_code, 0) << first.err;
  EXPECT_FALSE(cpo::json::parse(first.out)["completed"].get<bool>());
  // A killed run may leave rows after its checkpoint; resume must drop and recompute them.
  {
    std::ofstream torn(split / "metrics.csv", std::ios::app);
    torn << "1280,1,2,3";
  }
  const Result resumed = run("cpo-train", "--resume " + split.string() + " --json");
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_TRUE(cpo::json::parse(resumed.out)["completed"].get<bool>());
  expect_same_table(metrics_without_timing(whole / "metrics.csv"), metrics_without_timing(split / "metrics.csv"));
  EXPECT_EQ(cpo::read_file(whole / "checkpoint.bin"), cpo::read_file(split / "checkpoint.bin"));

  const Result overrides = run("cpo-train", "--resume " + split.string() + " --set /ppo/gamma=0.5");
  EXPECT_EQ(overrides.exit_code, 2);
}

}  // namespace

namespace {

const std::string kPendulumTd3 = std::string(CPO_SOURCE_DIR) + "/configs/pendulum_td3.json";

/// A small TD3 run on Pendulum: 3,000 steps, learning from step 1,000, 32-unit networks.
std::string short_td3(const fs::path& out, const std::string& extra = "") {
  return "--config " + kPendulumTd3 +
         " --set /train/total_steps=3000 --set /td3/learning_starts=1000 --set /train/checkpoint_every=1000"
         " --set '/policy/hidden=[32,32]' --out " + out.string() + " " + extra;
}

TEST(Td3Apps, ATd3RunResumesIdenticallyAndEvaluatesLikeAPpoRun) {
  const fs::path whole = scratch("td3-whole"), split = scratch("td3-split");
  const Result trained = run("cpo-train", short_td3(whole, "--json"));
  ASSERT_EQ(trained.exit_code, 0) << trained.err;
  EXPECT_EQ(cpo::json::parse(trained.out)["global_step"], 3000);
  const cpo::json header = cpo::read_json_file(whole / "checkpoint.json");
  EXPECT_EQ(header["algo"], "td3");
  EXPECT_EQ(header["reward_terms"], cpo::json::array({"reward"}));
  const cpo::MetricsTable metrics = cpo::read_metrics(whole / "metrics.csv");
  for (const char* column : {"charts/episodic_return", "losses/qf1_loss", "losses/qf1_values", "losses/actor_loss",
                             "charts/sps"}) {
    EXPECT_NE(std::find(metrics.columns.begin(), metrics.columns.end(), column), metrics.columns.end()) << column;
  }

  ASSERT_EQ(run("cpo-train", short_td3(split, "--stop-after 2000")).exit_code, 0);
  const Result resumed = run("cpo-train", "--resume " + split.string() + " --json");
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  expect_same_table(metrics_without_timing(whole / "metrics.csv"), metrics_without_timing(split / "metrics.csv"));
  EXPECT_EQ(cpo::read_file(whole / "checkpoint.bin"), cpo::read_file(split / "checkpoint.bin"));

  for (const char* mode : {"--deterministic", "--stochastic"}) {
    const Result eval = run("cpo-eval", "--run " + whole.string() + " --episodes 3 " + mode + " --json");
    ASSERT_EQ(eval.exit_code, 0) << eval.err;
    const cpo::json report = cpo::json::parse(eval.out);
    EXPECT_EQ(report["env"], "pendulum");
    EXPECT_TRUE(std::isfinite(report["return"]["mean"].get<double>()));
  }
}

TEST(Td3Apps, LambdaTuningOfATd3ConfigIsRefused) {
  const Result tuned = run("cpo-train", "--config " + kPendulumTd3 + " --tune-lambda --out " + scratch("td3-tune").string());
  EXPECT_EQ(tuned.exit_code, 2);
  EXPECT_NE(tuned.err.find("/algo"), std::string::npos) << tuned.err;
}

TEST(Td3Apps, ADacRunOnDrivingIsEvaluatedAndScoredLikeAnyPolicy) {
  const fs::path out = scratch("dac-driving");
  const Result trained = run("cpo-train", "--config " + std::string(CPO_SOURCE_DIR) +
                                              "/configs/driving_dac.json --set /train/total_steps=2000"
                                              " --set /td3/learning_starts=1000 --set '/policy/hidden=[16]' --out " +
                                              out.string());
  ASSERT_EQ(trained.exit_code, 0) << trained.err;
  const cpo::json header = cpo::read_json_file(out / "checkpoint.json");
  EXPECT_EQ(header["algo"], "dac");
  ASSERT_EQ(header["critic_inputs"].size(), 5u);
  EXPECT_EQ(header["critic_inputs"][2]["action"], cpo::json::array({"steer"}));  // steer_effort
  const Result eval = run("cpo-eval", "--run " + out.string() + " --episodes 2 --json");
  ASSERT_EQ(eval.exit_code, 0) << eval.err;
  const cpo::json report = cpo::json::parse(eval.out);
  EXPECT_TRUE(report.contains("cfs"));
  EXPECT_TRUE(report.contains("attribution"));
  // No explanations of its own: a post-hoc explainer scores it through the same option as PPO's.
  const Result shap = run("cpo-cfs", "--run " + out.string() + " --explainer shap --episodes 1 --json");
  ASSERT_EQ(shap.exit_code, 0) << shap.err;
  EXPECT_TRUE(cpo::json::parse(shap.out).contains("cfs")) << shap.out;
}

}  // namespace
