#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <vector>

#include "rl/bayes_opt.hpp"

namespace cpo::rl {
namespace {

Eigen::VectorXd vec(std::initializer_list<double> values) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (const double value : values) v(i++) = value;
  return v;
}

TEST(BayesOpt, Matern52MatchesItsFormula) {
  const GpHyperparameters hyper{0.5, 2.0, 0.0};
  const double s = std::sqrt(5.0) * 0.3 / 0.5;
  EXPECT_NEAR(matern52(0.1, 0.4, hyper), 2.0 * (1 + s + s * s / 3) * std::exp(-s), 1e-15);
  EXPECT_DOUBLE_EQ(matern52(0.7, 0.7, hyper), 2.0);
}

// Two points by hand: y = {2, 4} standardizes to {-1, 1} (mean 3, population sd 1), so
// mean(x*) = 3 + k*ᵀ K⁻¹ [-1, 1] and var(x*) = σ² − k*ᵀ K⁻¹ k* with the 2x2 inverse written out.
TEST(BayesOpt, PosteriorMatchesAHandComputationOnTwoPoints) {
  const GpHyperparameters hyper{1.0, 1.0, 0.01};
  const GaussianProcess gp(vec({0.0, 1.0}), vec({2.0, 4.0}), hyper);
  const auto k = [](double r) {
    const double s = std::sqrt(5.0) * r;
    return (1 + s + s * s / 3) * std::exp(-s);
  };
  const double a = 1.0 + 0.01, b = k(1.0), det = a * a - b * b;
  for (const double q : {0.25, 0.5, 1.7}) {
    const double k0 = k(std::abs(q - 0.0)), k1 = k(std::abs(q - 1.0));
    // K⁻¹ = [[a, -b], [-b, a]] / det
    const double w0 = (a * k0 - b * k1) / det, w1 = (-b * k0 + a * k1) / det;
    const double mean = 3.0 + (w0 * -1.0 + w1 * 1.0);
    const double variance = 1.0 - (w0 * k0 + w1 * k1);
    const GpPosterior posterior = gp.predict(vec({q}));
    EXPECT_NEAR(posterior.mean(0), mean, 1e-12) << "x* = " << q;
    EXPECT_NEAR(posterior.sd(0), std::sqrt(variance), 1e-12) << "x* = " << q;
  }
  // log N([-1, 1]; 0, K) = −½ yᵀK⁻¹y − ½ log det K − log 2π, with yᵀK⁻¹y = (2a + 2b) / det.
  const double lml = -0.5 * (2 * a + 2 * b) / det - 0.5 * std::log(det) - std::log(2 * std::numbers::pi);
  EXPECT_NEAR(gp.log_marginal_likelihood(), lml, 1e-12);
}

TEST(BayesOpt, InterpolatesTrainingPointsWithTinyNoise) {
  const Eigen::VectorXd x = vec({0.0, 0.4, 1.1, 2.0}), y = vec({1.0, -0.5, 0.3, 2.5});
  const GaussianProcess gp(x, y, {0.6, 1.0, 1e-10});
  const GpPosterior posterior = gp.predict(x);
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    EXPECT_NEAR(posterior.mean(i), y(i), 1e-6);
    EXPECT_NEAR(posterior.sd(i), 0.0, 1e-3);
  }
  // Between the points the posterior is uncertain again.
  EXPECT_GT(gp.predict(vec({1.55})).sd(0), 0.1);
}

TEST(BayesOpt, HyperparameterFitPrefersNoiseForScatteredDataAndSmoothnessForASmoothCurve) {
  Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(12, 0.0, 2.0), smooth(12), scattered(12);
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    smooth(i) = std::sin(x(i));
    scattered(i) = std::sin(x(i)) + ((i % 2 == 0) ? 0.4 : -0.4) * ((i % 3 == 0) ? 1.0 : -0.7);
  }
  const GaussianProcess a = GaussianProcess::fit(x, smooth, 2.0), b = GaussianProcess::fit(x, scattered, 2.0);
  EXPECT_LT(a.hyperparameters().noise_variance, b.hyperparameters().noise_variance);
  EXPECT_LE(a.hyperparameters().noise_variance, 1e-3);
  // The selected point is the grid's best: a fixed alternative is no better.
  EXPECT_GE(a.log_marginal_likelihood(), GaussianProcess(x, smooth, {0.1, 1.0, 0.25}).log_marginal_likelihood());
}

