/// The decision-time causal screen on the driving tier: what it reads (the observation only),
/// that it never raises the predicted risk, and that it brakes where the physics says it must.
#include <gtest/gtest.h>

#include <memory>

#include "core/error.hpp"
#include "envs/driving/driving_env.hpp"
#include "explain/attribution.hpp"
#include "explain/causal_screen.hpp"
#include "scm/simulate.hpp"

namespace cpo::envs::driving {
namespace {

explain::CausalScreen make_screen(const DrivingEnv& env, explain::ScreenOptions options = {}) {
  return explain::CausalScreen(explain::ground_truth_scm(env), env.spec(), std::move(options));
}

/// An observation with nothing on the rays, the ego at `speed` in its lane, and a detected
/// pedestrian at (rel_x, rel_y) walking at (vx, vy) in the ego frame, under `rain`.
Eigen::VectorXd crafted_observation(const DrivingEnv& env, double speed, double rel_x, double rel_y, double vx,
                                    double vy, double rain) {
  Eigen::VectorXd obs = Eigen::VectorXd::Constant(env.spec().observation_size(), 60.0);
  obs(env.obs_index(obs_ego_speed)) = speed;
  obs(env.obs_index(obs_lane_offset)) = 0.0;
  obs(env.obs_index(obs_heading_error)) = 0.0;
  obs(env.obs_index(obs_ped_rel_x)) = rel_x;
  obs(env.obs_index(obs_ped_rel_y)) = rel_y;
  obs(env.obs_index(obs_ped_vx)) = vx;
  obs(env.obs_index(obs_ped_vy)) = vy;
  obs(env.obs_index(obs_ped_detected)) = 1.0;
  obs(env.obs_index(obs_crosswalk_distance)) = 100.0;
  obs(env.obs_index(obs_crosswalk_status)) = 0.0;
  obs(env.obs_index(obs_visibility_reading)) = 50.0;
  obs(env.obs_index(obs_rain_reading)) = rain;
  return obs;
}

TEST(DrivingReadObservation, ReadsTheSensorsAndInvertsTheWeatherReadings) {
  DrivingEnv env("monsoon");
  const Eigen::VectorXd obs = env.reset(5);
  const std::map<std::string, double> read = env.read_observation(obs);
  const Eigen::VectorXd truth = env.scm_values();
  EXPECT_EQ(read.at("ego_speed"), truth[index(Var::ego_speed)]);
  EXPECT_EQ(read.at("lane_offset"), truth[index(Var::lane_offset)]);
  EXPECT_NEAR(read.at("rain_intensity"), truth[index(Var::rain_intensity)], 0.15) << "reading sd 0.03";
  EXPECT_NEAR(read.at("fog_density"), truth[index(Var::fog_density)], 0.12) << "visibility reading sd 1 m, 45 m per unit fog";
  EXPECT_EQ(read.count("road_friction"), 0u) << "friction is not read: the SCM completes it from the rain";
  EXPECT_EQ(read.count("district"), 0u) << "latent";
  // Only the observation: a never-reset env gives the same readings.
  EXPECT_EQ(DrivingEnv("train").read_observation(obs), read);
}

TEST(DrivingScreen, FrictionIsCompletedFromTheRainReadingByTheScm) {
  DrivingEnv env;
  const explain::CausalScreen screen = make_screen(env);
  const Eigen::VectorXd obs = crafted_observation(env, 10.0, 30.0, -1.75, 0.0, 0.0, 0.8);
  const Eigen::VectorXd context = screen.estimate_context(env.read_observation(obs));
  const scm::Scm model = explain::ground_truth_scm(env);
  // road_friction = 0.9 - 0.5 rain + U(-0.03, 0.03): its mean given the reading.
  EXPECT_NEAR(context(scm::variable_index(model, "road_friction")), 0.9 - 0.5 * 0.8, 1e-12);
}

TEST(DrivingScreen, BrakesForAPedestrianAheadOnAWetRoadAndNamesTheCause) {
  DrivingEnv env;
  const explain::CausalScreen screen = make_screen(env);
  Rng rng(1);
  Eigen::VectorXd full_throttle(2);
  full_throttle << 0.0, 1.0;
  // A pedestrian standing in the ego lane 14 m ahead, 10 m/s, heavy rain (μ ≈ 0.45).
  const Eigen::VectorXd obs = crafted_observation(env, 10.0, 14.0, 0.0, 0.0, 0.0, 0.9);
  const explain::ScreenDecision decision = screen.screen(env.read_observation(obs), full_throttle, rng);
  EXPECT_GT(decision.proposed_cost, 0.3);
  ASSERT_TRUE(decision.replaced);
  EXPECT_LT(decision.executed(1), 0.0) << "a braking candidate";
  EXPECT_EQ(decision.executed(0), 0.0) << "the steering is the policy's";
  EXPECT_LT(decision.executed_cost, decision.proposed_cost);
  EXPECT_NE(decision.note.find("action replaced: predicted collision_risk"), std::string::npos) << decision.note;
  EXPECT_NE(decision.note.find("road_friction 0.45"), std::string::npos) << decision.note;
  // Nobody ahead: the same throttle goes through untouched.
  Eigen::VectorXd empty = obs;
  empty(env.obs_index(obs_ped_detected)) = 0.0;
  const explain::ScreenDecision kept = screen.screen(env.read_observation(empty), full_throttle, rng);
  EXPECT_FALSE(kept.replaced);
  EXPECT_EQ(kept.executed, full_throttle);
  EXPECT_TRUE(kept.note.empty());
}

TEST(DrivingScreen, NeverRaisesThePredictedRiskAndKeepsActionsUnderTheThreshold) {
  DrivingEnv env;
  explain::ScreenOptions options;
  options.threshold = 0.2;
  const explain::CausalScreen screen = make_screen(env, options);
  Rng rng(3), actions(4);
  int replaced = 0, decisions = 0;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    Eigen::VectorXd obs = env.reset(seed);
    for (int t = 0; t < 400; ++t) {
      Eigen::VectorXd proposal(2);
      proposal << actions.uniform(-1.0, 1.0), actions.uniform(-0.2, 1.0);
      const explain::ScreenDecision d = screen.screen(env.read_observation(obs), proposal, rng);
      ++decisions;
      EXPECT_LE(d.executed_cost, d.proposed_cost + 1e-12);
      if (d.proposed_cost <= options.threshold) {
        EXPECT_FALSE(d.replaced);
        EXPECT_EQ(d.executed, d.proposed);
      }
      if (d.replaced) {
        ++replaced;
        EXPECT_GT(d.proposed_cost, options.threshold);
      }
      const rl::Step step = env.step(*env.reference_action());  // keep the episode going
      obs = step.obs;
      if (step.terminated || step.truncated) break;
    }
  }
  EXPECT_GT(replaced, 0) << "some random proposals near pedestrians are risky";
  EXPECT_LT(replaced, decisions);
}

TEST(DrivingScreen, UsesTheObservationOnlyNotTheSimulatorsState) {
  // The same observation in three different worlds: the live env mid-episode, a copy whose true
  // friction was changed behind the observation's back, and an env that was never reset.
  DrivingEnv live;
  Eigen::VectorXd obs = live.reset(9);
  for (int t = 0; t < 60; ++t) obs = live.step(*live.reference_action()).obs;
  std::unique_ptr<rl::Env> altered = live.clone();
  static_cast<DrivingEnv&>(*altered).mutable_sim().set_friction(0.1);
  const DrivingEnv fresh("monsoon");
  const explain::CausalScreen screen = make_screen(live);
  Eigen::VectorXd throttle(2);
  throttle << 0.1, 1.0;
  Rng a(1), b(1), c(1);
  const explain::ScreenDecision x = screen.screen(live.read_observation(obs), throttle, a);
  const explain::ScreenDecision y = screen.screen(altered->read_observation(obs), throttle, b);
  const explain::ScreenDecision z = screen.screen(fresh.read_observation(obs), throttle, c);
  EXPECT_EQ(x.executed, y.executed);
  EXPECT_EQ(x.executed, z.executed);
  EXPECT_EQ(x.proposed_cost, z.proposed_cost);
  EXPECT_EQ(x.causes, z.causes);
}

TEST(DrivingScreen, BadOptionsAreInputErrors) {
  DrivingEnv env;
  explain::ScreenOptions options;
  options.action = "throttle";
  EXPECT_THROW(make_screen(env, options), InputError);
  options = {};
  options.values.clear();
  EXPECT_THROW(make_screen(env, options), InputError);
}

}  // namespace
}  // namespace cpo::envs::driving
