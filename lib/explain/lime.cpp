#include "explain/lime.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "core/stats.hpp"

namespace cpo::explain {

int LimeTabular::ColumnBins::bin(double value) const {
  // numpy.searchsorted(boundaries, value) (side "left"): the boundaries below the value.
  return static_cast<int>(std::lower_bound(boundaries.begin(), boundaries.end(), value) - boundaries.begin());
}

LimeTabular::LimeTabular(Players players, const Eigen::MatrixXd& training, LimeOptions options)
    : players_(std::move(players)), options_(options) {
  if (training.rows() < 2) throw std::invalid_argument("LimeTabular: at least 2 training rows");
  if (options_.samples < 2) throw std::invalid_argument("LimeTabular: at least 2 samples");
  const Eigen::Index n = training.rows(), d = training.cols();
  training_bins_.resize(n, d);
  bins_.resize(static_cast<std::size_t>(d));
  Eigen::VectorXd bin_spread(d);
  for (Eigen::Index c = 0; c < d; ++c) {
    const std::vector<double> column(training.col(c).data(), training.col(c).data() + n);
    ColumnBins& bins = bins_[static_cast<std::size_t>(c)];
    for (const double q : {25.0, 50.0, 75.0}) bins.boundaries.push_back(percentile(column, q));
    bins.boundaries.erase(std::unique(bins.boundaries.begin(), bins.boundaries.end()), bins.boundaries.end());
    const std::size_t count = bins.boundaries.size() + 1;
    bins.mean.assign(count, 0.0);
    bins.sd.assign(count, 0.0);
    bins.low.resize(count);
    bins.high.resize(count);
    const double lowest = training.col(c).minCoeff(), highest = training.col(c).maxCoeff();
    for (std::size_t b = 0; b < count; ++b) {
      bins.low[b] = b == 0 ? lowest : bins.boundaries[b - 1];
      bins.high[b] = b + 1 == count ? highest : bins.boundaries[b];
    }
    std::vector<std::vector<double>> members(count);
    for (Eigen::Index r = 0; r < n; ++r) {
      const int b = bins.bin(training(r, c));
      training_bins_(r, c) = b;
      members[static_cast<std::size_t>(b)].push_back(training(r, c));
    }
    for (std::size_t b = 0; b < count; ++b) {
      if (members[b].empty()) continue;
      const Eigen::Map<const Eigen::VectorXd> values(members[b].data(), static_cast<Eigen::Index>(members[b].size()));
      bins.mean[b] = values.mean();
      bins.sd[b] = standard_deviation(values, Divisor::population) + 1e-11;  // lime's epsilon
    }
    bin_spread(c) = standard_deviation(training_bins_.col(c), Divisor::population);
  }
  // sklearn's StandardScaler gives a constant feature the scale 1.
  player_scale_.resize(static_cast<Eigen::Index>(players_.columns.size()));
  for (std::size_t p = 0; p < players_.columns.size(); ++p) {
    double squares = 0.0;
    for (const Eigen::Index c : players_.columns[p]) squares += bin_spread(c) * bin_spread(c);
    const double scale = std::sqrt(squares / static_cast<double>(players_.columns[p].size()));
    player_scale_(static_cast<Eigen::Index>(p)) = scale > 0.0 ? scale : 1.0;
  }
  column_mean_ = training.colwise().mean();
  column_sd_.resize(d);
  for (Eigen::Index c = 0; c < d; ++c) {
    const double sd = standard_deviation(training.col(c), Divisor::population);
    column_sd_(c) = sd > 0.0 ? sd : 1.0;
  }
}

double LimeTabular::sample_in_bin(const ColumnBins& bins, int bin, Rng& rng) const {
  const auto b = static_cast<std::size_t>(bin);
  const double mean = bins.mean[b], sd = bins.sd[b], low = bins.low[b], high = bins.high[b];
  if (sd <= 1e-10 || !(high > low)) return std::clamp(mean, low, high);
  // The bin's normal truncated to its bounds, by rejection (a bin holds its own mean's mass).
  for (int attempt = 0; attempt < 100; ++attempt) {
    const double value = rng.normal(mean, sd);
    if (value >= low && value <= high) return value;
  }
  return std::clamp(mean, low, high);
}

namespace {

/// sklearn Ridge(alpha, fit_intercept=True) with sample weights: centre X and y at their
/// weighted means, solve (XcᵀWXc + αI) β = XcᵀW yc.
void weighted_ridge(const Eigen::MatrixXd& x, const Eigen::MatrixXd& y, const Eigen::VectorXd& w, double alpha,
                    Eigen::MatrixXd& beta, Eigen::VectorXd& intercept) {
  const double total = w.sum();
  const Eigen::RowVectorXd x_mean = (w.transpose() * x) / total;
  const Eigen::RowVectorXd y_mean = (w.transpose() * y) / total;
  const Eigen::MatrixXd xc = x.rowwise() - x_mean;
  const Eigen::MatrixXd yc = y.rowwise() - y_mean;
  const Eigen::MatrixXd xtw = xc.transpose() * w.asDiagonal();
  Eigen::MatrixXd gram = xtw * xc;
  gram.diagonal().array() += alpha;
  beta = gram.ldlt().solve(xtw * yc);
  intercept = (y_mean - x_mean * beta).transpose();
}

}  // namespace

LimeValues LimeTabular::explain(const ObservationFunction& f, const Eigen::VectorXd& x, Rng& rng) const {
  const Eigen::Index n = options_.samples;
  const auto players = static_cast<Eigen::Index>(players_.columns.size());
  Eigen::MatrixXd values = x.transpose().replicate(n, 1);
  Eigen::MatrixXd features;  // the interpretable features, standardized
  if (options_.discretize) {
    features = Eigen::MatrixXd::Ones(n, players);
    for (Eigen::Index i = 1; i < n; ++i) {
      for (Eigen::Index p = 0; p < players; ++p) {
        const auto r = static_cast<Eigen::Index>(rng.below(static_cast<std::uint64_t>(training_bins_.rows())));
        bool same = true;
        for (const Eigen::Index c : players_.columns[static_cast<std::size_t>(p)]) {
          const ColumnBins& bins = bins_[static_cast<std::size_t>(c)];
          const int b = static_cast<int>(training_bins_(r, c));
          values(i, c) = sample_in_bin(bins, b, rng);
          same = same && b == bins.bin(x(c));
        }
        features(i, p) = same ? 1.0 : 0.0;
      }
    }
    features = features.array().rowwise() / player_scale_.transpose().array();
  } else {
    std::vector<Eigen::Index> columns;
    for (const auto& group : players_.columns) columns.insert(columns.end(), group.begin(), group.end());
    features.resize(n, static_cast<Eigen::Index>(columns.size()));
    for (std::size_t k = 0; k < columns.size(); ++k) {
      const Eigen::Index c = columns[k];
      for (Eigen::Index i = 1; i < n; ++i) values(i, c) = rng.normal(column_mean_(c), column_sd_(c));
      features.col(static_cast<Eigen::Index>(k)) = (values.col(c).array() - column_mean_(c)) / column_sd_(c);
    }
  }
  const Eigen::MatrixXd y = f(values);
  const double width = options_.kernel_width > 0.0 ? options_.kernel_width : 0.75 * std::sqrt(static_cast<double>(features.cols()));
  const Eigen::VectorXd distance2 = (features.rowwise() - features.row(0)).rowwise().squaredNorm();
  const Eigen::VectorXd weights = (-distance2.array() / (width * width)).exp().sqrt();

  LimeValues result;
  result.fx = y.row(0).transpose();
  Eigen::MatrixXd beta;
  weighted_ridge(features, y, weights, options_.ridge_alpha, beta, result.intercept);
  if (options_.discretize) {
    result.coefficients = beta;
    return result;
  }
  // A player's coefficient: its one column's, or the L1 sum of its columns'.
  result.coefficients.resize(players, y.cols());
  Eigen::Index next = 0;
  for (Eigen::Index p = 0; p < players; ++p) {
    const auto size = static_cast<Eigen::Index>(players_.columns[static_cast<std::size_t>(p)].size());
    if (size == 1) {
      result.coefficients.row(p) = beta.row(next);
    } else {
      result.coefficients.row(p) = beta.middleRows(next, size).cwiseAbs().colwise().sum();
    }
    next += size;
  }
  return result;
}

}  // namespace cpo::explain
