#pragma once
// Random DAGs and SEM samples for the structure-learning tests and benchmark, as NOTEARS's
// utils.py simulates them (simulate_dag with ER, simulate_linear_sem, simulate_nonlinear_sem).
#include <Eigen/Core>
#include <cmath>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

#include "core/rng.hpp"
#include "scm/graph.hpp"
#include "scm/scm.hpp"
#include "scm/simulate.hpp"

namespace cpo::scm::test_data {

/// "x3" (built in place: "x" + std::to_string(3) trips GCC 12's -Wrestrict false positive).
inline std::string xname(Eigen::Index i) {
  std::string name = "x";
  name += std::to_string(i);
  return name;
}

/// NOTEARS's ER setting: `edges` distinct node pairs drawn uniformly, oriented along a random
/// order, weights uniform on ±[0.5, 2]; W(i, j) is the weight of i -> j.
inline Eigen::MatrixXd random_er_dag(Rng& rng, int d, int edges) {
  std::vector<int> order(static_cast<std::size_t>(d));
  std::iota(order.begin(), order.end(), 0);
  for (int i = d - 1; i > 0; --i) std::swap(order[static_cast<std::size_t>(i)], order[rng.below(static_cast<std::uint64_t>(i + 1))]);
  std::vector<std::pair<int, int>> pairs;
  for (int a = 0; a < d; ++a)
    for (int b = a + 1; b < d; ++b) pairs.emplace_back(a, b);
  for (std::size_t k = pairs.size(); k > 1; --k) std::swap(pairs[k - 1], pairs[rng.below(k)]);
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(d, d);
  for (int e = 0; e < edges; ++e) {
    const auto [a, b] = pairs[static_cast<std::size_t>(e)];  // positions in the causal order
    const double magnitude = rng.uniform(0.5, 2.0);
    w(order[static_cast<std::size_t>(a)], order[static_cast<std::size_t>(b)]) = rng.uniform() < 0.5 ? -magnitude : magnitude;
  }
  return w;
}

/// n rows of X = XW + N(0, 1) (equal noise variances).
inline Eigen::MatrixXd simulate_linear_sem(Rng& rng, const Eigen::MatrixXd& w, int n) {
  const auto d = w.rows();
  Scm scm;
  for (Eigen::Index j = 0; j < d; ++j) scm.variables.push_back({xname(j), VariableKind::continuous, VariableRole::observed, {}, ""});
  for (Eigen::Index j = 0; j < d; ++j)
    for (Eigen::Index i = 0; i < d; ++i)
      if (w(i, j) != 0.0) scm.edges.emplace_back(scm.variables[static_cast<std::size_t>(i)].name, scm.variables[static_cast<std::size_t>(j)].name);
  for (Eigen::Index j = 0; j < d; ++j) {
    Mechanism m;
    m.parents = parents_of(scm, scm.variables[static_cast<std::size_t>(j)].name);
    m.coef.resize(static_cast<Eigen::Index>(m.parents.size()));
    for (std::size_t p = 0; p < m.parents.size(); ++p)
      m.coef(static_cast<Eigen::Index>(p)) = w(variable_index(scm, m.parents[p]), j);
    m.noise = {NoiseType::gaussian, 1.0, 0.0, 0.0};
    scm.mechanisms[scm.variables[static_cast<std::size_t>(j)].name] = m;
  }
  return sample(scm, n, rng).values;
}

inline std::vector<Edge> edges_of(const Eigen::MatrixXd& w) {
  std::vector<Edge> edges;
  for (Eigen::Index j = 0; j < w.cols(); ++j)
    for (Eigen::Index i = 0; i < w.rows(); ++i)
      if (w(i, j) != 0.0) edges.emplace_back(xname(i), xname(j));
  return edges;
}

inline bool acyclic(const Eigen::MatrixXd& w) {
  std::vector<std::string> names;
  for (Eigen::Index j = 0; j < w.cols(); ++j) names.push_back(xname(j));
  return find_cycle(names, edges_of(w)).empty();
}


/// An order in which every variable comes after its parents (W(i, j) != 0 is i -> j).
inline std::vector<Eigen::Index> topological_order(const Eigen::MatrixXd& w) {
  const Eigen::Index d = w.rows();
  std::vector<Eigen::Index> order;
  std::vector<char> placed(static_cast<std::size_t>(d), 0);
  while (static_cast<Eigen::Index>(order.size()) < d) {
    for (Eigen::Index j = 0; j < d; ++j) {
      if (placed[static_cast<std::size_t>(j)]) continue;
      bool ready = true;
      for (Eigen::Index i = 0; i < d; ++i)
        if (w(i, j) != 0.0 && !placed[static_cast<std::size_t>(i)]) ready = false;
      if (ready) {
        placed[static_cast<std::size_t>(j)] = 1;
        order.push_back(j);
      }
    }
  }
  return order;
}

/// n rows of NOTEARS's nonlinear "mlp" SEM: x_j = sigmoid(pa_j · W1) · w2 + N(0, 1) with 100
/// hidden units, W1 and w2 uniform on ±[0.5, 2] (random signs); roots are N(0, 1). Only the
/// graph of `w` is used.
inline Eigen::MatrixXd simulate_mlp_sem(Rng& rng, const Eigen::MatrixXd& w, int n) {
  const Eigen::Index d = w.rows();
  constexpr int kHidden = 100;
  Eigen::MatrixXd x = Eigen::MatrixXd::Zero(n, d);
  const auto weight = [&] {
    const double magnitude = rng.uniform(0.5, 2.0);
    return rng.uniform() < 0.5 ? -magnitude : magnitude;
  };
  for (const Eigen::Index j : topological_order(w)) {
    std::vector<Eigen::Index> parents;
    for (Eigen::Index i = 0; i < d; ++i)
      if (w(i, j) != 0.0) parents.push_back(i);
    Eigen::VectorXd value = Eigen::VectorXd::Zero(n);
    if (!parents.empty()) {
      Eigen::MatrixXd pa(n, static_cast<Eigen::Index>(parents.size()));
      for (std::size_t p = 0; p < parents.size(); ++p) pa.col(static_cast<Eigen::Index>(p)) = x.col(parents[p]);
      Eigen::MatrixXd w1(pa.cols(), kHidden);
      for (Eigen::Index k = 0; k < w1.size(); ++k) w1.data()[k] = weight();
      Eigen::VectorXd w2(kHidden);
      for (Eigen::Index k = 0; k < kHidden; ++k) w2(k) = weight();
      const Eigen::MatrixXd hidden = (1.0 / (1.0 + (-(pa * w1)).array().exp())).matrix();
      value = hidden * w2;
    }
    for (int r = 0; r < n; ++r) value(r) += rng.normal();
    x.col(j) = value;
  }
  return x;
}

}  // namespace cpo::scm::test_data
