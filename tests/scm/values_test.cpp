#include "scm/values.hpp"

#include <gtest/gtest.h>

#include <string>

namespace cpo::scm {
namespace {

enum class Three { a, b, c };
using ThreeValues = VarValues<Three, 3>;

TEST(VarValues, IndexedByTheEnumAndRoundTripsThroughTheEnvVector) {
  ThreeValues values;
  EXPECT_EQ(values[Three::b], 0.0);  // zero-initialized
  values[Three::a] = 1.5;
  values[Three::c] = -2.0;
  const Eigen::VectorXd vector = values.vector();
  ASSERT_EQ(vector.size(), 3);
  EXPECT_EQ(vector(0), 1.5);
  EXPECT_EQ(vector(1), 0.0);
  EXPECT_EQ(vector(2), -2.0);
  const ThreeValues back = ThreeValues::from_vector(vector, "test");
  for (Three var : {Three::a, Three::b, Three::c}) EXPECT_EQ(back[var], values[var]);
}

TEST(VarValues, AVectorOfAnotherSizeIsRejectedNamingTheEnv) {
  try {
    (void)ThreeValues::from_vector(Eigen::VectorXd::Zero(4), "driving");
    FAIL() << "accepted 4 values for 3 variables";
  } catch (const std::invalid_argument& error) {
    EXPECT_EQ(std::string(error.what()), "driving: observe() takes 3 SCM values, got 4");
  }
}

}  // namespace
}  // namespace cpo::scm
