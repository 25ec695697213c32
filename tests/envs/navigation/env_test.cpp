/// The navigation env's interface: spec, options, conditions, determinism, clone, observe().
#include <gtest/gtest.h>

#include <memory>
#include <set>
#include <vector>

#include "core/error.hpp"
#include "episodes.hpp"
#include "../tier_checks.hpp"

namespace cpo::envs::navigation {
namespace {

std::uint64_t trajectory_hash(std::uint64_t seed, const std::string& condition = "train") {
  NavigationEnv env(condition);
  env.reset(seed);
  auto policy = testing::random_policy(seed + 99);
  std::uint64_t hash = env.state_hash();
  for (int i = 0; i < 150; ++i) {
    const rl::Step step = env.step(i % 3 == 0 ? policy(env) : *env.reference_action());
    hash = splitmix64(hash ^ env.state_hash());
    if (step.terminated || step.truncated) break;
  }
  return hash;
}

TEST(NavigationEnv, SectorDropoutOptionSetsTheFaultsStrength) {
  // The strength axis of reproduce.sh figure3: P(a scan sector is missing) under the LiDAR fault
  // of sensor_dropout (its own value: 0.25); a condition without the fault stays at 0.
  for (const double p : {0.0, 0.6}) {
    std::unique_ptr<rl::Env> env = rl::make_env("navigation", {{"condition", "sensor_dropout"}, {"sector_dropout", p}});
    auto* navigation = dynamic_cast<NavigationEnv*>(env.get());
    ASSERT_NE(navigation, nullptr);
    env->reset(4);
    EXPECT_DOUBLE_EQ(navigation->sim().context().sector_dropout, p);
  }
  std::unique_ptr<rl::Env> own = rl::make_env("navigation", {{"condition", "sensor_dropout"}});
  own->reset(4);
  EXPECT_DOUBLE_EQ(dynamic_cast<NavigationEnv*>(own.get())->sim().context().sector_dropout, 0.25);
  std::unique_ptr<rl::Env> train = rl::make_env("navigation", {{"sector_dropout", 0.6}});
  train->reset(4);
  EXPECT_DOUBLE_EQ(dynamic_cast<NavigationEnv*>(train.get())->sim().context().sector_dropout, 0.0);
  EXPECT_THROW(rl::make_env("navigation", {{"sector_dropout", -0.1}}), InputError);
}

TEST(NavigationEnv, SpecNamesEveryFeatureAndItsScmVariable) {
  NavigationEnv env;
  const rl::EnvSpec& spec = env.spec();
  EXPECT_EQ(spec.name, "navigation");
  EXPECT_EQ(spec.observation_size(), 24 + kObsScalarCount);
  EXPECT_EQ(spec.action_size(), 2);
  EXPECT_EQ(spec.default_condition(), "train");
  EXPECT_EQ(spec.max_episode_steps, 600) << "60 s at 10 Hz";
  EXPECT_EQ(spec.conditions,
            (std::vector<std::string>{"train", "clutter", "low_light", "lighting_variance", "sensor_dropout"}));
  const nlohmann::json scm = *env.ground_truth_scm();
  std::set<std::string> observed;
  for (const auto& variable : scm["variables"])
    if (variable["role"] == "observed") observed.insert(variable["name"].get<std::string>());
  std::set<std::string> measured;
  for (const rl::Feature& feature : spec.observation) {
    EXPECT_TRUE(observed.count(feature.scm_variable)) << feature.name << " -> " << feature.scm_variable;
    measured.insert(feature.scm_variable);
  }
  EXPECT_EQ(measured, observed) << "every observed variable is measured by some feature";
  EXPECT_EQ(spec.action[0].scm_variable, "navigation_velocity");
  EXPECT_EQ(spec.action[1].scm_variable, "turn_rate");
  ASSERT_EQ(spec.reward_terms.size(), static_cast<std::size_t>(kRewardTermCount));
  EXPECT_EQ(spec.reward_terms[term_stop].name, "stop");
}

TEST(NavigationEnv, OptionsAndConditionsAreValidated) {
  NavigationEnv env;
  EXPECT_THROW(env.set_condition("night"), InputError);
  for (const char* name : {"train", "clutter", "low_light", "lighting_variance", "sensor_dropout"})
    EXPECT_NO_THROW(env.set_condition(name));
  EXPECT_THROW(rl::make_env("navigation", {{"condition", "night"}}), InputError);
  EXPECT_THROW(rl::make_env("navigation", {{"lights", "off"}}), InputError);
  EXPECT_THROW(rl::make_env("navigation", {{"robot", "waffle"}}), InputError);
  EXPECT_THROW(rl::make_env("navigation", {{"robot", 3}}), InputError);
  EXPECT_THROW(rl::make_env("navigation", {{"collision_penalty", -1.0}}), InputError);
  EXPECT_EQ(rl::make_env("navigation", {{"condition", "clutter"}})->condition(), "clutter");
  const std::unique_ptr<rl::Env> waffle = rl::make_env("navigation", {{"robot", "waffle_pi"}});
  const auto& typed = dynamic_cast<const NavigationEnv&>(*waffle);
  EXPECT_EQ(typed.sim().robot().name, "waffle_pi");
  EXPECT_DOUBLE_EQ(waffle->spec().observation[obs_index(obs_linear_velocity)].high, 0.26);
  EXPECT_EQ((*waffle->ground_truth_scm())["name"], "navigation/waffle_pi/train");
}

TEST(NavigationEnv, ConditionTakesEffectAtTheNextReset) {
  NavigationEnv env;
  env.set_condition("low_light");
  EXPECT_EQ(env.condition(), "low_light");
  EXPECT_EQ(*env.ground_truth_scm(), *NavigationEnv("low_light").ground_truth_scm());
  EXPECT_NE(*env.ground_truth_scm(), *NavigationEnv("train").ground_truth_scm());
  env.set_condition("train");
  env.reset(11);
  for (int i = 0; i < 10; ++i) env.step(*env.reference_action());
  const std::unique_ptr<rl::Env> unchanged = env.clone();
  env.set_condition("lighting_variance");
  for (int i = 0; i < 20; ++i) {
    EXPECT_EQ(env.step(*env.reference_action()).obs, unchanged->step(*unchanged->reference_action()).obs);
    EXPECT_EQ(env.state_hash(), unchanged->state_hash());
  }
  NavigationEnv variance("lighting_variance");
  EXPECT_EQ(env.reset(12), variance.reset(12));
  EXPECT_EQ(env.scm_values(), variance.scm_values());
}

TEST(NavigationEnv, SameSeedSameTrajectoryDifferentSeedsDiffer) {
  EXPECT_EQ(trajectory_hash(11), trajectory_hash(11));
  EXPECT_NE(trajectory_hash(11), trajectory_hash(12));
  EXPECT_NE(trajectory_hash(11, "train"), trajectory_hash(11, "clutter"));
}

TEST(NavigationEnv, LightingConditionsShareTheSeedsLayout) {
  // A seed's arena, start, goal and person are the same whatever the lighting (the lighting has
  // its own stream): the conditions differ in what the camera sees, not in the world.
  NavigationSim a, b;
  for (std::uint64_t seed = 0; seed < 5; ++seed) {
    a.reset(condition_params("train"), seed);
    for (const char* other : {"low_light", "lighting_variance", "sensor_dropout"}) {
      b.reset(condition_params(other), seed);
      EXPECT_EQ(a.obstacles().size(), b.obstacles().size());
      EXPECT_EQ(a.goal_x(), b.goal_x());
      EXPECT_EQ(a.person().x, b.person().x);
      EXPECT_EQ(a.context().person_present, b.context().person_present);
    }
    b.reset(condition_params("clutter"), seed);
    EXPECT_GT(b.obstacles().size(), a.obstacles().size()) << "denser clutter";
  }
}

TEST(NavigationEnv, CloneContinuesIdentically) {
  NavigationEnv env("lighting_variance");
  env.reset(21);
  for (int i = 0; i < 33; ++i) env.step(*env.reference_action());
  std::unique_ptr<rl::Env> copy = env.clone();
  EXPECT_EQ(copy->state_hash(), env.state_hash());
  auto policy = testing::random_policy(1);
  for (int i = 0; i < 80; ++i) {
    const Eigen::VectorXd action = i % 4 == 0 ? policy(env) : *env.reference_action();
    const rl::Step a = env.step(action);
    const rl::Step b = copy->step(action);
    ASSERT_EQ(a.obs, b.obs) << "step " << i;
    ASSERT_EQ(a.reward, b.reward);
    ASSERT_EQ(copy->scm_values(), env.scm_values());
    if (a.terminated || a.truncated) break;
  }
  EXPECT_EQ(copy->state_hash(), env.state_hash());
}

TEST(NavigationEnv, RewardTermsSumToTheReward) {
  NavigationEnv env("clutter");
  auto policy = testing::random_policy(8);
  double stop = 0.0;
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    env.reset(seed);
    for (int i = 0; i < 300; ++i) {
      const rl::Step step = env.step(i % 2 ? policy(env) : *env.reference_action());
      ASSERT_EQ(step.reward_terms.size(), kRewardTermCount);
      double sum = 0.0;
      for (int k = 0; k < kRewardTermCount; ++k) sum += step.reward_terms(k);
      ASSERT_EQ(sum, step.reward);
      EXPECT_EQ(step.reward_terms(term_time), -0.01);
      stop += step.reward_terms(term_stop);
      if (step.terminated || step.truncated) break;
    }
  }
  EXPECT_LT(stop, 0.0) << "moving while shown a stop is charged";
}

TEST(NavigationEnv, ObserveOfCurrentValuesReproducesTheObservation) {
  for (const char* condition : {"sensor_dropout", "lighting_variance"}) {
    NavigationEnv env(condition);
    Eigen::VectorXd obs = env.reset(31);
    auto policy = testing::random_policy(5);
    for (int i = 0; i < 60; ++i) {
      ASSERT_EQ(env.observe(env.scm_values()), obs) << condition << " step " << i;
      const rl::Step step = env.step(i % 2 ? policy(env) : *env.reference_action());
      obs = step.obs;
      if (step.terminated || step.truncated) break;
    }
  }
  EXPECT_THROW(NavigationEnv().observe(Eigen::VectorXd::Zero(3)), std::invalid_argument);
}

TEST(NavigationEnv, MovingThePersonMovesTheirLidarReturnsAndTrack) {
  NavigationEnv env("train");
  env.reset(41);
  Eigen::VectorXd values = env.scm_values();
  const Eigen::VectorXd before = env.observe(values);
  const double lidar_x = env.sim().robot().lidar_x, radius = env.sim().world().person_radius;
  // A person 1 m straight ahead, detected, then 1 m to the left.
  values(index(Var::person_present)) = 1.0;
  values(index(Var::person_detected)) = 1.0;
  values(index(Var::person_rel_x)) = 1.0;
  values(index(Var::person_rel_y)) = 0.0;
  const Eigen::VectorXd ahead = env.observe(values);
  EXPECT_NEAR(ahead(0), 1.0 - lidar_x - radius, 0.06) << "sector 0 sees them (±10 mm noise, 3.5 %)";
  EXPECT_NEAR(ahead(obs_index(obs_person_x)), 1.0, 0.3);
  EXPECT_EQ(ahead(obs_index(obs_person_detected)), 1.0);
  values(index(Var::person_rel_x)) = 0.0;
  values(index(Var::person_rel_y)) = 1.0;
  const Eigen::VectorXd left = env.observe(values);
  EXPECT_NEAR(left(6), std::hypot(lidar_x, 1.0) - radius, 0.06) << "sector 6 (90 degrees)";
  if (before(0) > ahead(0) + 0.2) {
    EXPECT_GT(left(0), ahead(0) + 0.2) << "sector 0 no longer sees them";
  }
  EXPECT_EQ(env.observe(env.scm_values()), before) << "observe is a pure function of the values";
}

TEST(NavigationEnv, InterveningOnTheClearanceMovesTheFrontReturns) {
  NavigationEnv env("train");
  std::uint64_t seed = 42;
  while (env.reset(seed), env.scm_values()(index(Var::obstacle_clearance)) < 1.0) ++seed;  // open space ahead
  Eigen::VectorXd values = env.scm_values();
  const Eigen::VectorXd before = env.observe(values);
  values(index(Var::obstacle_clearance)) = 0.4;
  const Eigen::VectorXd near = env.observe(values);
  // The front sectors' nearest return moved to 0.4 m (less the ranging noise of its beams).
  const double front = std::min({near(22), near(23), near(0), near(1), near(2)});
  EXPECT_GT(front, 0.33);
  EXPECT_LT(front, 0.42);
  EXPECT_LT(std::min({near(23), near(0), near(1)}), std::min({before(23), before(0), before(1)}));
  for (int s = 4; s <= 20; ++s) EXPECT_EQ(near(s), before(s)) << "sector " << s << " is outside the front";
  EXPECT_EQ(env.observe(env.scm_values()), before);
}

TEST(NavigationEnv, ReadingAndGestureFeatures) {
  NavigationEnv env("train");
  env.reset(43);
  Eigen::VectorXd values = env.scm_values();
  values(index(Var::person_detected)) = 1.0;
  values(index(Var::gesture_reading)) = gesture_stop;
  values(index(Var::gesture_confidence)) = 0.8;
  Eigen::VectorXd obs = env.observe(values);
  EXPECT_EQ(obs(obs_index(obs_reading_stop)), 1.0);
  EXPECT_EQ(obs(obs_index(obs_reading_go)), 0.0);
  EXPECT_EQ(obs(obs_index(obs_gesture_confidence)), 0.8);
  values(index(Var::gesture_reading)) = gesture_go;
  obs = env.observe(values);
  EXPECT_EQ(obs(obs_index(obs_reading_stop)), 0.0);
  EXPECT_EQ(obs(obs_index(obs_reading_go)), 1.0);
  values(index(Var::person_detected)) = 0.0;
  values(index(Var::gesture_reading)) = gesture_none;
  obs = env.observe(values);
  EXPECT_EQ(obs(obs_index(obs_person_x)), 0.0) << "no position without a detection";
}

TEST(NavigationEnv, ReadObservationUsesTheObservationAlone) {
  NavigationEnv stepped("train");
  Eigen::VectorXd obs;
  for (std::uint64_t seed = 0; seed < 30; ++seed) {  // a state with the person detected
    obs = stepped.reset(seed);
    for (int i = 0; i < 100 && obs(obs_index(obs_person_detected)) < 0.5; ++i) {
      const rl::Step step = stepped.step(*stepped.reference_action());
      if (step.terminated || step.truncated) break;
      obs = step.obs;
    }
    if (obs(obs_index(obs_person_detected)) > 0.5) break;
  }
  ASSERT_GT(obs(obs_index(obs_person_detected)), 0.5);
  const NavigationEnv fresh("train");  // never reset
  const std::map<std::string, double> read = fresh.read_observation(obs);
  EXPECT_EQ(read, stepped.read_observation(obs));
  const Eigen::VectorXd truth = stepped.scm_values();
  EXPECT_EQ(read.at("person_present"), 1.0);
  EXPECT_NEAR(read.at("person_rel_x"), truth(index(Var::person_rel_x)), 0.5);
  EXPECT_NEAR(read.at("linear_velocity"), truth(index(Var::linear_velocity)), 0.03);
  EXPECT_NEAR(read.at("goal_distance"), truth(index(Var::goal_distance)), 0.05);
  EXPECT_NEAR(read.at("lighting"), std::clamp(truth(index(Var::lighting)), 0.1, 0.6), 0.15);
  EXPECT_EQ(read.at("gesture_reading"), truth(index(Var::gesture_reading)));
  EXPECT_THROW(fresh.read_observation(Eigen::VectorXd::Zero(3)), std::invalid_argument);
}

TEST(NavigationEnv, ACollisionIsChargedThePenaltyOnItsStep) {
  // An open-loop circle on a seed where it hits something.
  Eigen::VectorXd spin_out(2);
  spin_out << 1.0, 0.2;
  envs::testing::expect_collision_charged("navigation", 3, spin_out);
}

}  // namespace
}  // namespace cpo::envs::navigation
