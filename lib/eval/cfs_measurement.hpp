#pragma once
/// The Causal Fidelity Score of a policy on its env (cpo-cfs --run, cpo-cfs --env; docs/cfs.md):
/// episodes played by a trained run's policy (acting with its mode) or by one of the env's own
/// policies, with both attribution matrices and their CFS.
#include <string>

#include "core/json.hpp"
#include "core/run_dir.hpp"
#include "eval/env_evaluation.hpp"
#include "explain/attribution.hpp"

namespace cpo::eval {

struct CfsMeasurement {
  explain::CfsReport report;
  std::string env;        ///< the env's name
  std::string condition;  ///< the condition it was measured in
  std::string policy;     ///< the env policy's name, or the run directory
  std::string label;      ///< the policy matrix's source: "causal:" + policy
  /// cfs_to_json(report.cfs) plus "env", "condition", "policy", "episodes", "states",
  /// "mean_return", "seconds", "policy_matrix" and "truth_matrix" (attribution_to_json):
  /// cpo-cfs --json's document.
  json document;
};

/// CFS of `policy` acting on the env `env` in `condition` ("": the env's default), over
/// `options`. InputError for an unknown env or condition (make_env_in_condition) or an env
/// without a ground-truth SCM (explain::ground_truth_scm).
CfsMeasurement measure_env_policy_cfs(const std::string& env, const std::string& condition, EnvPolicy policy,
                                      const explain::CfsRunOptions& options);

/// CFS of the policy trained in `run` acting deterministically (its mode) on the run's env in
/// `condition` ("": the run's /env/condition), over `options` (its seed also the agent's).
/// With a post-hoc `explainer` (shap, lime) the policy's attributions are that explainer's, its
/// background from the run's own episodes (run_post_hoc_explainer).
CfsMeasurement measure_run_cfs(const RunDir& run, const std::string& condition, const explain::CfsRunOptions& options,
                               explain::ExplainerKind explainer = explain::ExplainerKind::causal);

}  // namespace cpo::eval
