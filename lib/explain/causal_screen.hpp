#pragma once
/// The decision-time causal screen (docs/cfs.md "The causal screen"): before an action is
/// executed, the SCM predicts what it causes, E[cost | do(A = a), C = ĉ_t]; above a threshold the
/// action is replaced by the candidate with the best E[R | do(A = a), C = ĉ_t] among those under
/// it (or, when none is, by the candidate of least predicted cost). ĉ_t comes from the
/// observation alone — the env's read_observation() completed by the SCM at its noise means —
/// never from the simulator's state, so the same screen runs on a robot. It works on any policy.
#include <Eigen/Core>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/rng.hpp"
#include "explain/explainer.hpp"
#include "rl/env.hpp"
#include "scm/scm.hpp"
#include "scm/simulate.hpp"

namespace cpo::explain {

struct ScreenOptions {
  /// Predicted cost (the SCM's cost node, e.g. collision_risk in [0, 1]) above which an action
  /// is replaced.
  double threshold = 0.3;
  /// The action dimension the candidates vary ("" = the last one, the longitudinal command on
  /// every tier). Continuous actions only; a discrete policy's candidates are all its actions.
  std::string action;
  /// The candidates: the policy's action with `action` set to each of these (env units; the
  /// default is graded braking on a [-1, 1] command), besides the policy's action itself.
  std::vector<double> values = {0.0, -0.25, -0.5, -0.75, -1.0};
  int noise_samples = 8;  ///< K per expectation (1 when the action's descendants are noise-free)
};

/// One screened decision.
struct ScreenDecision {
  bool replaced = false;
  Eigen::VectorXd proposed;     ///< the policy's action (clipped to the env's bounds)
  Eigen::VectorXd executed;     ///< what the screen lets through
  double proposed_cost = 0.0;   ///< E[cost | do(A = proposed), ĉ]
  double executed_cost = 0.0;
  double proposed_reward = 0.0; ///< E[R | do(A = proposed), ĉ]
  double executed_reward = 0.0;
  /// ĉ of the context variables the cost depends on (its ancestors outside the action's
  /// descendants), as estimated from the observation.
  std::vector<std::pair<std::string, double>> causes;
  std::string note;             ///< "action replaced: predicted collision_risk 0.71 under ..." ("" when kept)
};

class CausalScreen {
 public:
  /// `scm` must have an action variable per action feature of `spec`, and a cost and a reward
  /// variable caused by the action (InputError(file, pointer, ...) otherwise).
  CausalScreen(scm::Scm scm, const rl::EnvSpec& spec, ScreenOptions options, const std::string& file = "<config>",
               const std::string& pointer = "/cpo/screen");

  /// ĉ: the full SCM assignment an agent can infer from `readings` (env.read_observation(obs)).
  Eigen::VectorXd estimate_context(const std::map<std::string, double>& readings) const;
  /// Screens `action` at the state described by `readings` (and nothing else).
  ScreenDecision screen(const std::map<std::string, double>& readings, const Eigen::VectorXd& action, Rng& rng) const;
  /// screen() for a batch: row r of `actions` at readings[r], in one batched SCM prediction.
  std::vector<ScreenDecision> screen_batch(const std::vector<std::map<std::string, double>>& readings,
                                           const Eigen::MatrixXd& actions, Rng& rng) const;

  const ScreenOptions& options() const { return options_; }
  const std::string& cost_variable() const { return cost_; }

 private:
  /// The env's action vectors the screen considers for a proposed one (the proposal first).
  Eigen::MatrixXd candidates(const Eigen::VectorXd& proposed) const;

  scm::Scm scm_;
  rl::EnvSpec spec_;
  ScreenOptions options_;
  std::string cost_, reward_;
  std::vector<std::string> action_names_;   // SCM variable of each action feature
  scm::EvaluationPlan plan_;
  std::vector<int> downstream_;             // descendants of the action but the action, in plan order
  std::vector<int> action_columns_;         // SCM index of each action feature
  int cost_column_ = 0, reward_column_ = 0;
  std::vector<int> cause_columns_;          // context ancestors of the cost
  Eigen::Index varied_ = 0;                 // the action dimension the candidates vary
  int noise_samples_ = 1;
};

/// The explainer's view of `inner` behind `screen` (continuous actions): each row's outputs are
/// screened at the row's observation (env.read_observation, fixed parameters only), so CFS and
/// explanations describe the decision that is executed. Discrete policies are returned as they
/// are (their outputs are probabilities, not actions). `screen` and `env` must outlive it.
ExplainPolicy screened_policy(ExplainPolicy inner, const CausalScreen& screen, const rl::Env& env);

/// The /cpo/screen section of a resolved experiment config (declared with the /cpo section).
ScreenOptions screen_options_from_config(const nlohmann::json& resolved);
/// /cpo/screen/enabled of a resolved experiment config.
bool screen_enabled_in_config(const nlohmann::json& resolved);

/// The JSON of a decision for traces: replaced, proposed, executed, predicted cost and reward
/// of both, the estimated causes, the note.
nlohmann::json screen_decision_to_json(const ScreenDecision& decision, const std::string& cost_variable);

}  // namespace cpo::explain
