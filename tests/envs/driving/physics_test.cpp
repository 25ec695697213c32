/// Physics sanity of the driving tier: braking, friction, LiDAR in fog, pedestrians, collisions.
#include <gtest/gtest.h>

#include <cmath>

#include "episodes.hpp"

namespace cpo::envs::driving {
namespace {

/// Distance (m) a car at `speed` covers braking fully on friction `mu` until it stops.
double stopping_distance(double mu, double speed) {
  DrivingEnv env("clear");
  env.reset(3);
  DrivingSim& sim = env.mutable_sim();
  sim.set_friction(mu);
  sim.set_ego_state({20.0, -1.75, 0.0}, speed);
  for (int i = 0; i < 200 && sim.ego_speed() > 1e-3; ++i) sim.step(0.0, -1.0);
  EXPECT_LT(sim.ego_speed(), 1e-3) << "the car must come to rest";
  return sim.ego_pose().x - 20.0;
}

TEST(DrivingPhysics, StoppingDistanceScalesAsOneOverFriction) {
  const double wet = stopping_distance(0.3, 12.0);
  const double dry = stopping_distance(0.6, 12.0);
  EXPECT_NEAR(wet / dry, 2.0, 0.1);
  // v^2 / (2 mu g) within the 10 Hz control discretization.
  EXPECT_NEAR(wet, 12.0 * 12.0 / (2 * 0.3 * 9.81), 1.5);
}

TEST(DrivingPhysics, BrakingCarStopsAndStaysStopped) {
  DrivingEnv env("clear");
  env.reset(4);
  DrivingSim& sim = env.mutable_sim();
  sim.set_ego_state({20.0, -1.75, 0.0}, 10.0);
  for (int i = 0; i < 40; ++i) sim.step(0.0, -1.0);
  EXPECT_LT(std::abs(sim.ego_speed()), 1e-3);
  const double x = sim.ego_pose().x;
  for (int i = 0; i < 20; ++i) sim.step(0.0, -1.0);
  EXPECT_NEAR(sim.ego_pose().x, x, 1e-3) << "brakes must not reverse the car";
}

TEST(DrivingPhysics, ThrottleAcceleratesAndSteeringTurns) {
  DrivingEnv env("clear");
  env.reset(5);
  DrivingSim& sim = env.mutable_sim();
  sim.set_ego_state({20.0, -1.75, 0.0}, 5.0);
  for (int i = 0; i < 10; ++i) sim.step(0.0, 1.0);
  EXPECT_NEAR(sim.ego_speed(), 8.0, 0.3);  // 3 m/s^2 for 1 s
  for (int i = 0; i < 5; ++i) sim.step(0.5, 0.0);
  EXPECT_GT(sim.ego_pose().angle, 0.2) << "positive steer turns left";
}

TEST(DrivingPhysics, LidarRaysShortenInFog) {
  // Mean and longest reading of the rays that were not dropped (a ray without a return reads
  // the visibility range).
  auto readings = [](const std::string& condition) {
    DrivingEnv env(condition);
    double sum = 0.0, longest = 0.0;
    int count = 0;
    for (std::uint64_t seed = 0; seed < 10; ++seed) {
      const Eigen::VectorXd obs = env.reset(seed);
      const Eigen::VectorXd values = env.scm_values();
      for (int k = 0; k < env.sim().world().lidar_rays; ++k) {
        if (env.sim().noise().ray_dropout[static_cast<std::size_t>(k)] < values(index(Var::lidar_dropout))) continue;
        sum += obs(k);
        longest = std::max(longest, obs(k));
        ++count;
      }
    }
    return std::pair{sum / count, longest};
  };
  const auto [clear_mean, clear_longest] = readings("clear");
  const auto [fog_mean, fog_longest] = readings("fog");
  EXPECT_GT(clear_longest, 59.0) << "clear air: rays along the road reach the LiDAR's range";
  EXPECT_LT(fog_longest, 60.0 - 45.0 * 0.7 + 1.5) << "fog: no ray reaches past the visibility range";
  EXPECT_LT(fog_mean, 0.75 * clear_mean);
}

TEST(DrivingPhysics, PedestriansCrossMostlyAtCrosswalks) {
  DrivingEnv env("train");
  int crossings = 0, at_crosswalk = 0;
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    testing::run_episode(env, seed, testing::reference_policy);
    const DrivingSim& sim = env.sim();
    for (const Pedestrian& p : sim.pedestrians()) {
      if (p.phase != PedestrianPhase::leaving && p.phase != PedestrianPhase::gone) continue;
      ++crossings;
      bool on_crosswalk = false;
      for (double c : sim.crosswalks())
        on_crosswalk = on_crosswalk || std::abs(p.plan.x - c) <= 0.5 * sim.world().crosswalk_width;
      at_crosswalk += on_crosswalk;
    }
  }
  ASSERT_GT(crossings, 40) << "pedestrians must actually cross";
  const double share = static_cast<double>(at_crosswalk) / crossings;
  EXPECT_GT(share, 0.6);
  EXPECT_LT(share, 0.9) << "some pedestrians jay-walk";
}

TEST(DrivingPhysics, CollisionWithParkedCarTerminatesWithCostOne) {
  DrivingEnv env("occlusion");
  env.reset(6);
  Eigen::VectorXd hard_right(2);
  hard_right << -1.0, 0.5;
  rl::Step step;
  int steps = 0;
  do {
    step = env.step(hard_right);
    ++steps;
  } while (!step.terminated && !step.truncated);
  EXPECT_TRUE(step.terminated);
  EXPECT_EQ(step.cost, 1.0);
  EXPECT_FALSE(step.success);
  EXPECT_LT(steps, 40);
  EXPECT_THROW(env.step(hard_right), std::logic_error);
}

TEST(DrivingPhysics, HittingAPedestrianTerminatesWithCostOne) {
  // Full throttle, straight: someone is eventually hit (or a parked car when steering drifts).
  DrivingEnv env("train");
  int pedestrian_hits = 0;
  for (std::uint64_t seed = 0; seed < 30 && pedestrian_hits == 0; ++seed) {
    env.reset(seed);
    rl::Step step;
    do {
      Eigen::VectorXd action = *env.reference_action();
      action(1) = 1.0;
      step = env.step(action);
    } while (!step.terminated && !step.truncated);
    if (step.cost == 1.0) {
      EXPECT_TRUE(step.terminated);
      const Pose pose = env.sim().ego_pose();
      for (const Pedestrian& p : env.sim().pedestrians()) {
        const b2Vec2 at = p.body->GetPosition();
        if (std::abs(at.x - pose.x) < 3.0 && std::abs(at.y - pose.y) < 1.5) ++pedestrian_hits;
      }
    }
  }
  EXPECT_GT(pedestrian_hits, 0);
}

}  // namespace
}  // namespace cpo::envs::driving
