#pragma once
/// Root-cause attribution of failed episodes (docs/cfs.md "Root causes of failures"): when an
/// episode ends in one of the env's failure modes (rl::FailureMode) whose SCM node gives the
/// failure's probability, the failure is attributed to the SCM ancestors of that node by
/// counterfactual necessity on the episode's recorded SCM values, and the intervention on the
/// agent's own actions that most lowers the failure's probability is proposed as a compensatory
/// strategy. Evaluation-time analysis in simulation: it reads the simulator's SCM values.
///
/// The counterfactual world of one decision (abduction–action–prediction, scm::counterfactual):
/// the recorded SCM values are the evidence (additive noise abducted from them); the actions are
/// held at what the agent took (the recorded values carry the reference controller's action, so
/// every query sets do(A = a_taken)); a cause X is then set to its nominal value, and the
/// failure node's expected value is the probability of the failure in that world. With the
/// failure drawn monotonically from its probability (F = 1[U < p]), the probability that the
/// failure would not have happened had X been nominal — the probability of necessity — is
/// PN_X = max(0, (p − p_X) / p), p the failure's probability with the taken actions and p_X with
/// X nominal; Φ_X = PN_X / Σ_Y PN_Y over the candidates. Causes are ranked by Φ; causes with the
/// same Φ (a 0/1 failure node makes several causes each fully necessary) by how abnormal their
/// value is, |x − nominal| / sd in the nominal model (Halpern & Hitchcock's "graded causation
/// and defaults": of two necessary causes, the one that departs from the default is the cause),
/// so a rated force that is constant in training and 40 % short now ranks before an object mass
/// within its training range.
#include <Eigen/Core>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/json.hpp"
#include "core/rng.hpp"
#include "rl/env.hpp"
#include "scm/scm.hpp"

namespace cpo::explain {

struct RootCauseOptions {
  /// The analyzed decision: the first of the final run of decisions at which the failure's
  /// probability (with the taken actions) was at least `onset` — when the failure became more
  /// likely than not; the run need not reach the last decision (a slipping object is lost some
  /// decisions after it slid); the last decision when it never was.
  double onset = 0.5;
  int max_lookback = 200;       ///< decisions searched back from the failure for that run
  int noise_samples = 32;       ///< draws of noise the evidence cannot pin down (threshold mechanisms)
  /// The compensatory strategies tried: each action dimension alone at these fractions of its
  /// range (0 = low bound, 1 = high bound), the others at the taken values; every choice of a
  /// discrete action.
  std::vector<double> action_grid = {0.0, 0.25, 0.5, 0.75, 1.0};
  int nominal_samples = 4096;   ///< rows of the nominal model sampled for the nominal values
  /// Per-variable overrides of the nominal value (e.g. a rated force); the rest are the mean
  /// (continuous) or the most frequent value (binary, categorical) in the nominal model.
  std::map<std::string, double> nominal_values;
};

/// One decision of an episode as recorded for the analysis.
struct RecordedDecision {
  Eigen::VectorXd values;  ///< env.scm_values() when the decision was made
  Eigen::VectorXd action;  ///< the action the agent took (as passed to env.step)
};

struct CauseEstimate {
  std::string variable;
  double value = 0.0;               ///< its recorded value at the analyzed decision
  double nominal = 0.0;
  double probability_after = 0.0;   ///< p_X: the failure's probability with the variable nominal
  double necessity = 0.0;           ///< PN_X
  double phi = 0.0;                 ///< Φ_X
  /// |value − nominal| / (its sd in the nominal model); +inf when the nominal model holds it
  /// constant and the value differs (written as null), 0 at the nominal value.
  double deviation = 0.0;
};

struct CompensatoryStrategy {
  std::string action;               ///< the action variable
  double taken = 0.0;               ///< what the agent did
  double value = 0.0;               ///< what the strategy does instead
  double probability_after = 0.0;   ///< the failure's probability then
  double beta = 0.0;                ///< (p − probability_after) / p: the share of the risk it removes
  std::string decision;             ///< how the value reads ("braking", ...), "" when unlabelled
};

struct FailureAnalysis {
  std::string event;                ///< the failure mode's name
  std::string failure_variable;     ///< its SCM node ("" when it has none)
  int episode = 0;
  int step = 0;                     ///< the step (0-based) that ended the episode in failure
  int analyzed_step = -1;           ///< the decision analyzed (-1: not attributed)
  double probability = 0.0;         ///< p at the analyzed decision
  bool attributed = false;          ///< causes were ranked (a node, a decision, p > 0, some PN > 0)
  std::string reason;               ///< why not, when not attributed
  std::vector<CauseEstimate> causes;  ///< by Φ, largest first
  std::optional<CompensatoryStrategy> strategy;
  std::string sentence;
};

class RootCauseAnalyzer {
 public:
  /// `truth` is the SCM of the evaluated condition (variables in env.scm_values() order),
  /// `nominal_model` the one whose typical values are "nominal" (the env's training condition).
  RootCauseAnalyzer(scm::Scm truth, const scm::Scm& nominal_model, const rl::EnvSpec& spec,
                    RootCauseOptions options = {});

  /// Analyzes an episode that ended in failure mode `failure` (an index into
  /// spec.failure_modes) at step `failure_step`; `decisions` are the episode's decisions in
  /// order (decision k was made before step k).
  FailureAnalysis analyze(const std::vector<RecordedDecision>& decisions, int failure, int failure_step,
                          Rng& rng) const;

  /// The failure's probability at a recorded decision with the actions it took (with
  /// do(extra) added, e.g. a cause at its nominal value or another action).
  double failure_probability(const RecordedDecision& decision, const std::string& failure_variable,
                             const std::map<std::string, double>& extra, Rng& rng) const;

  const std::map<std::string, double>& nominal_values() const { return nominal_; }
  /// The candidate causes of a failure mode: its node's ancestors that are neither actions,
  /// descendants of the actions nor the mode's preconditions (FailureMode::given), in SCM order.
  std::vector<std::string> candidates(const rl::FailureMode& mode) const;

 private:
  scm::Scm truth_;
  rl::EnvSpec spec_;
  RootCauseOptions options_;
  std::map<std::string, double> nominal_;
  std::map<std::string, double> nominal_sd_;  ///< each variable's sd in the nominal model
  std::vector<std::string> action_variables_;
};

/// The env's nominal model: its ground-truth SCM in its default (first) condition.
scm::Scm nominal_scm(const rl::Env& env);

/// The JSON record of an analysis (traces.jsonl's "type": "failure" lines, docs/cfs.md).
json failure_analysis_to_json(const FailureAnalysis& analysis);

/// Counts over an evaluation's failures, for its eval.json ("failures").
class FailureSummary {
 public:
  void add(const FailureAnalysis& analysis);
  json to_json() const;

 private:
  int failures_ = 0, attributed_ = 0;
  std::map<std::string, int> events_, top_causes_, strategies_;
  double top_phi_sum_ = 0.0, beta_sum_ = 0.0;
  int strategies_found_ = 0;
};

}  // namespace cpo::explain
