#include "explain/kernel_shap.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <stdexcept>

namespace cpo::explain {

Players observation_players(const rl::EnvSpec& spec, bool per_feature) {
  Players players;
  for (std::size_t f = 0; f < spec.observation.size(); ++f) {
    const std::string& variable = spec.observation[f].scm_variable;
    if (variable.empty()) continue;
    const auto column = static_cast<Eigen::Index>(f);
    const auto known = std::find(players.names.begin(), players.names.end(), variable);
    if (per_feature || known == players.names.end()) {
      players.names.push_back(variable);
      players.columns.push_back({column});
    } else {
      players.columns[static_cast<std::size_t>(known - players.names.begin())].push_back(column);
    }
  }
  return players;
}

Background kmeans_background(const Eigen::MatrixXd& data, int k, std::uint64_t seed, int iterations) {
  if (data.rows() == 0) throw std::invalid_argument("kmeans_background: no data");
  if (k < 1) throw std::invalid_argument("kmeans_background: k must be >= 1");
  const Eigen::Index n = data.rows();
  if (n <= k) return {data, Eigen::VectorXd::Constant(n, 1.0 / static_cast<double>(n))};
  Rng rng = Rng::stream(seed, 0x6b6d);
  // k-means++: each next centre drawn with probability proportional to D², the squared distance
  // to the nearest centre so far.
  Eigen::MatrixXd centres(k, data.cols());
  centres.row(0) = data.row(static_cast<Eigen::Index>(rng.below(static_cast<std::uint64_t>(n))));
  Eigen::VectorXd nearest = (data.rowwise() - centres.row(0)).rowwise().squaredNorm();
  for (int c = 1; c < k; ++c) {
    const double total = nearest.sum();
    Eigen::Index pick = static_cast<Eigen::Index>(rng.below(static_cast<std::uint64_t>(n)));
    if (total > 0.0) {
      double u = rng.uniform() * total;
      for (Eigen::Index r = 0; r < n; ++r) {
        u -= nearest(r);
        if (u < 0.0 || r == n - 1) {
          pick = r;
          break;
        }
      }
    }
    centres.row(c) = data.row(pick);
    nearest = nearest.cwiseMin((data.rowwise() - centres.row(c)).rowwise().squaredNorm());
  }
  // Lloyd's iterations until no assignment changes.
  std::vector<int> assignment(static_cast<std::size_t>(n), -1);
  for (int it = 0; it < iterations; ++it) {
    bool changed = false;
    for (Eigen::Index r = 0; r < n; ++r) {
      Eigen::Index best = 0;
      (centres.rowwise() - data.row(r)).rowwise().squaredNorm().minCoeff(&best);
      if (assignment[static_cast<std::size_t>(r)] != static_cast<int>(best)) {
        assignment[static_cast<std::size_t>(r)] = static_cast<int>(best);
        changed = true;
      }
    }
    if (!changed) break;
    Eigen::MatrixXd sums = Eigen::MatrixXd::Zero(k, data.cols());
    Eigen::VectorXd counts = Eigen::VectorXd::Zero(k);
    for (Eigen::Index r = 0; r < n; ++r) {
      sums.row(assignment[static_cast<std::size_t>(r)]) += data.row(r);
      counts(assignment[static_cast<std::size_t>(r)]) += 1.0;
    }
    for (int c = 0; c < k; ++c)
      if (counts(c) > 0.0) centres.row(c) = sums.row(c) / counts(c);  // an empty cluster keeps its centre
  }
  Eigen::VectorXd counts = Eigen::VectorXd::Zero(k);
  for (const int c : assignment) counts(c) += 1.0;
  Background background;
  background.rows.resize((counts.array() > 0.0).count(), data.cols());
  background.weights.resize(background.rows.rows());
  Eigen::Index kept = 0;
  for (int c = 0; c < k; ++c) {
    if (counts(c) == 0.0) continue;
    background.rows.row(kept) = centres.row(c);
    background.weights(kept++) = counts(c) / static_cast<double>(n);
  }
  return background;
}

namespace {

double binomial(int n, int k) {
  double result = 1.0;
  for (int i = 1; i <= k; ++i) result = result * static_cast<double>(n - k + i) / static_cast<double>(i);
  return std::round(result);
}

/// Calls visit(members) for every subset of size k of {0, ..., n − 1}, in lexicographic order.
template <class Visit>
void for_each_subset(int n, int k, Visit&& visit) {
  std::vector<int> members(static_cast<std::size_t>(k));
  std::iota(members.begin(), members.end(), 0);
  while (true) {
    visit(members);
    int i = k - 1;
    while (i >= 0 && members[static_cast<std::size_t>(i)] == n - k + i) --i;
    if (i < 0) return;
    ++members[static_cast<std::size_t>(i)];
    for (int j = i + 1; j < k; ++j) members[static_cast<std::size_t>(j)] = members[static_cast<std::size_t>(j - 1)] + 1;
  }
}

/// Masks and weights as they are added (rows appended).
struct MaskList {
  std::vector<std::vector<double>> masks;
  std::vector<double> weights;
  void add(std::vector<double> mask, double weight) {
    masks.push_back(std::move(mask));
    weights.push_back(weight);
  }
};

}  // namespace

CoalitionPlan plan_coalitions(int players, long nsamples, Rng& rng) {
  const int m = players;
  if (m < 2) throw std::invalid_argument("plan_coalitions: at least 2 players");
  long budget = nsamples > 0 ? nsamples : 2L * m + 2048;
  const double all = std::ldexp(1.0, m) - 2.0;
  if (m <= 30 && static_cast<double>(budget) > all) budget = static_cast<long>(all);

  const int sizes = (m - 1 + 1) / 2;       // ceil((M − 1) / 2): sizes 1..sizes, with complements
  const int paired_sizes = (m - 1) / 2;    // sizes whose complement is another size
  std::vector<double> weight(static_cast<std::size_t>(sizes));
  for (int s = 1; s <= sizes; ++s) {
    weight[static_cast<std::size_t>(s - 1)] = static_cast<double>(m - 1) / (static_cast<double>(s) * (m - s));
    if (s <= paired_sizes) weight[static_cast<std::size_t>(s - 1)] *= 2.0;
  }
  const double weight_sum = std::accumulate(weight.begin(), weight.end(), 0.0);
  for (double& w : weight) w /= weight_sum;

  MaskList list;
  std::vector<double> remaining = weight;
  double left = static_cast<double>(budget);
  int full_sizes = 0;
  for (int s = 1; s <= sizes; ++s) {
    const bool paired = s <= paired_sizes;
    const double subsets = binomial(m, s) * (paired ? 2.0 : 1.0);
    if (!(left * remaining[static_cast<std::size_t>(s - 1)] / subsets >= 1.0 - 1e-8)) break;
    ++full_sizes;
    left -= subsets;
    const double share = remaining[static_cast<std::size_t>(s - 1)];
    if (share < 1.0)
      for (double& r : remaining) r /= 1.0 - share;
    const double w = weight[static_cast<std::size_t>(s - 1)] / binomial(m, s) / (paired ? 2.0 : 1.0);
    for_each_subset(m, s, [&](const std::vector<int>& members) {
      std::vector<double> mask(static_cast<std::size_t>(m), 0.0);
      for (const int p : members) mask[static_cast<std::size_t>(p)] = 1.0;
      if (paired) {
        std::vector<double> complement(mask.size());
        for (std::size_t p = 0; p < mask.size(); ++p) complement[p] = 1.0 - mask[p];
        list.add(std::move(mask), w);
        list.add(std::move(complement), w);
      } else {
        list.add(std::move(mask), w);
      }
    });
  }
  const std::size_t fixed = list.masks.size();
  CoalitionPlan plan;
  plan.exact = full_sizes == sizes;
  if (!plan.exact) {
    // Sample the other sizes with the kernel's weights (a paired size draws two coalitions).
    std::vector<double> size_weight(weight.begin() + full_sizes, weight.end());
    for (int s = full_sizes + 1; s <= paired_sizes; ++s) size_weight[static_cast<std::size_t>(s - 1 - full_sizes)] /= 2.0;
    const double total = std::accumulate(size_weight.begin(), size_weight.end(), 0.0);
    std::map<std::vector<double>, std::size_t> seen;
    long samples_left = static_cast<long>(std::llround(left));
    std::vector<int> order(static_cast<std::size_t>(m));
    for (long draw = 0; samples_left > 0 && draw < 4 * std::max(1L, static_cast<long>(std::llround(left))); ++draw) {
      double u = rng.uniform() * total;
      std::size_t index = 0;
      while (index + 1 < size_weight.size() && (u -= size_weight[index]) >= 0.0) ++index;
      const int s = static_cast<int>(index) + full_sizes + 1;
      std::iota(order.begin(), order.end(), 0);
      for (int i = m - 1; i > 0; --i) std::swap(order[static_cast<std::size_t>(i)], order[rng.below(static_cast<std::uint64_t>(i + 1))]);
      std::vector<double> mask(static_cast<std::size_t>(m), 0.0);
      for (int i = 0; i < s; ++i) mask[static_cast<std::size_t>(order[static_cast<std::size_t>(i)])] = 1.0;
      const auto found = seen.find(mask);
      const bool fresh = found == seen.end();
      std::size_t at = fresh ? list.masks.size() : found->second;
      if (fresh) {
        seen.emplace(mask, at);
        list.add(mask, 1.0);
        --samples_left;
      } else {
        list.weights[at] += 1.0;
      }
      if (samples_left > 0 && s <= paired_sizes) {
        if (fresh) {
          std::vector<double> complement(mask.size());
          for (std::size_t p = 0; p < mask.size(); ++p) complement[p] = 1.0 - mask[p];
          list.add(std::move(complement), 1.0);
          --samples_left;
        } else {
          list.weights[at + 1] += 1.0;  // a fresh mask's complement is the row after it
        }
      }
    }
    const double mass_left = std::accumulate(weight.begin() + full_sizes, weight.end(), 0.0);
    const double sampled_sum = std::accumulate(list.weights.begin() + static_cast<std::ptrdiff_t>(fixed), list.weights.end(), 0.0);
    for (std::size_t r = fixed; r < list.weights.size(); ++r) list.weights[r] *= mass_left / sampled_sum;
  }
  plan.sampled = static_cast<long>(list.masks.size() - fixed);
  plan.masks.resize(static_cast<Eigen::Index>(list.masks.size()), m);
  plan.weights.resize(static_cast<Eigen::Index>(list.masks.size()));
  for (std::size_t r = 0; r < list.masks.size(); ++r) {
    for (int p = 0; p < m; ++p) plan.masks(static_cast<Eigen::Index>(r), p) = list.masks[r][static_cast<std::size_t>(p)];
    plan.weights(static_cast<Eigen::Index>(r)) = list.weights[r];
  }
  return plan;
}

KernelShap::KernelShap(Players players, Background background, KernelShapOptions options)
    : players_(std::move(players)), background_(std::move(background)), options_(options) {
  if (background_.rows.rows() == 0 || background_.weights.size() != background_.rows.rows()) {
    throw std::invalid_argument("KernelShap: a non-empty background with one weight per row");
  }
}

ShapValues KernelShap::explain(const ObservationFunction& f, const Eigen::VectorXd& x, Rng& rng) const {
  const Eigen::MatrixXd& bg = background_.rows;
  const Eigen::VectorXd& bg_weight = background_.weights;
  const Eigen::Index k = bg.rows();
  ShapValues result;
  result.fx = f(x.transpose()).row(0).transpose();
  result.expected = (f(bg).array().colwise() * bg_weight.array()).colwise().sum().transpose();
  const Eigen::Index outputs = result.fx.size();
  const auto total_players = static_cast<Eigen::Index>(players_.names.size());
  result.phi = Eigen::MatrixXd::Zero(total_players, outputs);

  // Players whose columns equal every background row's cannot change f: φ = 0 (as shap).
  std::vector<Eigen::Index> varying;
  for (Eigen::Index p = 0; p < total_players; ++p) {
    for (const Eigen::Index c : players_.columns[static_cast<std::size_t>(p)]) {
      if (((bg.col(c).array() - x(c)).abs() > 1e-12 * std::max(1.0, std::abs(x(c)))).any()) {
        varying.push_back(p);
        break;
      }
    }
  }
  const auto m = static_cast<Eigen::Index>(varying.size());
  const Eigen::VectorXd gap = result.fx - result.expected;
  result.exact = true;
  if (m == 0) return result;
  if (m == 1) {
    result.phi.row(varying[0]) = gap.transpose();
    return result;
  }
  const CoalitionPlan plan = plan_coalitions(static_cast<int>(m), options_.nsamples, rng);
  const Eigen::Index n = plan.masks.rows();
  result.coalitions = n;
  result.sampled = plan.sampled;
  result.exact = plan.exact;

  // f at each coalition: the mean over background rows of f(x with the absent players' columns
  // taken from the row), all coalitions × rows in one batch.
  Eigen::MatrixXd batch(n * k, x.size());
  for (Eigen::Index z = 0; z < n; ++z) {
    for (Eigen::Index b = 0; b < k; ++b) {
      auto row = batch.row(z * k + b);
      row = x.transpose();
      for (Eigen::Index q = 0; q < m; ++q) {
        if (plan.masks(z, q) != 0.0) continue;
        for (const Eigen::Index c : players_.columns[static_cast<std::size_t>(varying[static_cast<std::size_t>(q)])]) row(c) = bg(b, c);
      }
    }
  }
  const Eigen::MatrixXd values = f(batch);
  Eigen::MatrixXd y(n, outputs);
  for (Eigen::Index z = 0; z < n; ++z) {
    y.row(z) = (values.middleRows(z * k, k).array().colwise() * bg_weight.array()).colwise().sum() -
               result.expected.transpose().array();
  }
  // Eliminate the last varying player with Σφ = gap: regress y − z_last·gap on (z_i − z_last).
  const Eigen::MatrixXd design = plan.masks.leftCols(m - 1).colwise() - plan.masks.col(m - 1);
  const Eigen::MatrixXd target = y - plan.masks.col(m - 1) * gap.transpose();
  const Eigen::MatrixXd weighted = design.transpose() * plan.weights.asDiagonal();
  const Eigen::MatrixXd beta = (weighted * design).completeOrthogonalDecomposition().solve(weighted * target);
  for (Eigen::Index q = 0; q + 1 < m; ++q) result.phi.row(varying[static_cast<std::size_t>(q)]) = beta.row(q);
  result.phi.row(varying[static_cast<std::size_t>(m - 1)]) = gap.transpose() - beta.colwise().sum();
  return result;
}

}  // namespace cpo::explain
