#include "eval/statistics.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace cpo::eval {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kEpsilon = std::numeric_limits<double>::epsilon();

void require(bool condition, const std::string& message) {
  if (!condition) throw std::invalid_argument("cpo::eval statistics: " + message);
}

void require_df(double df, const char* function) {
  require(df > 0.0, std::string(function) + ": degrees of freedom must be > 0");
}

// ---- moments -----------------------------------------------------------------------------

struct Moments {
  std::size_t n = 0;
  double mean = kUndefinedStatistic;
  double variance = kUndefinedStatistic;  // sample variance (n - 1); 0 for n = 1
};

// Two passes: the mean, then squared deviations from it. The first pass's rounding error is
// removed by adding the mean residual, which also makes the mean of a constant set exact (so
// "all groups equal" is an exact comparison), and the corrected sum of squares
// (sum d^2 - (sum d)^2 / n) cancels the remaining first-order error.
Moments moments(std::span<const double> values) {
  Moments m;
  m.n = values.size();
  if (m.n == 0) return m;
  const double n = static_cast<double>(m.n);
  double sum = 0.0;
  for (double v : values) sum += v;
  const double rough_mean = sum / n;
  double residual_sum = 0.0;
  double squared_sum = 0.0;
  for (double v : values) {
    const double d = v - rough_mean;
    residual_sum += d;
    squared_sum += d * d;
  }
  m.mean = rough_mean + residual_sum / n;
  m.variance = m.n == 1 ? 0.0 : std::max(0.0, (squared_sum - residual_sum * residual_sum / n) / (n - 1.0));
  return m;
}

// ---- numerical tools ---------------------------------------------------------------------

// A root of f in [lo, hi] where f(lo) and f(hi) have opposite signs, by the Illinois variant
// of regula falsi (superlinear, and a bracketing method, so it cannot diverge). Stops when the
// bracket is narrower than `relative_tolerance` · |x|.
template <class Function>
double solve_bracketed(const Function& f, double lo, double hi, double relative_tolerance) {
  double f_lo = f(lo);
  double f_hi = f(hi);
  if (f_lo == 0.0) return lo;
  if (f_hi == 0.0) return hi;
  int last_moved = 0;  // -1: lo moved last, +1: hi moved last
  double x = 0.5 * (lo + hi);
  for (int iteration = 0; iteration < 200; ++iteration) {
    x = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
    if (!(x > lo && x < hi)) x = 0.5 * (lo + hi);
    const double f_x = f(x);
    if (f_x == 0.0) return x;
    if ((f_x > 0.0) == (f_lo > 0.0)) {
      lo = x;
      f_lo = f_x;
      if (last_moved == -1) f_hi *= 0.5;  // the stale end is pulled in, so both ends converge
      last_moved = -1;
    } else {
      hi = x;
      f_hi = f_x;
      if (last_moved == +1) f_lo *= 0.5;
      last_moved = +1;
    }
    if (hi - lo <= relative_tolerance * std::max(std::abs(x), 1e-300)) break;
  }
  return x;
}

// Nodes and weights of 16-point Gauss-Legendre on [-1, 1]: roots of P_16 by Newton from
// Chebyshev guesses, computed once.
struct GaussLegendreRule {
  static constexpr int kPoints = 16;
  std::array<double, kPoints> nodes{};
  std::array<double, kPoints> weights{};
};

GaussLegendreRule make_gauss_legendre_rule() {
  GaussLegendreRule rule;
  constexpr int n = GaussLegendreRule::kPoints;
  for (int i = 0; i < n; ++i) {
    double x = std::cos(std::numbers::pi * (i + 0.75) / (n + 0.5));
    double derivative = 0.0;
    for (int iteration = 0; iteration < 100; ++iteration) {
      double p_previous = 1.0;
      double p = x;
      for (int degree = 2; degree <= n; ++degree) {
        const double p_next = ((2.0 * degree - 1.0) * x * p - (degree - 1.0) * p_previous) / degree;
        p_previous = p;
        p = p_next;
      }
      derivative = n * (x * p - p_previous) / (x * x - 1.0);
      const double step = p / derivative;
      x -= step;
      if (std::abs(step) < 1e-16) break;
    }
    rule.nodes[i] = x;
    rule.weights[i] = 2.0 / ((1.0 - x * x) * derivative * derivative);
  }
  return rule;
}

