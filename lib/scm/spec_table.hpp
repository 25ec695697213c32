#pragma once
/// A tier's ground-truth SCM written as a table: one row per variable (in the tier's `Var`
/// order) with its kind, role, bounds, units and mechanism, turned into an SCM spec
/// (docs/scm-format.md) by one loop, Table::spec_json(). Each env family (envs/driving, navigation,
/// manipulation) writes only its table and its custom mechanisms; the mechanism constructors,
/// the JSON writing and the batched custom-mechanism wrapper are these.
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "scm/mechanism.hpp"

namespace cpo::scm::table {

using json = nlohmann::json;

/// Additive noise of a mechanism: none, uniform on [a, b], or Gaussian with sd a.
struct Noise {
  enum class Type { none, uniform, gaussian } type = Type::none;
  double a = 0.0, b = 0.0;
};
/// Uniform noise on [lo, hi]; none when hi <= lo.
inline Noise uniform_noise(double lo, double hi) { return hi <= lo ? Noise{} : Noise{Noise::Type::uniform, lo, hi}; }
/// Gaussian noise of standard deviation `sd`; none when sd <= 0.
inline Noise gaussian_noise(double sd) { return sd <= 0.0 ? Noise{} : Noise{Noise::Type::gaussian, sd, 0.0}; }

/// The spec's noise object.
inline json noise_json(const Noise& noise) {
  switch (noise.type) {
    case Noise::Type::uniform:
      return {{"type", "uniform"}, {"lo", noise.a}, {"hi", noise.b}};
    case Noise::Type::gaussian:
      return {{"type", "gaussian"}, {"sd", noise.a}};
    case Noise::Type::none:
      break;
  }
  return {{"type", "none"}};
}

/// The table of a tier whose variables are the enum `Var` (0 .. N-1). A tier's table function
/// is a static member of a struct deriving from Table<Var>, so that its rows read
/// `linear({{x, 0.5}}, 0.1)`, `bernoulli(0.3)`, `custom("f", {x, y}, {{"k", 1.0}})`.
template <typename Var>
struct Table {
  /// A mechanism as a row writes it (the JSON keys: docs/scm-format.md).
  struct Mechanism {
    enum class Type {
      prior,      ///< a root drawn uniformly over the variable's bounds (written as `linear`)
      linear,     ///< intercept + Σ coef·input + noise; a root without inputs
      threshold,  ///< 1[intercept + Σ coef·input + noise > 0]
      product,    ///< the product of the inputs (one input twice: its square)
      custom,     ///< the registered C++ function `function` of the inputs, with `params`
    };
    Type type = Type::prior;
    std::vector<Var> inputs;   ///< linear, threshold: the terms' variables; product: the factors
    std::vector<double> coef;  ///< linear, threshold: one per input
    double intercept = 0.0;
    Noise noise;
    std::string function;
    json params = json::object();
  };
  using Terms = std::vector<std::pair<Var, double>>;  ///< (input, coefficient)

  /// One variable of the spec.
  struct VariableRow {
    Var var;
    const char* kind;  ///< continuous | binary | categorical
    const char* role;  ///< observed | latent | action | reward | cost
    double lo, hi;     ///< bounds, in `units`
    const char* units;
    Mechanism mechanism;
  };

  static Mechanism prior() { return {}; }

  /// The linear and threshold forms: intercept + Σ coef·input + noise.
  static Mechanism affine(typename Mechanism::Type type, const Terms& terms, double intercept, Noise noise) {
    Mechanism m;
    m.type = type;
    for (const auto& [input, coef] : terms) {
      m.inputs.push_back(input);
      m.coef.push_back(coef);
    }
    m.intercept = intercept;
    m.noise = noise;
    return m;
  }

  static Mechanism linear(const Terms& terms, double intercept, Noise noise = {}) {
    return affine(Mechanism::Type::linear, terms, intercept, noise);
  }

  /// A root drawn uniformly over [lo, hi] (a constant when lo == hi).
  static Mechanism uniform(double lo, double hi) { return linear({}, hi <= lo ? lo : 0.0, uniform_noise(lo, hi)); }

  static Mechanism threshold(const Terms& terms, double intercept) {
    return affine(Mechanism::Type::threshold, terms, intercept, {});
  }

  /// A binary root (or a clamped linear probability) as a threshold on uniform noise:
  /// 1[intercept + coef·pa + U(-1, 0) > 0] has probability clamp(intercept + coef·pa, 0, 1).
  static Mechanism bernoulli(double intercept, const Terms& terms = {}) {
    return affine(Mechanism::Type::threshold, terms, intercept, uniform_noise(-1.0, 0.0));
  }

