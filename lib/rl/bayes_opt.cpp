#include "rl/bayes_opt.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <stdexcept>

#include "core/stats.hpp"

namespace cpo::rl {

double matern52(double a, double b, const GpHyperparameters& hyper) {
  const double s = std::sqrt(5.0) * std::abs(a - b) / hyper.length_scale;
  return hyper.signal_variance * (1.0 + s + s * s / 3.0) * std::exp(-s);
}

GaussianProcess::GaussianProcess(Eigen::VectorXd x, Eigen::VectorXd y, const GpHyperparameters& hyper)
    : x_(std::move(x)), hyper_(hyper) {
  if (x_.size() == 0 || x_.size() != y.size()) {
    throw std::invalid_argument("GaussianProcess: x and y must be non-empty and of the same size");
  }
  const auto n = x_.size();
  y_mean_ = y.mean();
  const double spread = standard_deviation(y, y_mean_, Divisor::population);
  y_scale_ = spread > 0.0 ? spread : 1.0;
  const Eigen::VectorXd standardized = (y.array() - y_mean_) / y_scale_;

  Eigen::MatrixXd kernel(n, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j <= i; ++j) kernel(i, j) = kernel(j, i) = matern52(x_(i), x_(j), hyper_);
  }
  kernel.diagonal().array() += hyper_.noise_variance;
  // Near-duplicate x with tiny noise make K singular in floating point: add the smallest jitter
  // that lets the factorization succeed rather than fail the whole tuning.
  const double diagonal = hyper_.signal_variance + hyper_.noise_variance;  // every k(x, x) + noise
  Eigen::LLT<Eigen::MatrixXd> llt(kernel);
  for (double jitter = 1e-10 * diagonal; llt.info() != Eigen::Success; jitter *= 10.0) {
    if (jitter > 1e-2 * diagonal) throw std::runtime_error("GaussianProcess: kernel matrix is not positive definite");
    Eigen::MatrixXd jittered = kernel;
    jittered.diagonal().array() += jitter;
    llt.compute(jittered);
  }
  cholesky_ = llt.matrixL();
  alpha_ = llt.solve(standardized);
  log_marginal_likelihood_ = -0.5 * standardized.dot(alpha_) - cholesky_.diagonal().array().log().sum() -
                             0.5 * static_cast<double>(n) * std::log(2.0 * std::numbers::pi);
}

GaussianProcess GaussianProcess::fit(const Eigen::VectorXd& x, const Eigen::VectorXd& y, double width) {
  constexpr int kLengthScales = 12;
  constexpr std::array kSignalVariances{0.25, 0.5, 1.0, 2.0, 4.0};
  constexpr std::array kNoiseVariances{1e-6, 1e-4, 1e-3, 1e-2, 0.05, 0.1, 0.25};
  std::optional<GaussianProcess> best;
  for (int i = 0; i < kLengthScales; ++i) {
    const double length = width * 0.05 * std::pow(2.0 / 0.05, static_cast<double>(i) / (kLengthScales - 1));
    for (const double signal : kSignalVariances) {
      for (const double noise : kNoiseVariances) {
        GaussianProcess candidate(x, y, {length, signal, noise});
        if (!best || candidate.log_marginal_likelihood() > best->log_marginal_likelihood()) best = std::move(candidate);
      }
    }
  }
  return *std::move(best);
}

GpPosterior GaussianProcess::predict(const Eigen::VectorXd& query) const {
  GpPosterior posterior;
  posterior.mean.resize(query.size());
  posterior.sd.resize(query.size());
  Eigen::VectorXd cross(x_.size());
  for (Eigen::Index q = 0; q < query.size(); ++q) {
    for (Eigen::Index i = 0; i < x_.size(); ++i) cross(i) = matern52(query(q), x_(i), hyper_);
    const Eigen::VectorXd v = cholesky_.triangularView<Eigen::Lower>().solve(cross);
    const double variance = std::max(hyper_.signal_variance - v.squaredNorm(), 0.0);
    posterior.mean(q) = y_mean_ + y_scale_ * cross.dot(alpha_);
    posterior.sd(q) = y_scale_ * std::sqrt(variance);
  }
  return posterior;
}

double expected_improvement(double mean, double sd, double best, double xi) {
  const double improvement = best - mean - xi;
  if (!(sd > 0.0)) return std::max(improvement, 0.0);
  const double z = improvement / sd;
  return std::max(improvement * normal_cdf(z) + sd * normal_pdf(z), 0.0);
}

double initial_design_point(int index, double lo, double hi) {
  if (index < 0) throw std::invalid_argument("initial_design_point: negative index");
  if (index <= 1) return index == 0 ? lo : hi;
  // Index 2, 3, 4, ... are the van der Corput points 1/2, 1/4, 3/4, 1/8, 3/8, ... of [0, 1].
  double fraction = 0.0, digit = 0.5;
  for (unsigned n = static_cast<unsigned>(index - 1); n > 0; n >>= 1, digit *= 0.5) {
    if (n & 1U) fraction += digit;
  }
  return lo + fraction * (hi - lo);
}

double propose_next(const std::vector<BayesObservation>& observations, double lo, double hi,
                    const BayesOptOptions& options) {
  if (!(lo < hi)) throw std::invalid_argument("propose_next: lo must be below hi");
  if (options.grid_points < 2) throw std::invalid_argument("propose_next: at least 2 grid points");
  if (static_cast<int>(observations.size()) < options.initial_points) {
    return initial_design_point(static_cast<int>(observations.size()), lo, hi);
  }
  const auto n = static_cast<Eigen::Index>(observations.size());
  Eigen::VectorXd x(n), y(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    x(i) = observations[static_cast<std::size_t>(i)].x;
    y(i) = observations[static_cast<std::size_t>(i)].y;
  }
  const Eigen::VectorXd grid = Eigen::VectorXd::LinSpaced(options.grid_points, lo, hi);
  const GpPosterior posterior = GaussianProcess::fit(x, y, hi - lo).predict(grid);
  const double best = y.minCoeff();
  const double half_step = 0.5 * (hi - lo) / (options.grid_points - 1);
  Eigen::Index by_ei = -1, by_sd = -1;
  double best_ei = 0.0, best_sd = -1.0;
  for (Eigen::Index g = 0; g < grid.size(); ++g) {
    if (((x.array() - grid(g)).abs() <= half_step).any()) continue;
    const double ei = expected_improvement(posterior.mean(g), posterior.sd(g), best, options.xi);
    if (ei > best_ei) {
      best_ei = ei;
      by_ei = g;
    }
    if (posterior.sd(g) > best_sd) {
      best_sd = posterior.sd(g);
      by_sd = g;
    }
  }
  if (by_sd < 0) throw std::invalid_argument("propose_next: every grid point has been observed");
  return grid(by_ei >= 0 ? by_ei : by_sd);
}

}  // namespace cpo::rl
