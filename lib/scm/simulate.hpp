#pragma once
/// Simulation of an SCM: ancestral sampling, interventions (hard and shift, scalar or one value
/// per row), the batched interventional expectation CPO's causal advantage needs, and
/// counterfactuals by abduction–action–prediction.
#include <map>
#include <string>
#include <vector>

#include "core/rng.hpp"
#include "scm/scm.hpp"
#include "scm/table.hpp"

namespace cpo::scm {

enum class InterventionKind {
  hard,   ///< do(X := x): X's incoming edges are cut, X takes the value
  shift,  ///< do(X := f(pa) + δ): X keeps its mechanism and noise, the value moves by δ
};

/// One intervention. `values` has one entry (every row) or one entry per simulated row.
struct Intervention {
  std::string variable;
  InterventionKind kind = InterventionKind::hard;
  Eigen::VectorXd values;  ///< hard: the value x; shift: the offset δ (variable's units)
};

/// A hard intervention with one value for every row.
Intervention set_value(const std::string& variable, double value);
/// A shift intervention with one offset for every row.
Intervention shift_value(const std::string& variable, double delta);

/// Ancestral sampling: `n` rows, columns in variable order. Needs a mechanism for every variable.
Table sample(const Scm& scm, Eigen::Index n, Rng& rng);

/// Samples `n` rows of the intervened model. Variables under a hard intervention need no
/// mechanism. Equal, draw for draw, to sample(do_intervention(scm, interventions), n, rng) when
/// every intervention has a single value.
Table simulate(const Scm& scm, Eigen::Index n, const std::vector<Intervention>& interventions, Rng& rng);

/// The mutilated model of do(interventions) with single values: edges into hard-intervened
/// variables removed and their mechanism a noise-free constant; shifted mechanisms get offset δ.
Scm do_intervention(const Scm& scm, const std::vector<Intervention>& interventions);

/// E[outcome | do(interventions), context] for every row of `context`, each averaged over
/// `noise_samples` independent draws of the exogenous noise: CPO's E[R | do(A = a_t), C = c_t]
/// for a batch of states at once. `context` columns (any subset of variables) are held at their
/// per-row values, as hard interventions; `interventions` values have 1 or context.rows()
/// entries. Variables neither in the context nor intervened are sampled from their mechanisms
/// (this is conditioning on the context when the context holds all of their ancestors that
/// are not descendants of the interventions). Returns context.rows() values.
Eigen::VectorXd expected_outcome(const Scm& scm, const Table& context,
                                 const std::vector<Intervention>& interventions, const std::string& outcome,
                                 int noise_samples, Rng& rng);
/// The same for several outcomes from one simulation: context.rows() x outcomes.size(), column o
/// the expectation of outcomes[o].
Eigen::MatrixXd expected_outcomes(const Scm& scm, const Table& context,
                                  const std::vector<Intervention>& interventions,
                                  const std::vector<std::string>& outcomes, int noise_samples, Rng& rng);
/// Whether every one of `variables` has a mechanism without noise (then, given its parents, one
/// draw of an expectation over the noise is exact).
bool noise_free(const Scm& scm, const std::vector<std::string>& variables);

/// One full assignment from a partial one: the `known` variables keep their values and every
/// other variable, in topological order, takes its mechanism's value at its parents with the
/// noise at its mean (the prior's centre for roots). What an agent can say about the variables
/// it cannot read, given those it can (e.g. road friction from a rain reading). Returns the
/// values in variable order; std::invalid_argument for an unknown name, InputError when an
/// unknown variable has no mechanism.
Eigen::VectorXd complete_assignment(const Scm& scm, const std::map<std::string, double>& known);
/// What batched evaluation of an SCM's mechanisms needs, computed once for repeated use: a
/// topological order of the variables and each variable's parent columns (mechanism order).
struct EvaluationPlan {
  std::vector<int> order;
  std::vector<std::vector<Eigen::Index>> parents;
};
EvaluationPlan evaluation_plan(const Scm& scm);

/// complete_assignment for a batch: row r of the result (rows x variables) completes known[r],
/// with each mechanism applied once to the whole batch. `plan` is evaluation_plan(scm).
Eigen::MatrixXd complete_assignments(const Scm& scm, const EvaluationPlan& plan,
                                     const std::vector<std::map<std::string, double>>& known);

/// The answer of a counterfactual query.
struct CounterfactualResult {
  double estimate = 0.0;  ///< E[outcome in the counterfactual world | evidence]
  double sd = 0.0;        ///< posterior standard deviation of the counterfactual outcome
  std::string method;     ///< "gaussian_conditioning" or "abduction"
};

/// E[outcome_{do(interventions)} | evidence] by abduction–action–prediction.
/// Linear-Gaussian models (every mechanism linear with gaussian or no noise): exact, for any
/// evidence (the noise posterior by Gaussian conditioning). Other additive-noise models: the
/// evidence must hold every ancestor of each evidence variable, so that the noise of the evidence
/// variables is recovered exactly and the rest is drawn from its prior (`noise_samples` draws).
/// A threshold variable in the evidence downstream of an intervention, missing ancestors, or
/// evidence of probability zero are cpo::InputError(file, "--evidence", ...).
CounterfactualResult counterfactual(const Scm& scm, const std::map<std::string, double>& evidence,
                                    const std::vector<Intervention>& interventions, const std::string& outcome,
                                    int noise_samples, Rng& rng, const std::string& file = "<command line>");

}  // namespace cpo::scm
