#include "scm/perturb.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <set>

#include "core/error.hpp"
#include "core/rng.hpp"
#include "scm/graph.hpp"
#include "scm/simulate.hpp"

namespace cpo::scm {

PerturbKind parse_perturb_kind(const std::string& name, const std::string& file, const std::string& location) {
  for (PerturbKind kind : {PerturbKind::edges, PerturbKind::omit_confounder, PerturbKind::functional_form})
    if (name == to_string(kind)) return kind;
  throw InputError(file, location, "\"edges\", \"omit_confounder\" or \"functional_form\", not \"" + name + "\"");
}

std::string to_string(PerturbKind kind) {
  switch (kind) {
    case PerturbKind::edges: return "edges";
    case PerturbKind::omit_confounder: return "omit_confounder";
    case PerturbKind::functional_form: return "functional_form";
  }
  return "edges";
}

namespace {

constexpr Eigen::Index kMomentSamples = 20000;

template <typename T>
void shuffle(std::vector<T>& items, Rng& rng) {
  for (std::size_t i = items.size(); i > 1; --i) std::swap(items[i - 1], items[rng.below(i)]);
}

/// The coefficient of `parent` in a linear or threshold mechanism, if it has one.
std::optional<double> coefficient(const Mechanism& mechanism, const std::string& parent) {
  if (mechanism.type != MechanismType::linear && mechanism.type != MechanismType::threshold) return std::nullopt;
  const auto it = std::find(mechanism.parents.begin(), mechanism.parents.end(), parent);
  if (it == mechanism.parents.end()) return std::nullopt;
  return mechanism.coef(it - mechanism.parents.begin());
}

double mean_abs_coefficient(const Scm& scm) {
  double sum = 0.0;
  int count = 0;
  for (const auto& [name, mechanism] : scm.mechanisms)
    for (const std::string& parent : mechanism.parents)
      if (const auto beta = coefficient(mechanism, parent)) {
        sum += std::abs(*beta);
        ++count;
      }
  return count == 0 ? 1.0 : sum / count;
}

/// `old` re-expressed over `parents`; `new_coefficient(p)` gives the coefficient of a parent
/// the old mechanism does not know.
template <typename CoefficientFn>
Mechanism rebuild(const Mechanism& old, const std::vector<std::string>& parents, CoefficientFn new_coefficient) {
  Mechanism out = old;
  out.parents = parents;
  const bool keeps_coefficients = old.type == MechanismType::linear || old.type == MechanismType::threshold;
  if (old.type == MechanismType::product) {
    out.factors.clear();
    for (const std::string& factor : old.factors)
      if (std::find(parents.begin(), parents.end(), factor) != parents.end()) out.factors.push_back(factor);
    for (const std::string& parent : parents)
      if (std::find(old.parents.begin(), old.parents.end(), parent) == old.parents.end()) out.factors.push_back(parent);
    if (!out.factors.empty()) return out;
    out.type = MechanismType::linear;
    out.intercept = old.scale;
  } else if (!keeps_coefficients) {
    // An mlp's or a C++ function's inputs cannot be re-wired: the variable gets a linear mechanism.
    out = Mechanism{};
    out.parents = parents;
    out.noise = old.noise;
    out.offset = old.offset;
  }
  out.coef.resize(static_cast<Eigen::Index>(parents.size()));
  for (std::size_t i = 0; i < parents.size(); ++i) {
    const auto kept = keeps_coefficients ? coefficient(old, parents[i]) : std::nullopt;
    out.coef(static_cast<Eigen::Index>(i)) = kept ? *kept : new_coefficient(parents[i]);
  }
  return out;
}

void check_fraction(double magnitude, bool allow_zero, const std::string& what) {
  if (!std::isfinite(magnitude) || magnitude < 0.0 || magnitude > 1.0 || (!allow_zero && magnitude == 0.0))
    throw InputError("<command line>", "--magnitude",
                     std::string(allow_zero ? "a fraction in [0, 1]" : "a fraction in (0, 1]") + " of " + what);
}

bool adjacent(const std::vector<Edge>& edges, const std::string& a, const std::string& b) {
  return std::any_of(edges.begin(), edges.end(), [&](const Edge& e) {
    return (e.first == a && e.second == b) || (e.first == b && e.second == a);
  });
}

void perturb_edges(PerturbResult& result, const Scm& scm, double magnitude, Rng& rng) {
  check_fraction(magnitude, true, "the edges to change");
  const auto changes = static_cast<std::size_t>(std::lround(magnitude * static_cast<double>(scm.edges.size())));
  std::vector<Edge> pool = scm.edges;
  shuffle(pool, rng);
  std::vector<Edge> edges = scm.edges;
  std::vector<std::string> names;
  for (const Variable& variable : scm.variables) names.push_back(variable.name);
  std::size_t next = 0;
  for (std::size_t change = 0; change < changes; ++change) {
    std::uint64_t op = rng.below(3);  // 0 reverse, 1 remove, 2 add
    if (op == 2) {
      // Orienting a new edge along a topological order can never close a cycle; a pair adjacent
      // in the original graph would undo or duplicate another change.
      const std::vector<int> order = topological_order(scm.variables, edges);
      std::vector<Edge> candidates;
      for (std::size_t i = 0; i < order.size(); ++i)
        for (std::size_t j = i + 1; j < order.size(); ++j) {
          const std::string& from = names[static_cast<std::size_t>(order[i])];
          const std::string& to = names[static_cast<std::size_t>(order[j])];
          if (!adjacent(edges, from, to) && !adjacent(scm.edges, from, to)) candidates.emplace_back(from, to);
        }
      if (candidates.empty()) {
        op = 1;
      } else {
        const Edge added = candidates[rng.below(candidates.size())];
        edges.push_back(added);
        result.added.push_back(added);
        continue;
      }
    }
    const Edge edge = pool[next++];
    const auto at = std::find(edges.begin(), edges.end(), edge);
    if (op == 0) {
      *at = {edge.second, edge.first};
      if (find_cycle(names, edges).empty()) {
        result.reversed.push_back(edge);
        continue;
      }
    }
    edges.erase(std::find(edges.begin(), edges.end(), op == 0 ? Edge{edge.second, edge.first} : edge));
    result.removed.push_back(edge);
  }
  result.scm.edges = edges;

  const double typical = mean_abs_coefficient(scm);
  for (auto& [name, mechanism] : result.scm.mechanisms) {
    const std::vector<std::string> parents = parents_of(result.scm, name);
    std::vector<std::string> before = mechanism.parents, after = parents;
    std::sort(before.begin(), before.end());
    std::sort(after.begin(), after.end());
    if (before == after) continue;
    const std::string child = name;
    mechanism = rebuild(mechanism, parents, [&](const std::string& parent) {
      // A reversed edge child -> parent carries its coefficient over to parent -> child.
      const auto original = scm.mechanisms.find(parent);
      if (original != scm.mechanisms.end())
        if (const auto beta = coefficient(original->second, child)) return *beta;
      return rng.bernoulli(0.5) ? typical : -typical;
    });
  }
}

/// Mean and variance of one variable, from samples of the sub-model of it and its ancestors.
std::pair<double, double> moments(const Scm& scm, const std::string& name, Rng& rng, const std::string& file) {
  const std::set<std::string> keep = ancestors(scm, {name});
  Scm sub;
  for (const Variable& variable : scm.variables)
    if (keep.count(variable.name) != 0) sub.variables.push_back(variable);
  for (const Edge& edge : scm.edges)
    if (keep.count(edge.second) != 0) sub.edges.push_back(edge);
  for (const auto& [variable, mechanism] : scm.mechanisms)
    if (keep.count(variable) != 0) sub.mechanisms.emplace(variable, mechanism);
  for (const std::string& needed : keep)
    if (sub.mechanisms.count(needed) == 0)
      throw InputError(file, "/mechanisms/" + needed,
                       "a mechanism for \"" + needed + "\", needed to marginalize \"" + name + "\" out of its children");
  const Eigen::VectorXd values = sample(sub, kMomentSamples, rng).values.col(variable_index(sub, name));
  const double mean = values.mean();
  return {mean, (values.array() - mean).square().sum() / static_cast<double>(values.size() - 1)};
}

void marginalize(Mechanism& mechanism, const std::string& confounder, double mean, double var,
                 const std::string& child, const std::string& file) {
  const auto it = std::find(mechanism.parents.begin(), mechanism.parents.end(), confounder);
  const auto column = it - mechanism.parents.begin();
  std::vector<std::string> parents = mechanism.parents;
  parents.erase(parents.begin() + column);
  switch (mechanism.type) {
    case MechanismType::linear:
    case MechanismType::threshold: {
      const double beta = mechanism.coef(column);
      const double noise_var = noise_variance(mechanism.noise) + beta * beta * var;
      mechanism.intercept += beta * mean + noise_mean(mechanism.noise);
      mechanism.noise = noise_var > 0.0 ? Noise{NoiseType::gaussian, std::sqrt(noise_var), 0.0, 0.0} : Noise{};
      Eigen::VectorXd coef(mechanism.coef.size() - 1);
      coef << mechanism.coef.head(column), mechanism.coef.tail(mechanism.coef.size() - column - 1);
      mechanism.coef = coef;
      break;
    }
    case MechanismType::product: {
      std::vector<std::string> factors;
      for (const std::string& factor : mechanism.factors) {
        if (factor == confounder) mechanism.scale *= mean;
        else factors.push_back(factor);
      }
      mechanism.factors = factors;
      if (factors.empty()) {
        mechanism.type = MechanismType::linear;
        mechanism.intercept = mechanism.scale;
        mechanism.coef.resize(0);
      }
      break;
    }
    case MechanismType::mlp: {
      nn::Linear& first = mechanism.network.layers.front();
      nn::Matrix& weight = first.weight.value;
      first.bias.value.row(0) += (weight.col(column) * mean).transpose();
      nn::Matrix reduced(weight.rows(), weight.cols() - 1);
      reduced << weight.leftCols(column), weight.rightCols(weight.cols() - column - 1);
      weight = reduced;
      first.weight.grad = nn::Matrix::Zero(weight.rows(), weight.cols());
      break;
    }
    case MechanismType::custom:
      throw InputError(file, "/mechanisms/" + child,
                       "a non-custom mechanism for \"" + child + "\" (omitting its parent \"" + confounder +
                           "\" would change the inputs of C++ function " + mechanism.function + ")");
  }
  mechanism.parents = parents;
}

void omit_confounders(PerturbResult& result, const Scm& scm, double magnitude, Rng& rng, const std::string& file) {
  check_fraction(magnitude, false, "the latent common causes to omit");
  std::vector<std::string> confounders = latent_common_causes(scm);
  if (confounders.empty())
    throw InputError(file, "/variables", "a latent variable with two or more children (a confounder to omit)");
  const auto count = std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(magnitude * static_cast<double>(confounders.size()))));
  shuffle(confounders, rng);
  confounders.resize(count);
  Scm& model = result.scm;
  for (const std::string& confounder : confounders) {
    std::pair<double, double> moment{0.0, 0.0};
    const std::vector<std::string> children = children_of(model, confounder);
    const bool needs_moments = std::any_of(children.begin(), children.end(),
                                           [&](const std::string& c) { return model.mechanisms.count(c) != 0; });
    if (needs_moments) moment = moments(model, confounder, rng, file);
    for (const std::string& child : children)
      if (auto it = model.mechanisms.find(child); it != model.mechanisms.end())
        marginalize(it->second, confounder, moment.first, moment.second, child, file);
    model.variables.erase(model.variables.begin() + variable_index(model, confounder));
    std::erase_if(model.edges, [&](const Edge& e) { return e.first == confounder || e.second == confounder; });
    model.mechanisms.erase(confounder);
    result.omitted.push_back(confounder);
  }
}

