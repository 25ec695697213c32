// Reference values come from closed forms, published tables and textbook data sets (R's
// `sleep` and `PlantGrowth` outputs as printed in R's documentation), and, where marked
// "scipy", from SciPy 1.10.1 / NumPy 1.24.2 (Debian bookworm), computed once and hard-coded.
// SciPy 1.10's t.ppf is only good to ~1e-9 (its qt(0.975, 1) = 12.7062047364 against
// tan(0.475π) = 12.7062047361747), so values that go through a t quantile are marked
// "mpmath": mpmath 1.2.1 at 40 digits, quadrature of the t density and findroot.
#include "eval/statistics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <vector>

namespace cpo::eval {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// R's `sleep` data: extra hours of sleep under two drugs, 10 patients each.
const std::vector<double> kSleepDrug1{0.7, -1.6, -0.2, -1.2, -0.1, 3.4, 3.7, 0.8, 0.0, 2.0};
const std::vector<double> kSleepDrug2{1.9, 0.8, 1.1, 0.1, -0.1, 4.4, 5.5, 1.6, 4.6, 3.4};

// R's `PlantGrowth` data: dried plant weight under a control and two treatments.
const std::vector<std::vector<double>> kPlantGrowth{
    {4.17, 5.58, 5.18, 6.11, 4.50, 4.61, 5.17, 4.53, 5.33, 5.14},   // ctrl
    {4.81, 4.17, 4.41, 3.59, 5.87, 3.83, 6.03, 4.89, 4.32, 4.69},   // trt1
    {6.31, 5.12, 5.54, 5.50, 5.37, 5.29, 4.92, 6.15, 5.80, 5.26}};  // trt2

// Four groups of unequal sizes (5, 6, 5, 4), for Tukey–Kramer.
const std::vector<std::vector<double>> kUnequalGroups{{24.5, 23.5, 26.4, 27.1, 29.9},
                                                      {28.4, 34.2, 29.5, 32.2, 30.1, 31.6},
                                                      {26.1, 28.3, 24.3, 26.2, 27.8},
                                                      {20.1, 22.3, 21.5, 23.0}};

void expect_relative(double actual, double expected, double tolerance) {
  EXPECT_NEAR(actual, expected, tolerance * std::abs(expected)) << "expected " << expected;
}

// ---- incomplete beta ---------------------------------------------------------------------

TEST(PooledSummary, EqualsTheSummaryOfTheUnion) {
  // Three uneven parts (one of a single value, one empty) of 12 values.
  const std::vector<double> all = {4.17, 5.58, 5.18, 6.11, 4.5, 4.61, 5.17, 4.53, 5.33, 5.14, 3.9, 7.2};
  const std::vector<double> a(all.begin(), all.begin() + 5), b(all.begin() + 5, all.begin() + 6),
      c(all.begin() + 6, all.end());
  const std::vector<Summary> parts = {summarize(a), summarize(b), Summary{}, summarize(c)};
  const Summary pooled = pooled_summary(parts), direct = summarize(all);
  EXPECT_EQ(pooled.n, 12u);
  EXPECT_NEAR(pooled.mean, direct.mean, 1e-13);
  EXPECT_NEAR(pooled.sd, direct.sd, 1e-13);
  EXPECT_NEAR(pooled.sem, direct.sem, 1e-13);
  EXPECT_NEAR(pooled.ci95[0], direct.ci95[0], 1e-12);
  EXPECT_NEAR(pooled.ci95[1], direct.ci95[1], 1e-12);
  // The interval is the union's (t with 11 df), not a part's.
  EXPECT_LT(pooled.ci95[1] - pooled.ci95[0], summarize(c).ci95[1] - summarize(c).ci95[0]);
  EXPECT_EQ(pooled_summary(std::vector<Summary>{}).n, 0u);
  EXPECT_TRUE(std::isnan(pooled_summary(std::vector<Summary>{}).mean));
  Summary bad = summarize(a);
  bad.sd = std::nan("");
  EXPECT_THROW(pooled_summary(std::vector<Summary>{bad}), std::invalid_argument);
}

TEST(IncompleteBeta, MatchesClosedForms) {
  for (double x : {1e-8, 0.01, 0.2, 0.5, 0.73, 0.999}) {
    expect_relative(regularized_incomplete_beta(3.5, 1.0, x), std::pow(x, 3.5), 1e-13);
    expect_relative(regularized_incomplete_beta(1.0, 2.5, x), -std::expm1(2.5 * std::log1p(-x)), 1e-13);
    expect_relative(regularized_incomplete_beta(2.0, 2.0, x), 3 * x * x - 2 * x * x * x, 1e-13);
  }
  for (double a : {0.5, 3.0, 250.0}) EXPECT_NEAR(regularized_incomplete_beta(a, a, 0.5), 0.5, 1e-13) << a;
  // Huge parameters right at the continued fraction's switch point: the documented ~1e-10.
  EXPECT_NEAR(regularized_incomplete_beta(5e6, 5e6, 0.5), 0.5, 1e-9);
  EXPECT_EQ(regularized_incomplete_beta(2.0, 3.0, 0.0), 0.0);
  EXPECT_EQ(regularized_incomplete_beta(2.0, 3.0, 1.0), 1.0);
}

TEST(IncompleteBeta, IsSymmetricAndMatchesScipy) {
  for (double x : {0.05, 0.3, 0.6, 0.95}) {
    EXPECT_NEAR(regularized_incomplete_beta(2.5, 7.0, x), 1.0 - regularized_incomplete_beta(7.0, 2.5, 1.0 - x), 1e-14);
  }
  expect_relative(regularized_incomplete_beta(2.5, 3.5, 0.3), 0.296752989295666, 1e-13);   // scipy
  expect_relative(regularized_incomplete_beta(200, 300, 0.41), 0.677628164772186, 1e-11);  // scipy
}

TEST(IncompleteBeta, RejectsInvalidParameters) {
  EXPECT_THROW(regularized_incomplete_beta(0.0, 1.0, 0.5), std::invalid_argument);
  EXPECT_THROW(regularized_incomplete_beta(1.0, 1.0, 1.5), std::invalid_argument);
  EXPECT_TRUE(std::isnan(regularized_incomplete_beta(1.0, 1.0, std::nan(""))));
}

// ---- Student t ---------------------------------------------------------------------------

TEST(StudentT, CdfMatchesClosedFormsForOneAndTwoDegreesOfFreedom) {
  for (double t : {-30.0, -2.5, -0.4, 0.0, 0.7, 3.0, 12.0}) {
    EXPECT_NEAR(student_t_cdf(t, 1.0), 0.5 + std::atan(t) / std::numbers::pi, 1e-15) << t;
    EXPECT_NEAR(student_t_cdf(t, 2.0), 0.5 + t / (2.0 * std::sqrt(2.0 + t * t)), 1e-15) << t;
  }
}

TEST(StudentT, LowerTailKeepsRelativePrecision) {
  // Cauchy: P(T <= -t) = atan(1/t)/π exactly; 1 - upper tail would have lost every digit.
  expect_relative(student_t_cdf(-1e10, 1.0), std::atan(1e-10) / std::numbers::pi, 1e-13);
  expect_relative(student_t_cdf(-40.0, 3.0), 1.71903403945793e-05, 1e-12);  // scipy
  expect_relative(student_t_cdf(2.5, 3.7), 0.964088988544087, 1e-13);      // scipy
}

TEST(StudentT, QuantileMatchesClosedFormsAndTables) {
  for (double p : {1e-9, 0.01, 0.2, 0.8, 0.975, 0.999999}) {
    // Cauchy: tan(π(p - 1/2)), written as ∓1/tan(π · tail) to stay accurate near the poles.
    const double cauchy = p < 0.5 ? -1.0 / std::tan(std::numbers::pi * p) : 1.0 / std::tan(std::numbers::pi * (1 - p));
    expect_relative(student_t_quantile(p, 1.0), cauchy, 1e-13);
    expect_relative(student_t_quantile(p, 2.0), (2 * p - 1) / std::sqrt(2 * p * (1 - p)), 1e-12);
  }
  // Published t tables (6 decimals).
  EXPECT_NEAR(student_t_quantile(0.975, 4), 2.776445, 5e-7);
  EXPECT_NEAR(student_t_quantile(0.975, 10), 2.228139, 5e-7);
  EXPECT_NEAR(student_t_quantile(0.995, 30), 2.749996, 5e-7);
  EXPECT_NEAR(student_t_quantile(0.025, 4), -2.776445, 5e-7);
  EXPECT_NEAR(student_t_quantile(0.975, kInf), 1.959964, 5e-7);
  EXPECT_EQ(student_t_quantile(0.0, 5), -kInf);
  EXPECT_EQ(student_t_quantile(1.0, 5), kInf);
}

TEST(StudentT, QuantileInvertsCdfAcrossDegreesOfFreedom) {
  for (double df : {0.5, 1.17, 3.0, 29.5, 1e3, 9.99e6, 1e9}) {
    for (double p : {1e-12, 0.003, 0.31, 0.6, 0.975}) {
      expect_relative(student_t_cdf(student_t_quantile(p, df), df), p, 1e-9);
    }
  }
  // Large df approaches the normal by the first-order expansion t ≈ z + (z³ + z) / (4 df).
  const double z = 1.959963984540054;
  EXPECT_NEAR(student_t_quantile(0.975, 1e9), z + (z * z * z + z) / 4e9, 1e-12);
}

TEST(StudentT, RejectsInvalidParameters) {
  EXPECT_THROW(student_t_cdf(1.0, 0.0), std::invalid_argument);
  EXPECT_THROW(student_t_quantile(1.2, 3.0), std::invalid_argument);
  EXPECT_TRUE(std::isnan(student_t_cdf(std::nan(""), 3.0)));
}

// ---- F -----------------------------------------------------------------------------------

TEST(FDistribution, MatchesTablesAndClosedForms) {
  // Critical values (scipy, to 16 digits; the printed tables give 3.49, 4.10, 10.04).
  EXPECT_NEAR(f_cdf(3.490294819497605, 3, 12), 0.95, 1e-13);
  EXPECT_NEAR(f_cdf(4.1028210151304005, 2, 10), 0.95, 1e-13);
  EXPECT_NEAR(f_cdf(10.04428927339659, 1, 10), 0.99, 1e-13);
  for (double f : {0.01, 0.5, 2.0, 30.0}) {
    EXPECT_NEAR(f_cdf(f, 2, 2), f / (1 + f), 1e-14) << f;  // F(2, 2) has cdf f / (1 + f)
    // F(1, ν) is the square of t(ν).
    EXPECT_NEAR(f_cdf(f, 1, 7), 2 * student_t_cdf(std::sqrt(f), 7) - 1, 1e-14) << f;
    EXPECT_NEAR(f_cdf(f, 4, 9) + f_survival(f, 4, 9), 1.0, 1e-15) << f;
  }
  expect_relative(f_survival(1e12, 2, 2), 1.0 / (1.0 + 1e12), 1e-12);  // beyond 1 - cdf's reach
  expect_relative(f_survival(50, 2, 27), 8.35719591368086e-10, 1e-11);  // scipy
  EXPECT_EQ(f_cdf(0.0, 3, 4), 0.0);
  EXPECT_EQ(f_survival(kInf, 3, 4), 0.0);
  EXPECT_THROW(f_cdf(1.0, -1, 4), std::invalid_argument);
}

// ---- studentized range -------------------------------------------------------------------

TEST(StudentizedRange, TwoGroupsReduceToStudentT) {
  // The range of two means is sqrt(2) |T|: P(Q <= q) = 2 F_t(q / sqrt(2)) - 1, erf(q / 2) at df = ∞.
  for (double q : {0.2, 1.0, 2.77, 6.0}) {
    for (double df : {1.0, 3.0, 7.0, 60.0}) {
      EXPECT_NEAR(studentized_range_cdf(q, 2, df), 2 * student_t_cdf(q / std::numbers::sqrt2, df) - 1, 1e-10)
          << q << " " << df;
    }
    EXPECT_NEAR(studentized_range_cdf(q, 2, kInf), std::erf(q / 2), 1e-12) << q;
  }
  // Large df takes the sharp-peak path of the outer integral.
  EXPECT_NEAR(studentized_range_quantile(0.95, 2, 1e6), 2.77181100360149, 1e-8);
}

TEST(StudentizedRange, QuantilesMatchPublishedTables) {
  struct Row {
    double p;
    std::size_t groups;
    double df;
    double q;
  };
  // Standard tables of upper points of the studentized range (3 decimals; 2 for df = 1).
  for (const Row& row : {Row{0.95, 3, 12, 3.773}, Row{0.95, 4, 20, 3.958}, Row{0.95, 5, 10, 4.654},
                         Row{0.99, 3, 10, 5.270}, Row{0.95, 10, 30, 4.824}, Row{0.95, 3, kInf, 3.314}}) {
    EXPECT_NEAR(studentized_range_quantile(row.p, row.groups, row.df), row.q, 5e-4) << row.groups << " " << row.df;
  }
  EXPECT_NEAR(studentized_range_quantile(0.95, 2, 1), 17.97, 5e-3);
}

TEST(StudentizedRange, CdfMatchesScipy) {
  EXPECT_NEAR(studentized_range_cdf(1.5, 4, 7), 0.277847817867695, 1e-10);
  EXPECT_NEAR(studentized_range_cdf(8, 3, 5), 0.994442121704844, 1e-10);
  EXPECT_NEAR(studentized_range_cdf(0.3, 6, 40), 6.40421587640765e-05, 1e-12);
  EXPECT_NEAR(studentized_range_cdf(5, 50, 3), 0.492773395957583, 1e-10);
  EXPECT_NEAR(studentized_range_cdf(50, 3, 1), 0.97300040851523, 1e-10);
  EXPECT_EQ(studentized_range_cdf(0.0, 3, 10), 0.0);
  EXPECT_THROW(studentized_range_cdf(1.0, 1, 10), std::invalid_argument);
  EXPECT_THROW(studentized_range_cdf(1.0, 3, 0.5), std::invalid_argument);
}

// ---- summaries -----------------------------------------------------------------------

TEST(Summarize, MatchesTextbookValues) {
  const Summary s = summarize(kSleepDrug1);
  EXPECT_EQ(s.n, 10u);
  EXPECT_NEAR(s.mean, 0.75, 1e-15);
  EXPECT_NEAR(s.sd, 1.78900965775916, 1e-13);   // R: sd(sleep$extra[1:10])
  EXPECT_NEAR(s.sem, 0.565734527455728, 1e-13);
  EXPECT_NEAR(s.ci95[0], -0.52978041352623256, 1e-14);  // mpmath
  EXPECT_NEAR(s.ci95[1], 2.0297804135262326, 1e-14);
}

TEST(Summarize, HandlesSmallSamples) {
  const Summary two = summarize(std::vector<double>{1.0, 2.0});
  EXPECT_NEAR(two.sd, std::sqrt(0.5), 1e-15);
  // sem = 0.5 and t(0.975, 1) = tan(0.475 π) = 12.706204736174704646 (mpmath).
  EXPECT_NEAR(two.ci95[0], 1.5 - 12.706204736174704646 * 0.5, 1e-14);
  EXPECT_NEAR(two.ci95[1], 1.5 + 12.706204736174704646 * 0.5, 1e-14);

  const Summary one = summarize(std::vector<double>{4.2});
  EXPECT_EQ(one.n, 1u);
  EXPECT_EQ(one.mean, 4.2);
  EXPECT_EQ(one.sd, 0.0);
  EXPECT_EQ(one.ci95[0], 4.2);
  EXPECT_EQ(one.ci95[1], 4.2);

  const Summary none = summarize(std::vector<double>{});
  EXPECT_EQ(none.n, 0u);
  EXPECT_TRUE(std::isnan(none.mean));
  EXPECT_TRUE(std::isnan(none.sd));
  EXPECT_TRUE(std::isnan(none.ci95[0]));
}

TEST(Summarize, IsNumericallyCareful) {
  const Summary constant = summarize(std::vector<double>(7, 0.1));
  EXPECT_EQ(constant.mean, 0.1);  // exact, not 0.1 ± an ulp
  EXPECT_EQ(constant.sd, 0.0);
  // A large offset: the naive sum-of-squares formula loses every digit of sd = 0.1 here.
  const Summary offset = summarize(std::vector<double>{1e9 + 0.1, 1e9 + 0.2, 1e9 + 0.3});
  EXPECT_NEAR(offset.sd, 0.1, 1e-7);
}

// ---- Welch t-test and Cohen's d ----------------------------------------------------------

TEST(Welch, MatchesRsSleepExample) {
  // R: t.test(extra ~ group, data = sleep) prints t = -1.8608, df = 17.776, p-value = 0.07939,
  // 95 percent confidence interval -3.3654832 0.2054832.
  const WelchResult r = welch_t_test(kSleepDrug1, kSleepDrug2);
  EXPECT_NEAR(r.t, -1.8608, 5e-5);
  EXPECT_NEAR(r.df, 17.776, 5e-4);
  EXPECT_NEAR(r.p, 0.07939, 5e-6);
  EXPECT_NEAR(r.mean_difference, -1.58, 1e-14);
  EXPECT_NEAR(r.ci95[0], -3.3654832, 5e-8);
  EXPECT_NEAR(r.ci95[1], 0.2054832, 5e-8);
  EXPECT_NEAR(r.t, -1.86081346749, 1e-10);  // scipy.stats.ttest_ind(equal_var=False)
  EXPECT_NEAR(r.p, 0.0793941401874, 1e-12);
}

TEST(Welch, IsAntisymmetricAndHandlesFractionalDf) {
  const WelchResult forward = welch_t_test(kUnequalGroups[0], kUnequalGroups[3]);
  const WelchResult backward = welch_t_test(kUnequalGroups[3], kUnequalGroups[0]);
  EXPECT_NEAR(forward.t, 3.5768789166300436, 1e-13);  // mpmath
  EXPECT_NEAR(forward.df, 6.1027515569342625, 1e-13);
  EXPECT_NEAR(forward.p, 0.011355768031975302, 1e-15);
  EXPECT_NEAR(forward.ci95[0], 1.4516374417738276, 1e-13);
  EXPECT_NEAR(forward.ci95[1], 7.6583625582261724, 1e-13);
  EXPECT_EQ(backward.t, -forward.t);
  EXPECT_EQ(backward.p, forward.p);
  EXPECT_NEAR(backward.ci95[0], -forward.ci95[1], 1e-14);

  // n = 2 against n = 3 with very different spreads: df = 1.1696.
  const WelchResult tiny = welch_t_test(std::vector<double>{1.0, 3.0}, std::vector<double>{10.0, 10.5, 11.0});
  EXPECT_NEAR(tiny.t, -8.16653584406, 1e-10);  // scipy
  EXPECT_NEAR(tiny.df, 1.16955017301, 1e-10);
  EXPECT_NEAR(tiny.p, 0.0565463638805, 1e-11);
}

TEST(Welch, ConstantGroupsAreDecidedByTheirMeans) {
  const WelchResult same = welch_t_test(std::vector<double>{2.0, 2.0, 2.0}, std::vector<double>{2.0, 2.0});
  EXPECT_EQ(same.t, 0.0);
  EXPECT_EQ(same.p, 1.0);
  const WelchResult different = welch_t_test(std::vector<double>{1.0, 1.0}, std::vector<double>{2.0, 2.0, 2.0});
  EXPECT_EQ(different.t, -kInf);
  EXPECT_EQ(different.p, 0.0);
  EXPECT_EQ(different.ci95[0], -1.0);
  EXPECT_EQ(different.ci95[1], -1.0);
  // Identical non-constant samples: t = 0, p = 1.
  const WelchResult identical = welch_t_test(kSleepDrug1, kSleepDrug1);
  EXPECT_EQ(identical.t, 0.0);
  EXPECT_NEAR(identical.p, 1.0, 1e-15);
  EXPECT_THROW(welch_t_test(std::vector<double>{1.0}, kSleepDrug1), std::invalid_argument);
}

TEST(CohensD, UsesThePooledStandardDeviation) {
  EXPECT_NEAR(cohens_d(std::vector<double>{1, 2, 3}, std::vector<double>{4, 5, 6}), -3.0, 1e-15);
  EXPECT_NEAR(cohens_d(kSleepDrug1, kSleepDrug2), -0.83218108135, 1e-10);            // numpy
  EXPECT_NEAR(cohens_d(kUnequalGroups[0], kUnequalGroups[1]), -2.07545222385, 1e-10);  // numpy
  EXPECT_EQ(cohens_d(std::vector<double>{3, 3}, std::vector<double>{3, 3, 3}), 0.0);
  EXPECT_EQ(cohens_d(std::vector<double>{4, 4}, std::vector<double>{3, 3, 3}), kInf);
  EXPECT_THROW(cohens_d(std::vector<double>{1}, std::vector<double>{2}), std::invalid_argument);
}

// ---- ANOVA -------------------------------------------------------------------------------

TEST(Anova, MatchesRsPlantGrowthExample) {
  // R: anova(lm(weight ~ group, PlantGrowth)) prints F = 4.8461, Df 2 and 27, Pr(>F) = 0.01591.
  const AnovaResult r = one_way_anova(kPlantGrowth);
  EXPECT_EQ(r.df_between, 2.0);
  EXPECT_EQ(r.df_within, 27.0);
  EXPECT_NEAR(r.f, 4.8461, 5e-5);
  EXPECT_NEAR(r.p, 0.01591, 5e-6);
  EXPECT_NEAR(r.f, 4.84608786238, 1e-10);  // scipy.stats.f_oneway
  EXPECT_NEAR(r.p, 0.0159099583256, 1e-12);
}

TEST(Anova, HandlesUnequalSizesAndTwoGroups) {
  const AnovaResult r = one_way_anova(kUnequalGroups);
  EXPECT_EQ(r.df_within, 16.0);
  EXPECT_NEAR(r.f, 18.3421966262, 1e-9);  // scipy
  expect_relative(r.p, 1.97960401662e-05, 1e-9);
  // Two groups: F is the square of the pooled two-sample t; for sizes 3 and 3 with means 2 and 5
  // and unit variances, t = 3 / sqrt(2/3).
  const std::vector<std::vector<double>> two{{1, 2, 3}, {4, 5, 6}};
  const AnovaResult pair = one_way_anova(two);
  EXPECT_NEAR(pair.f, 13.5, 1e-13);
  EXPECT_NEAR(pair.p, 2 * student_t_cdf(-std::sqrt(13.5), 4), 1e-14);
}

TEST(Anova, ZeroVarianceAndInvalidInput) {
  const std::vector<std::vector<double>> equal{{0.1, 0.1, 0.1}, {0.1, 0.1}, {0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1}};
  EXPECT_EQ(one_way_anova(equal).f, 0.0);
  EXPECT_EQ(one_way_anova(equal).p, 1.0);
  const std::vector<std::vector<double>> apart{{1.0, 1.0}, {2.0, 2.0}};
  EXPECT_EQ(one_way_anova(apart).f, kInf);
  EXPECT_EQ(one_way_anova(apart).p, 0.0);
  const std::vector<std::vector<double>> one_group{{1.0, 2.0}};
  EXPECT_THROW(one_way_anova(one_group), std::invalid_argument);
  const std::vector<std::vector<double>> singletons{{1.0}, {2.0}};
  EXPECT_THROW(one_way_anova(singletons), std::invalid_argument);
  const std::vector<std::vector<double>> empty_group{{1.0, 2.0}, {}};
  EXPECT_THROW(one_way_anova(empty_group), std::invalid_argument);
}

// ---- Tukey HSD ---------------------------------------------------------------------------

TEST(Tukey, MatchesRsPlantGrowthExample) {
  // R: TukeyHSD(aov(weight ~ group, PlantGrowth)) prints (diff, lwr, upr, p adj):
  //   trt1-ctrl -0.371 -1.0622161 0.3202161 0.3908711
  //   trt2-ctrl  0.494 -0.1972161 1.1852161 0.1979960
  //   trt2-trt1  0.865  0.1737839 1.5562161 0.0120064
  // Pairs here are (a, b) with difference mean(a) - mean(b), so signs and bounds flip.
  const std::vector<TukeyPair> pairs = tukey_hsd(kPlantGrowth);
  ASSERT_EQ(pairs.size(), 3u);
  const double expected[3][4] = {{0.371, -0.3202161, 1.0622161, 0.3908711},
                                 {-0.494, -1.1852161, 0.1972161, 0.1979960},
                                 {-0.865, -1.5562161, -0.1737839, 0.0120064}};
  const std::size_t expected_groups[3][2] = {{0, 1}, {0, 2}, {1, 2}};
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(pairs[i].group_a, expected_groups[i][0]);
    EXPECT_EQ(pairs[i].group_b, expected_groups[i][1]);
    EXPECT_NEAR(pairs[i].mean_difference, expected[i][0], 1e-13);
    EXPECT_NEAR(pairs[i].ci95[0], expected[i][1], 5e-8);
    EXPECT_NEAR(pairs[i].ci95[1], expected[i][2], 5e-8);
    EXPECT_NEAR(pairs[i].p_adjusted, expected[i][3], 5e-8);
  }
  EXPECT_FALSE(pairs[0].reject);
  EXPECT_FALSE(pairs[1].reject);
  EXPECT_TRUE(pairs[2].reject);
  // q = |diff| / sqrt(MSE / n) with MSE = 0.3885959 (R's residual mean square).
  EXPECT_NEAR(pairs[2].q, 0.865 / std::sqrt(0.3885959 / 10), 1e-5);
}

