/// DAC on the driving tier: the reward as named terms (they sum to the reward, bit for bit) and
/// the critics' masks, checked against the ground-truth graph walked here independently.
#include <gtest/gtest.h>

#include <map>
#include <set>

#include "../../rl/metrics_rows.hpp"
#include "../../rl/td3_checks.hpp"
#include "episodes.hpp"
#include "nn/archive.hpp"
#include "rl/td3.hpp"
#include "scm/scm.hpp"

namespace cpo::envs::driving {
namespace {

/// The nodes and their ancestors in the spec's edge list, by repeated expansion, without
/// crossing into an action variable (the critic is given the action: do(A)).
std::set<std::string> graph_ancestors(const nlohmann::json& spec, const std::vector<std::string>& nodes) {
  std::set<std::string> actions;
  for (const auto& variable : spec["variables"])
    if (variable["role"] == "action") actions.insert(variable["name"].get<std::string>());
  std::set<std::string> found(nodes.begin(), nodes.end());
  for (bool grew = true; grew;) {
    grew = false;
    for (const auto& edge : spec["edges"]) {
      const std::string from = edge[0], to = edge[1];
      if (found.contains(to) && !actions.contains(to) && found.insert(from).second) grew = true;
    }
  }
  return found;
}

TEST(DrivingRewardTerms, AreNamedAndSumToTheRewardBitForBit) {
  DrivingEnv env;
  std::vector<std::string> names;
  for (const rl::RewardTerm& term : env.spec().reward_terms) names.push_back(term.name);
  EXPECT_EQ(names, (std::vector<std::string>{"progress", "accel_effort", "steer_effort", "lane_error", "collision"}));
  auto policy = testing::random_policy(4);
  int collisions = 0;
  for (std::uint64_t seed = 0; seed < 6; ++seed) {
    env.reset(seed);
    for (;;) {
      const rl::Step step = env.step(policy(env));
      ASSERT_EQ(step.reward_terms.size(), 5);
      double sum = 0.0;
      for (Eigen::Index k = 0; k < 4; ++k) sum += step.reward_terms(k);
      if (step.cost > 0.0) sum += step.reward_terms(4);
      EXPECT_EQ(sum, step.reward);  // exactly: the env's reward is this sum
      EXPECT_EQ(step.reward_terms(4), step.cost > 0.0 ? -10.0 : 0.0);
      EXPECT_GE(step.reward_terms(0), -1.0);
      for (Eigen::Index k = 1; k < 4; ++k) EXPECT_LE(step.reward_terms(k), 0.0);
      collisions += step.cost > 0.0 ? 1 : 0;
      if (step.terminated || step.truncated) break;
    }
  }
  EXPECT_GT(collisions, 0) << "the random policy should crash at least once";
}

TEST(DrivingDacMasks, EachCriticReadsExactlyTheAncestorsOfItsTermInTheGraph) {
  DrivingEnv env;
  const rl::EnvSpec& spec = env.spec();
  const nlohmann::json graph = *env.ground_truth_scm();
  const std::vector<rl::CriticInputs> inputs =
      rl::scm_critic_inputs(spec, scm::load_scm(graph, "driving"), "driving_dac.json", "/dac/scm");
  ASSERT_EQ(inputs.size(), spec.reward_terms.size());
  std::map<std::string, std::set<std::string>> read;  // term -> observation features and actions it reads
  for (std::size_t k = 0; k < inputs.size(); ++k) {
    const rl::RewardTerm& term = spec.reward_terms[k];
    EXPECT_EQ(inputs[k].term, term.name);
    const std::set<std::string> causes = graph_ancestors(graph, term.scm_variables);
    std::vector<Eigen::Index> features, actions;
    for (std::size_t i = 0; i < spec.observation.size(); ++i)
      if (causes.contains(spec.observation[i].scm_variable)) features.push_back(static_cast<Eigen::Index>(i));
    for (std::size_t j = 0; j < spec.action.size(); ++j)
      if (causes.contains(spec.action[j].scm_variable)) actions.push_back(static_cast<Eigen::Index>(j));
    EXPECT_EQ(inputs[k].observation, features) << term.name;
    EXPECT_EQ(inputs[k].action, actions) << term.name;
    for (const Eigen::Index i : inputs[k].observation) read[term.name].insert(spec.observation[static_cast<std::size_t>(i)].name);
    for (const Eigen::Index j : inputs[k].action) read[term.name].insert(spec.action[static_cast<std::size_t>(j)].name);
  }
  // What the graph implies, spelled out: progress = f(speed, accel, friction ← rain); the efforts
  // read their own action only; lane error reads the lane offset and no action; the pedestrian
  // collision risk reads speed, accel, rain and the pedestrian track, never fog or the LiDAR.
  EXPECT_EQ(read["progress"], (std::set<std::string>{"ego_speed", "rain_reading", "accel"}));
  EXPECT_EQ(read["accel_effort"], (std::set<std::string>{"accel"}));
  EXPECT_EQ(read["steer_effort"], (std::set<std::string>{"steer"}));
  EXPECT_EQ(read["lane_error"], (std::set<std::string>{"lane_offset"}));
  EXPECT_EQ(read["collision"], (std::set<std::string>{"ego_speed", "ped_rel_x", "ped_rel_y", "ped_vx", "ped_vy",
                                                      "crosswalk_status", "rain_reading", "accel"}));
}

TEST(DrivingDacMasks, ATermAnExpertGraphLacksIsAnInputErrorNamingIt) {
  DrivingEnv env;
  nlohmann::json graph = *env.ground_truth_scm();
  scm::Scm model = scm::load_scm(graph, "driving");
  std::erase_if(model.variables, [](const scm::Variable& v) { return v.name == "lane_error_sq"; });
  std::erase_if(model.edges, [](const scm::Edge& e) { return e.first == "lane_error_sq" || e.second == "lane_error_sq"; });
  model.mechanisms.clear();
  try {
    rl::scm_critic_inputs(env.spec(), model, "x.json", "/dac/scm");
    FAIL() << "a missing term variable was accepted";
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "/dac/scm");
    EXPECT_NE(error.expected().find("lane_error_sq"), std::string::npos) << error.expected();
  }
}

TEST(DrivingDac, TrainsWithOneTwinCriticPerTermOnItsMaskedInputs) {
  const nlohmann::json user = {{"algo", "dac"},
                               {"env", {{"name", "driving"}}},
                               {"train", {{"total_steps", 400}, {"num_envs", 2}, {"seed", 3}}},
                               {"td3", {{"learning_starts", 200}, {"batch_size", 16}, {"steps_per_iteration", 200},
                                        {"buffer_size", 400}, {"scale_obs", true}}},
                               {"policy", {{"hidden", {8}}, {"activation", "relu"}}}};
  const rl::ExperimentConfig config =
      rl::parse_experiment(rl::ppo_experiment_schema().resolve(user, "dac.json"), "dac.json");
  rl::Td3Trainer trainer(config, nullptr);
  ASSERT_EQ(trainer.networks().critics.size(), 5u);
  EXPECT_EQ(trainer.networks().critics[3][0].input_size(), 1);  // lane_error: lane_offset alone
  EXPECT_EQ(trainer.networks().critics[4][1].input_size(), 8);
  EXPECT_EQ(trainer.replay().rewards.cols(), 5);
  trainer.iterate();
  const MetricsRow row = trainer.iterate();
  EXPECT_EQ(trainer.gradient_steps(), 100);
  bool logged = false;
  for (const auto& [name, value] : row) {
    if (name == "dac/q1/collision") logged = std::isfinite(value);
  }
  EXPECT_TRUE(logged);
  // The actor's gradient is that of −Σ_k Q_k1 over the masked critics (float64 for the check).
  rl::ExperimentConfig exact = config;
  exact.policy.precision = rl::Precision::float64;
  rl::Td3Trainer checked(exact, nullptr);
  checked.iterate();
  EXPECT_LT(rl::testing::actor_gradient_error(checked), 1e-6);
  // The buffer's reward columns are the terms, and the scaled observations are within [-1, 1] or so.
  const rl::ReplayBuffer& replay = trainer.replay();
  EXPECT_LE(replay.rewards.col(1).maxCoeff(), 0.0);
  EXPECT_LE(replay.obs.cwiseAbs().maxCoeff(), 1.5);
}


nlohmann::json counterfactual_user(int total_steps) {
  return {{"algo", "dac"},
          {"env", {{"name", "driving"}}},
          {"train", {{"total_steps", total_steps}, {"num_envs", 2}, {"seed", 4}}},
          {"td3", {{"learning_starts", 200}, {"batch_size", 16}, {"steps_per_iteration", 200},
                   {"buffer_size", 1000}, {"scale_obs", true}}},
          {"dac", {{"counterfactual_rows", 8}}},
          {"policy", {{"hidden", {8}}, {"activation", "relu"}}}};
}

Eigen::Index term_index(const rl::EnvSpec& spec, const std::string& name) {
  for (std::size_t k = 0; k < spec.reward_terms.size(); ++k)
    if (spec.reward_terms[k].name == name) return static_cast<Eigen::Index>(k);
  ADD_FAILURE() << "no reward term " << name;
  return 0;
}

rl::ExperimentConfig parse_dac(const nlohmann::json& user) {
  return rl::parse_experiment(rl::ppo_experiment_schema().resolve(user, "dac.json"), "dac.json");
}

TEST(DrivingDacCounterfactuals, AbductionGivesEachTermItsRewardUnderTheAlternativeAction) {
  rl::Td3Trainer trainer(parse_dac(counterfactual_user(400)), nullptr);
  trainer.iterate();  // 200 random-action steps: the fit's data
  DrivingEnv env;
  rl::CounterfactualTransitions counterfactual(env.spec(), env, scm::load_scm(*env.ground_truth_scm(), "driving"), 9,
                                               "dac.json");
  ASSERT_EQ(trainer.replay().context.cols(), counterfactual.context_size());
  Rng rng(5);
  counterfactual.fit(trainer.replay(), rng);
  ASSERT_TRUE(counterfactual.fitted());
  const Eigen::VectorXd& r2 = counterfactual.fit_r2();
  // The efforts are exactly linear in their nodes (−dt·w·a² against a²); lane error no action causes.
  EXPECT_NEAR(r2(term_index(env.spec(), "accel_effort")), 1.0, 1e-9);
  EXPECT_NEAR(r2(term_index(env.spec(), "steer_effort")), 1.0, 1e-9);
  EXPECT_TRUE(std::isnan(r2(term_index(env.spec(), "lane_error"))));
  std::printf("[ figure ] R² of the SCM's node for progress %.3f, collision %.3f (200 random-action steps)\n",
              r2(term_index(env.spec(), "progress")), r2(term_index(env.spec(), "collision")));

  rl::ReplayBatch batch;
  trainer.sample(batch);
  const rl::ReplayBatch factual = batch;
  counterfactual.augment(batch, 8, rng);
  ASSERT_EQ(batch.obs.rows(), 24);
  const auto extra = [](const rl::Matrix& m) { return rl::Matrix(m.bottomRows(8)); };
  const auto source = [](const rl::Matrix& m) { return rl::Matrix(m.topRows(8)); };
  EXPECT_EQ(extra(batch.obs), source(factual.obs));
  EXPECT_EQ(extra(batch.next_obs), source(factual.next_obs));
  EXPECT_EQ(extra(batch.terminated), source(factual.terminated));
  EXPECT_EQ(extra(batch.context), source(factual.context));
  const Eigen::Index accel = 1, lane = term_index(env.spec(), "lane_error");
  const Eigen::Index accel_term = term_index(env.spec(), "accel_effort");
  ASSERT_EQ(env.spec().action[static_cast<std::size_t>(accel)].name, "accel");
  for (Eigen::Index b = 0; b < 8; ++b) {
    const double a = factual.actions(b, accel), alternative = batch.actions(16 + b, accel);
    EXPECT_NE(alternative, a);
    EXPECT_EQ(batch.rewards(16 + b, lane), factual.rewards(b, lane)) << "a term no action causes keeps its reward";
    // The effort under do(accel = a') is −dt·w·a'², the stored one −dt·w·a²: the same w.
    if (std::abs(a) > 0.05) {
      EXPECT_NEAR(batch.rewards(16 + b, accel_term) / (alternative * alternative), factual.rewards(b, accel_term) / (a * a),
                  1e-9);
    }
  }
  EXPECT_EQ(batch.rewards.topRows(16), factual.rewards) << "the sampled rows are left as they were";
}

TEST(DrivingDacCounterfactuals, ResumeFromACheckpointEndsBitIdentically) {
  const rl::ExperimentConfig config = parse_dac(counterfactual_user(800));
  rl::Td3Trainer uninterrupted(config, nullptr);
  MetricsRow expected;
  while (!uninterrupted.finished()) expected = rl::testing::without_timing(uninterrupted.iterate());
  ASSERT_TRUE(uninterrupted.counterfactual()->fitted());
  rl::Td3Trainer first_half(config, nullptr);
  for (int i = 0; i < 2; ++i) first_half.iterate();  // past learning_starts: the fit is made
  const nn::TensorArchive saved = nn::decode_archive(nn::encode_archive(first_half.checkpoint()), "checkpoint.bin");
  rl::Td3Trainer resumed(config, nullptr);
  resumed.restore(saved, "checkpoint.bin");
  MetricsRow actual;
  while (!resumed.finished()) actual = rl::testing::without_timing(resumed.iterate());
  rl::testing::expect_same_rows(expected, actual);
  const rl::Td3Networks &a = uninterrupted.networks(), &b = resumed.networks();
  EXPECT_EQ(rl::testing::values(a.actor_parameters, a.critic_parameters),
            rl::testing::values(b.actor_parameters, b.critic_parameters));
  EXPECT_EQ(uninterrupted.replay().context, resumed.replay().context);
  // And the counterfactual rows change the run (against the same config without them).
  nlohmann::json off = counterfactual_user(800);
  off["dac"]["counterfactual_rows"] = 0;
  rl::Td3Trainer plain(parse_dac(off), nullptr);
  while (!plain.finished()) plain.iterate();
  EXPECT_NE(rl::testing::values(plain.networks().critic_parameters), rl::testing::values(a.critic_parameters));
  EXPECT_EQ(plain.replay().context.cols(), 0);
}

TEST(DrivingDacCounterfactuals, AreRefusedForTd3) {
  nlohmann::json td3 = counterfactual_user(400);
  td3["algo"] = "td3";
  try {
    parse_dac(td3);
    FAIL() << "counterfactual rows were accepted for td3";
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "/dac/counterfactual_rows");
  }
}

}  // namespace
}  // namespace cpo::envs::driving
