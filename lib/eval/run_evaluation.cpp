#include "eval/run_evaluation.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>

#include "core/error.hpp"
#include "explain/attribution.hpp"
#include "explain/root_cause.hpp"
#include "rl/causal_advantage.hpp"
#include "rl/experiment_config.hpp"

namespace cpo::eval {
namespace {

/// One decision's explanation record, made before the agent acts on `obs`.
using ExplainDecision = std::function<json(const Eigen::VectorXd& obs, const rl::Env& env, Rng& rng)>;

/// Wraps an agent: every decision is explained (causally, or post hoc; docs/cfs.md) and written
/// to the traces file inside act(), so the latency the episode runner measures includes the
/// explanation. The explanation comes first: it views the inner agent's decision before it acts
/// (a recurrent agent's state is then still h_{t-1}). It records the episode's decisions, and an
/// episode that ends in one of the env's failure modes gets a root-cause record after its
/// decisions (explain/root_cause.hpp), outside the measured latency.
class ExplainingAgent final : public Agent {
 public:
  /// `screened` is the inner agent when it is a ScreenedAgent (its decisions go into the trace).
  ExplainingAgent(Agent& inner, ExplainDecision explain, const std::filesystem::path& traces, std::uint64_t seed,
                  const ScreenedAgent* screened, const explain::RootCauseAnalyzer* root_causes)
      : inner_(inner), explain_(std::move(explain)), traces_(traces), rng_(seed), screened_(screened),
        root_causes_(root_causes), analysis_rng_(Rng::stream(seed, 0xfa11)) {}
  void begin_episode() override {
    inner_.begin_episode();
    ++episode_;
    step_ = 0;
    decisions_.clear();
  }
  Eigen::VectorXd act(const Eigen::VectorXd& obs, const rl::Env& env) override {
    json record = explain_(obs, env, rng_);
    record["type"] = "decision";
    record["episode"] = episode_ - 1;
    record["step"] = step_++;
    Eigen::VectorXd action = inner_.act(obs, env);
    if (screened_ != nullptr)
      record["screen"] = explain::screen_decision_to_json(screened_->last_decision(), screened_->screen().cost_variable());
    traces_.write(record);
    if (root_causes_ != nullptr) decisions_.push_back({env.scm_values(), action});
    return action;
  }
  void after_step(const rl::Step& step, const rl::Env& env) override {
    inner_.after_step(step, env);
    if (root_causes_ == nullptr || step.failure < 0) return;
    explain::FailureAnalysis analysis =
        root_causes_->analyze(decisions_, step.failure, static_cast<int>(decisions_.size()) - 1, analysis_rng_);
    analysis.episode = static_cast<int>(episode_ - 1);
    traces_.write(explain::failure_analysis_to_json(analysis));
    failures_.add(analysis);
  }
  const explain::FailureSummary& failures() const { return failures_; }

