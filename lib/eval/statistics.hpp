#pragma once
/// The statistics behind every cpo results table (DESIGN.md §3 "Metrics"): summaries over
/// seeds (mean ± sd, 95% CI) and method comparisons (Welch t-test,
/// Cohen's d, one-way ANOVA, Tukey HSD), with the distribution functions they need.
///
/// Accuracy (measured against mpmath at 40 digits and SciPy 1.10): the incomplete beta, hence
/// the t and F distributions, to ~1e-14 relative for parameters up to ~1e3, degrading to ~1e-10
/// near 1e7; beyond df = 1e7 the t distribution uses the first-order large-df expansion
/// (relative error ~(t⁴/4df)²/2: 1e-10 at |t| = 5, 3e-8 at |t| = 10 in a tail of 1e-23).
/// Tails are computed directly, never as 1 - cdf, so small p-values keep their digits.
/// The studentized range CDF is accurate to ~1e-11 absolute (adaptive Gauss-Legendre), so
/// Tukey p-values below ~1e-10 read as 0. Quantiles are solved to ~1e-15 (t) and ~1e-10 (q)
/// relative in x. Invalid parameters (df <= 0, p outside [0, 1], too few values) throw
/// std::invalid_argument; NaN arguments give NaN.
#include <array>
#include <cstddef>
#include <limits>
#include <span>
#include <vector>

#include "core/stats.hpp"  // kUndefinedStatistic, percentile (descriptive statistics)

namespace cpo::eval {

/// Mean, sample spread and 95% confidence interval of the mean of a set of values.
struct Summary {
  std::size_t n = 0;
  double mean = kUndefinedStatistic;
  double sd = kUndefinedStatistic;   ///< sample standard deviation (n - 1 denominator)
  double sem = kUndefinedStatistic;  ///< standard error of the mean, sd / sqrt(n)
  /// mean ± t(0.975, n - 1) · sem
  std::array<double, 2> ci95{kUndefinedStatistic, kUndefinedStatistic};
};

/// Summary of `values` (same units as the values). n = 1 gives sd = sem = 0 and
/// CI = [mean, mean]; n = 0 gives NaNs.
Summary summarize(std::span<const double> values);

/// The summary of the union of several sets of values, from each set's n, mean and sd alone
/// (e.g. the returns of every evaluation episode of several runs, from each run's summary):
/// n = Σ nᵢ, the weighted mean, the sample sd of the union (within + between sums of squares),
/// and the t interval with n - 1 degrees of freedom — what summarize() of the union gives.
/// Parts with n = 0 are skipped; a part with n >= 2 needs a finite sd >= 0 (n = 1: its sd is
/// ignored); std::invalid_argument otherwise.
Summary pooled_summary(std::span<const Summary> parts);

/// Regularized incomplete beta function I_x(a, b) for a, b > 0 and x in [0, 1]
/// (continued fraction evaluated by the modified Lentz method).
double regularized_incomplete_beta(double a, double b, double x);

/// P(T <= t) for Student's t with `df` > 0 degrees of freedom (df = +inf: standard normal).
double student_t_cdf(double t, double df);

/// The t with P(T <= t) = p, p in [0, 1] (±inf at 0 and 1), df > 0 (df = +inf: normal).
double student_t_quantile(double p, double df);

/// P(F <= f) for the F distribution with (df1, df2) > 0 degrees of freedom.
double f_cdf(double f, double df1, double df2);

/// P(F > f) computed directly (not as 1 - cdf), so small p-values keep their precision.
double f_survival(double f, double df1, double df2);

/// P(Q <= q) for the studentized range of `groups` >= 2 means with `df` >= 1 degrees of
/// freedom (df = +inf: known variance). Double integral by adaptive Gauss-Legendre.
double studentized_range_cdf(double q, std::size_t groups, double df);

/// The q with P(Q <= q) = p, p in [0, 1), e.g. the Tukey critical value at p = 0.95.
double studentized_range_quantile(double p, std::size_t groups, double df);

/// Welch's unequal-variance t-test of mean(a) - mean(b).
struct WelchResult {
  double t = kUndefinedStatistic;
  double df = kUndefinedStatistic;               ///< Welch–Satterthwaite degrees of freedom
  double p = kUndefinedStatistic;                ///< two-sided
  double mean_difference = kUndefinedStatistic;  ///< mean(a) - mean(b), units of the values
  /// 95% CI of mean_difference
  std::array<double, 2> ci95{kUndefinedStatistic, kUndefinedStatistic};
};

/// Welch's t-test; each group needs >= 2 values. When both groups are constant the test is
/// decided by the means: equal -> t = 0, p = 1; different -> t = ±inf, p = 0 (df = na + nb - 2).
WelchResult welch_t_test(std::span<const double> a, std::span<const double> b);

/// Cohen's d = (mean(a) - mean(b)) / pooled sd (n - 1 weighted); needs na + nb > 2.
/// Zero pooled sd gives 0 for equal means and ±inf otherwise.
double cohens_d(std::span<const double> a, std::span<const double> b);

/// One-way ANOVA of k >= 2 groups.
struct AnovaResult {
  double f = kUndefinedStatistic;
  double df_between = kUndefinedStatistic;  ///< k - 1
  double df_within = kUndefinedStatistic;   ///< N - k
  double p = kUndefinedStatistic;           ///< P(F > f)
};

/// One-way ANOVA; each group needs >= 1 value and N > k. Zero within-group variance gives
/// F = 0, p = 1 when all means are equal and F = inf, p = 0 otherwise.
AnovaResult one_way_anova(std::span<const std::vector<double>> groups);

/// One pair of a Tukey HSD comparison.
struct TukeyPair {
  std::size_t group_a = 0;
  std::size_t group_b = 0;
  /// mean(group_a) - mean(group_b), units of the values
  double mean_difference = kUndefinedStatistic;
  double q = kUndefinedStatistic;           ///< |difference| / sqrt(MSE/2 · (1/na + 1/nb))
  double p_adjusted = kUndefinedStatistic;  ///< P(Q > q) for the studentized range (k, N - k)
  /// 95% simultaneous CI of mean_difference
  std::array<double, 2> ci95{kUndefinedStatistic, kUndefinedStatistic};
  bool reject = false;  ///< p_adjusted < 0.05
};

/// Tukey HSD (Tukey–Kramer for unequal sizes) over all pairs a < b, in order
/// (0,1), (0,2), ..., (k-2,k-1). Same preconditions and zero-variance convention as ANOVA.
std::vector<TukeyPair> tukey_hsd(std::span<const std::vector<double>> groups);

}  // namespace cpo::eval
