#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "core/error.hpp"
#include "envs/classic/cartpole.hpp"
#include "envs/classic/pendulum.hpp"
#include "rl/env.hpp"

namespace cpo::envs::classic {
namespace {

Eigen::VectorXd action_of(double value) { return Eigen::VectorXd::Constant(1, value); }

// Golden values: Gymnasium's cartpole.py equations evaluated by hand (in double precision) from
// the state (0.01, -0.02, 0.03, 0.04): push right, then push left.
TEST(CartPolePhysics, MatchesPublishedEquations) {
  const CartPoleParams params;
  const CartPoleState start{0.01, -0.02, 0.03, 0.04};
  const CartPoleState first = cartpole_step(params, start, 1);
  EXPECT_NEAR(first.x, 0.0096, 1e-15);
  EXPECT_NEAR(first.x_dot, 0.17467919574755525, 1e-14);
  EXPECT_NEAR(first.theta, 0.0308, 1e-15);
  EXPECT_NEAR(first.theta_dot, -0.2430687179600081, 1e-14);
  const CartPoleState second = cartpole_step(params, first, 0);
  EXPECT_NEAR(second.x, 0.013093583914951107, 1e-14);
  EXPECT_NEAR(second.x_dot, -0.020868848948191993, 1e-14);
  EXPECT_NEAR(second.theta, 0.025938625640799837, 1e-14);
  EXPECT_NEAR(second.theta_dot, 0.0591679999394166, 1e-14);
}

TEST(CartPolePhysics, TerminatesOutsideThresholds) {
  const CartPoleParams params;
  EXPECT_FALSE(cartpole_terminated(params, {2.39, 0, 0.2, 0}));
  EXPECT_TRUE(cartpole_terminated(params, {2.41, 0, 0, 0}));
  EXPECT_TRUE(cartpole_terminated(params, {0, 0, -0.21, 0}));
  EXPECT_NEAR(params.theta_threshold, 0.20943951023931953, 1e-15);
}

TEST(PendulumPhysics, MatchesPublishedEquations) {
  const PendulumParams params;
  const PendulumState start{1.0, -0.5};
  EXPECT_NEAR(-pendulum_cost(start, 1.5), -1.02725, 1e-14);
  const PendulumState first = pendulum_step(params, start, 1.5);
  EXPECT_NEAR(first.theta, 1.0178051619302961, 1e-14);
  EXPECT_NEAR(first.theta_dot, 0.3561032386059225, 1e-14);
  // A torque of 3 is clipped to 2 before it enters the dynamics and the cost.
  EXPECT_NEAR(-pendulum_cost(first, 2.0), -1.0526082993065187, 1e-14);
  const PendulumState second = pendulum_step(params, first, 3.0);
  EXPECT_NEAR(second.theta, 1.0825212213701767, 1e-14);
  EXPECT_NEAR(second.theta_dot, 1.2943211887976127, 1e-14);
}

TEST(PendulumPhysics, ClipsSpeedAndNormalizesAngle) {
  const PendulumParams params;
  const PendulumState fast = pendulum_step(params, {1.0, 7.9}, 2.0);
  EXPECT_DOUBLE_EQ(fast.theta_dot, 8.0);
  EXPECT_DOUBLE_EQ(fast.theta, 1.0 + 8.0 * 0.05);
  EXPECT_NEAR(angle_normalize(4.0), 4.0 - 2.0 * std::numbers::pi, 1e-15);
  EXPECT_NEAR(angle_normalize(-4.0), -4.0 + 2.0 * std::numbers::pi, 1e-15);
  EXPECT_NEAR(angle_normalize(std::numbers::pi), -std::numbers::pi, 1e-15);
}

TEST(Registry, ListsClassicEnvsAndRejectsUnknownNames) {
  const auto envs = rl::registered_envs();
  bool has_cartpole = false, has_pendulum = false;
  for (const auto& [name, description] : envs) {
    has_cartpole = has_cartpole || name == "cartpole";
    has_pendulum = has_pendulum || name == "pendulum";
    EXPECT_FALSE(description.empty());
  }
  EXPECT_TRUE(has_cartpole);
  EXPECT_TRUE(has_pendulum);
  try {
    rl::make_env("cartpol", {}, "run.json", "/env/name");
    FAIL() << "unknown env accepted";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), "run.json");
    EXPECT_EQ(error.location(), "/env/name");
    EXPECT_NE(error.expected().find("cartpole"), std::string::npos);
    EXPECT_NE(error.expected().find("pendulum"), std::string::npos);
  }
}

