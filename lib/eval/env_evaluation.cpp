#include "eval/env_evaluation.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"

namespace cpo::eval {
namespace {

const std::string kCommandLine = "<command line>";

}  // namespace

const std::vector<std::string>& env_policy_names() {
  static const std::vector<std::string> names = {"reference", "reference_observed", "random"};
  return names;
}

std::string to_string(EnvPolicy policy) { return env_policy_names().at(static_cast<std::size_t>(policy)); }

EnvPolicy parse_env_policy(const std::string& name) {
  const std::vector<std::string>& names = env_policy_names();
  const auto found = std::find(names.begin(), names.end(), name);
  if (found == names.end())
    throw InputError(kCommandLine, "--policy", "reference, reference_observed or random (got \"" + name + "\")");
  return static_cast<EnvPolicy>(found - names.begin());
}

std::unique_ptr<rl::Env> make_env_in_condition(const std::string& name, const std::string& condition) {
  std::unique_ptr<rl::Env> env = rl::make_env(name, json::object(), kCommandLine, "--env");
  if (!condition.empty()) {
    try {
      env->set_condition(condition);
    } catch (const InputError& error) {
      throw InputError(kCommandLine, "--condition", error.expected());
    }
  }
  return env;
}

EnvPolicyAgent make_env_policy_agent(const rl::Env& env, EnvPolicy policy, std::uint64_t seed) {
  EnvPolicyAgent result;
  result.label = "causal:" + to_string(policy);
  switch (policy) {
    case EnvPolicy::reference:
      result.agent = std::make_unique<ReferenceAgent>(env);
      if (env.ground_truth_scm()) result.view = explain::scm_controller_policy(explain::ground_truth_scm(env), env.spec());
      break;
    case EnvPolicy::reference_observed: {
      auto agent = std::make_unique<ObservedReferenceAgent>(env);  // it needs the SCM: InputError without one
      result.view = agent->view();
      result.agent = std::move(agent);
      break;
    }
    case EnvPolicy::random:
      result.agent = std::make_unique<RandomAgent>(seed);
      if (env.ground_truth_scm()) result.view = explain::constant_policy(env.spec());
      break;
  }
  return result;
}

EnvEvaluation evaluate_env_policy(const EnvEvaluationOptions& options) {
  const std::unique_ptr<rl::Env> env = make_env_in_condition(options.env, options.condition);
  const EnvPolicyAgent acting = make_env_policy_agent(*env, options.policy, options.eval.seed);
  EnvEvaluation result;
  result.report = evaluate(*env, *acting.agent, options.eval);
  result.document = report_to_json(result.report);
  if (acting.view) {
    explain::CfsRunOptions cfs_options;
    cfs_options.episodes = std::min(options.cfs_episodes, options.eval.episodes);
    cfs_options.seed = options.eval.seed;
    const explain::CfsReport cfs = explain::measure_cfs(*env, *acting.view, *acting.agent, cfs_options, acting.label);
    if (std::isfinite(cfs.cfs.cfs)) result.cfs = cfs.cfs.cfs;
    result.document.update(explain::cfs_document_fields(cfs));
  }
  result.document["policy"] = to_string(options.policy);
  result.document["seed"] = options.eval.seed;
  return result;
}

}  // namespace cpo::eval
