/// The manipulation env's interface: spec, conditions, options, determinism (also across
/// threads), clone, observe(), read_observation().
#include <gtest/gtest.h>

#include <memory>
#include <set>
#include <thread>
#include <vector>

#include "core/error.hpp"
#include "episodes.hpp"

namespace cpo::envs::manipulation {
namespace {

/// Hash of a 120-step trajectory of a random policy from `seed`.
std::uint64_t trajectory_hash(std::uint64_t seed, const std::string& condition = "train") {
  ManipulationEnv env(condition);
  env.reset(seed);
  auto policy = testing::random_policy(seed + 99);
  std::uint64_t hash = env.state_hash();
  for (int i = 0; i < 120; ++i) {
    const rl::Step step = env.step(policy(env));
    hash = splitmix64(hash ^ env.state_hash());
    if (step.terminated || step.truncated) break;
  }
  return hash;
}

/// Hash of a reference episode (grasps, contacts, lifts: the solver at work).
std::uint64_t reference_hash(std::uint64_t seed, const std::string& condition = "train") {
  ManipulationEnv env(condition);
  env.reset(seed);
  std::uint64_t hash = env.state_hash();
  for (int i = 0; i < 150; ++i) {
    const rl::Step step = env.step(*env.reference_action());
    hash = splitmix64(hash ^ env.state_hash());
    if (step.terminated || step.truncated) break;
  }
  return hash;
}

TEST(ManipulationEnv, SpecNamesEveryFeatureAndItsScmVariable) {
  ManipulationEnv env;
  const rl::EnvSpec& spec = env.spec();
  EXPECT_EQ(spec.name, "manipulation");
  EXPECT_EQ(spec.observation_size(), kObsScalarCount + 32);
  EXPECT_EQ(spec.action_size(), 4);
  EXPECT_EQ(spec.default_condition(), "train");
  EXPECT_EQ(spec.conditions,
            (std::vector<std::string>{"train", "actuator_noise", "actuator_failure", "moving_obstacles", "heavy"}));
  const nlohmann::json scm = *env.ground_truth_scm();
  std::set<std::string> observed;
  for (const auto& variable : scm["variables"])
    if (variable["role"] == "observed") observed.insert(variable["name"].get<std::string>());
  std::set<std::string> measured;
  for (const rl::Feature& feature : spec.observation) {
    if (feature.scm_variable.empty()) continue;  // geometry outside the SCM (positions, goal)
    EXPECT_TRUE(observed.count(feature.scm_variable)) << feature.name << " -> " << feature.scm_variable;
    measured.insert(feature.scm_variable);
  }
  EXPECT_EQ(measured, observed) << "every observed variable is measured by some feature";
  const std::vector<std::string> actions = {"vx", "vy", "vz", "grip"};
  for (std::size_t j = 0; j < 4; ++j) EXPECT_EQ(spec.action[j].scm_variable, actions[j]);
  ASSERT_EQ(spec.reward_terms.size(), static_cast<std::size_t>(kRewardTermCount));
}

TEST(ManipulationEnv, UnknownConditionAndBadOptionsAreInputErrors) {
  ManipulationEnv env;
  EXPECT_THROW(env.set_condition("snow"), InputError);
  for (const std::string& name : env.spec().conditions) EXPECT_NO_THROW(env.set_condition(name));
  EXPECT_THROW(rl::make_env("manipulation", {{"condition", "snow"}}), InputError);
  EXPECT_THROW(rl::make_env("manipulation", {{"weather", "fog"}}), InputError);
  EXPECT_THROW(rl::make_env("manipulation", {{"collision_penalty", -1.0}}), InputError);
  EXPECT_THROW(rl::make_env("manipulation", {{"actuator_noise_sd", "high"}}), InputError);
  for (const char* key : {"effort_weight", "reach_weight", "lift_weight", "transport_weight", "success_bonus"}) {
    EXPECT_THROW(rl::make_env("manipulation", {{key, -0.1}}), InputError) << key;
    EXPECT_THROW(rl::make_env("manipulation", {{key, "big"}}), InputError) << key;
  }
  EXPECT_EQ(rl::make_env("manipulation", {{"condition", "heavy"}})->condition(), "heavy");
  // The noise option is the sd of the actuator_noise condition's gain.
  const auto noisy = rl::make_env("manipulation", {{"condition", "actuator_noise"}, {"actuator_noise_sd", 0.3}});
  EXPECT_DOUBLE_EQ((*noisy->ground_truth_scm())["mechanisms"]["actuator_gain"]["noise"]["sd"].get<double>(), 0.3);
}

TEST(ManipulationEnv, TheShapingWeightOptionsScaleTheirTerms) {
  // The same first step of the same episode, reach paid 1x and 10x.
  std::vector<double> reach;
  for (const double weight : {1.0, 10.0}) {
    const auto env = rl::make_env("manipulation", {{"reach_weight", weight}});
    env->reset(2);
    Eigen::VectorXd a(4);
    a << 1.0, 0.5, -1.0, -1.0;
    reach.push_back(env->step(a).reward_terms(term_reach));
  }
  EXPECT_NE(reach[0], 0.0);
  EXPECT_NEAR(reach[1], 10.0 * reach[0], 1e-12);
}

TEST(ManipulationEnv, TheEffortWeightOptionChargesTheEnvAndItsScmAlike) {
  // The same full-speed step costs 10x less effort at effort_weight 0.001, in the reward term
  // and in the exported SCM's reward mechanism.
  for (const double weight : {0.01, 0.001}) {
    const auto env = rl::make_env("manipulation", {{"effort_weight", weight}});
    env->reset(1);
    Eigen::VectorXd a(4);
    a << 1.0, 1.0, 0.0, -1.0;
    const rl::Step step = env->step(a);
    EXPECT_NEAR(step.reward_terms(term_effort), -2.0 * weight, 1e-15);
    const nlohmann::json scm = *env->ground_truth_scm();
    EXPECT_DOUBLE_EQ(scm["mechanisms"]["step_reward"]["params"]["effort_weight"].get<double>(), weight);
  }
}

TEST(ManipulationEnv, ConditionTakesEffectAtTheNextReset) {
  ManipulationEnv env;
  env.reset(11);
  for (int i = 0; i < 10; ++i) env.step(*env.reference_action());
  const std::unique_ptr<rl::Env> unchanged = env.clone();
  env.set_condition("actuator_failure");
  EXPECT_EQ(env.condition(), "actuator_failure");
  EXPECT_EQ(*env.ground_truth_scm(), *ManipulationEnv("actuator_failure").ground_truth_scm());
  for (int i = 0; i < 20; ++i) {
    EXPECT_EQ(env.step(*env.reference_action()).obs, unchanged->step(*unchanged->reference_action()).obs);
    EXPECT_EQ(env.state_hash(), unchanged->state_hash());
  }
  ManipulationEnv failure("actuator_failure");
  EXPECT_EQ(env.reset(12), failure.reset(12));
  EXPECT_EQ(env.scm_values(), failure.scm_values());
  EXPECT_EQ(env.sim().context().grip_force_limit, 12.0);
}

TEST(ManipulationEnv, SameSeedSameTrajectoryDifferentSeedsDiffer) {
  EXPECT_EQ(trajectory_hash(11), trajectory_hash(11));
  EXPECT_NE(trajectory_hash(11), trajectory_hash(12));
  EXPECT_NE(trajectory_hash(11, "train"), trajectory_hash(11, "moving_obstacles"));
  EXPECT_EQ(reference_hash(5), reference_hash(5));
}

TEST(ManipulationEnv, TrajectoriesDoNotDependOnTheThreadCount) {
  // The same seeds on 1 thread and on 4 concurrent threads (each its own env; ODE's solver
  // shuffling stream is per instance) give the same trajectories.
  const std::vector<std::uint64_t> seeds = {1, 2, 3, 4, 5, 6, 7, 8};
  std::vector<std::uint64_t> serial, parallel(seeds.size());
  for (std::uint64_t seed : seeds) serial.push_back(reference_hash(seed));
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (std::size_t i = t; i < seeds.size(); i += 4) parallel[i] = reference_hash(seeds[i]);
    });
  }
  for (std::thread& thread : threads) thread.join();
  EXPECT_EQ(serial, parallel);
}

