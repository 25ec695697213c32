/// The tier's own check: the reference controller (true causes only) succeeds in every
/// condition; a random policy does not.
#include <gtest/gtest.h>

#include "episodes.hpp"

namespace cpo::envs::driving {
namespace {

class ReferenceInCondition : public ::testing::TestWithParam<std::string> {};

TEST_P(ReferenceInCondition, SucceedsWithoutCollisions) {
  const testing::Rates reference = testing::measure(GetParam(), testing::reference_policy, 50, 1000);
  EXPECT_GE(reference.success, 0.95) << GetParam();
  EXPECT_LE(reference.collision, 0.02) << GetParam();
  EXPECT_GT(reference.mean_return, 8.5) << GetParam();
  EXPECT_LT(reference.mean_return, 11.0) << GetParam();
  const testing::Rates random = testing::measure(GetParam(), testing::random_policy(7), 20, 1000);
  EXPECT_LT(random.success, 0.2) << GetParam();
  EXPECT_LT(random.mean_return, reference.mean_return - 3.0) << GetParam();
}

INSTANTIATE_TEST_SUITE_P(Conditions, ReferenceInCondition,
                         ::testing::Values("train", "clear", "fog", "monsoon", "decoy", "sensor_dropout", "occlusion"));

}  // namespace
}  // namespace cpo::envs::driving