  static Mechanism product(std::vector<Var> factors) {
    Mechanism m;
    m.type = Mechanism::Type::product;
    m.inputs = std::move(factors);
    return m;
  }

  /// The registered custom mechanism `function` of `parents` (in that order), with `params`.
  static Mechanism custom(std::string function, std::vector<Var> parents, json params = json::object(),
                          Noise noise = {}) {
    Mechanism m;
    m.type = Mechanism::Type::custom;
    m.function = std::move(function);
    m.inputs = std::move(parents);
    m.params = params.is_null() ? json::object() : std::move(params);
    m.noise = noise;
    return m;
  }

  /// The SCM spec named `name` of `table` (row i must be variable i; `family` names the tier in
  /// the logic_error otherwise): variables, an edge from each distinct input of a mechanism, and
  /// the mechanisms (a prior resolved to its uniform root over the bounds).
  template <std::size_t N, typename NameOf>
  static json spec_json(const std::string& name, const std::array<VariableRow, N>& table, NameOf var_name,
                        const std::string& family) {
    using Type = typename Mechanism::Type;
    const auto names = [&](const std::vector<Var>& vars) {
      json out = json::array();
      for (Var var : vars) out.push_back(var_name(var));
      return out;
    };
    json variables = json::array();
    json edges = json::array();
    json mechanisms = json::object();
    for (std::size_t i = 0; i < N; ++i) {
      const VariableRow& row = table[i];
      if (row.var != static_cast<Var>(i)) throw std::logic_error(family + ": the SCM table is out of Var order");
      const std::string variable = var_name(row.var);
      variables.push_back({{"name", variable}, {"kind", row.kind}, {"role", row.role}, {"bounds", {row.lo, row.hi}},
                           {"units", row.units}});
      const Mechanism m = row.mechanism.type == Type::prior ? uniform(row.lo, row.hi) : row.mechanism;
      std::vector<Var> parents;  // the inputs, each once
      for (Var input : m.inputs) {
        if (std::find(parents.begin(), parents.end(), input) == parents.end()) parents.push_back(input);
      }
      for (Var parent : parents) edges.push_back({var_name(parent), variable});
      json mechanism;
      switch (m.type) {
        case Type::linear:
        case Type::threshold: {
          mechanism = {{"type", m.type == Type::linear ? "linear" : "threshold"}, {"intercept", m.intercept},
                       {"noise", noise_json(m.noise)}};
          if (m.type == Type::threshold) mechanism["threshold"] = 0.0;
          if (!m.inputs.empty()) {
            json coef = json::object();
            for (std::size_t k = 0; k < m.inputs.size(); ++k) coef[var_name(m.inputs[k])] = m.coef[k];
            mechanism["coef"] = std::move(coef);
          }
          break;
        }
        case Type::product:
          mechanism = {{"type", "product"}, {"factors", names(m.inputs)}, {"noise", noise_json(m.noise)}};
          break;
        case Type::custom:
          mechanism = {{"type", "custom"}, {"function", m.function}, {"parents", names(m.inputs)},
                       {"params", m.params}, {"noise", noise_json(m.noise)}};
          break;
        case Type::prior:
          throw std::logic_error(family + ": an unresolved prior");
      }
      mechanisms[variable] = std::move(mechanism);
    }
    return {{"name", name}, {"variables", std::move(variables)}, {"edges", std::move(edges)},
            {"mechanisms", std::move(mechanisms)}};
  }
};

/// A parameter of a custom mechanism: params[key] when it is a number, else `fallback`.
inline double param(const json& params, const char* key, double fallback) {
  return params.contains(key) && params[key].is_number() ? params[key].get<double>() : fallback;
}

/// One row of a custom mechanism's parent batch.
using Row = Eigen::Ref<const Eigen::RowVectorXd>;

/// A batched custom mechanism from a per-row function: `make(params)` parses the mechanism's
/// params once per batch and returns the function of one row of parents (`arity` of them;
/// `family` names the tier in the error when the batch has another number of columns).
template <typename Make>
CustomMechanismFn rowwise(std::string family, int arity, Make make) {
  return [family = std::move(family), arity, make](const ParentBatch& parents, const json& params) {
    if (parents.cols() != arity)
      throw std::invalid_argument(family + " mechanism expects " + std::to_string(arity) + " parents");
    const auto run = make(params);
    Eigen::VectorXd out(parents.rows());
    for (Eigen::Index i = 0; i < parents.rows(); ++i) out(i) = run(parents.row(i));
    return out;
  };
}

}  // namespace cpo::scm::table