const GaussLegendreRule& gauss_legendre_rule() {
  static const GaussLegendreRule rule = make_gauss_legendre_rule();
  return rule;
}

template <class Function>
double gauss_legendre(const Function& f, double a, double b) {
  const GaussLegendreRule& rule = gauss_legendre_rule();
  const double half = 0.5 * (b - a);
  const double middle = 0.5 * (a + b);
  double sum = 0.0;
  for (int i = 0; i < GaussLegendreRule::kPoints; ++i) sum += rule.weights[i] * f(middle + half * rule.nodes[i]);
  return half * sum;
}

// Recursive bisection until a panel agrees with the sum of its halves within `tolerance`.
template <class Function>
double integrate_panel(const Function& f, double a, double b, double whole, double tolerance, int depth) {
  const double middle = 0.5 * (a + b);
  const double left = gauss_legendre(f, a, middle);
  const double right = gauss_legendre(f, middle, b);
  if (depth == 0 || std::abs(left + right - whole) <= tolerance) return left + right;
  return integrate_panel(f, a, middle, left, 0.5 * tolerance, depth - 1) +
         integrate_panel(f, middle, b, right, 0.5 * tolerance, depth - 1);
}

// ∫_a^b f within about `absolute_tolerance`, starting from `panels` equal panels so that a
// narrow feature cannot hide between the nodes of one coarse panel.
template <class Function>
double integrate(const Function& f, double a, double b, double absolute_tolerance, int panels) {
  const double width = (b - a) / panels;
  double total = 0.0;
  for (int i = 0; i < panels; ++i) {
    const double lo = a + i * width;
    const double hi = i + 1 == panels ? b : lo + width;
    total += integrate_panel(f, lo, hi, gauss_legendre(f, lo, hi), absolute_tolerance / panels, 30);
  }
  return total;
}

// ---- beta family -------------------------------------------------------------------------

// I_x(a, b) and 1 - I_x(a, b), each accurate (the smaller one is computed directly).
struct BetaTails {
  double lower;
  double upper;
};

// ln Γ(x) - [(x - 1/2) ln x - x + ln(2π)/2] for x >= 20, from Stirling's series (error < 2e-15).
double stirling_correction(double x) {
  const double inverse_square = 1.0 / (x * x);
  return (1.0 / 12.0 - inverse_square * (1.0 / 360.0 - inverse_square * (1.0 / 1260.0 - inverse_square / 1680.0))) /
         x;
}

// ln B(a, b). For large arguments the lgamma terms are huge and nearly cancel (df = 1e9 would
// lose six digits), so the Stirling form is rearranged to combine them analytically.
double log_beta(double a, double b) {
  const double large = std::max(a, b);
  const double small = std::min(a, b);
  constexpr double kStirlingFrom = 20.0;
  if (large < kStirlingFrom) return std::lgamma(a) + std::lgamma(b) - std::lgamma(a + b);
  const double sum = large + small;
  // ln Γ(large) - ln Γ(large + small) without its Stirling corrections:
  const double large_minus_sum = -(large - 0.5) * std::log1p(small / large) - small * std::log(sum) + small;
  const double corrections = stirling_correction(large) - stirling_correction(sum);
  if (small < kStirlingFrom) return std::lgamma(small) + large_minus_sum + corrections;
  // ln Γ(small) by Stirling too, folding its (small - 1/2) ln small into the ratio small / sum.
  return 0.5 * std::log(2.0 * std::numbers::pi) + (small - 0.5) * std::log(small / sum) - 0.5 * std::log(sum) -
         (large - 0.5) * std::log1p(small / large) + corrections + stirling_correction(small);
}

