// The descriptive statistics every module shares (lib/core/stats.hpp).
#include "core/stats.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

namespace cpo {
namespace {

TEST(StandardDeviation, NamesItsDivisor) {
  const Eigen::VectorXd values = (Eigen::VectorXd(4) << 1.0, 2.0, 3.0, 6.0).finished();
  // mean 3, squared deviations 4 + 1 + 0 + 9 = 14
  EXPECT_DOUBLE_EQ(standard_deviation(values, Divisor::population), std::sqrt(14.0 / 4.0));
  EXPECT_DOUBLE_EQ(standard_deviation(values, Divisor::sample), std::sqrt(14.0 / 3.0));
  // About a given centre: deviations from 0 are 1 + 4 + 9 + 36 = 50.
  EXPECT_DOUBLE_EQ(standard_deviation(values, 0.0, Divisor::population), std::sqrt(50.0 / 4.0));
}

TEST(StandardDeviation, IsTheSameExpressionOnMatricesArraysAndColumns) {
  Eigen::MatrixXd table(3, 2);
  table << 1.0, 10.0, 4.0, 20.0, 7.0, 60.0;
  const Eigen::VectorXd column = table.col(1);
  EXPECT_EQ(standard_deviation(table.col(1), Divisor::sample), standard_deviation(column, Divisor::sample));
  EXPECT_EQ(standard_deviation(column.array(), Divisor::sample), standard_deviation(column, Divisor::sample));
  // What the call sites it replaced computed, bit for bit.
  EXPECT_EQ(standard_deviation(column, Divisor::population), std::sqrt((column.array() - column.mean()).square().mean()));
}

TEST(StandardDeviation, IsZeroWithoutDegreesOfFreedom) {
  EXPECT_EQ(standard_deviation(Eigen::VectorXd(), Divisor::population), 0.0);
  EXPECT_EQ(standard_deviation(Eigen::VectorXd::Constant(1, 5.0), Divisor::sample), 0.0);
  EXPECT_EQ(standard_deviation(Eigen::VectorXd::Constant(1, 5.0), Divisor::population), 0.0);
}

TEST(Percentile, MatchesNumpyLinearInterpolation) {
  const std::vector<double> values{3.2, 1.5, 9.9, 4.4, 7.0, 2.2, 5.5};
  // numpy.percentile(values, p)
  EXPECT_EQ(percentile(values, 0), 1.5);
  EXPECT_NEAR(percentile(values, 10), 1.9200000000000002, 1e-15);
  EXPECT_NEAR(percentile(values, 25), 2.7, 1e-15);
  EXPECT_EQ(percentile(values, 50), 4.4);
  EXPECT_NEAR(percentile(values, 90), 8.160000000000002, 1e-14);
  EXPECT_NEAR(percentile(values, 99), 9.725999999999999, 1e-14);
  EXPECT_EQ(percentile(values, 100), 9.9);
  EXPECT_EQ(percentile(std::vector<double>{1.0, 2.0, 3.0, 4.0}, 50), 2.5);
  EXPECT_EQ(percentile(std::vector<double>{6.0}, 99), 6.0);
}

TEST(Percentile, HandlesEdgeCases) {
  EXPECT_TRUE(std::isnan(percentile(std::vector<double>{}, 50)));
  EXPECT_TRUE(std::isnan(percentile(std::vector<double>{1.0, std::nan(""), 3.0}, 50)));
  EXPECT_THROW(percentile(std::vector<double>{1.0}, 101), std::invalid_argument);
  EXPECT_THROW(percentile(std::vector<double>{1.0}, -1), std::invalid_argument);
}

}  // namespace
}  // namespace cpo
