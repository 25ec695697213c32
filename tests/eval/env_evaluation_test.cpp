// The evaluation of an env's own policies and the CFS measurements of cpo-eval --env and
// cpo-cfs (lib/eval/env_evaluation, lib/eval/cfs_measurement), on the crossing world (a
// ground-truth SCM and a reference controller) and the line world (neither; two conditions).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "../core/input_error.hpp"
#include "../core/temp_dir.hpp"
#include "../explain/crossing_world.hpp"
#include "../rl/line_world.hpp"
#include "core/error.hpp"
#include "eval/cfs_measurement.hpp"
#include "eval/env_evaluation.hpp"
#include "rl/training_run.hpp"

namespace cpo::eval {
namespace {

void register_test_envs() {
  rl::testing::register_line_world();
  explain::testing::register_crossing_world();
}

using test::input_error_of;

EnvEvaluationOptions crossing(EnvPolicy policy, int episodes) {
  EnvEvaluationOptions options;
  options.env = "crossing_world";
  options.policy = policy;
  options.eval.episodes = episodes;
  return options;
}

TEST(EnvPolicy, NamesRoundTripAndOthersAreRefused) {
  ASSERT_EQ(env_policy_names().size(), 3u);
  for (const std::string& name : env_policy_names()) EXPECT_EQ(to_string(parse_env_policy(name)), name);
  EXPECT_EQ(parse_env_policy("reference_observed"), EnvPolicy::reference_observed);
  const InputError error = input_error_of([] { parse_env_policy("greedy"); });
  EXPECT_EQ(error.location(), "--policy");
  EXPECT_NE(error.expected().find("greedy"), std::string::npos);
}

TEST(EnvInCondition, NamesTheFlagOfWhatIsUnknown) {
  register_test_envs();
  EXPECT_EQ(make_env_in_condition("line_world", "")->condition(), "default");
  EXPECT_EQ(make_env_in_condition("line_world", "slippery")->condition(), "slippery");
  const InputError env = input_error_of([] { make_env_in_condition("no_such_world", ""); });
  EXPECT_EQ(env.file(), "<command line>");
  EXPECT_EQ(env.location(), "--env");
  EXPECT_NE(env.expected().find("line_world"), std::string::npos) << env.expected();  // the known envs
  const InputError condition = input_error_of([] { make_env_in_condition("line_world", "icy"); });
  EXPECT_EQ(condition.location(), "--condition");
  EXPECT_NE(condition.expected().find("slippery"), std::string::npos) << condition.expected();
}

TEST(EnvPolicyAgent, ViewsExistWhereTheEnvHasAnScm) {
  register_test_envs();
  const auto world = make_env_in_condition("crossing_world", "");
  const EnvPolicyAgent reference = make_env_policy_agent(*world, EnvPolicy::reference, kDefaultSeed);
  ASSERT_TRUE(reference.view.has_value());
  EXPECT_EQ(reference.label, "causal:reference");
  EXPECT_FALSE(reference.view->reads_observation);  // the SCM's controller reads the true state
  const EnvPolicyAgent random = make_env_policy_agent(*world, EnvPolicy::random, kDefaultSeed);
  ASSERT_TRUE(random.view.has_value());
  EXPECT_EQ(random.view->outputs, (std::vector<std::string>{"accel"}));

  const auto line = make_env_in_condition("line_world", "");
  EXPECT_FALSE(make_env_policy_agent(*line, EnvPolicy::random, kDefaultSeed).view.has_value());
  EXPECT_EQ(input_error_of([&] { make_env_policy_agent(*line, EnvPolicy::reference, 1); }).file(), "--policy");
  EXPECT_EQ(input_error_of([&] { make_env_policy_agent(*line, EnvPolicy::reference_observed, 1); }).location(),
            "reference_observed");
}

TEST(EvaluateEnvPolicy, DefaultsComeFromTheOptionStructs) {
  const EnvEvaluationOptions options;
  EXPECT_EQ(options.eval.episodes, EvalOptions{}.episodes);
  EXPECT_EQ(options.eval.seed, kDefaultSeed);
  EXPECT_EQ(options.eval.gamma, EvalOptions{}.gamma);
  EXPECT_EQ(options.cfs_episodes, explain::CfsRunOptions{}.episodes);
  EXPECT_EQ(explain::CfsRunOptions{}.seed, kDefaultSeed);
}

TEST(EvaluateEnvPolicy, ReferenceIsEvaluatedAndScoresOne) {
  register_test_envs();
  const EnvEvaluation result = evaluate_env_policy(crossing(EnvPolicy::reference, 8));
  EXPECT_EQ(result.document.at("env"), "crossing_world");
  EXPECT_EQ(result.document.at("condition"), "default");
  EXPECT_EQ(result.document.at("episodes"), 8);
  EXPECT_EQ(result.document.at("policy"), "reference");
  EXPECT_EQ(result.document.at("seed"), kDefaultSeed);
  ASSERT_TRUE(result.cfs.has_value());
  EXPECT_NEAR(*result.cfs, 1.0, 1e-9);
  EXPECT_EQ(result.document.at("cfs"), *result.cfs);
  // CFS over the first kCfsEpisodes of the 8: 20 steps each, every 5th state explained.
  EXPECT_EQ(result.document.at("cfs_states"), explain::kCfsEpisodes * 4);

  // The same episodes as the episode runner's with the reference agent, seed and γ.
  explain::testing::CrossingWorld world;
  ReferenceAgent agent(world);
  EvalOptions eval;
  eval.episodes = 8;
  const EvalReport direct = evaluate(world, agent, eval);
  EXPECT_EQ(result.report.returns.mean, direct.returns.mean);
  EXPECT_EQ(result.report.discounted_returns.mean, direct.discounted_returns.mean);
}

TEST(EvaluateEnvPolicy, CfsEpisodesAreAtMostTheEpisodes) {
  register_test_envs();
  const EnvEvaluation result = evaluate_env_policy(crossing(EnvPolicy::reference, 2));
  EXPECT_EQ(result.document.at("cfs_states"), 2 * 4);
}

TEST(EvaluateEnvPolicy, RandomPolicyDrawsFromTheSeedAndScoresZero) {
  register_test_envs();
  EnvEvaluationOptions options = crossing(EnvPolicy::random, 6);
  const EnvEvaluation first = evaluate_env_policy(options);
  const EnvEvaluation again = evaluate_env_policy(options);
  options.eval.seed = 12;
  const EnvEvaluation other = evaluate_env_policy(options);
  EXPECT_EQ(first.report.returns.mean, again.report.returns.mean);
  EXPECT_NE(first.report.returns.mean, other.report.returns.mean);
  EXPECT_EQ(other.document.at("seed"), 12);
  ASSERT_TRUE(first.cfs.has_value());
  EXPECT_NEAR(*first.cfs, 0.0, 1e-12);  // a constant view: no causal effects at all
}

TEST(EvaluateEnvPolicy, NoCfsWithoutAnScm) {
  register_test_envs();
  EnvEvaluationOptions options;
  options.env = "line_world";
  options.condition = "slippery";
  options.policy = EnvPolicy::random;
  options.eval.episodes = 3;
  const EnvEvaluation result = evaluate_env_policy(options);
  EXPECT_FALSE(result.cfs.has_value());
  EXPECT_FALSE(result.document.contains("cfs"));
  EXPECT_EQ(result.document.at("condition"), "slippery");
  EXPECT_EQ(result.document.at("policy"), "random");
}

TEST(MeasureEnvPolicyCfs, ReferenceScoresOneWithBothMatrices) {
  register_test_envs();
  explain::CfsRunOptions options;
  options.episodes = 2;
  const CfsMeasurement measured = measure_env_policy_cfs("crossing_world", "", EnvPolicy::reference, options);
  EXPECT_NEAR(measured.report.cfs.cfs, 1.0, 1e-9);
  EXPECT_EQ(measured.env, "crossing_world");
  EXPECT_EQ(measured.condition, "default");
  EXPECT_EQ(measured.policy, "reference");
  EXPECT_EQ(measured.label, "causal:reference");
  EXPECT_EQ(measured.report.states, 2 * 4);
  const json& document = measured.document;
  EXPECT_EQ(document.at("cfs"), measured.report.cfs.cfs);
  EXPECT_EQ(document.at("episodes"), 2);
  EXPECT_EQ(document.at("states"), 8);
  EXPECT_EQ(document.at("policy"), "reference");
  EXPECT_EQ(document.at("policy_matrix").at("source"), "causal:reference");
  EXPECT_EQ(document.at("truth_matrix").at("outputs"), json::array({"accel"}));
  EXPECT_TRUE(document.contains("contributions"));
  EXPECT_TRUE(document.contains("mean_return"));
}

TEST(MeasureEnvPolicyCfs, AnEnvWithoutAnScmIsRefusedBeforeItsAgent) {
  register_test_envs();
  for (const EnvPolicy policy : {EnvPolicy::reference, EnvPolicy::random}) {
    const InputError error = input_error_of([&] { measure_env_policy_cfs("line_world", "", policy, {}); });
    EXPECT_EQ(error.file(), "<env line_world>") << to_string(policy);
    EXPECT_NE(error.expected().find("ground-truth SCM"), std::string::npos) << error.expected();
  }
}

TEST(MeasureRunCfs, ScoresTheTrainedPolicyOnItsEnv) {
  register_test_envs();
  const test::TempDir dir;
  const std::filesystem::path run_dir = dir.path() / "run";
  const json user = {{"env", {{"name", "crossing_world"}}},
                     {"train", {{"total_steps", 2 * 32}, {"num_envs", 2}, {"seed", 3}}},
                     {"ppo", {{"num_steps", 32}, {"num_minibatches", 2}, {"update_epochs", 1}}},
                     {"policy", {{"hidden", {8}}}}};
  rl::start_training(rl::ppo_experiment_schema().resolve(user, "test.json"), "test.json", run_dir, {});
  const RunDir run = open_run_dir(run_dir);
  explain::CfsRunOptions options;
  options.episodes = 2;
  const CfsMeasurement measured = measure_run_cfs(run, "", options);
  EXPECT_EQ(measured.policy, run_dir.string());
  EXPECT_EQ(measured.label, "causal:" + run_dir.string());
  EXPECT_EQ(measured.env, "crossing_world");
  EXPECT_EQ(measured.report.states, 2 * 4);
  EXPECT_TRUE(std::isfinite(measured.report.cfs.cfs));
  EXPECT_LE(measured.report.cfs.cfs, 1.0);
  EXPECT_EQ(measured.document.at("policy_matrix").at("source"), measured.label);
  EXPECT_EQ(measured.document.at("truth_matrix").at("source"), "causal:reference");
  // The policy acts with its mode: the same options give the same score.
  EXPECT_EQ(measure_run_cfs(run, "", options).report.cfs.cfs, measured.report.cfs.cfs);
  EXPECT_EQ(input_error_of([&] { measure_run_cfs(run, "icy", options); }).location(), "--condition");
}

}  // namespace
}  // namespace cpo::eval
