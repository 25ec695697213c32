#include "scm/learn.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <map>
#include <set>
#include <stdexcept>
#include <unsupported/Eigen/MatrixFunctions>

#include "core/error.hpp"
#include "core/json.hpp"
#include "scm/graph.hpp"
#include "scm/learn_detail.hpp"

namespace cpo::scm {

// ---------------------------------------------------------------------------------------------
// The bounded quasi-Newton solver

namespace {

struct CurvaturePair {
  Eigen::VectorXd s, y;
};

/// -H·g over the free variables (two-loop recursion on the pairs restricted to them).
Eigen::VectorXd quasi_newton_direction(const std::deque<CurvaturePair>& pairs, const Eigen::VectorXd& gradient,
                                       const Eigen::Array<bool, Eigen::Dynamic, 1>& free) {
  const Eigen::VectorXd mask = free.cast<double>().matrix();
  Eigen::VectorXd q = gradient.cwiseProduct(mask);
  std::vector<double> alpha(pairs.size(), 0.0), rho(pairs.size(), 0.0);
  double gamma = 1.0;
  bool scaled = false;
  for (std::size_t k = pairs.size(); k-- > 0;) {
    const Eigen::VectorXd s = pairs[k].s.cwiseProduct(mask), y = pairs[k].y.cwiseProduct(mask);
    const double sy = s.dot(y);
    if (sy <= 1e-12 * std::max(1.0, y.squaredNorm())) continue;  // not curvature on this face
    rho[k] = 1.0 / sy;
    alpha[k] = rho[k] * s.dot(q);
    q -= alpha[k] * y;
    if (!scaled) {
      gamma = sy / y.squaredNorm();
      scaled = true;
    }
  }
  Eigen::VectorXd r = gamma * q;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    if (rho[k] == 0.0) continue;
    const Eigen::VectorXd s = pairs[k].s.cwiseProduct(mask), y = pairs[k].y.cwiseProduct(mask);
    const double beta = rho[k] * y.dot(r);
    r += (alpha[k] - beta) * s;
  }
  return -r.cwiseProduct(mask);
}

}  // namespace

BoundedLbfgsResult minimize_bounded(const std::function<double(const Eigen::VectorXd&, Eigen::VectorXd&)>& f,
                                    const Eigen::VectorXd& x0, const Eigen::VectorXd& lower,
                                    const Eigen::VectorXd& upper, const BoundedLbfgsOptions& options) {
  const Eigen::Index n = x0.size();
  if (lower.size() != n || upper.size() != n) throw std::invalid_argument("minimize_bounded: bounds of the wrong size");
  const auto project = [&](const Eigen::VectorXd& x) { return x.cwiseMax(lower).cwiseMin(upper).eval(); };
  BoundedLbfgsResult result;
  result.x = project(x0);
  Eigen::VectorXd g(n);
  result.f = f(result.x, g);
  result.evaluations = 1;
  std::deque<CurvaturePair> pairs;
  for (; result.iterations < options.max_iterations; ++result.iterations) {
    // A variable is held when it sits at a bound the gradient pushes it against.
    Eigen::Array<bool, Eigen::Dynamic, 1> free(n);
    double projected_max = 0.0;
    for (Eigen::Index i = 0; i < n; ++i) {
      const bool held = lower(i) == upper(i) || (result.x(i) <= lower(i) && g(i) > 0.0) ||
                        (result.x(i) >= upper(i) && g(i) < 0.0);
      free(i) = !held;
      if (!held) projected_max = std::max(projected_max, std::abs(g(i)));
    }
    if (projected_max <= options.pgtol) {
      result.converged = true;
      break;
    }
    Eigen::VectorXd direction = quasi_newton_direction(pairs, g, free);
    if (pairs.empty() || g.dot(direction) >= 0.0) {
      pairs.clear();
      direction = -(g.array() * free.cast<double>()).matrix();
    }
    // The first step of steepest descent is scaled to length 1 (as L-BFGS-B's first iteration).
    double step = pairs.empty() ? std::min(1.0, 1.0 / direction.norm()) : 1.0;
    Eigen::VectorXd x_new, g_new(n);
    double f_new = result.f;
    bool accepted = false;
    for (int trial = 0; trial < 40; ++trial) {
      x_new = project(result.x + step * direction);
      const double decrease = g.dot(x_new - result.x);  // < 0 along a descent path
      f_new = f(x_new, g_new);
      ++result.evaluations;
      if (std::isfinite(f_new) && f_new <= result.f + 1e-4 * decrease) {
        accepted = true;
        break;
      }
      step *= 0.5;
    }
    if (!accepted) {
      if (pairs.empty()) break;  // not even steepest descent improves: done as far as we can tell
      pairs.clear();             // the memory misled the step: start over from steepest descent
      continue;
    }
    CurvaturePair pair{x_new - result.x, g_new - g};
    if (pair.s.dot(pair.y) > 1e-10 * pair.y.squaredNorm()) {
      pairs.push_back(std::move(pair));
      if (static_cast<int>(pairs.size()) > options.memory) pairs.pop_front();
    }
    const double reduction = (result.f - f_new) / std::max({std::abs(result.f), std::abs(f_new), 1.0});
    result.x = std::move(x_new);
    g = g_new;
    result.f = f_new;
    if (reduction <= options.ftol) {
      result.converged = true;
      ++result.iterations;
      break;
    }
  }
  return result;
}