// The continued fraction of I_x(a, b) (converges fast for x < (a + 1) / (a + b + 2)),
// by the modified Lentz method. `one_minus_x` is passed separately because callers know
// it more precisely than 1 - x.
double incomplete_beta_continued_fraction(double a, double b, double x, double one_minus_x) {
  constexpr double kTiny = 1e-300;
  // The logarithm of whichever of x, 1 - x is near 1 is taken from the other, exactly known.
  const double log_x = x < 0.5 ? std::log(x) : std::log1p(-one_minus_x);
  const double log_one_minus_x = one_minus_x < 0.5 ? std::log(one_minus_x) : std::log1p(-x);
  const double log_front = a * log_x + b * log_one_minus_x - log_beta(a, b);
  // 1 / (1 + d1 / (1 + d2 / (1 + ...))) with d_{2m+1} = -(a+m)(a+b+m)x / ((a+2m)(a+2m+1))
  // and d_{2m} = m(b-m)x / ((a+2m-1)(a+2m)).
  // The first denominator 1 - (a + b)x / (a + 1), rearranged to not cancel when x is near 1.
  double c = 1.0;
  double d = one_minus_x + (1.0 - b) * x / (a + 1.0);
  if (std::abs(d) < kTiny) d = kTiny;
  d = 1.0 / d;
  double fraction = d;
  for (int m = 1; m <= 1000000; ++m) {
    const double two_m = 2.0 * m;
    for (const double term : {m * (b - m) * x / ((a + two_m - 1.0) * (a + two_m)),
                              -(a + m) * (a + b + m) * x / ((a + two_m) * (a + two_m + 1.0))}) {
      d = 1.0 + term * d;
      if (std::abs(d) < kTiny) d = kTiny;
      c = 1.0 + term / c;
      if (std::abs(c) < kTiny) c = kTiny;
      d = 1.0 / d;
      fraction *= c * d;
    }
    if (std::abs(c * d - 1.0) < 4.0 * kEpsilon) break;
  }
  return std::exp(log_front) * fraction / a;
}

BetaTails beta_tails(double a, double b, double x, double one_minus_x) {
  if (x <= 0.0) return {0.0, 1.0};
  if (one_minus_x <= 0.0) return {1.0, 0.0};
  if (x < (a + 1.0) / (a + b + 2.0)) {
    const double lower = incomplete_beta_continued_fraction(a, b, x, one_minus_x);
    return {lower, 1.0 - lower};
  }
  const double upper = incomplete_beta_continued_fraction(b, a, one_minus_x, x);
  return {1.0 - upper, upper};
}

// P(T > t) for t >= 0: 0.5 · I_{df/(df+t²)}(df/2, 1/2), with both arguments of the beta
// written so that neither t = 0 nor t² overflowing loses them.
double student_t_upper_tail(double t, double df) {
  // The continued fraction needs O(sqrt(df)) terms; beyond kLargeDf the first-order Fisher
  // expansion P(T > t) = Q(t) + φ(t)(t³ + t)/(4 df) + O(df^-2) is exact in double precision.
  constexpr double kLargeDf = 1e7;
  if (df > kLargeDf) {
    const double density = normal_pdf(t);
    return normal_cdf(-t) + density * (t * t * t + t) / (4.0 * df);
  }
  const double r = t / std::sqrt(df);
  const double x = 1.0 / (1.0 + r * r);
  const double one_minus_x = 1.0 / (1.0 + 1.0 / (r * r));
  return 0.5 * beta_tails(0.5 * df, 0.5, x, one_minus_x).lower;
}

BetaTails f_tails(double f, double df1, double df2) {
  require_df(df1, "F distribution");
  require_df(df2, "F distribution");
  if (f <= 0.0) return {0.0, 1.0};
  if (std::isinf(f)) return {1.0, 0.0};
  const double scaled = df1 * f;
  return beta_tails(0.5 * df1, 0.5 * df2, scaled / (scaled + df2), df2 / (scaled + df2));
}

// ---- studentized range -------------------------------------------------------------------

// P(range of `groups` standard normals <= w) = k ∫ φ(z) [Φ(z + w) - Φ(z)]^(k-1) dz, z being
// the smallest of them. Outside |z| < 8.5 the density is below 1e-16, so that is the range.
double range_cdf_known_variance(double w, std::size_t groups) {
  if (w <= 0.0) return 0.0;
  const double k = static_cast<double>(groups);
  const auto integrand = [w, k](double z) {
    // Differences of upper tails for z >= 0 avoid cancelling two numbers close to 1.
    const double inside = z >= 0.0 ? normal_cdf(-z) - normal_cdf(-(z + w))
                                   : normal_cdf(z + w) - normal_cdf(z);
    const double density = normal_pdf(z);
    return density * std::pow(inside, k - 1.0);
  };
  return std::clamp(k * integrate(integrand, -8.5, 8.5, 1e-12, 4), 0.0, 1.0);
}

}  // namespace