TEST(Tukey, KramerMatchesScipyForUnequalSizes) {
  // scipy.stats.tukey_hsd(*kUnequalGroups): statistic, pvalue, confidence_interval(0.95).
  const double expected[6][4] = {{-4.72, 0.00527837174088, -8.10843308869, -1.33156691131},
                                 {-0.26, 0.996579097914, -3.79910293665, 3.27910293665},
                                 {4.555, 0.0149736852005, 0.801214471261, 8.30878552874},
                                 {4.46, 0.00825219761045, 1.07156691131, 7.84843308869},
                                 {9.275, 8.97766498043e-06, 5.66291819084, 12.8870818092},
                                 {4.815, 0.010028074413, 1.06121447126, 8.56878552874}};
  const std::vector<TukeyPair> pairs = tukey_hsd(kUnequalGroups);
  ASSERT_EQ(pairs.size(), 6u);
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(pairs[i].mean_difference, expected[i][0], 1e-12) << i;
    EXPECT_NEAR(pairs[i].p_adjusted, expected[i][1], 1e-9) << i;
    EXPECT_NEAR(pairs[i].ci95[0], expected[i][2], 1e-9) << i;
    EXPECT_NEAR(pairs[i].ci95[1], expected[i][3], 1e-9) << i;
    // The decision and the simultaneous interval agree.
    EXPECT_EQ(pairs[i].reject, pairs[i].ci95[0] > 0.0 || pairs[i].ci95[1] < 0.0) << i;
  }
  EXPECT_EQ(pairs[4].group_a, 1u);
  EXPECT_EQ(pairs[4].group_b, 3u);
}