// ---------------------------------------------------------------------------------------------
// NOTEARS

double trace_exp_acyclicity(const Eigen::MatrixXd& a, Eigen::MatrixXd* gradient, const Eigen::MatrixXd& required) {
  const Eigen::MatrixXd e = required.size() > 0 ? (a + required).exp().eval() : a.exp().eval();
  if (gradient != nullptr) *gradient = e.transpose();
  return e.trace() - static_cast<double>(a.rows());
}

double notears_acyclicity(const Eigen::MatrixXd& w, Eigen::MatrixXd* gradient, const Eigen::MatrixXd& required) {
  const double h = trace_exp_acyclicity(w.cwiseProduct(w), gradient, required);
  if (gradient != nullptr) *gradient = 2.0 * gradient->cwiseProduct(w);
  return h;
}

double notears_loss(const Eigen::MatrixXd& covariance, const Eigen::MatrixXd& w, Eigen::MatrixXd* gradient) {
  const Eigen::MatrixXd residual_map = Eigen::MatrixXd::Identity(w.rows(), w.cols()) - w;  // I − W
  const Eigen::MatrixXd s_r = covariance * residual_map;
  if (gradient != nullptr) *gradient = -s_r;
  return 0.5 * residual_map.cwiseProduct(s_r).sum();  // ½ tr((I−W)ᵀ S (I−W))
}

AugmentedLagrangianResult augmented_lagrangian(
    const std::function<double(const Eigen::VectorXd&, Eigen::VectorXd&)>& score,
    const std::function<double(const Eigen::VectorXd&, Eigen::VectorXd*)>& acyclicity, const Eigen::VectorXd& x0,
    const Eigen::VectorXd& lower, const Eigen::VectorXd& upper, const NotearsOptions& options) {
  double rho = 1.0, alpha = 0.0, h = std::numeric_limits<double>::infinity();
  Eigen::VectorXd g_h;
  const auto objective = [&](const Eigen::VectorXd& x, Eigen::VectorXd& gradient) {
    const double value = score(x, gradient);
    const double h_value = acyclicity(x, &g_h);
    gradient += (rho * h_value + alpha) * g_h;
    return value + 0.5 * rho * h_value * h_value + alpha * h_value;
  };
  AugmentedLagrangianResult result;
  result.x = x0.cwiseMax(lower).cwiseMin(upper);
  for (int outer = 0; outer < options.max_outer; ++outer) {
    Eigen::VectorXd x_new;
    double h_new = h;
    while (rho < options.rho_max) {
      const BoundedLbfgsResult solved = minimize_bounded(objective, result.x, lower, upper, options.inner);
      result.inner_iterations += solved.iterations;
      x_new = solved.x;
      h_new = acyclicity(x_new, nullptr);
      if (h_new > 0.25 * h) rho *= 10.0;
      else break;
    }
    if (x_new.size() == 0) break;  // rho_max reached before a subproblem ran
    result.x = std::move(x_new);
    h = h_new;
    alpha += rho * h;
    result.outer_iterations = outer + 1;
    if (h <= options.h_tol || rho >= options.rho_max) break;
  }
  result.h = acyclicity(result.x, nullptr);
  result.rho = rho;
  return result;
}