TEST(Registry, RejectsBadOptionsWithTheirPointer) {
  try {
    rl::make_env("pendulum", {{"gravity", 9.81}}, "run.json", "/env/name");
    FAIL() << "unknown option accepted";
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "/env/options/gravity");
  }
  EXPECT_THROW(rl::make_env("pendulum", {{"g", -1.0}}), InputError);
  EXPECT_THROW(rl::make_env("cartpole", {{"sutton_barto_reward", 3}}), InputError);
  EXPECT_NO_THROW(rl::make_env("pendulum", {{"g", 9.81}}));
}

TEST(CartPoleEnv, SpecMatchesGymnasium) {
  const auto env = rl::make_env("cartpole");
  const rl::EnvSpec& spec = env->spec();
  EXPECT_EQ(spec.observation_size(), 4);
  EXPECT_EQ(spec.action_kind, rl::ActionKind::discrete);
  EXPECT_EQ(spec.action_count, 2);
  EXPECT_EQ(spec.action_size(), 1);
  EXPECT_EQ(spec.max_episode_steps, 500);
  EXPECT_EQ(spec.default_condition(), "default");
  EXPECT_DOUBLE_EQ(spec.observation[0].high, 4.8);
  EXPECT_DOUBLE_EQ(spec.observation[2].high, 2.0 * 0.20943951023931953);
}

TEST(CartPoleEnv, ResetIsSmallAndRewardIsOnePerStepUntilTermination) {
  const auto env = rl::make_env("cartpole");
  const Eigen::VectorXd obs = env->reset(7);
  EXPECT_LE(obs.cwiseAbs().maxCoeff(), 0.05);
  int steps = 0;
  rl::Step step;
  do {
    step = env->step(action_of(1));  // always push right: the pole falls left quickly
    EXPECT_DOUBLE_EQ(step.reward, 1.0);
    ++steps;
  } while (!step.terminated && !step.truncated);
  EXPECT_TRUE(step.terminated);
  EXPECT_FALSE(step.truncated);
  EXPECT_FALSE(step.success);
  EXPECT_GT(steps, 3);
  EXPECT_LT(steps, 30);
  EXPECT_GT(std::abs(step.obs(2)), 0.2094);
  EXPECT_THROW(env->step(action_of(0)), std::logic_error);
  EXPECT_THROW(env->step(action_of(2)), std::logic_error);  // still over, checked first
}

TEST(CartPoleEnv, SuttonBartoRewardIsMinusOneAtTheEnd) {
  const auto env = rl::make_env("cartpole", {{"sutton_barto_reward", true}});
  env->reset(1);
  rl::Step step = env->step(action_of(1));
  EXPECT_DOUBLE_EQ(step.reward, 0.0);
  while (!step.terminated) step = env->step(action_of(1));
  EXPECT_DOUBLE_EQ(step.reward, -1.0);
}

TEST(PendulumEnv, TruncatesAt200AndRewardsThePreStepState) {
  const auto env = rl::make_env("pendulum");
  Eigen::VectorXd obs = env->reset(3);
  const double theta = std::atan2(obs(1), obs(0));
  EXPECT_LE(std::abs(obs(2)), 1.0);
  const rl::Step first = env->step(action_of(5.0));  // clipped to 2 N·m
  EXPECT_NEAR(first.reward, -(theta * theta + 0.1 * obs(2) * obs(2) + 0.001 * 4.0), 1e-12);
  for (int t = 2; t < 200; ++t) {
    const rl::Step step = env->step(action_of(0.0));
    ASSERT_FALSE(step.truncated) << t;
    ASSERT_FALSE(step.terminated);
  }
  const rl::Step last = env->step(action_of(0.0));
  EXPECT_TRUE(last.truncated);
  EXPECT_FALSE(last.terminated);
}

