#include "eval/cfs_measurement.hpp"

#include <memory>

#include "rl/experiment_config.hpp"
#include "rl/ppo.hpp"

namespace cpo::eval {
namespace {

/// Plays `options.episodes` with `agent` on `env`, explaining `view`, and fills the document.
CfsMeasurement measure(rl::Env& env, const explain::ExplainPolicy& view, Agent& agent,
                       const explain::CfsRunOptions& options, std::string policy) {
  CfsMeasurement result;
  result.policy = std::move(policy);
  result.label = "causal:" + result.policy;
  result.report = explain::measure_cfs(env, view, agent, options, result.label);
  result.env = env.spec().name;
  result.condition = env.condition();
  result.document = explain::cfs_to_json(result.report.cfs);
  result.document["env"] = result.env;
  result.document["condition"] = result.condition;
  result.document["policy"] = result.policy;
  result.document["episodes"] = options.episodes;
  result.document["states"] = result.report.states;
  result.document["mean_return"] = result.report.mean_return;
  result.document["seconds"] = result.report.seconds;
  result.document["policy_matrix"] = explain::attribution_to_json(result.report.policy);
  result.document["truth_matrix"] = explain::attribution_to_json(result.report.truth);
  return result;
}

}  // namespace

CfsMeasurement measure_env_policy_cfs(const std::string& env_name, const std::string& condition, EnvPolicy policy,
                                      const explain::CfsRunOptions& options) {
  const std::unique_ptr<rl::Env> env = make_env_in_condition(env_name, condition);
  explain::ground_truth_scm(*env);  // CFS needs one: say so before any agent's own complaint
  const EnvPolicyAgent acting = make_env_policy_agent(*env, policy, options.seed);
  return measure(*env, *acting.view, *acting.agent, options, to_string(policy));
}

CfsMeasurement measure_run_cfs(const RunDir& run, const std::string& condition, const explain::CfsRunOptions& options) {
  rl::TrainedPolicy trained = rl::load_trained_policy(run);
  const std::unique_ptr<rl::Env> env = rl::make_experiment_env(trained.config, condition);
  PolicyAgent agent(trained, /*deterministic=*/true, options.seed);
  return measure(*env, agent.explain_policy(env->spec()), agent, options, run.root.string());
}

}  // namespace cpo::eval
