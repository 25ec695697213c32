#include "scm/simulate.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>
#include <string_view>
#include <unordered_map>

#include "core/error.hpp"
#include "core/stats.hpp"
#include "scm/graph.hpp"

namespace cpo::scm {

Intervention set_value(const std::string& variable, double value) {
  return {variable, InterventionKind::hard, Eigen::VectorXd::Constant(1, value)};
}

Intervention shift_value(const std::string& variable, double delta) {
  return {variable, InterventionKind::shift, Eigen::VectorXd::Constant(1, delta)};
}

namespace {

/// Variable name -> index, so that loops over edges and parents stay O(V + E) (variable_index
/// is a linear scan).
std::unordered_map<std::string_view, int> name_index(const Scm& scm) {
  std::unordered_map<std::string_view, int> index;
  index.reserve(scm.variables.size());
  for (std::size_t v = 0; v < scm.variables.size(); ++v) index.emplace(scm.variables[v].name, static_cast<int>(v));
  return index;
}

int index_in(const std::unordered_map<std::string_view, int>& index, const std::string& name) {
  const auto found = index.find(name);
  return found == index.end() ? -1 : found->second;
}

/// Interventions indexed by variable, checked against the model and the batch size.
std::vector<const Intervention*> index_interventions(const Scm& scm, const std::vector<Intervention>& interventions,
                                                     Eigen::Index n) {
  std::vector<const Intervention*> by_variable(scm.variables.size(), nullptr);
  const auto names = name_index(scm);
  for (const Intervention& intervention : interventions) {
    const int index = index_in(names, intervention.variable);
    if (index < 0) throw std::invalid_argument("intervention on unknown variable '" + intervention.variable + "'");
    if (intervention.values.size() != 1 && intervention.values.size() != n)
      throw std::invalid_argument("intervention on '" + intervention.variable + "' has " +
                                  std::to_string(intervention.values.size()) + " values for " + std::to_string(n) +
                                  " rows");
    if (by_variable[static_cast<std::size_t>(index)] != nullptr)
      throw std::invalid_argument("two interventions on '" + intervention.variable + "'");
    by_variable[static_cast<std::size_t>(index)] = &intervention;
  }
  return by_variable;
}

Eigen::VectorXd broadcast(const Eigen::VectorXd& values, Eigen::Index n) {
  return values.size() == 1 ? Eigen::VectorXd::Constant(n, values(0)) : values;
}

std::vector<Edge> cut_incoming(const Scm& scm, const std::vector<const Intervention*>& by_variable) {
  std::vector<Edge> kept;
  const auto names = name_index(scm);
  for (const Edge& edge : scm.edges) {
    const Intervention* intervention = by_variable[static_cast<std::size_t>(index_in(names, edge.second))];
    if (intervention == nullptr || intervention->kind != InterventionKind::hard) kept.push_back(edge);
  }
  return kept;
}

/// parents_index[v] = column indices of v's parents in the mechanism's parent order.
std::vector<std::vector<Eigen::Index>> parent_columns(const Scm& scm) {
  std::vector<std::vector<Eigen::Index>> columns(scm.variables.size());
  const auto names = name_index(scm);
  for (const auto& [name, mechanism] : scm.mechanisms)
    for (const std::string& parent : mechanism.parents)
      columns[static_cast<std::size_t>(index_in(names, name))].push_back(index_in(names, parent));
  return columns;
}

const Mechanism& mechanism_for(const Scm& scm, const Variable& variable) {
  const auto it = scm.mechanisms.find(variable.name);
  if (it == scm.mechanisms.end() || !is_evaluable(it->second)) require_mechanisms(scm);
  return it->second;
}

}  // namespace

Table simulate(const Scm& scm, Eigen::Index n, const std::vector<Intervention>& interventions, Rng& rng) {
  const std::vector<const Intervention*> by_variable = index_interventions(scm, interventions, n);
  const std::vector<std::vector<Eigen::Index>> columns = parent_columns(scm);
  Table table;
  for (const Variable& variable : scm.variables) table.columns.push_back(variable.name);
  table.values.resize(n, static_cast<Eigen::Index>(scm.variables.size()));
  for (const int v : topological_order(scm.variables, cut_incoming(scm, by_variable))) {
    const auto vi = static_cast<std::size_t>(v);
    const Intervention* intervention = by_variable[vi];
    if (intervention != nullptr && intervention->kind == InterventionKind::hard) {
      table.values.col(v) = broadcast(intervention->values, n);
      continue;
    }
    const Mechanism& mechanism = mechanism_for(scm, scm.variables[vi]);
    ParentBatch parents(n, static_cast<Eigen::Index>(columns[vi].size()));
    for (std::size_t p = 0; p < columns[vi].size(); ++p)
      parents.col(static_cast<Eigen::Index>(p)) = table.values.col(columns[vi][p]);
    table.values.col(v) = apply_mechanism(mechanism, parents, sample_noise(mechanism.noise, n, rng));
    if (intervention != nullptr) table.values.col(v) += broadcast(intervention->values, n);
  }
  return table;
}

Table sample(const Scm& scm, Eigen::Index n, Rng& rng) { return simulate(scm, n, {}, rng); }

EvaluationPlan evaluation_plan(const Scm& scm) { return {topological_order(scm.variables, scm.edges), parent_columns(scm)}; }

Eigen::VectorXd complete_assignment(const Scm& scm, const std::map<std::string, double>& known) {
  return complete_assignments(scm, evaluation_plan(scm), {known}).row(0).transpose();
}

Eigen::MatrixXd complete_assignments(const Scm& scm, const EvaluationPlan& plan,
                                     const std::vector<std::map<std::string, double>>& known) {
  const auto rows = static_cast<Eigen::Index>(known.size());
  const auto count = static_cast<Eigen::Index>(scm.variables.size());
  // The known values and where they are (a row may know a variable another row does not).
  Eigen::MatrixXd given = Eigen::MatrixXd::Zero(rows, count);
  Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic> is_known =
      Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic>::Constant(rows, count, false);
  std::unordered_map<std::string_view, int> index_of;
  for (std::size_t v = 0; v < scm.variables.size(); ++v) index_of.emplace(scm.variables[v].name, static_cast<int>(v));
  for (Eigen::Index r = 0; r < rows; ++r) {
    for (const auto& [name, value] : known[static_cast<std::size_t>(r)]) {
      const auto found = index_of.find(name);
      if (found == index_of.end()) throw std::invalid_argument("complete_assignment: unknown variable '" + name + "'");
      const int index = found->second;
      given(r, index) = value;
      is_known(r, index) = true;
    }
  }
  const std::vector<std::vector<Eigen::Index>>& columns = plan.parents;
  Eigen::MatrixXd values(rows, count);
  for (const int v : plan.order) {
    const auto vi = static_cast<std::size_t>(v);
    if (is_known.col(v).all()) {
      values.col(v) = given.col(v);
      continue;
    }
    const Mechanism& mechanism = mechanism_for(scm, scm.variables[vi]);
    ParentBatch parents(rows, static_cast<Eigen::Index>(columns[vi].size()));
    for (std::size_t p = 0; p < columns[vi].size(); ++p) parents.col(static_cast<Eigen::Index>(p)) = values.col(columns[vi][p]);
    values.col(v) = apply_mechanism(mechanism, parents, Eigen::VectorXd::Constant(rows, noise_mean(mechanism.noise)));
    for (Eigen::Index r = 0; r < rows; ++r)
      if (is_known(r, v)) values(r, v) = given(r, v);
  }
  return values;
}

Scm do_intervention(const Scm& scm, const std::vector<Intervention>& interventions) {
  const std::vector<const Intervention*> by_variable = index_interventions(scm, interventions, 1);
  Scm mutilated = scm;
  mutilated.edges = cut_incoming(scm, by_variable);
  for (const Intervention& intervention : interventions) {
    if (intervention.kind == InterventionKind::hard) {
      Mechanism constant;
      constant.intercept = intervention.values(0);
      mutilated.mechanisms[intervention.variable] = constant;
    } else {
      const auto it = mutilated.mechanisms.find(intervention.variable);
      if (it == mutilated.mechanisms.end())
        throw std::invalid_argument("shift intervention on '" + intervention.variable + "', which has no mechanism");
      it->second.offset += intervention.values(0);
    }
  }
  return mutilated;
}

Eigen::VectorXd expected_outcome(const Scm& scm, const Table& context, const std::vector<Intervention>& interventions,
                                 const std::string& outcome, int noise_samples, Rng& rng) {
  return expected_outcomes(scm, context, interventions, {outcome}, noise_samples, rng).col(0);
}

Eigen::MatrixXd expected_outcomes(const Scm& scm, const Table& context, const std::vector<Intervention>& interventions,
                                  const std::vector<std::string>& outcomes, int noise_samples, Rng& rng) {
  std::vector<int> outcome_index;
  for (const std::string& outcome : outcomes) {
    outcome_index.push_back(variable_index(scm, outcome));
    if (outcome_index.back() < 0) throw std::invalid_argument("unknown outcome variable '" + outcome + "'");
  }
  if (noise_samples < 1) throw std::invalid_argument("expected_outcome needs noise_samples >= 1");
  const Eigen::Index rows = context.values.rows();
  const Eigen::Index k = noise_samples;
  // Row i of the context becomes rows i, i + rows, ..., i + (k-1)·rows of one big batch, so the
  // K draws of row i are column i of the outcome reshaped to rows x K.
  std::vector<Intervention> batch;
  for (std::size_t c = 0; c < context.columns.size(); ++c)
    batch.push_back({context.columns[c], InterventionKind::hard,
                     context.values.col(static_cast<Eigen::Index>(c)).replicate(k, 1)});
  for (const Intervention& intervention : interventions)
    batch.push_back({intervention.variable, intervention.kind,
                     intervention.values.size() == 1 ? intervention.values : intervention.values.replicate(k, 1)});
  const Table draws = simulate(scm, rows * k, batch, rng);
  Eigen::MatrixXd means(rows, static_cast<Eigen::Index>(outcomes.size()));
  for (std::size_t o = 0; o < outcomes.size(); ++o) {
    const Eigen::Map<const Eigen::MatrixXd> per_row(draws.values.col(outcome_index[o]).data(), rows, k);
    means.col(static_cast<Eigen::Index>(o)) = per_row.rowwise().mean();
  }
  return means;
}

bool noise_free(const Scm& scm, const std::vector<std::string>& variables) {
  return std::all_of(variables.begin(), variables.end(), [&](const std::string& name) {
    const auto found = scm.mechanisms.find(name);
    return found != scm.mechanisms.end() && found->second.noise.type == NoiseType::none;
  });
}

// ---------------------------------------------------------------------------------------------
// Counterfactuals

namespace {

bool is_linear_gaussian(const Scm& scm) {
  if (scm.mechanisms.size() != scm.variables.size()) return false;
  for (const auto& [name, mechanism] : scm.mechanisms)
    if (mechanism.type != MechanismType::linear || mechanism.noise.type == NoiseType::uniform) return false;
  return true;
}

/// Exact counterfactual in X = B X + c + U, U ~ N(0, D): the noise posterior given the evidence
/// is Gaussian; the counterfactual outcome is linear in the noise.
CounterfactualResult gaussian_counterfactual(const Scm& scm, const std::map<std::string, double>& evidence,
                                             const std::vector<Intervention>& interventions, int outcome,
                                             const std::string& file) {
  const auto n = static_cast<Eigen::Index>(scm.variables.size());
  Eigen::MatrixXd b = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd c(n), d(n);
  for (Eigen::Index v = 0; v < n; ++v) {
    const Mechanism& mechanism = scm.mechanisms.at(scm.variables[static_cast<std::size_t>(v)].name);
    for (std::size_t p = 0; p < mechanism.parents.size(); ++p)
      b(v, variable_index(scm, mechanism.parents[p])) = mechanism.coef(static_cast<Eigen::Index>(p));
    c(v) = mechanism.intercept + mechanism.offset;
    d(v) = noise_variance(mechanism.noise);
  }
  const Eigen::MatrixXd identity = Eigen::MatrixXd::Identity(n, n);
  const Eigen::MatrixXd m = (identity - b).inverse();

  // Abduction: U | X_E = x_E.
  const auto e = static_cast<Eigen::Index>(evidence.size());
  Eigen::MatrixXd m_e(e, n);
  Eigen::VectorXd x_e(e);
  Eigen::Index row = 0;
  for (const auto& [name, value] : evidence) {
    m_e.row(row) = m.row(variable_index(scm, name));
    x_e(row++) = value;
  }
  const Eigen::MatrixXd dm = d.asDiagonal() * m_e.transpose();  // Cov(U, X_E)
  const Eigen::MatrixXd s = m_e * dm;                            // Cov(X_E)
  const Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> solver(s);
  const Eigen::VectorXd residual = x_e - m_e * c;
  const Eigen::VectorXd weights = solver.solve(residual);
  if ((s * weights - residual).norm() > 1e-8 * (1.0 + residual.norm()))
    throw InputError(file, "--evidence", "evidence with nonzero probability under the SCM (these values "
                                         "contradict its noise-free mechanisms)");
  const Eigen::VectorXd noise_mean = dm * weights;
  const Eigen::MatrixXd noise_cov = Eigen::MatrixXd(d.asDiagonal()) - dm * solver.solve(dm.transpose());

  // Action: the mutilated model; prediction: the outcome under the posterior noise.
  Eigen::MatrixXd b_do = b;
  Eigen::VectorXd c_do = c;
  Eigen::VectorXd keep_noise = Eigen::VectorXd::Ones(n);
  for (const Intervention& intervention : interventions) {
    const int v = variable_index(scm, intervention.variable);
    if (intervention.kind == InterventionKind::hard) {
      b_do.row(v).setZero();
      c_do(v) = intervention.values(0);
      keep_noise(v) = 0.0;
    } else {
      c_do(v) += intervention.values(0);
    }
  }
  const Eigen::RowVectorXd gain = (identity - b_do).inverse().row(outcome) * keep_noise.asDiagonal();
  const Eigen::RowVectorXd direct = (identity - b_do).inverse().row(outcome);
  const double variance = std::max(0.0, (gain * noise_cov * gain.transpose())(0, 0));
  return {direct.dot(c_do) + gain.dot(noise_mean), std::sqrt(variance), "gaussian_conditioning"};
}

CounterfactualResult abduction_counterfactual(const Scm& scm, const std::map<std::string, double>& evidence,
                                              const std::vector<Intervention>& interventions, int outcome,
                                              int noise_samples, Rng& rng, const std::string& file) {
  std::set<std::string> observed;
  for (const auto& [name, value] : evidence) observed.insert(name);
  std::string missing;
  for (const std::string& ancestor : ancestors(scm, observed))
    if (observed.count(ancestor) == 0) missing += (missing.empty() ? "" : ", ") + ancestor;
  if (!missing.empty())
    throw InputError(file, "--evidence",
                     "values for every ancestor of the evidence variables (missing: " + missing +
                         "); only linear-Gaussian SCMs are conditioned on partial evidence");
  std::set<std::string> intervened;
  for (const Intervention& intervention : interventions) intervened.insert(intervention.variable);
  const std::set<std::string> downstream = descendants(scm, intervened);

  // Abduction: evidence variables keep their exact noise; with ancestral evidence, the other
  // variables' noise is independent of the evidence, so it keeps its prior.
  const Eigen::Index k = noise_samples;
  std::vector<Intervention> world;
  std::vector<Intervention> recovered_noise;
  for (const auto& [name, value] : evidence) {
    const Mechanism* mechanism = nullptr;
    if (const auto it = scm.mechanisms.find(name); it != scm.mechanisms.end()) mechanism = &it->second;
    const bool recomputed = downstream.count(name) != 0 && intervened.count(name) == 0;
    if (!recomputed) {
      if (intervened.count(name) == 0) world.push_back({name, InterventionKind::hard, Eigen::VectorXd::Constant(1, value)});
      continue;
    }
    if (mechanism == nullptr) require_mechanisms(scm, file);
    if (!is_additive_noise(*mechanism))
      throw InputError(file, "--evidence",
                       "evidence on additive-noise variables only downstream of the intervention: the noise of \"" +
                           name + "\" (" + to_string(mechanism->type) + ") cannot be abducted");
    ParentBatch parents(1, static_cast<Eigen::Index>(mechanism->parents.size()));
    for (std::size_t p = 0; p < mechanism->parents.size(); ++p)
      parents(0, static_cast<Eigen::Index>(p)) = evidence.at(mechanism->parents[p]);
    const double noise = value - mechanism_signal(*mechanism, parents)(0) - mechanism->offset;
    recovered_noise.push_back({name, InterventionKind::shift, Eigen::VectorXd::Constant(1, noise)});
  }
  // Action + prediction: recomputed evidence variables get their mechanism with the abducted
  // noise (a noise-free copy shifted by the recovered noise).
  Scm counterfactual_model = scm;
  for (const Intervention& noise : recovered_noise) {
    Mechanism& mechanism = counterfactual_model.mechanisms.at(noise.variable);
    mechanism.noise = Noise{};
    world.push_back(noise);
  }
  for (const Intervention& intervention : interventions) {
    auto merged = std::find_if(world.begin(), world.end(), [&](const Intervention& w) { return w.variable == intervention.variable; });
    if (merged != world.end() && intervention.kind == InterventionKind::shift) merged->values(0) += intervention.values(0);
    else world.push_back(intervention);
  }
  const Table draws = simulate(counterfactual_model, k, world, rng);
  const Eigen::VectorXd y = draws.values.col(outcome);
  const double mean = y.mean();
  const double sd = standard_deviation(y, mean, Divisor::sample);
  return {mean, sd, "abduction"};
}

}  // namespace

CounterfactualResult counterfactual(const Scm& scm, const std::map<std::string, double>& evidence,
                                    const std::vector<Intervention>& interventions, const std::string& outcome,
                                    int noise_samples, Rng& rng, const std::string& file) {
  const int outcome_index = require_variable(scm, outcome, file, "--outcome");
  for (const auto& [name, value] : evidence) require_variable(scm, name, file, "--evidence");
  for (const Intervention& intervention : interventions) {
    require_variable(scm, intervention.variable, file, "--set");
    if (intervention.values.size() != 1)
      throw std::invalid_argument("counterfactual interventions take a single value");
  }
  if (noise_samples < 1) throw std::invalid_argument("counterfactual needs noise_samples >= 1");
  if (is_linear_gaussian(scm)) return gaussian_counterfactual(scm, evidence, interventions, outcome_index, file);
  return abduction_counterfactual(scm, evidence, interventions, outcome_index, noise_samples, rng, file);
}

}  // namespace cpo::scm
