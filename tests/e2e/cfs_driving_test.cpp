#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <unistd.h>
#include <memory>
#include <string>

#include "core/json.hpp"
#include "run_binary.hpp"
#include "eval/episodes.hpp"
#include "explain/attribution.hpp"
#include "explain/explainer.hpp"
#include "scm/scm.hpp"
#include "rl/env.hpp"

namespace {

using cpo::json;

using Result = cpo::e2e::BinaryRun;
constexpr auto& run = cpo::e2e::run_binary;

TEST(CfsDriving, ReferenceControllerScoresOne) {
  const Result r = run("cpo-cfs --env driving --policy reference --episodes 1 --stride 20 --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const json result = json::parse(r.out);
  EXPECT_NEAR(result["cfs"].get<double>(), 1.0, 1e-9);
  EXPECT_GT(result["states"].get<int>(), 3);
  EXPECT_EQ(result["env"], "driving");
  EXPECT_EQ(result["truth_matrix"]["outputs"], (json{"steer", "accel"}));
}

TEST(CfsDriving, OraclePerceptionIsTheReferenceOnWhatItCanObserve) {
  // The reference controller on its inputs as estimated from the observation alone: it still
  // drives (most episodes succeed) but differs from the true-state reference where the
  // observation misleads (noise, undetected pedestrians), so 0.7 < CFS < 1.
  const Result r = run("cpo-eval --env driving --policy reference_observed --episodes 10 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json result = json::parse(r.out);
  EXPECT_GE(result["success_rate"].get<double>(), 0.8);
  EXPECT_GT(result["cfs"].get<double>(), 0.7);
  EXPECT_LT(result["cfs"].get<double>(), 1.0 - 1e-6);
  EXPECT_EQ(result["policy"], "reference_observed");
  EXPECT_EQ(result["seed"], 1);  // cpo::kDefaultSeed, as in every app

  // cpo-cfs scores the same policy, over its own (5) episodes.
  const Result cfs = run("cpo-cfs --env driving --policy reference_observed --json");
  ASSERT_EQ(cfs.exit_code, 0) << cfs.err;
  const json scored = json::parse(cfs.out);
  EXPECT_EQ(scored["policy"], "reference_observed");
  EXPECT_EQ(scored["policy_matrix"]["source"], "causal:reference_observed");
  EXPECT_GT(scored["cfs"].get<double>(), 0.7);
  EXPECT_LT(scored["cfs"].get<double>(), 1.0 - 1e-6);
}

TEST(CfsDriving, RandomPolicyScoresZero) {
  const Result r = run("cpo-cfs --env driving --policy random --episodes 1 --stride 20 --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  // A uniform random policy's action distribution ignores the state: E_policy = 0, CFS = 0.
  EXPECT_NEAR(json::parse(r.out)["cfs"].get<double>(), 0.0, 1e-12);
}

TEST(CfsDriving, FogOnlyPolicyScoresLow) {
  std::unique_ptr<cpo::rl::Env> env = cpo::rl::make_env("driving");
  const cpo::rl::EnvSpec& spec = env->spec();
  Eigen::Index visibility = -1;
  for (std::size_t k = 0; k < spec.observation.size(); ++k)
    if (spec.observation[k].scm_variable == "fog_density" || spec.observation[k].name == "visibility_reading")
      visibility = static_cast<Eigen::Index>(k);
  ASSERT_GE(visibility, 0);
  // Brakes harder the lower the visibility reading: reads only what fog causes.
  const cpo::explain::ExplainPolicy fog = cpo::explain::observation_policy(
      [visibility](const Eigen::VectorXd& obs) {
        Eigen::VectorXd action(2);
        action << 0.0, std::clamp(obs(visibility) / 30.0 - 1.0, -1.0, 1.0);
        return action;
      },
      {"steer", "accel"});
  cpo::explain::CfsRunOptions options;
  options.episodes = 1;
  options.state_stride = 20;
  cpo::eval::ReferenceAgent reference(*env);
  const cpo::explain::CfsReport report = cpo::explain::measure_cfs(*env, fog, reference, options, "causal:fog");
  EXPECT_LT(report.cfs.cfs, 0.3);
}

TEST(CfsDriving, ExplainsABrakingDecisionOfTheReferenceController) {
  std::unique_ptr<cpo::rl::Env> env = cpo::rl::make_env("driving");
  const cpo::scm::Scm scm = cpo::explain::ground_truth_scm(*env);
  const cpo::explain::ExplainPolicy reference = cpo::explain::scm_controller_policy(scm, env->spec());
  cpo::explain::CausalExplainer explainer(scm, env->spec(), cpo::explain::default_explainer_options(env->spec()));
  cpo::Rng rng(1);
  bool found = false;
  for (std::uint64_t seed = 1; seed <= 20 && !found; ++seed) {
    env->reset(seed);
    for (int t = 0; t < env->spec().max_episode_steps && !found; ++t) {
      const Eigen::VectorXd action = *env->reference_action();
      if (action(1) < -0.2) {
        const cpo::explain::Explanation e = explainer.explain(*env, env->scm_values(), reference, rng);
        EXPECT_EQ(e.outputs[static_cast<std::size_t>(e.explained_output)], "accel");
        EXPECT_NEAR(e.action(1), action(1), 1e-12);
        EXPECT_NEAR(e.beta.col(1).sum(), 1.0, 1e-12);
        EXPECT_EQ(e.counterfactual.quantity, "braking probability");
        EXPECT_EQ(e.counterfactual.before, 1.0);
        EXPECT_EQ(e.decisions[1], "braking");
        EXPECT_NE(e.sentence.find("; braking driven by "), std::string::npos) << e.sentence;
        found = true;
      }
      const cpo::rl::Step step = env->step(action);
      if (step.terminated || step.truncated) break;
    }
  }
  EXPECT_TRUE(found) << "no braking decision in 20 reference episodes";
}

TEST(CfsDriving, ScoresATrainedRun) {
  const std::filesystem::path run_dir =
      std::filesystem::temp_directory_path() / ("cpo_e2e_cfs_" + std::to_string(::getpid())) / "ppo";
  std::filesystem::remove_all(run_dir);
  ASSERT_EQ(run("cpo-train --config " + std::string(CPO_SOURCE_DIR) +
                "/configs/driving_ppo.json --set /train/total_steps=2048 --set /ppo/num_steps=256 --log-level warn --out " + run_dir.string())
                .exit_code,
            0);
  const Result r = run("cpo-cfs --run " + run_dir.string() + " --episodes 1 --stride 10 --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const json result = json::parse(r.out);
  EXPECT_LT(result["cfs"].get<double>(), 0.999);  // an untrained-ish policy is not the reference
  EXPECT_GT(result["states"].get<int>(), 0);
  const cpo::explain::AttributionMatrix policy =
      cpo::explain::attribution_from_json(result["policy_matrix"], "policy_matrix");
  EXPECT_NEAR(policy.values.col(1).sum(), 1.0, 1e-9);
  std::filesystem::remove_all(run_dir.parent_path());
}

TEST(CfsDriving, MatrixModeScoresTwoFilesAndRejectsBadOnes) {
  const std::string data = std::string(CPO_TEST_DATA_DIR) + "/explain/";
  const Result r = run("cpo-cfs --matrix " + data + "policy_matrix.json --truth " + data + "truth_matrix.json --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const json result = json::parse(r.out);
  EXPECT_NEAR(result["cfs"].get<double>(), 1.0 - std::sqrt(0.5 / 1.5), 1e-12);
  EXPECT_EQ(result["contributions"].size(), 2u);
  EXPECT_EQ(run("cpo-cfs --matrix " + data + "bad_matrix.json --truth " + data + "truth_matrix.json").exit_code, 2);
  EXPECT_EQ(run("cpo-cfs --env driving").exit_code, 2);
  EXPECT_EQ(run("cpo-cfs --env no_such_env --policy reference").exit_code, 2);
}

}  // namespace