void threshold_linear(PerturbResult& result, const Scm& scm, double magnitude, Rng& rng, const std::string& file) {
  check_fraction(magnitude, true, "the linear mechanisms to replace");
  std::vector<std::string> linear;
  for (const Variable& variable : scm.variables)
    if (const auto it = scm.mechanisms.find(variable.name);
        it != scm.mechanisms.end() && it->second.type == MechanismType::linear && !it->second.parents.empty())
      linear.push_back(variable.name);
  if (linear.empty()) throw InputError(file, "/mechanisms", "a linear mechanism with parents to replace by a threshold");
  const auto count = static_cast<std::size_t>(std::lround(magnitude * static_cast<double>(linear.size())));
  shuffle(linear, rng);
  linear.resize(count);
  if (linear.empty()) return;
  require_mechanisms(scm, file);
  const Table draws = sample(scm, kMomentSamples, rng);
  for (const std::string& name : linear) {
    Mechanism& mechanism = result.scm.mechanisms.at(name);
    ParentBatch parents(draws.values.rows(), static_cast<Eigen::Index>(mechanism.parents.size()));
    for (std::size_t p = 0; p < mechanism.parents.size(); ++p)
      parents.col(static_cast<Eigen::Index>(p)) = draws.values.col(variable_index(scm, mechanism.parents[p]));
    mechanism.type = MechanismType::threshold;
    mechanism.threshold = mechanism_signal(mechanism, parents).mean();
    Variable& variable = result.scm.variables[static_cast<std::size_t>(variable_index(result.scm, name))];
    variable.kind = VariableKind::binary;
    variable.units.clear();
    if (variable.bounds) variable.bounds = std::make_pair(0.0, 1.0);
    result.thresholded.push_back(name);
  }
}

}  // namespace

std::vector<std::string> latent_common_causes(const Scm& scm) {
  std::vector<std::string> confounders;
  for (const Variable& variable : scm.variables)
    if (variable.role == VariableRole::latent && children_of(scm, variable.name).size() >= 2)
      confounders.push_back(variable.name);
  return confounders;
}

PerturbResult perturb(const Scm& scm, PerturbKind kind, double magnitude, std::uint64_t seed, const std::string& file) {
  PerturbResult result;
  result.scm = scm;
  Rng rng(seed);
  switch (kind) {
    case PerturbKind::edges: perturb_edges(result, scm, magnitude, rng); break;
    case PerturbKind::omit_confounder: omit_confounders(result, scm, magnitude, rng, file); break;
    case PerturbKind::functional_form: threshold_linear(result, scm, magnitude, rng, file); break;
  }
  return result;
}

}  // namespace cpo::scm