TEST(ManipulationEnv, CloneContinuesIdentically) {
  for (const char* condition : {"train", "actuator_noise", "moving_obstacles"}) {
    ManipulationEnv env(condition);
    env.reset(21);
    // Into the grasp: contacts, finger motors and the object in the air are all in the state.
    for (int i = 0; i < 70; ++i) env.step(*env.reference_action());
    std::unique_ptr<rl::Env> copy = env.clone();
    EXPECT_EQ(copy->state_hash(), env.state_hash());
    for (int i = 0; i < 80; ++i) {
      const rl::Step a = env.step(*env.reference_action());
      const rl::Step b = copy->step(*copy->reference_action());
      ASSERT_EQ(a.obs, b.obs) << condition << " step " << i;
      ASSERT_EQ(a.reward, b.reward);
      ASSERT_EQ(a.cost, b.cost);
      if (a.terminated || a.truncated) break;
    }
    EXPECT_EQ(copy->state_hash(), env.state_hash()) << condition;
  }
}

TEST(ManipulationEnv, ObserveOfCurrentValuesReproducesTheObservation) {
  for (const char* condition : {"train", "actuator_noise"}) {
    ManipulationEnv env(condition);
    Eigen::VectorXd obs = env.reset(31);
    auto policy = testing::random_policy(5);
    for (int i = 0; i < 120; ++i) {
      ASSERT_EQ(env.observe(env.scm_values()), obs) << "step " << i;
      const rl::Step step = env.step(i % 2 == 0 ? *env.reference_action() : policy(env));
      obs = step.obs;
      if (step.terminated || step.truncated) break;
    }
  }
  EXPECT_THROW(ManipulationEnv().observe(Eigen::VectorXd::Zero(3)), std::invalid_argument);
}