std::uint64_t trajectory_hash(rl::Env& env, std::uint64_t seed) {
  env.reset(seed);
  std::uint64_t combined = env.state_hash();
  for (int t = 0; t < 150; ++t) {
    const double action = env.spec().action_kind == rl::ActionKind::discrete ? (t * 7 % 3 == 0 ? 1 : 0)
                                                                            : std::sin(0.3 * t) * 2.5;
    const rl::Step step = env.step(action_of(action));
    combined = splitmix64(combined ^ env.state_hash());
    if (step.terminated || step.truncated) env.reset(seed + static_cast<std::uint64_t>(t));
  }
  return combined;
}

TEST(ClassicEnvs, DeterministicForASeedAndCloneable) {
  for (const char* name : {"cartpole", "pendulum"}) {
    const auto first = rl::make_env(name);
    const auto second = rl::make_env(name);
    EXPECT_EQ(trajectory_hash(*first, 42), trajectory_hash(*second, 42)) << name;
    EXPECT_NE(trajectory_hash(*first, 42), trajectory_hash(*first, 43)) << name;
    first->reset(9);
    first->step(action_of(1));
    const auto copy = first->clone();
    EXPECT_EQ(copy->state_hash(), first->state_hash());
    EXPECT_EQ(copy->step(action_of(0)).obs, first->step(action_of(0)).obs);
  }
}

TEST(ClassicEnvs, ConditionIsTheSelectedOneAndTakesEffectAtTheNextReset) {
  for (const char* name : {"cartpole", "pendulum"}) {
    const auto env = rl::make_env(name);
    const std::string other = env->spec().conditions.at(1);
    EXPECT_EQ(env->condition(), env->spec().default_condition()) << name;
    env->reset(5);
    env->step(action_of(1));
    const auto unchanged = env->clone();
    env->set_condition(other);
    EXPECT_EQ(env->condition(), other) << name << ": the selected one, before any reset";
    // The episode in progress keeps its dynamics...
    for (int t = 0; t < 5; ++t) EXPECT_EQ(env->step(action_of(1)).obs, unchanged->step(action_of(1)).obs) << name;
    // ...and the next one runs in the selected condition.
    const auto configured = rl::make_env(name);
    configured->set_condition(other);
    EXPECT_EQ(trajectory_hash(*env, 8), trajectory_hash(*configured, 8)) << name;
    EXPECT_NE(trajectory_hash(*env, 8), trajectory_hash(*rl::make_env(name), 8)) << name;
    EXPECT_EQ(env->condition(), other) << name;
  }
}

TEST(ClassicEnvs, ConditionsChangeTheDynamicsAndUnknownOnesAreRejected) {
  for (const char* name : {"cartpole", "pendulum"}) {
    const auto env = rl::make_env(name);
    const std::uint64_t default_hash = trajectory_hash(*env, 5);
    env->set_condition(env->spec().conditions.at(1));
    EXPECT_EQ(env->condition(), env->spec().conditions.at(1));
    EXPECT_NE(trajectory_hash(*env, 5), default_hash) << name;
    try {
      env->set_condition("monsoon");
      FAIL() << "unknown condition accepted";
    } catch (const InputError& error) {
      EXPECT_EQ(error.location(), "/env/condition");
      EXPECT_NE(error.expected().find("default"), std::string::npos);
    }
  }
}

TEST(ClassicEnvs, HaveNoScm) {
  const auto env = rl::make_env("cartpole");
  EXPECT_FALSE(env->ground_truth_scm().has_value());
  EXPECT_EQ(env->scm_values().size(), 0);
  EXPECT_FALSE(env->reference_action().has_value());
  EXPECT_THROW(env->observe(Eigen::VectorXd::Zero(0)), std::logic_error);
}

}  // namespace
}  // namespace cpo::envs::classic