TEST(BayesOpt, ExpectedImprovementMatchesANumericalIntegral) {
  for (const auto& [mean, sd, best, xi] : std::vector<std::array<double, 4>>{
           {0.0, 1.0, 0.0, 0.0}, {0.3, 0.5, 0.1, 0.01}, {-1.0, 0.2, 0.5, 0.1}, {2.0, 1.5, -1.0, 0.0}}) {
    // ∫ max(best − xi − f, 0) N(f; mean, sd²) df by Simpson's rule on [mean − 12 sd, best − xi].
    const double top = best - xi, bottom = mean - 12.0 * sd;
    double integral = 0.0;
    if (top > bottom) {
      const int n = 20000;
      const double h = (top - bottom) / n;
      for (int i = 0; i <= n; ++i) {
        const double f = bottom + i * h, z = (f - mean) / sd;
        const double value = (top - f) * std::exp(-0.5 * z * z) / (sd * std::sqrt(2 * std::numbers::pi));
        integral += value * (i == 0 || i == n ? 1.0 : (i % 2 == 1 ? 4.0 : 2.0));
      }
      integral *= h / 3.0;
    }
    EXPECT_NEAR(expected_improvement(mean, sd, best, xi), integral, 1e-9) << mean << " " << sd << " " << best;
  }
}

TEST(BayesOpt, ExpectedImprovementWithoutUncertainty) {
  EXPECT_EQ(expected_improvement(1.0, 0.0, 0.5, 0.0), 0.0);   // no improvement possible
  EXPECT_EQ(expected_improvement(0.5, 0.0, 0.5, 0.01), 0.0);  // ties are not improvements
  EXPECT_DOUBLE_EQ(expected_improvement(0.2, 0.0, 0.5, 0.1), 0.2);
  EXPECT_GT(expected_improvement(1.0, 0.5, 0.5, 0.0), 0.0);   // uncertainty alone gives some
}

TEST(BayesOpt, InitialDesignIsSpaceFilling) {
  const std::vector<double> expected{0.0, 2.0, 1.0, 0.5, 1.5, 0.25, 1.25, 0.75, 1.75};
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_DOUBLE_EQ(initial_design_point(static_cast<int>(i), 0.0, 2.0), expected[i]) << i;
  }
  std::vector<BayesObservation> observations;
  for (int i = 0; i < 3; ++i) {
    const double x = propose_next(observations, 0.0, 2.0, {3, 512, 0.01});
    EXPECT_DOUBLE_EQ(x, expected[static_cast<std::size_t>(i)]);
    observations.push_back({x, x * x});
  }
}

double wavy(double x) { return (x - 0.7) * (x - 0.7) + 0.1 * std::sin(5.0 * x); }

std::vector<BayesObservation> optimize_wavy(int evaluations) {
  std::vector<BayesObservation> observations;
  for (int i = 0; i < evaluations; ++i) {
    const double x = propose_next(observations, 0.0, 2.0, {3, 512, 0.01});
    observations.push_back({x, wavy(x)});
  }
  return observations;
}

TEST(BayesOpt, FindsTheMinimumOfAKnownFunctionInTenEvaluations) {
  double true_min = 1e9, true_argmin = 0.0;
  for (int i = 0; i <= 200000; ++i) {
    const double x = 2.0 * i / 200000.0;
    if (wavy(x) < true_min) {
      true_min = wavy(x);
      true_argmin = x;
    }
  }
  const std::vector<BayesObservation> observations = optimize_wavy(10);
  const BayesObservation best =
      *std::min_element(observations.begin(), observations.end(), [](auto& a, auto& b) { return a.y < b.y; });
  EXPECT_NEAR(best.x, true_argmin, 0.02);
  EXPECT_LT(best.y - true_min, 1e-3);
  for (std::size_t i = 0; i < observations.size(); ++i) {
    EXPECT_GE(observations[i].x, 0.0);
    EXPECT_LE(observations[i].x, 2.0);
    for (std::size_t j = 0; j < i; ++j) EXPECT_NE(observations[i].x, observations[j].x) << "duplicate proposal";
  }
}

TEST(BayesOpt, IsDeterministic) {
  const std::vector<BayesObservation> a = optimize_wavy(8), b = optimize_wavy(8);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i].x, b[i].x);
}

TEST(BayesOpt, RejectsAnEmptyDomain) {
  EXPECT_THROW(propose_next({}, 1.0, 1.0), std::invalid_argument);
  EXPECT_THROW(GaussianProcess(Eigen::VectorXd(0), Eigen::VectorXd(0), {}), std::invalid_argument);
}

}  // namespace
}  // namespace cpo::rl
