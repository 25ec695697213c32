#include "eval/cfs_measurement.hpp"

#include <memory>

#include "eval/run_evaluation.hpp"
#include "rl/experiment_config.hpp"
#include "rl/ppo.hpp"

namespace cpo::eval {
namespace {

/// Plays `options.episodes` with `agent` on `env`, explaining `view`, and fills the document.
CfsMeasurement measure(rl::Env& env, const explain::ExplainPolicy& view, Agent& agent,
                       const explain::CfsRunOptions& options, std::string policy,
                       const explain::PostHocExplainer* post_hoc = nullptr) {
  CfsMeasurement result;
  result.policy = std::move(policy);
  result.label = (post_hoc != nullptr ? explain::to_string(post_hoc->kind()) : std::string("causal")) + ":" + result.policy;
  result.report = explain::measure_cfs(env, view, agent, options, result.label, post_hoc);
  result.env = env.spec().name;
  result.condition = env.condition();
  result.document = explain::cfs_to_json(result.report.cfs);
  result.document["env"] = result.env;
  result.document["condition"] = result.condition;
  result.document["policy"] = result.policy;
  result.document["explainer"] = post_hoc != nullptr ? explain::to_string(post_hoc->kind()) : std::string("causal");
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

CfsMeasurement measure_run_cfs(const RunDir& run, const std::string& condition, const explain::CfsRunOptions& options,
                               explain::ExplainerKind explainer) {
  rl::TrainedPolicy trained = rl::load_trained_policy(run);
  const std::unique_ptr<rl::Env> env = rl::make_experiment_env(trained.config, condition);
  PolicyAgent agent(trained, /*deterministic=*/true, options.seed);
  if (explainer == explain::ExplainerKind::causal) {
    return measure(*env, agent.explain_policy(env->spec()), agent, options, run.root.string());
  }
  const explain::CausalExplainer rows(explain::ground_truth_scm(*env), env->spec());
  const explain::PostHocExplainer post_hoc = run_post_hoc_explainer(trained, explainer, rows.observed_variables(), options.seed);
  return measure(*env, agent.explain_policy(env->spec()), agent, options, run.root.string(), &post_hoc);
}

}  // namespace cpo::eval