// ---- public functions --------------------------------------------------------------------

Summary summarize(std::span<const double> values) {
  Summary summary;
  const Moments m = moments(values);
  summary.n = m.n;
  if (m.n == 0) return summary;
  summary.mean = m.mean;
  summary.sd = std::sqrt(m.variance);
  summary.sem = summary.sd / std::sqrt(static_cast<double>(m.n));
  const double half_width = m.n == 1 ? 0.0 : student_t_quantile(0.975, static_cast<double>(m.n - 1)) * summary.sem;
  summary.ci95 = {summary.mean - half_width, summary.mean + half_width};
  return summary;
}

Summary pooled_summary(std::span<const Summary> parts) {
  Summary summary;
  double total = 0.0, weighted_sum = 0.0;
  for (const Summary& part : parts) {
    if (part.n == 0) continue;
    require(std::isfinite(part.mean), "pooled_summary: a part's mean must be finite");
    require(part.n == 1 || (std::isfinite(part.sd) && part.sd >= 0.0), "pooled_summary: a part's sd must be finite and >= 0");
    total += static_cast<double>(part.n);
    weighted_sum += static_cast<double>(part.n) * part.mean;
    summary.n += part.n;
  }
  if (summary.n == 0) return summary;
  summary.mean = weighted_sum / total;
  double sum_of_squares = 0.0;
  for (const Summary& part : parts) {
    if (part.n == 0) continue;
    const double n = static_cast<double>(part.n);
    if (part.n >= 2) sum_of_squares += (n - 1.0) * part.sd * part.sd;
    sum_of_squares += n * (part.mean - summary.mean) * (part.mean - summary.mean);
  }
  summary.sd = summary.n == 1 ? 0.0 : std::sqrt(sum_of_squares / (total - 1.0));
  summary.sem = summary.sd / std::sqrt(total);
  const double half_width = summary.n == 1 ? 0.0 : student_t_quantile(0.975, total - 1.0) * summary.sem;
  summary.ci95 = {summary.mean - half_width, summary.mean + half_width};
  return summary;
}

double regularized_incomplete_beta(double a, double b, double x) {
  require(a > 0.0 && b > 0.0, "incomplete beta: a and b must be > 0");
  if (std::isnan(x)) return kUndefinedStatistic;
  require(x >= 0.0 && x <= 1.0, "incomplete beta: x must be in [0, 1]");
  return beta_tails(a, b, x, 1.0 - x).lower;
}

double student_t_cdf(double t, double df) {
  require_df(df, "student_t_cdf");
  if (std::isnan(t)) return kUndefinedStatistic;
  const double tail = student_t_upper_tail(std::abs(t), df);
  return t < 0.0 ? tail : 1.0 - tail;
}

double student_t_quantile(double p, double df) {
  require_df(df, "student_t_quantile");
  if (std::isnan(p)) return kUndefinedStatistic;
  require(p >= 0.0 && p <= 1.0, "student_t_quantile: p must be in [0, 1]");
  if (p == 0.0) return -kInf;
  if (p == 1.0) return kInf;
  if (p == 0.5) return 0.0;
  // Solve on the smaller tail (1 - p is exact for p >= 0.5), in logs so that tails many
  // orders of magnitude apart converge alike.
  const double tail = std::min(p, 1.0 - p);
  const double log_tail = std::log(tail);
  const auto excess = [df, log_tail](double t) { return std::log(student_t_upper_tail(t, df)) - log_tail; };
  double lo = 0.0;
  double hi = 1.0;
  while (excess(hi) > 0.0) {
    lo = hi;
    hi *= 2.0;
  }
  const double t = solve_bracketed(excess, lo, hi, 4.0 * kEpsilon);
  return p < 0.5 ? -t : t;
}

double f_cdf(double f, double df1, double df2) {
  if (std::isnan(f)) return kUndefinedStatistic;
  return f_tails(f, df1, df2).lower;
}