namespace {

/// A cycle of the thresholded graph as (from, to) pairs, or empty.
std::vector<std::pair<int, int>> cycle_of(const Eigen::MatrixXd& w) {
  const auto d = static_cast<int>(w.rows());
  std::vector<int> colour(static_cast<std::size_t>(d), 0), parent(static_cast<std::size_t>(d), -1);
  for (int start = 0; start < d; ++start) {
    if (colour[static_cast<std::size_t>(start)] != 0) continue;
    std::vector<std::pair<int, int>> stack{{start, 0}};
    colour[static_cast<std::size_t>(start)] = 1;
    while (!stack.empty()) {
      auto& [node, next] = stack.back();
      if (next == d) {
        colour[static_cast<std::size_t>(node)] = 2;
        stack.pop_back();
        continue;
      }
      const int child = next++;
      if (w(node, child) == 0.0) continue;
      if (colour[static_cast<std::size_t>(child)] == 1) {
        std::vector<std::pair<int, int>> cycle{{node, child}};
        for (int at = node; at != child; at = parent[static_cast<std::size_t>(at)])
          cycle.emplace_back(parent[static_cast<std::size_t>(at)], at);
        return cycle;
      }
      if (colour[static_cast<std::size_t>(child)] == 0) {
        colour[static_cast<std::size_t>(child)] = 1;
        parent[static_cast<std::size_t>(child)] = node;
        stack.emplace_back(child, 0);
      }
    }
  }
  return {};
}

}  // namespace

namespace detail {

Eigen::MatrixXd preprocess(const Eigen::MatrixXd& data, const NotearsOptions& options, const char* method) {
  const Eigen::Index n = data.rows(), d = data.cols();
  if (n < 2) throw std::invalid_argument(std::string(method) + " needs at least 2 rows");
  Eigen::MatrixXd x = data.rowwise() - data.colwise().mean();
  if (options.standardize) {
    for (Eigen::Index j = 0; j < d; ++j) {
      const double sd = std::sqrt(x.col(j).squaredNorm() / static_cast<double>(n));
      if (sd > 0.0) x.col(j) /= sd;
    }
  }
  return x;
}

ConstraintMasks constraint_masks(Eigen::Index d, const EdgeConstraints& constraints, const char* method) {
  ConstraintMasks masks{Eigen::MatrixXd::Zero(d, d), Eigen::MatrixXd::Zero(d, d)};
  const auto check = [&](const std::pair<int, int>& edge) {
    if (edge.first < 0 || edge.second < 0 || edge.first >= d || edge.second >= d || edge.first == edge.second)
      throw std::invalid_argument(std::string(method) + ": a constraint edge outside the d columns or a self-loop");
  };
  for (const auto& edge : constraints.forbidden) {
    check(edge);
    masks.forbidden(edge.first, edge.second) = 1.0;
  }
  for (const auto& edge : constraints.required) {
    check(edge);
    masks.required(edge.first, edge.second) = 1.0;
  }
  return masks;
}

void finish_graph(NotearsResult& result, const Eigen::MatrixXd& required, double threshold) {
  const Eigen::Index d = result.raw.rows();
  result.weights = result.raw;
  for (Eigen::Index j = 0; j < d; ++j)
    for (Eigen::Index i = 0; i < d; ++i)
      if (required(i, j) == 0.0 && std::abs(result.weights(i, j)) < threshold) result.weights(i, j) = 0.0;
  // Required edges stay even at weight 0 (a tiny marker keeps them in the graph).
  for (Eigen::Index j = 0; j < d; ++j)
    for (Eigen::Index i = 0; i < d; ++i)
      if (required(i, j) != 0.0 && result.weights(i, j) == 0.0) result.weights(i, j) = std::numeric_limits<double>::min();
  for (std::vector<std::pair<int, int>> cycle = cycle_of(result.weights); !cycle.empty();
       cycle = cycle_of(result.weights)) {
    std::pair<int, int> weakest{-1, -1};
    for (const auto& [from, to] : cycle)
      if (required(from, to) == 0.0 &&
          (weakest.first < 0 || std::abs(result.weights(from, to)) < std::abs(result.weights(weakest.first, weakest.second))))
        weakest = {from, to};
    if (weakest.first < 0) throw std::logic_error("notears: the required edges form a cycle");
    result.weights(weakest.first, weakest.second) = 0.0;
    result.broken.push_back(weakest);
  }
}

}  // namespace detail

