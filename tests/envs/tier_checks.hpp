#pragma once
/// Checks that every tier's tests make the same way (tests/envs/*/): the context of CPO's
/// query E[R | do(A = a), C = c_t] from an env's SCM values, and a collision's charge.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "rl/env.hpp"
#include "scm/simulate.hpp"

namespace cpo::envs::testing {

/// A one-row table of every SCM variable in `values` (Var order, named by `name`) except
/// `descendants`: the action's descendants, which a test lists by hand as a cross-check on the
/// graph.
template <typename Var>
scm::Table context_without(const Eigen::VectorXd& values, const std::set<std::string>& descendants,
                           const char* (*name)(Var)) {
  scm::Table context;
  std::vector<double> row;
  for (int i = 0; i < values.size(); ++i) {
    if (descendants.count(name(Var(i)))) continue;
    context.columns.emplace_back(name(Var(i)));
    row.push_back(values(i));
  }
  context.values = Eigen::Map<Eigen::MatrixXd>(row.data(), 1, static_cast<Eigen::Index>(row.size()));
  return context;
}

/// Runs the episode of `seed` of env `env_name` (its `collision_penalty` option set to 10, then
/// to 0) with the fixed `action` until it ends, which must be on a collision (cost 1); the step
/// that collides pays the charge on top of the step reward, every other step is unchanged.
inline void expect_collision_charged(const std::string& env_name, std::uint64_t seed, const Eigen::VectorXd& action) {
  auto run = [&](double penalty) {
    std::unique_ptr<rl::Env> env = rl::make_env(env_name, {{"collision_penalty", penalty}});
    env->reset(seed);
    std::vector<double> rewards;
    for (;;) {
      const rl::Step step = env->step(action);
      rewards.push_back(step.reward);
      if (step.terminated || step.truncated) {
        EXPECT_EQ(step.cost, 1.0) << env_name << ": this seed's open-loop run must end on a collision";
        break;
      }
    }
    return rewards;
  };
  const std::vector<double> charged = run(10.0), free = run(0.0);
  ASSERT_EQ(charged.size(), free.size());
  for (std::size_t i = 0; i + 1 < charged.size(); ++i) EXPECT_EQ(charged[i], free[i]) << "step " << i;
  EXPECT_DOUBLE_EQ(charged.back(), free.back() - 10.0);
}

}  // namespace cpo::envs::testing
