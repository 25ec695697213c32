#include <gtest/gtest.h>

#include "rl/rollout.hpp"

namespace cpo::rl {
namespace {

// Hand-computed (γ = 0.9, λ = 0.8) for one env over 5 steps: a time-limit cut after step 1
// (bootstrapped from V(final obs) = 2), a termination at step 3 (no bootstrap), and a last step
// that continues into V = 0.7.
//   t=4: δ = 0.25 + 0.9·0.7 − 0.3 = 0.58                        A = 0.58
//   t=3: δ = −1 + 0 − 0.4 = −1.4 (terminated)                   A = −1.4
//   t=2: δ = 0.5 + 0.9·0.4 − 0.2 = 0.66;  A = 0.66 + 0.72·(−1.4) = −0.348
//   t=1: δ = 2 + 0.9·2.0 − 1.5 = 2.3 (truncated: recursion cut)  A = 2.3
//   t=0: δ = 1 + 0.9·1.5 − 0.5 = 1.85; A = 1.85 + 0.72·2.3 = 3.506
TEST(Gae, HandComputedWithTruncationAndTermination) {
  Matrix rewards(5, 1), values(5, 1), terminated = Matrix::Zero(5, 1), truncated = Matrix::Zero(5, 1),
      final_values = Matrix::Zero(5, 1);
  rewards << 1.0, 2.0, 0.5, -1.0, 0.25;
  values << 0.5, 1.5, 0.2, 0.4, 0.3;
  truncated(1, 0) = 1.0;
  final_values(1, 0) = 2.0;
  terminated(3, 0) = 1.0;
  const Eigen::VectorXd last_values = Eigen::VectorXd::Constant(1, 0.7);
  Matrix advantages, returns;
  compute_gae(rewards, values, terminated, truncated, final_values, last_values, 0.9, 0.8, advantages, returns);
  const double expected[] = {3.506, 2.3, -0.348, -1.4, 0.58};
  for (int t = 0; t < 5; ++t) {
    EXPECT_NEAR(advantages(t, 0), expected[t], 1e-12) << t;
    EXPECT_NEAR(returns(t, 0), expected[t] + values(t, 0), 1e-12) << t;
  }
}

TEST(Gae, EnvsAreIndependentColumnsAndLambdaOneIsMonteCarlo) {
  // Two envs; env 1 never ends, so with λ = 1 its advantage is the discounted return to the
  // horizon plus the bootstrap, minus V.
  Matrix rewards(3, 2), values = Matrix::Zero(3, 2), none = Matrix::Zero(3, 2);
  rewards << 1, 1, 1, 2, 1, 3;
  Matrix terminated = none;
  terminated(0, 0) = 1.0;
  Eigen::VectorXd last_values(2);
  last_values << 10.0, 10.0;
  Matrix advantages, returns;
  compute_gae(rewards, values, terminated, none, none, last_values, 0.5, 1.0, advantages, returns);
  EXPECT_DOUBLE_EQ(advantages(2, 1), 3 + 0.5 * 10);
  EXPECT_DOUBLE_EQ(advantages(1, 1), 2 + 0.5 * 3 + 0.25 * 10);
  EXPECT_DOUBLE_EQ(advantages(0, 1), 1 + 0.5 * 2 + 0.25 * 3 + 0.125 * 10);
  EXPECT_DOUBLE_EQ(advantages(0, 0), 1.0);  // terminated: no bootstrap from the next step
  EXPECT_DOUBLE_EQ(advantages(2, 0), 1.0 + 0.5 * 10);
}

}  // namespace
}  // namespace cpo::rl
