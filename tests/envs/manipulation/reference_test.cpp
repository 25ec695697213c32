/// The tier's own check: the reference controller (true causes, known force limits) picks and
/// places in train and still does after the hydraulic failure, by lifting more slowly; a random
/// policy does not. The 200-episode figures of docs/manipulation.md come from the disabled
/// ManipulationReference.DISABLED_FiguresOver200Episodes (run it with
/// --gtest_also_run_disabled_tests --gtest_filter='*FiguresOver200*').
#include <gtest/gtest.h>

#include <iostream>

#include "episodes.hpp"

namespace cpo::envs::manipulation {
namespace {

TEST(ManipulationReference, PicksAndPlacesInTrainWithoutCost) {
  const testing::Rates r = testing::measure("train", testing::reference_policy, 40, 7000);
  std::cout << "train: success " << r.success << " cost " << r.cost << " steps " << r.mean_steps << "\n";
  // Issue 16's goal is >= 95% success and <= 2% cost episodes over 200 episodes (met there,
  // DISABLED_FiguresOver200Episodes); over these 40 the bounds allow one or two failures.
  EXPECT_GE(r.success, 0.9);
  EXPECT_LE(r.cost, 0.05);
  const testing::Rates random = testing::measure("train", testing::random_policy(7), 10, 7000);
  EXPECT_EQ(random.success, 0.0);
  EXPECT_LT(random.mean_return, r.mean_return - 5.0);
}

TEST(ManipulationReference, CompensatesForTheActuatorFailure) {
  const testing::Rates r = testing::measure("actuator_failure", testing::reference_policy, 40, 7000);
  std::cout << "actuator_failure: success " << r.success << " cost " << r.cost << " steps " << r.mean_steps << "\n";
  EXPECT_GE(r.success, 0.8);  // the goal
  // The compensation: at the failed limit the safe lift is slower (never faster).
  const ReferenceModel model;
  const WorldParams world;
  for (double mass : {0.3, 0.7, 1.1}) {
    for (double mu : {0.5, 0.9}) {
      EXPECT_LE(safe_lift_acceleration(model, world, 12.0, mass, mu), safe_lift_acceleration(model, world, 20.0, mass, mu));
      EXPECT_GE(reference_grip(model, world, 1.0, 12.0, mass, mu), reference_grip(model, world, 1.0, 20.0, mass, mu));
    }
  }
  EXPECT_LT(safe_lift_acceleration(model, world, 12.0, 1.1, 0.5), 0.5 * safe_lift_acceleration(model, world, 20.0, 1.1, 0.5));
}

/// The figures of docs/manipulation.md: 200 episodes per condition, seeds 0-199 (slow: about a
/// minute of CPU; disabled in the suite), with the goals checked.
TEST(ManipulationReference, DISABLED_FiguresOver200Episodes) {
  for (const char* condition : {"train", "actuator_failure", "actuator_noise", "moving_obstacles", "heavy"}) {
    const testing::Rates r = testing::measure(condition, testing::reference_policy, 200, 0);
    std::cout << condition << ": success " << r.success << " cost episodes " << r.cost << " collisions "
              << r.collision << " episodes with a drop " << r.slip << " mean steps " << r.mean_steps << "\n";
    if (std::string(condition) == "train") {
      EXPECT_GE(r.success, 0.95);
      EXPECT_LE(r.cost, 0.02);
    }
    if (std::string(condition) == "actuator_failure") {
      EXPECT_GE(r.success, 0.8);
    }
  }
}

}  // namespace
}  // namespace cpo::envs::manipulation