TEST(Tukey, EqualAndConstantGroups) {
  const std::vector<std::vector<double>> equal{kSleepDrug1, kSleepDrug1, kSleepDrug1};
  for (const TukeyPair& pair : tukey_hsd(equal)) {
    EXPECT_EQ(pair.q, 0.0);
    EXPECT_NEAR(pair.p_adjusted, 1.0, 1e-12);
    EXPECT_FALSE(pair.reject);
    EXPECT_LT(pair.ci95[0], 0.0);
    EXPECT_GT(pair.ci95[1], 0.0);
  }
  const std::vector<std::vector<double>> constant{{1.0, 1.0}, {1.0, 1.0, 1.0}, {3.0, 3.0}};
  const std::vector<TukeyPair> pairs = tukey_hsd(constant);
  EXPECT_EQ(pairs[0].q, 0.0);
  EXPECT_EQ(pairs[0].p_adjusted, 1.0);
  EXPECT_FALSE(pairs[0].reject);
  EXPECT_EQ(pairs[1].q, kInf);
  EXPECT_EQ(pairs[1].p_adjusted, 0.0);
  EXPECT_TRUE(pairs[1].reject);
  EXPECT_EQ(pairs[1].ci95[0], -2.0);
}

}  // namespace
}  // namespace cpo::eval