TEST(ManipulationEnv, ObserveRendersChangedVariables) {
  ManipulationEnv env;
  env.reset(41);
  Eigen::VectorXd values = env.scm_values();
  const Eigen::VectorXd before = env.observe(values);
  values(index(Var::obstacle_distance)) = 0.1;
  values(index(Var::object_marker)) = 0.95;
  const Eigen::VectorXd moved = env.observe(values);
  const int nearest = env.sim().sensed().nearest_pillar;
  ASSERT_GE(nearest, 0);
  const int bin = env.sim().sensed().pillar_bin[static_cast<std::size_t>(nearest)];
  EXPECT_NEAR(moved(env.pillar_lidar_index() + bin), 1.0 - 0.1 / 0.5, 1e-12) << "the nearest pillar at 0.1 m";
  EXPECT_EQ(moved(obs_marker), 0.95);
  EXPECT_EQ(moved(obs_tcp_x), before(obs_tcp_x)) << "geometry outside the SCM is kept";
  const std::map<std::string, double> read = env.read_observation(moved);
  EXPECT_NEAR(read.at("obstacle_distance"), 0.1, 1e-12);
  EXPECT_EQ(read.at("object_marker"), 0.95);
}

TEST(ManipulationEnv, ReadObservationRecoversTheSensedVariables) {
  for (const char* condition : {"train", "actuator_failure"}) {
    ManipulationEnv env(condition);
    Eigen::VectorXd obs = env.reset(7);
    int limit_reads = 0;
    for (int i = 0; i < 200; ++i) {
      const Eigen::VectorXd v = env.scm_values();
      const std::map<std::string, double> read = env.read_observation(obs);
      EXPECT_EQ(read.at("object_marker"), v(index(Var::object_marker)));
      EXPECT_EQ(read.at("object_held"), v(index(Var::object_held)));
      EXPECT_EQ(read.at("gripper_vz"), v(index(Var::gripper_vz)));
      EXPECT_NEAR(read.at("obstacle_distance"), v(index(Var::obstacle_distance)), 1e-12);
      EXPECT_NEAR(read.at("hazard_distance"), std::max(0.0, v(index(Var::hazard_distance))), 1e-12);
      // The grip force limit, read off the force reading while the fingers squeeze: the only
      // way a policy sees the hydraulic failure.
      if (read.count("grip_force_limit") && env.sim().grasp_steps() > 3) {
        // The squeeze over the command reads the limit (the motors saturate on the object).
        EXPECT_NEAR(read.at("grip_force_limit"), v(index(Var::grip_force_limit)),
                    0.1 * v(index(Var::grip_force_limit)))
            << condition << " step " << i;
        ++limit_reads;
      }
      const rl::Step step = env.step(*env.reference_action());
      obs = step.obs;
      if (step.terminated || step.truncated) break;
    }
    EXPECT_GT(limit_reads, 20) << condition;
  }
}

}  // namespace
}  // namespace cpo::envs::manipulation
