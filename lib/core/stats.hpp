#pragma once
/// Descriptive statistics every module shares, defined once: the standard deviation (with its
/// divisor named at each call) and the percentile. Inference (t-tests, ANOVA, confidence
/// intervals) lives in eval/statistics.hpp.
#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <numbers>
#include <span>

namespace cpo {

/// The value of a statistic that the data do not define (e.g. the percentile of no values).
inline constexpr double kUndefinedStatistic = std::numeric_limits<double>::quiet_NaN();

/// The divisor of a variance: the population's n, or the sample's n − 1 (Bessel's correction,
/// torch's Tensor.std() default, what PPO's advantage normalization uses).
enum class Divisor { population, sample };

/// sqrt(Σ (x − mean)² / d), d = n or n − 1 by `divisor`; 0 when d ≤ 0. One Eigen reduction, so
/// the same expression gives the same bits wherever it is used.
template <class Derived>
double standard_deviation(const Eigen::DenseBase<Derived>& values, double mean, Divisor divisor) {
  const Eigen::Index d = divisor == Divisor::sample ? values.size() - 1 : values.size();
  if (d <= 0) return 0.0;
  return std::sqrt((values.derived().array() - mean).square().sum() / static_cast<double>(d));
}

/// The standard deviation about the values' own mean; 0 for no values.
template <class Derived>
double standard_deviation(const Eigen::DenseBase<Derived>& values, Divisor divisor) {
  if (values.size() == 0) return 0.0;
  return standard_deviation(values, values.mean(), divisor);
}

/// The standard normal density φ(z).
inline double normal_pdf(double z) { return std::exp(-0.5 * z * z) / std::sqrt(2.0 * std::numbers::pi); }
/// The standard normal CDF Φ(z) = P(Z ≤ z), through erfc so that the lower tail keeps its digits.
inline double normal_cdf(double z) { return 0.5 * std::erfc(-z / std::numbers::sqrt2); }

/// The `percent`-th percentile (percent in [0, 100]) by linear interpolation between order
/// statistics (numpy.percentile's default "linear" method); NaN for no values or when any value
/// is NaN. Throws std::invalid_argument for a percent outside [0, 100].
double percentile(std::span<const double> values, double percent);

}  // namespace cpo
