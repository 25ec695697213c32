#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "line_world.hpp"
#include "metrics_rows.hpp"
#include "nn/archive.hpp"
#include "rl/ppo.hpp"

namespace cpo::rl {
namespace {

ExperimentConfig line_world_config(const std::string& env, const std::string& policy_type, std::uint64_t seed = 5) {
  testing::register_line_world();
  json user = {{"env", {{"name", env}}},
               {"train", {{"total_steps", 4 * 4 * 32}, {"num_envs", 4}, {"seed", seed}}},
               {"ppo", {{"num_steps", 32}, {"num_minibatches", 2}, {"update_epochs", 2}, {"norm_obs", true},
                        {"norm_reward", true}, {"learning_rate", 3e-3}}},
               {"policy", {{"type", policy_type}, {"hidden", {16}}, {"gru_units", 8}, {"gru_layers", 2}, {"seq_len", 8}}}};
  return parse_experiment(ppo_experiment_schema().resolve(user, "test.json"), "test.json");
}

using testing::expect_same_rows;
using testing::without_timing;

MetricsRow run_all(PpoTrainer& trainer) {
  MetricsRow last;
  while (!trainer.finished()) last = without_timing(trainer.iterate());
  return last;
}

class TrainerKinds : public ::testing::TestWithParam<std::pair<const char*, const char*>> {};

TEST_P(TrainerKinds, SameSeedGivesIdenticalMetricsForAnyThreadCount) {
  const auto [env, policy] = GetParam();
  const ExperimentConfig config = line_world_config(env, policy);
  ThreadPool pool(2);
  PpoTrainer single(config, nullptr), pooled(config, &pool);
  for (int iteration = 0; iteration < 4; ++iteration) expect_same_rows(without_timing(single.iterate()), without_timing(pooled.iterate()));
  EXPECT_TRUE(single.finished());
  EXPECT_EQ(single.global_step(), 512);

  PpoTrainer other_seed(line_world_config(env, policy, 6), nullptr);
  EXPECT_NE(without_timing(other_seed.iterate()), without_timing(PpoTrainer(config, nullptr).iterate()));
}

TEST_P(TrainerKinds, ResumeFromACheckpointEndsBitIdentically) {
  const auto [env, policy] = GetParam();
  const ExperimentConfig config = line_world_config(env, policy);
  PpoTrainer uninterrupted(config, nullptr);
  const MetricsRow expected = run_all(uninterrupted);

  PpoTrainer first_half(config, nullptr);
  first_half.iterate();
  first_half.iterate();
  // Through the bytes of checkpoint.bin, as a resumed process would see them.
  const nn::TensorArchive saved = nn::decode_archive(nn::encode_archive(first_half.checkpoint()), "checkpoint.bin");
  PpoTrainer resumed(config, nullptr);
  resumed.restore(saved, "checkpoint.bin");
  EXPECT_EQ(resumed.iteration(), 2);
  const MetricsRow actual = run_all(resumed);
  expect_same_rows(expected, actual);
  const auto a = uninterrupted.policy().parameters(), b = resumed.policy().parameters();
  for (std::size_t k = 0; k < a.size(); ++k) EXPECT_EQ(a[k]->value, b[k]->value) << a[k]->name;
}

INSTANTIATE_TEST_SUITE_P(Policies, TrainerKinds,
                         ::testing::Values(std::pair{"line_world", "mlp"}, std::pair{"line_world_continuous", "mlp"},
                                           std::pair{"line_world", "gru"}, std::pair{"line_world_continuous", "gru"}));

TEST(Trainer, AnnealClipShrinksTheClipRangeLinearlyAndReachesTheLoss) {
  ExperimentConfig config = line_world_config("line_world", "mlp");
  config.ppo.learning_rate = 0.05;  // large steps, so that the clip binds and its range matters
  config.ppo.update_epochs = 8;
  PpoTrainer constant(config, nullptr);
  config.ppo.anneal_clip = true;
  PpoTrainer annealed(config, nullptr);
  auto value = [](const MetricsRow& row, const std::string& key) {
    for (const auto& [name, v] : row) if (name == key) return v;
    return std::nan("");
  };
  const double iterations = static_cast<double>(config.num_iterations());
  for (int i = 0; i < config.num_iterations(); ++i) {
    const MetricsRow a = annealed.iterate(), c = constant.iterate();
    EXPECT_DOUBLE_EQ(value(a, "charts/clip_coef"), config.ppo.clip_coef * (1.0 - i / iterations));
    EXPECT_EQ(value(c, "charts/clip_coef"), config.ppo.clip_coef);
    if (i == 0) {
      EXPECT_EQ(value(a, "losses/policy_loss"), value(c, "losses/policy_loss"));  // same clip so far
    } else {
      EXPECT_NE(value(a, "losses/policy_loss"), value(c, "losses/policy_loss"));
    }
  }
}

TEST(Trainer, LearnsToReachTheGoal) {
  testing::register_line_world();
  json user = {{"env", {{"name", "line_world"}}},
               {"train", {{"total_steps", 8 * 64 * 12}, {"num_envs", 8}, {"seed", 2}}},
               {"ppo", {{"num_steps", 64}, {"learning_rate", 3e-3}, {"ent_coef", 0.0}}}};
  const ExperimentConfig config = parse_experiment(ppo_experiment_schema().resolve(user, "t.json"), "t.json");
  PpoTrainer trainer(config, nullptr);
  const MetricsRow first = trainer.iterate();
  MetricsRow last;
  while (!trainer.finished()) last = trainer.iterate();
  auto value = [](const MetricsRow& row, const std::string& key) {
    for (const auto& [name, v] : row) if (name == key) return v;
    return std::nan("");
  };
  // A random walk rarely reaches x = 1 in 25 steps; the trained policy pushes right at once.
  EXPECT_LT(value(first, "charts/success_rate"), 0.5);
  EXPECT_GT(value(last, "charts/success_rate"), 0.95);
  EXPECT_GT(value(last, "charts/episodic_return"), 0.8);
}

/// A correction that records what it saw and adds a constant: the hook's contract.
class ShiftAdvantages final : public AdvantageCorrection {
 public:
  explicit ShiftAdvantages(double shift) : shift_(shift) {}
  void correct_advantages(RolloutBuffer& rollout, VectorEnv& envs, MetricsRow& metrics) override {
    seen_returns = rollout.returns;
    seen_advantages = rollout.advantages;
    EXPECT_EQ(envs.size(), static_cast<std::size_t>(rollout.num_envs));
    rollout.advantages.array() += shift_;
    metrics.emplace_back("causal/shift", shift_);
  }
  Matrix seen_returns, seen_advantages;