NotearsResult notears_linear(const Eigen::MatrixXd& data, const NotearsOptions& options,
                             const EdgeConstraints& constraints) {
  const Eigen::MatrixXd x = detail::preprocess(data, options, "notears_linear");
  const Eigen::Index n = x.rows(), d = x.cols();
  const Eigen::MatrixXd covariance = x.transpose() * x / static_cast<double>(n);
  const Eigen::Index dd = d * d;
  const detail::ConstraintMasks masks = detail::constraint_masks(d, constraints, "notears_linear");
  // w = [W⁺; W⁻] column-major, W = W⁺ − W⁻; bounds [0, ∞) except the diagonal and forbidden
  // edges, fixed at 0. Required edges: free, unpenalized, and in h at full strength.
  Eigen::VectorXd lower = Eigen::VectorXd::Zero(2 * dd);
  Eigen::VectorXd upper = Eigen::VectorXd::Constant(2 * dd, std::numeric_limits<double>::infinity());
  Eigen::MatrixXd penalty = Eigen::MatrixXd::Constant(d, d, options.lambda1);
  for (Eigen::Index j = 0; j < d; ++j)
    for (Eigen::Index i = 0; i < d; ++i) {
      if (i == j || masks.forbidden(i, j) != 0.0) upper(i + j * d) = upper(dd + i + j * d) = 0.0;
      if (masks.required(i, j) != 0.0) penalty(i, j) = 0.0;
    }
  const auto to_matrix = [&](const Eigen::VectorXd& w) {
    return (Eigen::Map<const Eigen::MatrixXd>(w.data(), d, d) - Eigen::Map<const Eigen::MatrixXd>(w.data() + dd, d, d)).eval();
  };
  const Eigen::VectorXd penalty_flat = Eigen::Map<const Eigen::VectorXd>(penalty.data(), dd);
  const auto score = [&](const Eigen::VectorXd& w, Eigen::VectorXd& gradient) {
    Eigen::MatrixXd g_loss;
    const double loss = notears_loss(covariance, to_matrix(w), &g_loss);
    const Eigen::Map<const Eigen::VectorXd> g_flat(g_loss.data(), dd);
    gradient.resize(2 * dd);
    gradient.head(dd) = g_flat + penalty_flat;
    gradient.tail(dd) = -g_flat + penalty_flat;
    return loss + penalty_flat.dot(w.head(dd) + w.tail(dd));
  };
  const auto acyclicity = [&](const Eigen::VectorXd& w, Eigen::VectorXd* gradient) {
    if (gradient == nullptr) return notears_acyclicity(to_matrix(w), nullptr, masks.required);
    Eigen::MatrixXd g_h;
    const double h = notears_acyclicity(to_matrix(w), &g_h, masks.required);
    const Eigen::Map<const Eigen::VectorXd> g_flat(g_h.data(), dd);
    gradient->resize(2 * dd);
    gradient->head(dd) = g_flat;
    gradient->tail(dd) = -g_flat;
    return h;
  };
  const AugmentedLagrangianResult solved =
      augmented_lagrangian(score, acyclicity, Eigen::VectorXd::Zero(2 * dd), lower, upper, options);
  NotearsResult result;
  result.raw = to_matrix(solved.x);
  result.h = solved.h;
  result.rho = solved.rho;
  result.outer_iterations = solved.outer_iterations;
  result.inner_iterations = solved.inner_iterations;
  detail::finish_graph(result, masks.required, options.threshold);
  return result;
}

