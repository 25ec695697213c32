#pragma once
/// One-dimensional Bayesian optimization (DESIGN.md §3: λ* = argmin L_reward + γ·L_causal "by
/// Bayesian optimization (Gaussian process, expected improvement)"): a zero-mean Gaussian process
/// with a Matérn 5/2 kernel on standardized targets, its hyper-parameters chosen by maximizing the
/// log marginal likelihood over a fixed grid, closed-form expected improvement for minimization,
/// and the proposal rule of the λ tuning. Everything is deterministic: the same observations give
/// the same proposal.
#include <Eigen/Core>
#include <vector>

namespace cpo::rl {

/// Matérn 5/2 kernel hyper-parameters, in the units of x and of the standardized targets.
struct GpHyperparameters {
  double length_scale = 1.0;     ///< (units of x)
  double signal_variance = 1.0;  ///< prior variance of f (standardized units²)
  double noise_variance = 1e-6;  ///< observation noise variance (standardized units²)
};

/// k(r) = σ²·(1 + √5 r/ℓ + 5r²/(3ℓ²))·exp(−√5 r/ℓ), r = |a − b|.
double matern52(double a, double b, const GpHyperparameters& hyper);

/// Posterior of f at query points, in the units of the targets.
struct GpPosterior {
  Eigen::VectorXd mean;
  Eigen::VectorXd sd;  ///< of the latent f (observation noise excluded)
};

/// GP regression of y on scalar x. Targets are standardized (y − mean(y)) / sd(y) (population
/// sd; 1 when the targets do not vary) before the zero-mean GP sees them, and predictions are
/// mapped back. The kernel matrix is factored by Cholesky, with growing diagonal jitter when it is
/// numerically indefinite.
class GaussianProcess {
 public:
  /// Fits with fixed hyper-parameters. Throws std::invalid_argument when x and y differ in size
  /// or are empty.
  GaussianProcess(Eigen::VectorXd x, Eigen::VectorXd y, const GpHyperparameters& hyper);

  /// Fits with the hyper-parameters that maximize the log marginal likelihood over a fixed grid:
  /// length scales 0.05–2 × `width` (log-spaced), signal variances 0.25–4, noise variances
  /// 1e-6–0.25 (standardized units). `width` is the extent of the search domain (units of x).
  static GaussianProcess fit(const Eigen::VectorXd& x, const Eigen::VectorXd& y, double width);

  /// Posterior mean and sd at every query point (units of y).
  GpPosterior predict(const Eigen::VectorXd& query) const;

  /// log p(y_standardized | x, hyper-parameters) (nats).
  double log_marginal_likelihood() const { return log_marginal_likelihood_; }
  const GpHyperparameters& hyperparameters() const { return hyper_; }

 private:
  Eigen::VectorXd x_;
  GpHyperparameters hyper_;
  double y_mean_ = 0.0;
  double y_scale_ = 1.0;
  Eigen::MatrixXd cholesky_;  // lower factor L of K + noise·I (+ jitter)
  Eigen::VectorXd alpha_;     // (K + noise·I)⁻¹ y_standardized
  double log_marginal_likelihood_ = 0.0;
};

/// E[max(best − f − xi, 0)] for f ~ N(mean, sd²): the expected improvement over `best` when
/// minimizing, with exploration margin `xi` (units of f). sd = 0 gives max(best − mean − xi, 0).
double expected_improvement(double mean, double sd, double best, double xi);

/// One evaluated point of the objective.
struct BayesObservation {
  double x = 0.0;
  double y = 0.0;  ///< objective value (lower is better)
};

struct BayesOptOptions {
  int initial_points = 3;  ///< space-filling design before the GP proposes (>= 2)
  int grid_points = 512;   ///< EI is maximized over this many evenly spaced points of [lo, hi]
  double xi = 0.01;        ///< EI exploration margin (units of the objective)
};

/// The i-th point of the space-filling initial design of [lo, hi]: lo, hi, the middle, then the
/// quarter points, the eighth points, ... (the binary van der Corput order of [0, 1]).
double initial_design_point(int index, double lo, double hi);

/// The next x to evaluate in [lo, hi]: while fewer than options.initial_points observations
/// exist, the next initial design point; then the grid point that maximizes the expected
/// improvement over the best observed y under GaussianProcess::fit. Grid points within half a
/// grid step of an observed x are never proposed (no duplicate trials); when no point has
/// positive EI, the point of largest posterior sd is proposed. Throws std::invalid_argument when
/// lo >= hi or every grid point has been observed.
double propose_next(const std::vector<BayesObservation>& observations, double lo, double hi,
                    const BayesOptOptions& options = {});

}  // namespace cpo::rl