 private:
  Agent& inner_;
  ExplainDecision explain_;
  JsonLinesWriter traces_;
  Rng rng_;
  const ScreenedAgent* screened_;
  const explain::RootCauseAnalyzer* root_causes_;
  Rng analysis_rng_;
  std::vector<explain::RecordedDecision> decisions_;
  explain::FailureSummary failures_;
  long episode_ = 0;
  int step_ = 0;
};

}  // namespace

explain::PostHocExplainer run_post_hoc_explainer(rl::TrainedPolicy& trained, explain::ExplainerKind kind,
                                                 const std::vector<std::string>& observed_variables,
                                                 std::uint64_t seed) {
  const std::unique_ptr<rl::Env> env = rl::make_experiment_env(trained.config);  // the training condition
  PolicyAgent agent(trained, /*deterministic=*/true, seed);
  const Eigen::MatrixXd background = explain::rollout_observations(*env, agent, kBackgroundEpisodes, seed);
  explain::PostHocOptions options;
  options.seed = seed;
  return explain::PostHocExplainer(kind, env->spec(), observed_variables, background, options);
}

RunEvaluation evaluate_run(const RunDir& run, const RunEvaluationOptions& options) {
  rl::TrainedPolicy trained = rl::load_trained_policy(run);
  std::unique_ptr<rl::Env> env;
  if (options.env_options.empty()) {
    env = rl::make_experiment_env(trained.config, options.condition);
  } else {
    rl::ExperimentConfig evaluated = trained.config;
    for (const auto& [key, value] : options.env_options.items()) evaluated.env.options[key] = value;
    try {
      env = rl::make_experiment_env(evaluated, options.condition);
    } catch (const InputError& error) {
      if (error.file() != evaluated.file) throw;
      throw InputError("--env-option", error.location(), error.expected());
    }
  }
  const bool deterministic = options.deterministic.value_or(trained.config.eval.deterministic);
  const std::uint64_t seed = options.seed.value_or(trained.config.train.seed + 1);
  PolicyAgent agent(trained, deterministic, seed);
  const EvalOptions episodes{options.episodes > 0 ? options.episodes : trained.config.eval.episodes, seed,
                             trained.config.gamma()};
  const bool explainable = env->ground_truth_scm().has_value();
  if (options.traces && !explainable) throw InputError("--explain", "", "a run on an env with a ground-truth SCM");
  const bool post_hoc_kind = options.explainer != explain::ExplainerKind::causal;
  if (post_hoc_kind && !explainable) {
    throw InputError("--explainer", explain::to_string(options.explainer),
                     "a run on an env with a ground-truth SCM (CFS scores attributions against it)");
  }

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
  std::optional<explain::PostHocExplainer> post_hoc;
  if (post_hoc_kind) post_hoc.emplace(run_post_hoc_explainer(trained, options.explainer, explainer->observed_variables(), seed));
  json failures;
  if (options.traces) {
    ExplainDecision explain_decision = [&](const Eigen::VectorXd& obs, const rl::Env& at, Rng& rng) {
      if (!post_hoc) {
        json record = explain::explanation_to_json(explainer->explain(at, at.scm_values(), *view, rng));
        record["explainer"] = "causal";
        return record;
      }
      json record;
      post_hoc->attribution(*view, obs, rng, &record);
      return record;
    };
    std::optional<explain::RootCauseAnalyzer> root_causes;
    if (!env->spec().failure_modes.empty())
      root_causes.emplace(explain::ground_truth_scm(*env), explain::nominal_scm(*env), env->spec());
    ExplainingAgent explaining(acting, explain_decision, *options.traces, seed, screened ? &*screened_agent : nullptr,
                               root_causes ? &*root_causes : nullptr);
    result.report = evaluate(*env, explaining, episodes);
    if (root_causes) failures = explaining.failures().to_json();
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
  if (!failures.is_null()) result.document["failures"] = failures;
  if (explainable) {
    explain::CfsRunOptions cfs_options;
    cfs_options.episodes = std::min(options.cfs_episodes, episodes.episodes);
    cfs_options.seed = seed;
    const explain::CfsReport cfs =
        explain::measure_cfs(*env, *view, acting, cfs_options, explain::to_string(options.explainer) + ":" + run.root.string(),
                             post_hoc ? &*post_hoc : nullptr);
    if (std::isfinite(cfs.cfs.cfs)) result.cfs = cfs.cfs.cfs;
    result.document.update(explain::cfs_document_fields(cfs));
    result.document["attribution"] = explain::attribution_to_json(cfs.policy);
  }
  result.document["explainer"] = explain::to_string(options.explainer);
  if (!options.env_options.empty()) result.document["env_options"] = options.env_options;
  result.document["run"] = run.root.string();
  result.document["global_step"] = trained.global_step;
  result.document["deterministic"] = deterministic;
  result.document["seed"] = seed;
  return result;
}

}  // namespace cpo::eval