GraphAccuracy graph_accuracy(const std::vector<Edge>& truth, const std::vector<Edge>& estimate) {
  GraphAccuracy accuracy;
  const std::set<Edge> true_set(truth.begin(), truth.end()), estimated(estimate.begin(), estimate.end());
  accuracy.true_edges = static_cast<int>(true_set.size());
  accuracy.predicted_edges = static_cast<int>(estimated.size());
  int correct = 0;
  for (const Edge& edge : estimated) {
    if (true_set.count(edge)) ++correct;
    else if (true_set.count({edge.second, edge.first})) ++accuracy.reversed;
    else ++accuracy.extra;
  }
  for (const Edge& edge : true_set)
    if (!estimated.count(edge) && !estimated.count({edge.second, edge.first})) ++accuracy.missing;
  accuracy.shd = structural_hamming_distance(truth, estimate);
  accuracy.tpr = accuracy.true_edges > 0 ? static_cast<double>(correct) / accuracy.true_edges : 0.0;
  accuracy.fdr = accuracy.predicted_edges > 0
                     ? static_cast<double>(accuracy.reversed + accuracy.extra) / accuracy.predicted_edges
                     : 0.0;
  return accuracy;
}

// ---------------------------------------------------------------------------------------------
// learn_scm

std::optional<LearnMethod> learn_method_from_name(const std::string& name) {
  if (name == "notears") return LearnMethod::notears;
  if (name == "notears-mlp") return LearnMethod::notears_mlp;
  return std::nullopt;
}

std::string to_string(LearnMethod method) { return method == LearnMethod::notears_mlp ? "notears-mlp" : "notears"; }

namespace {

const std::string kCommandLine = "<command line>";

std::string join_names(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& name : names) out += (out.empty() ? "" : ", ") + name;
  return out;
}

/// "A->B" -> the (from, to) column pairs it names ("*" = every column; self-loops skipped).
std::vector<std::pair<int, int>> parse_edge_rule(const std::string& rule, const std::vector<std::string>& columns,
                                                 const std::string& option, const std::string& data_file,
                                                 bool wildcards) {
  const std::size_t arrow = rule.find("->");
  const std::string form = wildcards ? "FROM->TO with FROM and TO columns of " + data_file + " or *"
                                     : "FROM->TO with FROM and TO columns of " + data_file;
  if (arrow == std::string::npos || arrow == 0 || arrow + 2 >= rule.size())
    throw InputError(kCommandLine, option, form + ", not \"" + rule + "\"");
  const auto side = [&](const std::string& name) {
    std::vector<int> ids;
    if (wildcards && name == "*") {
      for (std::size_t c = 0; c < columns.size(); ++c) ids.push_back(static_cast<int>(c));
      return ids;
    }
    const auto found = std::find(columns.begin(), columns.end(), name);
    if (found == columns.end())
      throw InputError(kCommandLine, option,
                       form + " (one of: " + join_names(columns) + "), not \"" + name + "\" in \"" + rule + "\"");
    ids.push_back(static_cast<int>(found - columns.begin()));
    return ids;
  };
  std::vector<std::pair<int, int>> edges;
  for (const int from : side(rule.substr(0, arrow)))
    for (const int to : side(rule.substr(arrow + 2)))
      if (from != to) edges.emplace_back(from, to);
  if (edges.empty()) throw InputError(kCommandLine, option, "an edge between two different columns, not \"" + rule + "\"");
  return edges;
}

}  // namespace

