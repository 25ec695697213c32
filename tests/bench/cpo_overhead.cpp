/// The training-time overhead of CPO's causal term (issue 6: paper +20.2%, goal <= +10%):
/// PPO and CPO iterations side by side on the driving config (configs/driving_ppo.json's
/// hyper-parameters: 8 envs x 256 steps, 10 epochs of 8 minibatches, 128x128 MLP), with the
/// causal term's own seconds as a counter, for both estimators of the observational term. Named so that it links cpo::cpo.
#include <benchmark/benchmark.h>

#include <memory>

#include "rl/causal_advantage.hpp"
#include "rl/ppo.hpp"

namespace {

using namespace cpo;

rl::ExperimentConfig driving_config() {
  const json user = {
      {"env", {{"name", "driving"}, {"condition", "train"}}},
      {"train", {{"total_steps", 1000000}, {"num_envs", 8}, {"seed", 1}}},
      {"ppo", {{"learning_rate", 3e-4}, {"num_steps", 256}, {"num_minibatches", 8}, {"update_epochs", 10},
               {"ent_coef", 0.0}, {"norm_obs", true}, {"norm_reward", true}}},
      {"policy", {{"hidden", {128, 128}}, {"init_log_std", -0.5}}}};
  return rl::parse_experiment(rl::ppo_experiment_schema().resolve(user, "bench"), "bench");
}

/// Times iterate() of a trainer with (`lambda` > 0) or without the causal advantage, whose
/// observational term uses `estimator`.
void run_iterations(benchmark::State& state, double lambda,
                    rl::ObservationalEstimator estimator = rl::ObservationalEstimator::policy) {
  const rl::ExperimentConfig config = driving_config();
  std::shared_ptr<rl::CausalAdvantage> correction;
  if (lambda > 0.0) {
    rl::CausalAdvantageConfig cpo;
    cpo.lambda = lambda;
    cpo.observational = estimator;
    correction = std::make_shared<rl::CausalAdvantage>(cpo, *rl::make_experiment_env(config));
  }
  rl::PpoTrainer trainer(config, nullptr, correction);
  double causal_seconds = 0.0;
  for (auto _ : state) {
    for (const auto& [key, value] : trainer.iterate())
      if (key == "causal/seconds") causal_seconds += value;
  }
  state.counters["causal_s_per_iteration"] = causal_seconds / static_cast<double>(state.iterations());
  state.counters["steps_per_iteration"] = static_cast<double>(config.batch_size());
}

void BM_PpoIteration(benchmark::State& state) { run_iterations(state, 0.0); }
/// The default `policy` estimator: one actor pass and one batched SCM simulation of the taken
/// and policy_samples (4) drawn actions per iteration.
void BM_CpoIteration(benchmark::State& state) { run_iterations(state, 0.5); }
/// The `kernel` estimator (kept for study): one SCM simulation and an n x n kernel regression.
void BM_CpoKernelEstimatorIteration(benchmark::State& state) {
  run_iterations(state, 0.5, rl::ObservationalEstimator::kernel);
}
BENCHMARK(BM_PpoIteration)->Unit(benchmark::kMillisecond)->Iterations(4);
BENCHMARK(BM_CpoIteration)->Unit(benchmark::kMillisecond)->Iterations(4);
BENCHMARK(BM_CpoKernelEstimatorIteration)->Unit(benchmark::kMillisecond)->Iterations(4);

}  // namespace

BENCHMARK_MAIN();
