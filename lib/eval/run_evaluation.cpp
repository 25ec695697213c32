#include "eval/run_evaluation.hpp"

#include <algorithm>
#include <memory>

#include "core/error.hpp"
#include "explain/attribution.hpp"
#include "rl/causal_advantage.hpp"
#include "rl/experiment_config.hpp"

namespace cpo::eval {
namespace {

/// Wraps an agent: every decision is explained causally (docs/cfs.md) and written to the traces
/// file inside act(), so the latency the episode runner measures includes the explanation. The
/// explanation comes first: `policy` views the inner agent's decision before it acts (a
/// recurrent agent's state is then still h_{t-1}).
class ExplainingAgent final : public Agent {
 public:
  /// `screened` is the inner agent when it is a ScreenedAgent (its decisions go into the trace).
  ExplainingAgent(Agent& inner, explain::CausalExplainer& explainer, explain::ExplainPolicy policy,
                  const std::filesystem::path& traces, std::uint64_t seed, const ScreenedAgent* screened)
      : inner_(inner), explainer_(explainer), policy_(std::move(policy)), traces_(traces), rng_(seed),
        screened_(screened) {}
  void begin_episode() override {
    inner_.begin_episode();
    ++episode_;
    step_ = 0;
  }
  Eigen::VectorXd act(const Eigen::VectorXd& obs, const rl::Env& env) override {
    json record = explain::explanation_to_json(explainer_.explain(env, env.scm_values(), policy_, rng_));
    record["episode"] = episode_ - 1;
    record["step"] = step_++;
    Eigen::VectorXd action = inner_.act(obs, env);
    if (screened_ != nullptr)
      record["screen"] = explain::screen_decision_to_json(screened_->last_decision(), screened_->screen().cost_variable());
    traces_.write(record);
    return action;
  }

 private:
  Agent& inner_;
  explain::CausalExplainer& explainer_;
  explain::ExplainPolicy policy_;
  JsonLinesWriter traces_;
  Rng rng_;
  const ScreenedAgent* screened_;
  long episode_ = 0;
  int step_ = 0;
};

}  // namespace

RunEvaluation evaluate_run(const RunDir& run, const RunEvaluationOptions& options) {
  rl::TrainedPolicy trained = rl::load_trained_policy(run);
  const std::unique_ptr<rl::Env> env = rl::make_experiment_env(trained.config, options.condition);
  const bool deterministic = options.deterministic.value_or(trained.config.eval.deterministic);
  const std::uint64_t seed = options.seed.value_or(trained.config.train.seed + 1);
  PolicyAgent agent(trained, deterministic, seed);
  const EvalOptions episodes{options.episodes > 0 ? options.episodes : trained.config.eval.episodes, seed,
                             trained.config.ppo.gamma};
  const bool explainable = env->ground_truth_scm().has_value();
  if (options.traces && !explainable) throw InputError("--explain", "", "a run on an env with a ground-truth SCM");

  // The screen, when on, stands between the policy and the env in every episode below.
  const bool screened = options.screen.value_or(explain::screen_enabled_in_config(trained.config.resolved));
  std::optional<explain::CausalScreen> screen;
  std::optional<ScreenedAgent> screened_agent;
  if (screened) {
    bool learned = false;
    const std::string source = trained.config.resolved.at("cpo").at("scm").get<std::string>();
    scm::Scm model = rl::resolve_scm_source(source, *env, trained.config.file, "/cpo", learned);
    if (learned)
      throw InputError(trained.config.file, "/cpo/scm", "ground_truth or expert:FILE for the screen (a learned SCM is "
                                                        "fit during training; give its spec as expert:FILE)");
    screen.emplace(std::move(model), env->spec(), explain::screen_options_from_config(trained.config.resolved),
                   trained.config.file, "/cpo/screen");
    screened_agent.emplace(agent, *screen, seed);
  }
  Agent& acting = screened ? static_cast<Agent&>(*screened_agent) : agent;

  RunEvaluation result;
  std::optional<explain::CausalExplainer> explainer;
  std::optional<explain::ExplainPolicy> view;
  if (explainable) {
    explainer.emplace(explain::ground_truth_scm(*env), env->spec(), explain::default_explainer_options(env->spec()));
    view = agent.explain_policy(env->spec());
    if (screened) view = explain::screened_policy(*view, *screen, *env);
  }
  if (options.traces) {
    ExplainingAgent explaining(acting, *explainer, *view, *options.traces, seed,
                               screened ? &*screened_agent : nullptr);
    result.report = evaluate(*env, explaining, episodes);
  } else {
    result.report = evaluate(*env, acting, episodes);
  }
  result.document = report_to_json(result.report);
  if (screened) {
    result.document["screen"] = {
        {"enabled", true},
        {"threshold", screen->options().threshold},
        {"replaced_fraction", screened_agent->decisions() > 0 ? static_cast<double>(screened_agent->replacements()) /
                                                                    static_cast<double>(screened_agent->decisions())
                                                              : 0.0}};
  }
  if (options.traces) result.document["traces"] = options.traces->string();
  if (explainable) {
    explain::CfsRunOptions cfs_options;
    cfs_options.episodes = std::min(options.cfs_episodes, episodes.episodes);
    cfs_options.seed = seed;
    const explain::CfsReport cfs = explain::measure_cfs(*env, *view, acting, cfs_options, "causal:" + run.root.string());
    result.cfs = cfs.cfs.cfs;
    result.document["cfs"] = cfs.cfs.cfs;
    result.document["cfs_states"] = cfs.states;
    result.document["attribution"] = explain::attribution_to_json(cfs.policy);
  }
  result.document["run"] = run.root.string();
  result.document["global_step"] = trained.global_step;
  result.document["deterministic"] = deterministic;
  result.document["seed"] = seed;
  return result;
}

}  // namespace cpo::eval
