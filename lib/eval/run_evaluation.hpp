#pragma once
/// The evaluation of a trained run (cpo-eval --run, the λ tuning's trials): episodes of the run's
/// policy under a condition with the metrics of episodes.hpp, its CFS where the env has a
/// ground-truth SCM, optionally behind the decision-time causal screen (its decisions, CFS and
/// explanations are then those of the screened agent), and on request a causal explanation of every decision (written to a traces
/// file inside the decision, so the measured latency includes it).
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "core/json.hpp"
#include "core/run_dir.hpp"
#include "eval/episodes.hpp"
#include "explain/attribution.hpp"

namespace cpo::eval {

struct RunEvaluationOptions {
  std::string condition;                        ///< "" = the run's /env/condition
  /// Env options set over the run's /env/options for this evaluation only (e.g. {"rain_intensity":
  /// 0.5}: a perturbation strength); recorded in the document's "env_options" when not empty.
  json env_options = json::object();
  int episodes = 0;                             ///< 0 = the run's /eval/episodes
  std::optional<std::uint64_t> seed;            ///< unset: /train/seed + 1 (episodes unseen in training)
  std::optional<bool> deterministic;            ///< unset: the run's /eval/deterministic
  std::optional<std::filesystem::path> traces;  ///< explain every decision into this JSON-lines file
  int cfs_episodes = explain::kCfsEpisodes;     ///< episodes CFS is measured over (at most `episodes`)
  std::optional<bool> screen;                   ///< unset: the run's /cpo/screen/enabled
  /// Who explains the decisions (traces) and gives the attribution CFS scores: the causal
  /// explainer, or KernelSHAP / LIME post hoc (the PPO+SHAP and PPO+LIME baselines).
  explain::ExplainerKind explainer = explain::ExplainerKind::causal;
};

/// Episodes of the run's own policy (deterministic) in its training condition whose observations
/// are the post-hoc explainers' background (docs/cfs.md "Post-hoc baselines").
inline constexpr int kBackgroundEpisodes = 5;

/// A KernelSHAP or LIME explainer of `trained`'s env, its background from kBackgroundEpisodes
/// episodes of the policy in the run's training condition (seeds from `seed`); rows
/// `observed_variables` (CausalExplainer::observed_variables()).
explain::PostHocExplainer run_post_hoc_explainer(rl::TrainedPolicy& trained, explain::ExplainerKind kind,
                                                 const std::vector<std::string>& observed_variables,
                                                 std::uint64_t seed);

struct RunEvaluation {
  EvalReport report;
  std::optional<double> cfs;  ///< where the env has a ground-truth SCM
  /// report_to_json plus "cfs", "cfs_states" and "attribution" (the policy's attribution matrix,
  /// explain::attribution_to_json; with a ground-truth SCM), "explainer", "screen" (when
  /// screened), "run", "global_step", "deterministic", "seed", and "traces" when every decision
  /// was explained: eval.json.
  json document;
};

/// Evaluates the run in `run` (load_trained_policy's errors; InputError("--explain", ...) when
/// traces are asked for on an env without a ground-truth SCM). Writes only the traces file.
RunEvaluation evaluate_run(const RunDir& run, const RunEvaluationOptions& options);

}  // namespace cpo::eval