 private:
  double shift_;
};

TEST(Trainer, AdvantageCorrectionHookSeesGaeAndZeroIsBitIdenticalToPpo) {
  const ExperimentConfig config = line_world_config("line_world", "mlp");
  PpoTrainer plain(config, nullptr);
  auto zero = std::make_shared<ShiftAdvantages>(0.0);
  PpoTrainer corrected(config, nullptr, zero);
  for (int iteration = 0; iteration < 3; ++iteration) {
    MetricsRow with_hook = without_timing(corrected.iterate());
    EXPECT_EQ(with_hook.back().first, "causal/shift");
    with_hook.pop_back();
    expect_same_rows(without_timing(plain.iterate()), with_hook);
    EXPECT_EQ(zero->seen_advantages, plain.rollout().advantages);
    EXPECT_EQ(corrected.rollout().returns, plain.rollout().returns);
  }
  auto shifted = std::make_shared<ShiftAdvantages>(0.5);
  PpoTrainer changed(config, nullptr, shifted);
  changed.iterate();
  EXPECT_EQ(changed.rollout().returns, shifted->seen_returns);  // value targets stay A_GAE + V
  EXPECT_NE(changed.policy().parameters().front()->value, PpoTrainer(config, nullptr).policy().parameters().front()->value);
}

TEST(Trainer, DivergenceStopsWithAClearMessage) {
  ExperimentConfig config = line_world_config("line_world_continuous", "mlp");
  PpoTrainer trainer(config, nullptr);
  // A NaN in a parameter makes every loss NaN: the update must refuse to step.
  trainer.policy().parameters().back()->value(0, 0) = std::nan("");
  try {
    trainer.iterate();
    FAIL() << "a NaN loss was accepted";
  } catch (const TrainingDiverged& error) {
    EXPECT_NE(std::string(error.what()).find("PPO loss is nan at iteration 1"), std::string::npos) << error.what();
  }
}

TEST(ExperimentConfig, RejectsCombinationsTheSchemaCannotExpress) {
  testing::register_line_world();
  const json base = {{"env", {{"name", "line_world"}}}, {"train", {{"total_steps", 10000}, {"num_envs", 3}}}};
  auto parse = [&](json patch) {
    json user = base;
    user.merge_patch(patch);
    return parse_experiment(ppo_experiment_schema().resolve(user, "x.json"), "x.json");
  };
  EXPECT_NO_THROW(parse({{"ppo", {{"num_minibatches", 3}}}}));
  try {
    parse({{"ppo", {{"num_minibatches", 5}}}});
    FAIL();
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "/ppo/num_minibatches");
    EXPECT_EQ(error.file(), "x.json");
  }
  EXPECT_THROW(parse({{"policy", {{"type", "gru"}, {"seq_len", 100}}}}), InputError);
  EXPECT_THROW(parse({{"train", {{"total_steps", 100}}}}), InputError);
  try {
    make_experiment_env(parse({{"env", {{"condition", "icy"}}}}));
    FAIL();
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "/env/condition");
    EXPECT_EQ(error.file(), "x.json");
  }
}

}  // namespace
}  // namespace cpo::rl
