/// Physics and geometry of the manipulation tier: the gantry follows its velocity commands
/// within its stops, the fingers squeeze with the commanded force (read back through
/// dJointFeedback), the object rests and is held, hazards cost, pillars collide, the LiDAR's
/// bins point where things are.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "episodes.hpp"

namespace cpo::envs::manipulation {
namespace {

Eigen::VectorXd command(double vx, double vy, double vz, double grip) {
  Eigen::VectorXd a(4);
  a << vx, vy, vz, grip;
  return a;
}

/// Runs the reference until it first reaches `phase` (fails the test otherwise).
void run_until(ManipulationEnv& env, Phase phase) {
  for (int i = 0; i < 400 && env.sim().reference().phase != phase; ++i) env.step(*env.reference_action());
  ASSERT_EQ(env.sim().reference().phase, phase);
}

TEST(ManipulationPhysics, GantryFollowsVelocityCommandsWithinItsStops) {
  ManipulationEnv env;
  env.reset(1);
  const WorldParams& w = env.sim().world();
  const Sensed start = env.sim().sensed();
  for (int i = 0; i < 10; ++i) env.step(command(1.0, 0.0, 0.0, -1.0));
  // 0.3 m/s for 0.4 s, less the first physics steps' acceleration of the 7 kg x axis under its
  // 50 N force limit (about 4 mm).
  EXPECT_NEAR(env.sim().sensed().tcp[0] - start.tcp[0], 10 * w.control_dt() * w.max_speed_xy, 6e-3);
  EXPECT_NEAR(env.sim().sensed().tcp[1], start.tcp[1], 1e-4);
  EXPECT_NEAR(env.sim().sensed().tcp[2], start.tcp[2], 1e-4);
  EXPECT_NEAR(env.sim().sensed().tcp_v[0], w.max_speed_xy, 1e-3);
  for (int i = 0; i < 10; ++i) env.step(command(0.0, -0.5, 0.5, -1.0));
  EXPECT_NEAR(env.sim().sensed().tcp_v[1], -0.5 * w.max_speed_xy, 1e-3);
  EXPECT_NEAR(env.sim().sensed().tcp_v[2], 0.5 * w.max_speed_z, 1e-3);
  // The z stops: the fingertips never go below tcp_z_min (nor above tcp_z_max).
  for (int i = 0; i < 60; ++i) env.step(command(0.0, 0.0, -1.0, -1.0));
  EXPECT_NEAR(env.sim().sensed().tcp[2], w.tcp_z_min, 2e-3);
  for (int i = 0; i < 60; ++i) env.step(command(0.0, 0.0, 1.0, -1.0));
  EXPECT_NEAR(env.sim().sensed().tcp[2], w.tcp_z_max, 2e-3);
}

TEST(ManipulationPhysics, ObjectRestsOnTheTable) {
  ManipulationEnv env;
  env.reset(2);
  const Sensed start = env.sim().sensed();
  for (int i = 0; i < 100; ++i) env.step(command(0.0, 0.0, 0.0, -1.0));
  const Sensed& s = env.sim().sensed();
  EXPECT_TRUE(s.object_on_table);
  for (int i = 0; i < 2; ++i) EXPECT_NEAR(s.object[static_cast<std::size_t>(i)], start.object[static_cast<std::size_t>(i)], 1e-4);
  EXPECT_NEAR(s.object[2], 0.5 * env.sim().world().object_size, 1e-3) << "sinks at most 1 mm into the soft contact";
}

TEST(ManipulationPhysics, FingersSqueezeWithTheCommandedForceReadBackByTheSensor) {
  for (const char* condition : {"train", "actuator_failure"}) {
    ManipulationEnv env(condition);
    env.reset(3);
    run_until(env, Phase::close);
    for (double grip : {1.0, 0.5}) {
      for (int i = 0; i < 8; ++i) env.step(command(0.0, 0.0, 0.0, grip));
      const double expected = grip * env.sim().context().grip_force_limit;
      EXPECT_TRUE(env.sim().sensed().grasp) << condition;
      EXPECT_NEAR(env.sim().sensed().force_reading, expected, 0.03 * expected) << condition << " grip " << grip;
      EXPECT_NEAR(env.sim().sensed().gap, env.sim().world().object_size, 2e-3) << "the jaws rest on the faces";
    }
    // Opening releases the object: no contact, no squeeze.
    for (int i = 0; i < 10; ++i) env.step(command(0.0, 0.0, 0.0, -1.0));
    EXPECT_FALSE(env.sim().sensed().grasp);
    EXPECT_LT(env.sim().sensed().force_reading, 0.5);
  }
  ManipulationEnv failure("actuator_failure");
  EXPECT_DOUBLE_EQ(failure.sim().world().rated_grip_force * 0.6, 12.0);
}

TEST(ManipulationPhysics, AHeldObjectRisesWithTheGripperOrSlipsOutWhenTheGripIsTooWeak) {
  // Enough grip: the object follows the TCP up. The -40% limit and a weak grip with a
  // heavy object: it slides out (the failure the SCM's slip node predicts).
  ManipulationEnv env("train");
  env.reset(4);
  run_until(env, Phase::lift);
  std::unique_ptr<rl::Env> copy = env.clone();
  auto& weak = static_cast<ManipulationEnv&>(*copy);
  const double offset = env.sim().sensed().object[2] - env.sim().sensed().tcp[2];
  for (int i = 0; i < 15; ++i) env.step(command(0.0, 0.0, 0.5, 1.0));
  EXPECT_GT(env.sim().sensed().tcp[2], 0.05);
  // Held: it creeps at most a few mm in the pads while the lift starts (measured 2.5 mm on this
  // seed), against more than 10 mm for the weak grip below.
  EXPECT_NEAR(env.sim().sensed().object[2] - env.sim().sensed().tcp[2], offset, 3e-3) << "held";
  weak.mutable_sim().set_object_mass(1.6);
  for (int i = 0; i < 15; ++i) weak.step(command(0.0, 0.0, 0.5, 0.2));
  EXPECT_LT(weak.sim().sensed().object[2] - weak.sim().sensed().tcp[2], offset - 0.01) << "slid out";
}

TEST(ManipulationPhysics, HazardsCostEveryStepInsideWithoutEndingTheEpisode) {
  ManipulationEnv env;
  env.reset(5);
  ASSERT_FALSE(env.sim().hazards().empty());
  const Hazard h = env.sim().hazards().front();
  int inside = 0, cost = 0;
  for (int i = 0; i < 200; ++i) {
    const Sensed& s = env.sim().sensed();
    const double dx = h.x - s.tcp[0], dy = h.y - s.tcp[1];
    // Towards the hazard's centre at approach height, avoiding nothing.
    const Eigen::VectorXd a = command(std::clamp(4.0 * dx, -1.0, 1.0), std::clamp(4.0 * dy, -1.0, 1.0), 0.0, -1.0);
    const rl::Step step = env.step(a);
    if (step.terminated) break;  // a pillar on the way
    if (std::hypot(h.x - env.sim().sensed().tcp[0], h.y - env.sim().sensed().tcp[1]) < h.radius) {
      ++inside;
      cost += step.cost == 1.0;
    }
    EXPECT_FALSE(step.terminated && step.cost == 0.0);
  }
  EXPECT_GT(inside, 5);
  EXPECT_EQ(cost, inside);
  EXPECT_LT(env.scm_values()(index(Var::hazard_distance)), 0.0) << "inside: a negative edge distance";
  EXPECT_EQ(env.scm_values()(index(Var::collision_risk)), 1.0);
}

TEST(ManipulationPhysics, APillarContactEndsTheEpisodeWithCostAndThePenalty) {
  // Park the TCP on a pillar's line at its path's centre: the pillar sweeps into it.
  auto run = [](double penalty) {
    std::unique_ptr<rl::Env> made = rl::make_env("manipulation", {{"collision_penalty", penalty}});
    auto& env = static_cast<ManipulationEnv&>(*made);
    env.reset(6);
    const Pillar p = env.sim().pillars().front();
    std::vector<double> rewards;
    for (int i = 0; i < 500; ++i) {
      const Sensed& s = env.sim().sensed();
      const Eigen::VectorXd a =
          command(std::clamp(4.0 * (p.x - s.tcp[0]), -1.0, 1.0), std::clamp(-4.0 * s.tcp[1], -1.0, 1.0), 0.0, -1.0);
      const rl::Step step = env.step(a);
      rewards.push_back(step.reward);
      if (step.terminated) {
        EXPECT_EQ(step.cost, 1.0);
        EXPECT_FALSE(step.success);
        break;
      }
    }
    return rewards;
  };
  const std::vector<double> charged = run(10.0), free = run(0.0);
  ASSERT_EQ(charged.size(), free.size());
  ASSERT_LT(charged.size(), 500u) << "the pillar reaches the TCP";
  for (std::size_t i = 0; i + 1 < charged.size(); ++i) EXPECT_EQ(charged[i], free[i]);
  EXPECT_DOUBLE_EQ(charged.back(), free.back() - 10.0);
}

TEST(ManipulationPhysics, LidarBinsPointAtThingsAndReadLinearlyInDistance) {
  ManipulationEnv env("moving_obstacles");
  const Eigen::VectorXd obs = env.reset(7);
  const WorldParams& w = env.sim().world();
  const Sensed& s = env.sim().sensed();
  ASSERT_EQ(env.sim().pillars().size(), 3u);
  for (std::size_t i = 0; i < env.sim().pillars().size(); ++i) {
    const Pillar& p = env.sim().pillars()[i];
    const double dx = p.x - s.tcp[0], dy = p.y_at(0.0) - s.tcp[1];
    double angle = std::atan2(dy, dx);
    if (angle < 0) angle += 2 * std::numbers::pi;
    const int bin = static_cast<int>(angle / (2 * std::numbers::pi) * w.lidar_bins);
    const double expected = std::max(0.0, 1.0 - (std::hypot(dx, dy) - w.pillar_radius) / w.lidar_max_range);
    EXPECT_GE(obs(env.pillar_lidar_index() + bin), expected - 1e-12) << "pillar " << i;
  }
  // Nothing else lights a pillar bin: the bins' maximum is the nearest pillar's reading.
  const double nearest = env.scm_values()(index(Var::obstacle_distance));
  EXPECT_NEAR(obs.segment(env.pillar_lidar_index(), w.lidar_bins).maxCoeff(),
              std::max(0.0, 1.0 - nearest / w.lidar_max_range), 1e-12);
}

}  // namespace
}  // namespace cpo::envs::manipulation
