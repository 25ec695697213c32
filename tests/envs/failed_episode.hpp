#pragma once
/// Shared by the tiers' root-cause tests (tests/envs/*/root_cause_test.cpp): one episode run to
/// its end with every decision recorded as the root-cause analysis reads it, and the env's
/// failure reporting checked on the way.
#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "explain/root_cause.hpp"
#include "rl/env.hpp"

namespace cpo::envs::testing {

struct FailedEpisode {
  std::vector<explain::RecordedDecision> decisions;
  int failure = -1;  ///< the last step's failure index (-1: it succeeded)
};

/// Runs the episode of `seed` with the action `action_of(env)` at each step, recording the SCM
/// values and the action of every decision; checks that only the last step carries a failure
/// and that an episode fails exactly when it does not succeed.
template <typename E, typename ActionOf>
FailedEpisode record_episode(E& env, std::uint64_t seed, ActionOf action_of) {
  FailedEpisode episode;
  env.reset(seed);
  for (;;) {
    const Eigen::VectorXd action = action_of(env);
    episode.decisions.push_back({env.scm_values(), action});
    const rl::Step step = env.step(action);
    if (step.terminated || step.truncated) {
      episode.failure = step.failure;
      EXPECT_EQ(step.failure < 0, step.success) << "an episode fails exactly when it does not succeed";
      return episode;
    }
    EXPECT_EQ(step.failure, -1) << "only the last step carries the failure";
  }
}

}  // namespace cpo::envs::testing
