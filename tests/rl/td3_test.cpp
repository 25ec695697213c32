// TD3 (and DAC's machinery without an SCM): the deterministic actor, the target update, target
// policy smoothing, the delayed actor, determinism, resume, and the config's refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "../core/temp_dir.hpp"
#include "line_world.hpp"
#include "metrics_rows.hpp"
#include "td3_checks.hpp"
#include "nn/archive.hpp"
#include "rl/trained_policy.hpp"
#include "rl/training_run.hpp"

namespace cpo::rl {
namespace {

using testing::actor_gradient_error;
using testing::values;

json td3_user(std::uint64_t seed = 5) {
  testing::register_line_world();
  return {{"algo", "td3"},
          {"env", {{"name", "line_world_continuous"}}},
          {"train", {{"total_steps", 600}, {"num_envs", 2}, {"seed", seed}}},
          {"td3", {{"learning_starts", 100}, {"batch_size", 32}, {"steps_per_iteration", 100}, {"buffer_size", 400}}},
          {"policy", {{"hidden", {16, 16}}, {"activation", "relu"}}}};
}

ExperimentConfig parse(const json& user) {
  return parse_experiment(ppo_experiment_schema().resolve(user, "td3.json"), "td3.json");
}

using testing::expect_same_rows;
using testing::without_timing;

double value_of(const MetricsRow& row, const std::string& key) {
  for (const auto& [name, value] : row) {
    if (name == key) return value;
  }
  return std::nan("");
}

/// A trainer whose buffer holds `steps` env steps (all of them before learning starts).
Td3Trainer filled_trainer(json user, std::int64_t steps) {
  user["td3"]["learning_starts"] = steps;
  user["td3"]["steps_per_iteration"] = steps;
  Td3Trainer trainer(parse(user), nullptr);
  trainer.iterate();
  EXPECT_EQ(trainer.gradient_steps(), 0);
  return trainer;
}

TEST(Td3, TheDeterministicActorSquashesIntoTheBoundsAndExploresWithGaussianNoise) {
  const ExperimentConfig config = parse(td3_user());
  EXPECT_EQ(config.algo, Algo::td3);
  EXPECT_EQ(config.policy.actor, ActorKind::deterministic);
  std::unique_ptr<Env> env = make_experiment_env(config);
  EnvSpec spec = env->spec();
  spec.action = {{"push", -3.0, 1.0, ""}};  // centre -1, half range 2
  Rng rng(1);
  ActorCritic actor(config.policy, spec, rng);
  ASSERT_EQ(actor.parameters().size(), 6u);  // three layers, no log_std, no critic
  for (const nn::Parameter* parameter : actor.parameters()) EXPECT_EQ(parameter->name.rfind("actor/", 0), 0u);
  EXPECT_EQ(actor.action_centre()(0), -1.0);
  EXPECT_EQ(actor.action_half_range()(0), 2.0);
  actor.actor_network().layers.back().bias.value(0, 0) = 50.0;  // saturate: tanh = 1
  const Matrix obs = Matrix::Random(400, 2);
  std::vector<Matrix> hidden;
  PolicyOutput mode, sampled;
  actor.act(obs, hidden, Matrix::Zero(400, 1), nullptr, mode);
  EXPECT_TRUE(mode.actions.isApproxToConstant(1.0, 1e-12));
  EXPECT_TRUE(mode.values.isZero(0.0));
  Rng noise(2);
  actor.act(obs, hidden, Matrix::Zero(400, 1), &noise, sampled);
  const Matrix deviation = sampled.actions - mode.actions;
  const double sd = std::sqrt(deviation.squaredNorm() / 400.0);
  EXPECT_NEAR(sd, 0.1 * 2.0, 0.03);  // exploration_noise 0.1 half ranges
  EXPECT_THROW(actor.value(obs, hidden), std::logic_error);
  spec.action = {{"push", -1.0, std::numeric_limits<double>::infinity(), ""}};
  EXPECT_THROW(ActorCritic(config.policy, spec, rng), std::invalid_argument);
}

TEST(Td3, CriticStepsLeaveTheActorAndTargetsActorStepsMoveTargetsByPolyak) {
  Td3Trainer trainer = filled_trainer(td3_user(), 200);
  Td3Networks& nets = trainer.networks();
  ReplayBatch batch;
  trainer.sample(batch);
  const std::vector<nn::Matrix> actor = values(nets.actor_parameters), critics = values(nets.critic_parameters);
  const std::vector<nn::Matrix> targets = values(nets.target_parameters);
  const Td3Losses critic_only = trainer.gradient_step(batch, false);
  EXPECT_FALSE(critic_only.actor_step);
  EXPECT_EQ(values(nets.actor_parameters), actor);
  EXPECT_EQ(values(nets.target_parameters), targets);
  EXPECT_NE(values(nets.critic_parameters), critics);
  EXPECT_EQ(nets.critic_optimizer.steps, 1);
  EXPECT_EQ(nets.actor_optimizer.steps, 0);

  const Td3Losses both = trainer.gradient_step(batch, true);
  EXPECT_TRUE(both.actor_step);
  EXPECT_NE(values(nets.actor_parameters), actor);
  const std::vector<nn::Matrix> online = values(nets.actor_parameters, nets.critic_parameters);
  const std::vector<nn::Matrix> moved = values(nets.target_parameters);
  ASSERT_EQ(online.size(), moved.size());
  for (std::size_t k = 0; k < online.size(); ++k) {
    EXPECT_TRUE(moved[k].isApprox(0.005 * online[k] + 0.995 * targets[k], 1e-15)) << nets.target_parameters[k]->name;
  }
  EXPECT_EQ(nets.target_parameters.front()->name, "target/" + nets.actor_parameters.front()->name);
}

TEST(Td3, TheActorGradientIsThatOfMinusTheCriticAtTheActorsAction) {
  json user = td3_user();
  user["policy"]["precision"] = "float64";
  Td3Trainer trainer = filled_trainer(user, 200);
  EXPECT_LT(actor_gradient_error(trainer), 1e-6);
}

TEST(Td3, TargetsStartAsCopiesOfTheOnlineNetworks) {
  Td3Trainer trainer(parse(td3_user()), nullptr);
  const Td3Networks& nets = trainer.networks();
  EXPECT_EQ(values(nets.target_parameters), values(nets.actor_parameters, nets.critic_parameters));
  ASSERT_EQ(trainer.critic_inputs().size(), 1u);  // TD3: one critic of the summed reward, reading everything
  EXPECT_EQ(trainer.critic_inputs()[0].observation.size(), 2u);
  EXPECT_EQ(trainer.critic_inputs()[0].action.size(), 1u);
}

TEST(Td3, SmoothingNoiseIsClippedGaussianAndBatchesComeFromTheBuffer) {
  json user = td3_user();
  user["td3"]["batch_size"] = 4000;
  user["td3"]["buffer_size"] = 4000;
  Td3Trainer trainer = filled_trainer(user, 200);
  ReplayBatch batch;
  trainer.sample(batch);
  ASSERT_EQ(batch.smoothing_noise.rows(), 4000);
  EXPECT_LE(batch.smoothing_noise.cwiseAbs().maxCoeff(), 0.5);
  EXPECT_GT(batch.smoothing_noise.cwiseAbs().maxCoeff(), 0.45);  // 2.5σ draws happen in 4000
  const double sd = std::sqrt(batch.smoothing_noise.squaredNorm() / 4000.0);
  EXPECT_NEAR(sd, 0.2, 0.01);  // a 2.5σ clip removes little of N(0, 0.2²)
  const ReplayBuffer& replay = trainer.replay();
  EXPECT_EQ(replay.size, 200);
  for (Eigen::Index b = 0; b < 50; ++b) {
    bool found = false;
    for (Eigen::Index k = 0; k < replay.size && !found; ++k) {
      found = replay.obs.row(k) == batch.obs.row(b) && replay.actions.row(k) == batch.actions.row(b) &&
              replay.next_obs.row(k) == batch.next_obs.row(b);
    }
    EXPECT_TRUE(found) << "batch row " << b;
  }
  // Actions before learning starts are uniform in the bounds.
  EXPECT_LE(replay.actions.cwiseAbs().maxCoeff(), 1.0);
  EXPECT_GT(replay.actions.maxCoeff(), 0.9);
  EXPECT_LT(replay.actions.minCoeff(), -0.9);
}

TEST(Td3, TheActorUpdatesEveryPolicyFrequencyCriticSteps) {
  json user = td3_user();
  user["td3"]["policy_frequency"] = 3;
  Td3Trainer trainer(parse(user), nullptr);
  while (!trainer.finished()) trainer.iterate();
  // 600 steps of 2 envs: gradient steps once the buffer holds more than 100 transitions.
  EXPECT_EQ(trainer.global_step(), 600);
  EXPECT_EQ(trainer.gradient_steps(), 250);
  EXPECT_EQ(trainer.networks().critic_optimizer.steps, 250);
  EXPECT_EQ(trainer.networks().actor_optimizer.steps, 250 / 3);
  EXPECT_EQ(trainer.replay().size, 400);  // the ring wrapped
}

TEST(Td3, SameSeedGivesIdenticalMetricsForAnyThreadCountAndOtherSeedsDiffer) {
  const ExperimentConfig config = parse(td3_user());
  ThreadPool pool(2);
  Td3Trainer single(config, nullptr), pooled(config, &pool);
  while (!single.finished()) expect_same_rows(without_timing(single.iterate()), without_timing(pooled.iterate()));
  EXPECT_EQ(values(single.networks().actor_parameters), values(pooled.networks().actor_parameters));
  Td3Trainer other(parse(td3_user(6)), nullptr);
  while (!other.finished()) other.iterate();
  EXPECT_NE(values(single.networks().actor_parameters), values(other.networks().actor_parameters));
}

TEST(Td3, ResumeFromACheckpointEndsBitIdentically) {
  for (const char* precision : {"float32", "float64"}) {
    json user = td3_user();
    user["policy"]["precision"] = precision;
    const ExperimentConfig config = parse(user);
    Td3Trainer uninterrupted(config, nullptr);
    MetricsRow expected;
    while (!uninterrupted.finished()) expected = without_timing(uninterrupted.iterate());

    Td3Trainer first_half(config, nullptr);
    for (int i = 0; i < 3; ++i) first_half.iterate();  // past learning_starts, mid-way in the policy delay
    const nn::TensorArchive saved = nn::decode_archive(nn::encode_archive(first_half.checkpoint()), "checkpoint.bin");
    Td3Trainer resumed(config, nullptr);
    resumed.restore(saved, "checkpoint.bin");
    EXPECT_EQ(resumed.iteration(), 3);
    MetricsRow actual;
    while (!resumed.finished()) actual = without_timing(resumed.iterate());
    expect_same_rows(expected, actual);
    const Td3Networks &a = uninterrupted.networks(), &b = resumed.networks();
    EXPECT_EQ(values(a.actor_parameters, a.critic_parameters), values(b.actor_parameters, b.critic_parameters)) << precision;
    EXPECT_EQ(values(a.target_parameters), values(b.target_parameters)) << precision;
    EXPECT_EQ(uninterrupted.replay().obs, resumed.replay().obs);
  }
}

TEST(Td3, ARunLoadsAsADeterministicPolicyThatActsLikeTheTrainer) {
  const test::TempDir dir;
  const std::filesystem::path out = dir.path() / "run";
  const TrainingRunResult result = start_training(ppo_experiment_schema().resolve(td3_user(), "td3.json"), "td3.json", out, {});
  EXPECT_TRUE(result.completed);
  const nn::TensorArchive archive = nn::load_archive(out / "checkpoint.bin");
  EXPECT_EQ(archive.meta.at("header").at("algo"), "td3");
  EXPECT_EQ(archive.meta.at("header").at("critic_inputs").at(0).at("action"), json::array({"push"}));
  TrainedPolicy trained = load_trained_policy(RunDir{out});
  EXPECT_TRUE(trained.policy->deterministic());
  EXPECT_FALSE(trained.normalizer.enabled);
  // The same actor as the trainer's: resume the run's checkpoint into a trainer and compare.
  Td3Trainer trainer(trained.config, nullptr);
  trainer.restore(archive, "checkpoint.bin");
  const Matrix obs = Matrix::Random(8, 2);
  std::vector<Matrix> hidden;
  PolicyOutput a, b;
  trained.policy->act(obs, hidden, Matrix::Zero(8, 1), nullptr, a);
  trainer.policy().act(obs, hidden, Matrix::Zero(8, 1), nullptr, b);
  EXPECT_EQ(a.actions, b.actions);
}

TEST(Td3, LearnsToPushRight) {
  json user = td3_user(3);
  user["train"] = {{"total_steps", 8000}, {"num_envs", 1}, {"seed", 3}};
  user["td3"] = {{"learning_starts", 500}, {"batch_size", 64}, {"steps_per_iteration", 500}, {"learning_rate", 1e-3},
                 {"exploration_noise", 1.0}, {"buffer_size", 8000}};
  Td3Trainer trainer(parse(user), nullptr);
  const MetricsRow first = trainer.iterate();
  MetricsRow last;
  while (!trainer.finished()) last = trainer.iterate();
  // Random pushes (the first 500 steps) rarely reach x = 1 in 25 steps; the trained actor pushes
  // right at once (the success rate counts the exploration noise, σ = 1 here).
  EXPECT_LT(value_of(first, "charts/success_rate"), 0.2);
  EXPECT_GT(value_of(last, "charts/success_rate"), 0.9);
  EXPECT_GT(value_of(last, "losses/qf1_values"), 0.5);  // Q of the reached goal, discounted
}

TEST(Td3, ConfigRefusesWhatTd3CannotTrain) {
  auto location_of = [](json user) {
    try {
      Td3Trainer trainer(parse(user), nullptr);
    } catch (const InputError& error) {
      EXPECT_EQ(error.file(), "td3.json");
      return error.location();
    }
    return std::string("(accepted)");
  };
  json discrete = td3_user();
  discrete["env"]["name"] = "line_world";
  EXPECT_EQ(location_of(discrete), "/algo");
  json dac = discrete;
  dac["algo"] = "dac";
  EXPECT_EQ(location_of(dac), "/algo");
  json gru = td3_user();
  gru["policy"]["type"] = "gru";
  EXPECT_EQ(location_of(gru), "/policy/type");
  json cpo = td3_user();
  cpo["cpo"] = {{"lambda", 0.5}};
  EXPECT_EQ(location_of(cpo), "/cpo/lambda");
  json uneven = td3_user();
  uneven["td3"]["steps_per_iteration"] = 101;
  EXPECT_EQ(location_of(uneven), "/td3/steps_per_iteration");
  json big_batch = td3_user();
  big_batch["td3"]["batch_size"] = 500;
  EXPECT_EQ(location_of(big_batch), "/td3/batch_size");
  json no_scm = td3_user();
  no_scm["algo"] = "dac";
  EXPECT_EQ(location_of(no_scm), "/dac/masks");  // line_world has no SCM to derive masks from
  no_scm["dac"] = {{"masks", "none"}};
  EXPECT_EQ(location_of(no_scm), "(accepted)");
  // A PPO config is untouched by the new sections.
  json ppo = td3_user();
  ppo.erase("algo");
  EXPECT_EQ(parse(ppo).algo, Algo::ppo);
  EXPECT_EQ(parse(ppo).policy.actor, ActorKind::stochastic);
}

}  // namespace
}  // namespace cpo::rl
