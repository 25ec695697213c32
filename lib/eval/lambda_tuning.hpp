#pragma once
/// The λ tuning of `cpo-train --tune-lambda` (DESIGN.md §3): λ* = argmin L_reward(λ) + γ·L_causal(λ)
/// by Bayesian optimization (rl/bayes_opt.hpp) over short runs, with
///   L_reward = −normalized return = −(R − R_random) / (R_reference − R_random)
///   L_causal = 1 − CFS
/// R is the deterministic evaluation return of the trial's policy over /tune/episodes episodes;
/// R_reference and R_random are the env's reference controller and a uniform random policy on the
/// same episodes (evaluated once per tuning). Every trial uses the config's seed, so λ is the only
/// difference between trials (common random numbers). λ* is the λ of the trial with the lowest
/// observed objective (not the GP's predicted minimum: every reported λ* was actually run).
///
/// Layout, in OUT/tuning:
///   config.json   the experiment config the tuning was started with
///   trial-<k>/    the run directory of trial k (1-based), with its eval.json
///   trials.csv    one row per finished trial (kTrialColumns), rewritten atomically after each
///   result.json   tuning_to_json, rewritten after each trial (completed_trials < budget until done)
/// A killed tuning continues when tune_lambda is called again on the same OUT: the rows of
/// trials.csv are reused (the proposals are deterministic in them, so the continuation proposes
/// what the uninterrupted tuning would have), and a half-finished trial-<k> is deleted and re-run.
#include <array>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "core/json.hpp"
#include "rl/experiment_config.hpp"
#include "rl/training_run.hpp"

namespace cpo::eval {

/// The columns of trials.csv, in order.
inline constexpr std::array<std::string_view, 12> kTrialColumns{
    "k",   "lambda",         "return",         "return_sd", "normalized_return", "success_rate", "collision_rate",
    "cfs", "latency_p50_ms", "latency_p99_ms", "objective", "seconds"};

/// One finished trial.
struct LambdaTrial {
  int k = 0;                       ///< 1-based; the run is OUT/tuning/trial-<k>
  double lambda = 0.0;             ///< its /cpo/lambda
  double return_mean = 0.0;        ///< undiscounted evaluation return (mean over episodes)
  double return_sd = 0.0;
  double normalized_return = 0.0;  ///< (R − R_random) / (R_reference − R_random)
  double success_rate = 0.0;
  double collision_rate = 0.0;
  double cfs = 0.0;
  double latency_p50_ms = 0.0;     ///< of the policy's decision alone (no explanation), ms
  double latency_p99_ms = 0.0;
  double objective = 0.0;          ///< −normalized_return + γ·(1 − cfs)
  double seconds = 0.0;            ///< wall time of the trial: training and evaluation
};

struct LambdaTuningResult {
  rl::TuneConfig tune;               ///< with trials = the budget
  std::filesystem::path dir;         ///< OUT/tuning
  std::vector<LambdaTrial> trials;   ///< in trial order
  int reused_trials = 0;             ///< read back from an interrupted tuning
  double reference_return = 0.0;     ///< R_reference
  double random_return = 0.0;        ///< R_random
  std::uint64_t eval_seed = 0;       ///< the evaluation episodes' seed (/train/seed + 1, as cpo-eval --run)
  std::size_t best = 0;              ///< index in trials of the lowest objective (the first on ties)

  /// λ*: the λ of the best trial.
  double lambda() const { return trials.at(best).lambda; }
};

/// Runs (or continues) the tuning of the experiment `resolved` (read from `file`) into
/// OUT/tuning. Each trial trains with start_training(trial config, file, trial-<k>, training)
/// where the trial config has /cpo/lambda = λ_k, /train/total_steps = /tune/steps and no
/// intermediate checkpoints; `training` is what cpo-train trains with (threads, make_correction;
/// its stop_after_steps is ignored). InputError(file, "/env/name", ...) for an env without a
/// ground-truth SCM or reference controller, (file, "/tune/...", ...) for bad /tune values, and
/// (OUT/tuning/config.json, pointer, ...) when OUT holds a tuning of a different config.
LambdaTuningResult tune_lambda(const json& resolved, const std::string& file, const std::filesystem::path& out,
                               const rl::TrainingRunOptions& training);

/// `resolved` with /cpo/lambda = lambda.
json with_lambda(json resolved, double lambda);

/// result.json: {"lambda": λ*, "best_trial": k, "selection", "objective", "trials": [{column:
/// value}], "completed_trials", "reused_trials", "budget", "initial_points", "steps", "episodes",
/// "lambda_min", "lambda_max", "gamma", "xi", "reference_return", "random_return", "eval_seed",
/// "latency", "trials_csv"}.
json tuning_to_json(const LambdaTuningResult& result);

}  // namespace cpo::eval