double f_survival(double f, double df1, double df2) {
  if (std::isnan(f)) return kUndefinedStatistic;
  return f_tails(f, df1, df2).upper;
}

double studentized_range_cdf(double q, std::size_t groups, double df) {
  require(groups >= 2, "studentized_range_cdf: needs at least 2 groups");
  require(df >= 1.0, "studentized_range_cdf: degrees of freedom must be >= 1");
  if (std::isnan(q)) return kUndefinedStatistic;
  if (q <= 0.0) return 0.0;
  if (std::isinf(q)) return 1.0;
  if (std::isinf(df)) return range_cdf_known_variance(q, groups);
  // P(Q <= q) = ∫ f(s) P∞(q s) ds with s = sqrt(χ²_df / df), whose log-density
  // g(s) = (df-1) ln s - df s²/2 + c has curvature <= -df: it falls by more than 45 (e^-45 ≈
  // 3e-20) within sqrt(90/df) of its mode. g is evaluated relative to the mode and the density
  // normalized by the same quadrature, which keeps large df (a sharp peak at 1) accurate.
  const double mode = std::sqrt((df - 1.0) / df);
  const double reach = std::sqrt(90.0 / df);
  const double lo = std::max(0.0, mode - reach);
  const double hi = mode + reach;
  const auto density = [df, mode](double s) {
    const double log_ratio = df == 1.0 ? 0.0 : (df - 1.0) * std::log(s / mode);
    return std::exp(log_ratio - 0.5 * df * (s - mode) * (s + mode));
  };
  const auto weighted = [&](double s) { return density(s) * range_cdf_known_variance(q * s, groups); };
  const double normalizer = integrate(density, lo, hi, 1e-13, 4);
  return std::clamp(integrate(weighted, lo, hi, 1e-11, 4) / normalizer, 0.0, 1.0);
}

double studentized_range_quantile(double p, std::size_t groups, double df) {
  if (std::isnan(p)) return kUndefinedStatistic;
  require(p >= 0.0 && p < 1.0, "studentized_range_quantile: p must be in [0, 1)");
  if (p == 0.0) return 0.0;
  const auto excess = [p, groups, df](double q) { return studentized_range_cdf(q, groups, df) - p; };
  double lo = 0.0;
  double hi = 4.0;
  while (excess(hi) < 0.0) {
    lo = hi;
    hi *= 2.0;
  }
  return solve_bracketed(excess, lo, hi, 1e-10);
}

WelchResult welch_t_test(std::span<const double> a, std::span<const double> b) {
  require(a.size() >= 2 && b.size() >= 2, "welch_t_test: each group needs at least 2 values");
  const Moments ma = moments(a);
  const Moments mb = moments(b);
  const double va = ma.variance / static_cast<double>(ma.n);  // squared standard errors
  const double vb = mb.variance / static_cast<double>(mb.n);
  WelchResult result;
  result.mean_difference = ma.mean - mb.mean;
  const double standard_error = std::sqrt(va + vb);
  if (standard_error == 0.0) {
    result.df = static_cast<double>(ma.n + mb.n - 2);
    result.t = result.mean_difference == 0.0 ? 0.0 : std::copysign(kInf, result.mean_difference);
    result.p = result.mean_difference == 0.0 ? 1.0 : 0.0;
    result.ci95 = {result.mean_difference, result.mean_difference};
    return result;
  }
  result.t = result.mean_difference / standard_error;
  result.df = (va + vb) * (va + vb) /
              (va * va / static_cast<double>(ma.n - 1) + vb * vb / static_cast<double>(mb.n - 1));
  result.p = 2.0 * student_t_upper_tail(std::abs(result.t), result.df);
  const double half_width = student_t_quantile(0.975, result.df) * standard_error;
  result.ci95 = {result.mean_difference - half_width, result.mean_difference + half_width};
  return result;
}

double cohens_d(std::span<const double> a, std::span<const double> b) {
  require(!a.empty() && !b.empty() && a.size() + b.size() > 2,
          "cohens_d: needs a value in each group and at least 3 in all");
  const Moments ma = moments(a);
  const Moments mb = moments(b);
  const double difference = ma.mean - mb.mean;
  const double pooled_variance =
      (static_cast<double>(ma.n - 1) * ma.variance + static_cast<double>(mb.n - 1) * mb.variance) /
      static_cast<double>(ma.n + mb.n - 2);
  if (pooled_variance == 0.0) return difference == 0.0 ? 0.0 : std::copysign(kInf, difference);
  return difference / std::sqrt(pooled_variance);
}

