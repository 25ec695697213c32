#pragma once
/// The evaluation of an env's own policies without a trained run (cpo-eval --env, cpo-cfs --env):
/// the env built by name in a named condition, its reference controller (on the true state or on
/// its inputs as estimated from the observation) or a uniform random policy acting on it, and the
/// explainer's view of that policy's decisions for its CFS.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/json.hpp"
#include "eval/episodes.hpp"
#include "explain/attribution.hpp"
#include "rl/env.hpp"

namespace cpo::eval {

/// The policies every env offers of its own (--policy).
enum class EnvPolicy {
  reference,           ///< the reference controller on the true state (ReferenceAgent)
  reference_observed,  ///< the reference controller on what the observation tells (ObservedReferenceAgent)
  random,              ///< uniform random actions (RandomAgent)
};

/// "reference", "reference_observed", "random": the names of the EnvPolicy values, in that order.
const std::vector<std::string>& env_policy_names();
std::string to_string(EnvPolicy policy);
/// The policy named `name`; InputError("<command line>", "--policy", ...) for any other name.
EnvPolicy parse_env_policy(const std::string& name);

/// The registered env `name` with its default options, in `condition` ("": the env's default).
/// An unknown env is InputError("<command line>", "--env", ...), an unknown condition
/// InputError("<command line>", "--condition", ...) listing the env's conditions.
std::unique_ptr<rl::Env> make_env_in_condition(const std::string& name, const std::string& condition);

/// One of an env's own policies, ready to act on it.
struct EnvPolicyAgent {
  std::unique_ptr<Agent> agent;
  /// The explainer's view of the agent's decisions, when the env has a ground-truth SCM: the
  /// SCM's controller (reference), the agent's own view (reference_observed) or a constant
  /// policy (random: its causal effects are all zero).
  std::optional<explain::ExplainPolicy> view;
  std::string label;  ///< the source of its attribution matrix: "causal:" + the policy's name
};

/// `policy` acting on `env` (which must outlive the result); the random policy draws from
/// `seed`. The agents' InputErrors (an env without a reference controller or SCM) name --policy.
EnvPolicyAgent make_env_policy_agent(const rl::Env& env, EnvPolicy policy, std::uint64_t seed);

struct EnvEvaluationOptions {
  std::string env;        ///< a registered env name
  std::string condition;  ///< "" = the env's default
  EnvPolicy policy = EnvPolicy::reference;
  /// Episodes, γ, and the seed of the episodes, of the random policy and of the CFS.
  EvalOptions eval;
  int cfs_episodes = explain::kCfsEpisodes;  ///< the first episodes CFS is measured over (at most eval.episodes)
};

struct EnvEvaluation {
  EvalReport report;
  std::optional<double> cfs;  ///< where the env has a ground-truth SCM
  /// report_to_json plus "cfs" and "cfs_states" (with a ground-truth SCM), "policy" and "seed":
  /// cpo-eval --env's document.
  json document;
};

/// Evaluates `options.policy` on `options.env` in `options.condition` over `options.eval`'s
/// episodes, and measures its CFS (explain::measure_cfs) where the env has a ground-truth SCM.
EnvEvaluation evaluate_env_policy(const EnvEvaluationOptions& options);

}  // namespace cpo::eval
