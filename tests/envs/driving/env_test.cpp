/// The driving env's interface: spec, conditions, determinism, clone, observe().
#include <gtest/gtest.h>

#include <memory>
#include <set>
#include <vector>

#include "core/error.hpp"
#include "episodes.hpp"
#include "../tier_checks.hpp"

namespace cpo::envs::driving {
namespace {

std::uint64_t trajectory_hash(std::uint64_t seed, const std::string& condition = "train") {
  DrivingEnv env(condition);
  env.reset(seed);
  auto policy = testing::random_policy(seed + 99);
  std::uint64_t hash = env.state_hash();
  for (int i = 0; i < 100; ++i) {
    const rl::Step step = env.step(policy(env));
    hash = splitmix64(hash ^ env.state_hash());
    if (step.terminated || step.truncated) break;
  }
  return hash;
}

TEST(DrivingEnv, SpecNamesEveryFeatureAndItsScmVariable) {
  DrivingEnv env;
  const rl::EnvSpec& spec = env.spec();
  EXPECT_EQ(spec.name, "driving");
  EXPECT_EQ(spec.observation_size(), 32 + kObsScalarCount);
  EXPECT_EQ(spec.action_size(), 2);
  EXPECT_EQ(spec.default_condition(), "train");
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
  EXPECT_EQ(spec.action[0].scm_variable, "steer");
  EXPECT_EQ(spec.action[1].scm_variable, "accel");
}

TEST(DrivingEnv, UnknownConditionIsAnInputError) {
  DrivingEnv env;
  EXPECT_THROW(env.set_condition("snow"), InputError);
  for (const char* name : {"train", "clear", "fog", "monsoon", "decoy", "sensor_dropout", "occlusion"})
    EXPECT_NO_THROW(env.set_condition(name));
  EXPECT_THROW(rl::make_env("driving", {{"condition", "snow"}}), InputError);
  EXPECT_THROW(rl::make_env("driving", {{"weather", "fog"}}), InputError);
  EXPECT_EQ(rl::make_env("driving", {{"condition", "fog"}})->condition(), "fog");
}

TEST(DrivingEnv, ConditionIsTheSelectedOneAndTakesEffectAtTheNextReset) {
  DrivingEnv env;
  env.set_condition("fog");
  EXPECT_EQ(env.condition(), "fog") << "the selected condition, before any reset";
  EXPECT_EQ(*env.ground_truth_scm(), *DrivingEnv("fog").ground_truth_scm()) << "the SCM of condition()";
  EXPECT_NE(*env.ground_truth_scm(), *DrivingEnv("train").ground_truth_scm());
  // The episode in progress keeps its dynamics; the next one runs in the selected condition.
  env.set_condition("train");
  env.reset(11);
  for (int i = 0; i < 10; ++i) env.step(*env.reference_action());
  const std::unique_ptr<rl::Env> unchanged = env.clone();
  env.set_condition("monsoon");
  EXPECT_EQ(env.condition(), "monsoon");
  for (int i = 0; i < 20; ++i) {
    EXPECT_EQ(env.step(*env.reference_action()).obs, unchanged->step(*unchanged->reference_action()).obs);
    EXPECT_EQ(env.state_hash(), unchanged->state_hash());
  }
  DrivingEnv monsoon("monsoon");
  EXPECT_EQ(env.reset(12), monsoon.reset(12));
  EXPECT_EQ(env.scm_values(), monsoon.scm_values());
  EXPECT_EQ(env.condition(), "monsoon");
}

TEST(DrivingEnv, RainIntensityOptionFixesEveryEpisodesRain) {
  // The strength axis of reproduce.sh figure3: the option replaces the condition's draw, in the
  // episodes and in the ground-truth SCM; without it the condition draws (train: U(0, 0.3)).
  std::unique_ptr<rl::Env> env = rl::make_env("driving", {{"rain_intensity", 0.85}});
  auto* driving = dynamic_cast<DrivingEnv*>(env.get());
  ASSERT_NE(driving, nullptr);
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    env->reset(seed);
    EXPECT_DOUBLE_EQ(driving->sim().context().rain, 0.85) << seed;
  }
  EXPECT_NE(env->ground_truth_scm()->dump().find("0.85"), std::string::npos);
  DrivingEnv plain;
  plain.reset(1);
  EXPECT_LE(plain.sim().context().rain, 0.3);
  EXPECT_THROW(rl::make_env("driving", {{"rain_intensity", 1.5}}), InputError);
  EXPECT_THROW(rl::make_env("driving", {{"rain_intensity", "heavy"}}), InputError);
}

TEST(DrivingEnv, ACollisionIsChargedThePenaltyOnItsStep) {
  // Full throttle straight ahead on a seed whose run hits something.
  Eigen::VectorXd full_throttle(2);
  full_throttle << 0.0, 1.0;
  envs::testing::expect_collision_charged("driving", 3, full_throttle);
  EXPECT_DOUBLE_EQ(DrivingEnv().sim().world().collision_penalty, 10.0) << "the documented default";
  EXPECT_THROW(rl::make_env("driving", {{"collision_penalty", -1.0}}), InputError);
  EXPECT_THROW(rl::make_env("driving", {{"collision_penalty", "high"}}), InputError);
}

TEST(DrivingEnv, SameSeedSameTrajectoryDifferentSeedsDiffer) {
  EXPECT_EQ(trajectory_hash(11), trajectory_hash(11));
  EXPECT_NE(trajectory_hash(11), trajectory_hash(12));
  EXPECT_NE(trajectory_hash(11, "train"), trajectory_hash(11, "monsoon"));
}

TEST(DrivingEnv, CloneContinuesIdentically) {
  DrivingEnv env("monsoon");
  env.reset(21);
  for (int i = 0; i < 30; ++i) env.step(*env.reference_action());
  std::unique_ptr<rl::Env> copy = env.clone();
  EXPECT_EQ(copy->state_hash(), env.state_hash());
  for (int i = 0; i < 50; ++i) {
    const rl::Step a = env.step(*env.reference_action());
    const rl::Step b = copy->step(*copy->reference_action());
    ASSERT_EQ(a.obs, b.obs) << "step " << i;
    ASSERT_EQ(a.reward, b.reward);
    if (a.terminated || a.truncated) break;
  }
  EXPECT_EQ(copy->state_hash(), env.state_hash());
}

TEST(DrivingEnv, ObserveOfCurrentValuesReproducesTheObservation) {
  DrivingEnv env("sensor_dropout");
  Eigen::VectorXd obs = env.reset(31);
  auto policy = testing::random_policy(5);
  for (int i = 0; i < 40; ++i) {
    ASSERT_EQ(env.observe(env.scm_values()), obs) << "step " << i;
    const rl::Step step = env.step(policy(env));
    obs = step.obs;
    if (step.terminated || step.truncated) break;
  }
  EXPECT_THROW(env.observe(Eigen::VectorXd::Zero(3)), std::invalid_argument);
}

TEST(DrivingEnv, MovingThePedestrianRecastsTheRaysThatHitIt) {
  DrivingEnv env("clear");
  env.reset(41);
  Eigen::VectorXd values = env.scm_values();
  const Eigen::VectorXd before = env.observe(values);
  // Put the tracked pedestrian 8 m straight ahead, then 4 m ahead and 4 m to the left.
  values(index(Var::ped_present)) = 1.0;
  values(index(Var::ped_rel_x)) = 8.0;
  values(index(Var::ped_rel_y)) = 0.0;
  const Eigen::VectorXd ahead = env.observe(values);
  EXPECT_NEAR(ahead(0), 8.0 - env.sim().world().pedestrian_radius, 0.1) << "ray 0 hits the pedestrian";
  values(index(Var::ped_rel_x)) = 4.0;
  values(index(Var::ped_rel_y)) = 4.0;
  const Eigen::VectorXd left = env.observe(values);
  EXPECT_NEAR(left(4), std::hypot(4.0, 4.0) - env.sim().world().pedestrian_radius, 0.1) << "the 45 deg ray";
  EXPECT_GT(left(0), ahead(0) + 5.0) << "ray 0 no longer hits it";
  // Rays that never pointed at it are unchanged.
  EXPECT_EQ(left(16), before(16));
  EXPECT_EQ(ahead(16), before(16));
}

TEST(DrivingEnv, FogReappliesDropoutWithTheSameDraws) {
  DrivingEnv env("clear");
  env.reset(51);
  Eigen::VectorXd values = env.scm_values();
  const Eigen::VectorXd clear = env.observe(values);
  values(index(Var::lidar_dropout)) = 0.6;
  values(index(Var::visibility_range)) = 20.0;
  const Eigen::VectorXd foggy = env.observe(values);
  const Eigen::VectorXd foggy_again = env.observe(values);
  EXPECT_EQ(foggy, foggy_again) << "observe is a pure function of the values";
  int dropped = 0;
  for (int k = 0; k < 32; ++k) {
    const double draw = env.sim().noise().ray_dropout[static_cast<std::size_t>(k)];
    if (draw < 0.6) {
      EXPECT_EQ(foggy(k), env.sim().world().lidar_max_range);
      ++dropped;
    } else {
      EXPECT_LE(foggy(k), 20.0 + 1.0);
    }
    if (draw < 0.02) {
      EXPECT_EQ(clear(k), foggy(k)) << "dropped in both";
    }
  }
  EXPECT_GT(dropped, 8);
  EXPECT_LT(dropped, 28);
}

TEST(DrivingEnv, MovingTheEgoRecastsAgainstTheWorld) {
  DrivingEnv env("clear");
  env.reset(61);
  Eigen::VectorXd values = env.scm_values();
  const Eigen::VectorXd centre = env.observe(values);
  values(index(Var::lane_offset)) = -1.0;  // 1 m towards the parked cars
  const Eigen::VectorXd right = env.observe(values);
  // The ray straight right (ray 24) gets shorter by about 1 m.
  EXPECT_NEAR(centre(24) - right(24), 1.0, 0.3);
}

}  // namespace
}  // namespace cpo::envs::driving