namespace {

// What ANOVA and Tukey HSD share: per-group moments and the pooled within-group variance.
struct GroupedMoments {
  std::vector<Moments> groups;
  double total_count = 0.0;
  double grand_mean = 0.0;
  double between_sum_of_squares = 0.0;
  double within_sum_of_squares = 0.0;
  double df_between = 0.0;
  double df_within = 0.0;
};

GroupedMoments grouped_moments(std::span<const std::vector<double>> groups, const char* function) {
  require(groups.size() >= 2, std::string(function) + ": needs at least 2 groups");
  GroupedMoments g;
  for (const std::vector<double>& values : groups) {
    require(!values.empty(), std::string(function) + ": every group needs at least 1 value");
    g.groups.push_back(moments(values));
  }
  double weighted_sum = 0.0;
  for (const Moments& m : g.groups) {
    g.total_count += static_cast<double>(m.n);
    weighted_sum += static_cast<double>(m.n) * m.mean;
    g.within_sum_of_squares += static_cast<double>(m.n - 1) * m.variance;
  }
  g.grand_mean = weighted_sum / g.total_count;
  for (const Moments& m : g.groups) {
    g.between_sum_of_squares += static_cast<double>(m.n) * (m.mean - g.grand_mean) * (m.mean - g.grand_mean);
  }
  g.df_between = static_cast<double>(groups.size() - 1);
  g.df_within = g.total_count - static_cast<double>(groups.size());
  require(g.df_within >= 1.0, std::string(function) + ": needs more values than groups");
  return g;
}

bool all_means_equal(const GroupedMoments& g) {
  return std::all_of(g.groups.begin(), g.groups.end(),
                     [&](const Moments& m) { return m.mean == g.groups.front().mean; });
}

}  // namespace

AnovaResult one_way_anova(std::span<const std::vector<double>> groups) {
  const GroupedMoments g = grouped_moments(groups, "one_way_anova");
  AnovaResult result;
  result.df_between = g.df_between;
  result.df_within = g.df_within;
  if (g.within_sum_of_squares == 0.0) {
    const bool equal = all_means_equal(g);
    result.f = equal ? 0.0 : kInf;
    result.p = equal ? 1.0 : 0.0;
    return result;
  }
  result.f = (g.between_sum_of_squares / g.df_between) / (g.within_sum_of_squares / g.df_within);
  result.p = f_survival(result.f, g.df_between, g.df_within);
  return result;
}

std::vector<TukeyPair> tukey_hsd(std::span<const std::vector<double>> groups) {
  const GroupedMoments g = grouped_moments(groups, "tukey_hsd");
  const double mean_square_error = g.within_sum_of_squares / g.df_within;
  const double q_critical = studentized_range_quantile(0.95, groups.size(), g.df_within);
  std::vector<TukeyPair> pairs;
  for (std::size_t a = 0; a < groups.size(); ++a) {
    for (std::size_t b = a + 1; b < groups.size(); ++b) {
      TukeyPair pair;
      pair.group_a = a;
      pair.group_b = b;
      pair.mean_difference = g.groups[a].mean - g.groups[b].mean;
      const double standard_error =
          std::sqrt(0.5 * mean_square_error *
                    (1.0 / static_cast<double>(g.groups[a].n) + 1.0 / static_cast<double>(g.groups[b].n)));
      if (standard_error == 0.0) {
        pair.q = pair.mean_difference == 0.0 ? 0.0 : kInf;
      } else {
        pair.q = std::abs(pair.mean_difference) / standard_error;
      }
      pair.p_adjusted = 1.0 - studentized_range_cdf(pair.q, groups.size(), g.df_within);
      const double half_width = q_critical * standard_error;
      pair.ci95 = {pair.mean_difference - half_width, pair.mean_difference + half_width};
      pair.reject = pair.p_adjusted < 0.05;
      pairs.push_back(pair);
    }
  }
  return pairs;
}

}  // namespace cpo::eval
