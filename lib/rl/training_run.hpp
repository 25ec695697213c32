#pragma once
/// A training run on disk (DESIGN.md §4): creates or reopens the run directory, drives the
/// config's trainer (PpoTrainer for /algo = ppo, Td3Trainer for td3 and dac) through the Trainer
/// interface, appends metrics.csv, writes checkpoints (every /train/checkpoint_every steps and
/// at the end) and shows a progress line on a terminal. cpo-train is a thin layer over this.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/json.hpp"
#include "core/run_dir.hpp"
#include "rl/ppo.hpp"
#include "rl/td3.hpp"

namespace cpo::rl {

/// Where a run is, after one of its iterations (for a caller's own progress display).
struct TrainingProgress {
  std::int64_t start_step = 0;     ///< the step this process started (or resumed) at
  std::int64_t global_step = 0;    ///< env steps done
  std::int64_t total_steps = 0;    ///< env steps at completion
  double steps_per_second = 0.0;   ///< this process's rate so far
};

struct TrainingRunOptions {
  int threads = 1;
  /// Stop with a checkpoint once this many env steps are done (0: run to /train/total_steps);
  /// the run continues later with resume_training (time-boxed jobs, tests).
  std::int64_t stop_after_steps = 0;
  /// The schema the run's config.json is resolved with on resume (a method that adds a config
  /// section passes its extended schema).
  const ConfigSchema* schema = &ppo_experiment_schema();
  /// Builds the advantage hook for the run's config (unset: plain PPO; /algo = ppo only).
  std::function<std::shared_ptr<AdvantageCorrection>(const ExperimentConfig&)> make_correction;
  /// Called after every iteration. When set, the run draws no progress line of its own: the
  /// caller shows progress (an experiment of many runs shows one line for all of them).
  std::function<void(const TrainingProgress&)> on_iteration;
};

/// The trainer of `config`'s /algo: PpoTrainer (with options.make_correction's hook) or Td3Trainer.
std::unique_ptr<Trainer> make_trainer(const ExperimentConfig& config, ThreadPool* pool,
                                      const TrainingRunOptions& options);

/// Thresholds of the health checks every training iteration runs (docs/core.md "Training
/// health"). A policy whose entropy falls below them has collapsed to (nearly) deterministic
/// actions, so PPO's ratio explodes and the run stops learning; an approx_kl above
/// kExplodingApproxKl means one update moved the policy by more than a nat (PPO's trust region
/// is ~0.01–0.05), typically a learning rate too high with no effective clipping.
inline constexpr double kCollapsedEntropyDiscrete = 1e-6;  ///< nats, categorical entropy
/// nats per action dimension of a diagonal Gaussian: σ ≈ 2e-9 (entropy 0.5·ln(2πe) + ln σ).
inline constexpr double kCollapsedEntropyPerDimension = -18.0;
inline constexpr double kExplodingApproxKl = 1.0;  ///< nats, losses/approx_kl of the last minibatch

/// A health check that failed during the run: the first iteration and how many iterations.
struct TrainingWarning {
  std::string kind;     ///< "entropy_collapse" or "approx_kl_explosion"
  std::string message;  ///< one sentence with the first value seen and the threshold
  std::int64_t first_iteration = 0;
  std::int64_t iterations = 0;  ///< iterations of this process that failed the check
};

struct TrainingRunResult {
  RunDir run;
  std::string env;
  bool completed = false;         ///< reached /train/total_steps (false: stopped early)
  std::int64_t global_step = 0;
  std::int64_t iterations = 0;
  double steps_per_second = 0.0;  ///< this process's whole loop (env + inference + update)
  MetricsRow last_metrics;        ///< the final metrics row (empty if no iteration ran)
  std::vector<TrainingWarning> warnings;  ///< failed health checks (also logged as warnings)
};

/// The health checks of one iteration's metrics row (losses/entropy, losses/approx_kl) against
/// the thresholds above: a failed check is added to `warnings` and logged the first time, and
/// counted after that.
void check_training_health(const EnvSpec& spec, std::int64_t iteration, const MetricsRow& row,
                           std::vector<TrainingWarning>& warnings);

/// Creates the run directory `out` (InputError if it already holds a run), writes config.json
/// (the resolved config) and trains.
TrainingRunResult start_training(const json& resolved_config, const std::string& config_file,
                                 const std::filesystem::path& out, const TrainingRunOptions& options);

/// Continues the run in `run_dir` from its last checkpoint (or from the start if it was killed
/// before the first one), bit-identically: metrics rows after the checkpoint are dropped and
/// recomputed.
TrainingRunResult resume_training(const std::filesystem::path& run_dir, const TrainingRunOptions& options);

/// {"run", "env", "completed", "global_step", "iterations", "sps", "final": {metric: value},
///  "healthy": no warnings, "warnings": [{"kind", "message", "first_iteration", "iterations"}]}.
json training_result_to_json(const TrainingRunResult& result);

}  // namespace cpo::rl