LearnResult learn_scm(const Table& data, const std::optional<Scm>& roles, const LearnOptions& options,
                      const std::string& data_file) {
  const auto d = static_cast<Eigen::Index>(data.columns.size());
  const Eigen::Index n = data.values.rows();
  if (d < 1) throw InputError(data_file, "line 1", "at least one column to learn a graph over");
  if (n < std::max<Eigen::Index>(d, 2))
    throw InputError(data_file, "line 2", "at least as many data rows as variables (" + std::to_string(d) +
                                              " columns, at least 2 rows), found " + std::to_string(n) + " rows");
  LearnResult result;
  EdgeConstraints constraints;
  std::vector<char> constant(static_cast<std::size_t>(d), 0);
  for (Eigen::Index j = 0; j < d; ++j) {
    const Eigen::VectorXd column = data.values.col(j);
    if ((column.array() == column(0)).all()) {
      if (options.strict)
        throw InputError(data_file, "column " + data.columns[static_cast<std::size_t>(j)],
                         "a column that varies (every row is " + format_number(column(0)) +
                             "; a constant has no causes or effects to learn)");
      constant[static_cast<std::size_t>(j)] = 1;
      result.constant.push_back(data.columns[static_cast<std::size_t>(j)]);
      for (Eigen::Index other = 0; other < d; ++other)
        if (other != j) {
          constraints.forbidden.emplace_back(static_cast<int>(j), static_cast<int>(other));
          constraints.forbidden.emplace_back(static_cast<int>(other), static_cast<int>(j));
        }
    }
  }
  std::set<std::pair<int, int>> forbidden;
  for (const std::string& rule : options.forbid)
    for (const auto& edge : parse_edge_rule(rule, data.columns, "--forbid", data_file, true)) forbidden.insert(edge);
  std::set<std::pair<int, int>> required;
  for (const std::string& rule : options.require)
    for (const auto& edge : parse_edge_rule(rule, data.columns, "--require", data_file, false)) {
      if (forbidden.count(edge))
        throw InputError(kCommandLine, "--require",
                         "an edge that --forbid does not also forbid (" + data.columns[static_cast<std::size_t>(edge.first)] +
                             "->" + data.columns[static_cast<std::size_t>(edge.second)] + ")");
      if (constant[static_cast<std::size_t>(edge.first)] || constant[static_cast<std::size_t>(edge.second)])
        throw InputError(kCommandLine, "--require", "an edge between varying columns (\"" + rule + "\" touches a constant one)");
      required.insert(edge);
    }
  std::vector<Edge> required_named;
  for (const auto& [from, to] : required)
    required_named.emplace_back(data.columns[static_cast<std::size_t>(from)], data.columns[static_cast<std::size_t>(to)]);
  if (const std::vector<std::string> cycle = find_cycle(data.columns, required_named); !cycle.empty()) {
    std::string text;
    for (const std::string& node : cycle) text += (text.empty() ? "" : " -> ") + node;
    throw InputError(kCommandLine, "--require", "required edges without a cycle, but they have the cycle " + text);
  }
  constraints.forbidden.insert(constraints.forbidden.end(), forbidden.begin(), forbidden.end());
  constraints.required.assign(required.begin(), required.end());

  result.notears = options.method == LearnMethod::notears_mlp ? notears_mlp(data.values, options.mlp, constraints)
                                                              : notears_linear(data.values, options.notears, constraints);

  // The spec: the columns as variables (roles from the template), the learned edges, fitted
  // mechanisms. Edges are listed by target in column order, then by source.
  Scm& scm = result.scm;
  scm.name = roles ? (roles->name.empty() ? "learned" : roles->name + " (learned)") : "learned";
  for (const std::string& column : data.columns) {
    Variable variable{column, VariableKind::continuous, VariableRole::observed, {}, ""};
    const int index = roles ? variable_index(*roles, column) : -1;
    if (index >= 0) {
      const Variable& declared = roles->variables[static_cast<std::size_t>(index)];
      variable.kind = declared.kind;
      variable.role = declared.role;
      variable.bounds = declared.bounds;
      variable.units = declared.units;
    } else if (roles) {
      result.not_in_template.push_back(column);
    }
    scm.variables.push_back(std::move(variable));
  }
  if (roles)
    for (const Variable& variable : roles->variables)
      if (data.column(variable.name) < 0) result.template_only.push_back(variable.name);
  for (Eigen::Index to = 0; to < d; ++to)
    for (Eigen::Index from = 0; from < d; ++from)
      if (result.notears.weights(from, to) != 0.0)
        scm.edges.emplace_back(data.columns[static_cast<std::size_t>(from)], data.columns[static_cast<std::size_t>(to)]);
  validate_scm(scm, "<learned graph>");
  if (options.method == LearnMethod::notears_mlp && options.mlp_mechanisms) {
    // Nonlinear mechanisms for what the MLP found nonlinear: continuous variables with parents.
    for (const Variable& variable : scm.variables) {
      if (variable.kind != VariableKind::continuous || parents_of(scm, variable.name).empty()) continue;
      Mechanism mechanism;
      mechanism.type = MechanismType::mlp;
      mechanism.parents = parents_of(scm, variable.name);
      mechanism.hidden = options.mlp.hidden;
      mechanism.activation = nn::Activation::tanh;
      scm.mechanisms[variable.name] = std::move(mechanism);
    }
  }
  FitResult fitted = fit(scm, data, options.fit, data_file);
  scm = std::move(fitted.scm);
  result.fit = std::move(fitted.summary);
  return result;
}

}  // namespace cpo::scm
