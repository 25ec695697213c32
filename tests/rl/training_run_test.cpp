#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <vector>

#include "../core/temp_dir.hpp"
#include "line_world.hpp"
#include "nn/archive.hpp"
#include "rl/training_run.hpp"

namespace cpo::rl {
namespace {

json line_world_user(double init_log_std = 0.0) {
  testing::register_line_world();
  return {{"env", {{"name", "line_world_continuous"}}},
          {"train", {{"total_steps", 4 * 4 * 32}, {"num_envs", 4}, {"seed", 5}, {"checkpoint_every", 128}}},
          {"ppo", {{"num_steps", 32}, {"num_minibatches", 2}, {"update_epochs", 2}, {"learning_rate", 3e-3}}},
          {"policy", {{"hidden", {16}}, {"init_log_std", init_log_std}}}};
}

json resolved(const json& user) { return ppo_experiment_schema().resolve(user, "test.json"); }

/// Makes every advantage NaN from iteration `from` on (1-based), so that update diverges.
class PoisonFrom : public AdvantageCorrection {
 public:
  explicit PoisonFrom(int from) : from_(from) {}
  void correct_advantages(RolloutBuffer& rollout, VectorEnv&, MetricsRow&) override {
    if (++iteration_ >= from_) rollout.advantages.setConstant(std::numeric_limits<double>::quiet_NaN());
  }

 private:
  int from_;
  int iteration_ = 0;
};

TrainingRunOptions poisoned(int from) {
  TrainingRunOptions options;
  options.make_correction = [from](const ExperimentConfig&) { return std::make_shared<PoisonFrom>(from); };
  return options;
}

TEST(TrainingRun, DivergenceBeforeTheFirstCheckpointSaysThereIsNone) {
  const test::TempDir dir;
  try {
    start_training(resolved(line_world_user()), "test.json", dir.path() / "run", poisoned(1));
    FAIL() << "a NaN loss was accepted";
  } catch (const TrainingDiverged& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find("at iteration 1"), std::string::npos) << message;
    EXPECT_NE(message.find("No good checkpoint exists"), std::string::npos) << message;
    EXPECT_EQ(message.find("is kept"), std::string::npos) << message;
  }
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "run" / "checkpoint.bin"));
}

TEST(TrainingRun, DivergenceLaterKeepsTheLastGoodCheckpointAndNamesIt) {
  const test::TempDir dir;
  const std::filesystem::path run = dir.path() / "run";
  try {
    start_training(resolved(line_world_user()), "test.json", run, poisoned(3));
    FAIL() << "a NaN loss was accepted";
  } catch (const TrainingDiverged& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find("at iteration 3"), std::string::npos) << message;
    EXPECT_NE(message.find("The last good checkpoint, " + (run / "checkpoint.bin").string() + " at step 256, is kept"),
              std::string::npos)
        << message;
  }
  // The kept checkpoint is the good one: it loads (finite) and is at step 256.
  const nn::TensorArchive archive = nn::load_archive(run / "checkpoint.bin");
  EXPECT_EQ(archive.meta.at("header").at("global_step"), 256);
}

TEST(TrainingRun, AHealthyRunHasNoWarnings) {
  const test::TempDir dir;
  const TrainingRunResult result = start_training(resolved(line_world_user()), "test.json", dir.path() / "run", {});
  EXPECT_TRUE(result.warnings.empty());
  EXPECT_TRUE(training_result_to_json(result).at("healthy").get<bool>());
}

TEST(TrainingRun, ReportsEveryIterationToTheCallerFromWhereItStarted) {
  const test::TempDir dir;
  std::vector<TrainingProgress> seen;
  TrainingRunOptions options;
  options.stop_after_steps = 256;
  options.on_iteration = [&](const TrainingProgress& progress) { seen.push_back(progress); };
  start_training(resolved(line_world_user()), "test.json", dir.path() / "run", options);
  options.stop_after_steps = 0;
  resume_training(dir.path() / "run", options);
  ASSERT_EQ(seen.size(), 4u);  // 4 iterations of 128 steps: two before the stop, two after
  for (std::size_t k = 0; k < seen.size(); ++k) {
    EXPECT_EQ(seen[k].global_step, 128 * static_cast<std::int64_t>(k + 1));
    EXPECT_EQ(seen[k].start_step, k < 2 ? 0 : 256);
    EXPECT_EQ(seen[k].total_steps, 512);
    EXPECT_GT(seen[k].steps_per_second, 0.0);
  }
}

TEST(TrainingRun, HealthChecksWarnOnACollapsedPolicyAndAnExplodingKl) {
  EnvSpec discrete;
  discrete.action_kind = ActionKind::discrete;
  EnvSpec continuous;
  continuous.action_kind = ActionKind::continuous;
  continuous.action.resize(2);
  std::vector<TrainingWarning> warnings;
  check_training_health(discrete, 1, {{"losses/entropy", 0.3}, {"losses/approx_kl", 0.02}}, warnings);
  check_training_health(continuous, 1, {{"losses/entropy", -35.0}, {"losses/approx_kl", 0.9}}, warnings);  // -17.5 per dim
  EXPECT_TRUE(warnings.empty());

  check_training_health(discrete, 7, {{"losses/entropy", 7.8e-67}, {"losses/approx_kl", 5e9}}, warnings);
  check_training_health(discrete, 8, {{"losses/entropy", 1e-9}, {"losses/approx_kl", 0.5}}, warnings);
  check_training_health(continuous, 9, {{"losses/entropy", -37.0}, {"losses/approx_kl", 2.0}}, warnings);
  ASSERT_EQ(warnings.size(), 2u);
  EXPECT_EQ(warnings[0].kind, "entropy_collapse");
  EXPECT_EQ(warnings[0].first_iteration, 7);
  EXPECT_EQ(warnings[0].iterations, 3);
  EXPECT_NE(warnings[0].message.find("entropy 7.8e-67 at iteration 7 is below 1e-06 nats"), std::string::npos)
      << warnings[0].message;
  EXPECT_EQ(warnings[1].kind, "approx_kl_explosion");
  EXPECT_EQ(warnings[1].iterations, 2);
  EXPECT_NE(warnings[1].message.find("approx_kl 5000000000 at iteration 7 is above 1 nats"), std::string::npos)
      << warnings[1].message;

  TrainingRunResult result;
  result.warnings = warnings;
  const json summary = training_result_to_json(result);
  EXPECT_FALSE(summary.at("healthy").get<bool>());
  EXPECT_EQ(summary.at("warnings").at(1).at("first_iteration"), 7);
}

TEST(TrainingRun, ResumeRefusesACheckpointWithANonFiniteTensor) {
  const test::TempDir dir;
  const std::filesystem::path run = dir.path() / "run";
  TrainingRunOptions options;
  options.stop_after_steps = 256;
  start_training(resolved(line_world_user()), "test.json", run, options);
  nn::TensorArchive archive = nn::load_archive(run / "checkpoint.bin");
  archive.tensors.at("adam/m/" + archive.tensors.begin()->first)(0, 0) = std::numeric_limits<double>::infinity();
  nn::save_archive(run / "checkpoint.bin", archive);
  try {
    resume_training(run, {});
    FAIL() << "a checkpoint with inf was resumed";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), (run / "checkpoint.bin").string());
    EXPECT_EQ(error.location(), "tensor adam/m/" + archive.tensors.begin()->first);
  }
}

}  // namespace
}  // namespace cpo::rl
