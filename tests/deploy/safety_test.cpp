#include "deploy/safety.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "core/error.hpp"

namespace cpo::deploy {
namespace {

namespace nav = envs::navigation;

/// Fresh readings at `now` with every beam free (no return).
Readings fresh(double now) {
  Readings r;
  r.scan_stamp_s = now;
  r.scan_data_stamp_s = now;
  r.odometry_stamp_s = now;
  r.scan_count = r.odometry_count = 1;
  return r;
}

bool has(const SafeCommand& c, OverrideReason reason) {
  for (const Override& o : c.overrides)
    if (o.reason == reason) return true;
  return false;
}

TEST(Safety, OptionsFollowTheRobotModel) {
  const SafetyOptions burger = safety_options(nav::burger());
  EXPECT_DOUBLE_EQ(burger.max_linear, 0.22);
  EXPECT_DOUBLE_EQ(burger.max_angular, 2.84);
  EXPECT_DOUBLE_EQ(burger.max_angular_accel, 2.0 * 0.5 / 0.160);
  EXPECT_NEAR(burger.front_edge_from_lidar, 0.069, 1e-12);
  EXPECT_NEAR(burger.rear_edge_from_lidar, 0.069, 1e-12);
  const SafetyOptions waffle = safety_options(nav::waffle_pi(), 0.1, 1.0);
  EXPECT_DOUBLE_EQ(waffle.max_linear, 0.1);
  EXPECT_DOUBLE_EQ(waffle.max_angular, 1.0);
  EXPECT_THROW(safety_options(nav::burger(), 0.3), InputError);  // above the model's 0.22 m/s
  EXPECT_THROW(safety_options(nav::burger(), 0.0, 3.0), InputError);
  EXPECT_THROW(safety_options(nav::burger(), NAN), InputError);
}

TEST(Safety, ClampsVelocityToTheLimits) {
  SafetyLayer layer(safety_options(nav::burger(), 0.15));
  // A long interval, so the acceleration limit is not what binds.
  const SafeCommand c = layer.apply(fresh(0.0), 0.3, -5.0, 0.0, 10.0);
  EXPECT_DOUBLE_EQ(c.linear, 0.15);
  EXPECT_DOUBLE_EQ(c.angular, -2.84);
  EXPECT_TRUE(has(c, OverrideReason::linear_limit));
  EXPECT_TRUE(has(c, OverrideReason::angular_limit));
  const SafeCommand nan = layer.apply(fresh(0.0), NAN, INFINITY, 0.0, 10.0);
  EXPECT_DOUBLE_EQ(nan.linear, 0.0);
  EXPECT_DOUBLE_EQ(nan.angular, 0.0);
}

TEST(Safety, LimitsAccelerationFromTheLastCommand) {
  SafetyLayer layer(safety_options(nav::burger()));
  SafeCommand c = layer.apply(fresh(0.0), 0.22, 2.0, 0.0, 0.1);
  EXPECT_NEAR(c.linear, 0.05, 1e-12);  // 0.5 m/s^2 x 0.1 s
  EXPECT_NEAR(c.angular, 0.625, 1e-12);
  EXPECT_TRUE(has(c, OverrideReason::linear_acceleration));
  EXPECT_TRUE(has(c, OverrideReason::angular_acceleration));
  c = layer.apply(fresh(0.1), 0.22, 2.0, 0.1, 0.1);
  EXPECT_NEAR(c.linear, 0.10, 1e-12);
  // Reversing is limited too, but slowing towards rest is not.
  c = layer.apply(fresh(0.2), 0.0, 0.0, 0.2, 0.1);
  EXPECT_DOUBLE_EQ(c.linear, 0.0);
  EXPECT_TRUE(c.overrides.empty());
  c = layer.apply(fresh(0.3), -0.2, 0.0, 0.3, 0.1);
  EXPECT_NEAR(c.linear, -0.05, 1e-12);
}

TEST(Safety, WatchdogZeroesOnTheFirstCyclePastTheDeadline) {
  SafetyLayer layer(safety_options(nav::burger()));
  Readings r = fresh(1.0);
  ASSERT_DOUBLE_EQ(layer.options().watchdog_s, 0.15);
  // A fake clock stepping 10 ms: fresh until 1.15 s (exclusive), stopped from there on.
  for (int ms = 1000; ms <= 1300; ms += 10) {
    const double now = ms / 1000.0;
    const SafeCommand c = layer.apply(r, 0.1, 0.0, now, 10.0);
    if (ms < 1150) {
      EXPECT_FALSE(c.stale) << ms;
      EXPECT_GT(c.linear, 0.0) << ms;
    } else {
      EXPECT_TRUE(c.stale) << ms;
      EXPECT_TRUE(has(c, OverrideReason::watchdog_scan)) << ms;
      EXPECT_EQ(c.linear, 0.0) << ms;
      EXPECT_EQ(c.angular, 0.0) << ms;
    }
  }
  EXPECT_DOUBLE_EQ(layer.watchdog_deadline(r, 1.0), 1.15);
  // A live scanner between turns (a turn completes every 200 ms, its packets every 3.3 ms) is
  // fresh; one whose packets stopped is not, whatever the age of its last turn.
  r = fresh(3.0);
  r.scan_stamp_s = 2.81;  // the last turn 190 ms ago, packets of the next one arriving
  EXPECT_FALSE(layer.apply(r, 0.1, 0.0, 3.0, 0.1).stale);
  EXPECT_FALSE(layer.watchdog_fires(r, 3.0));
  r.scan_data_stamp_s = 2.84;  // silent for 160 ms
  const SafeCommand silent = layer.apply(r, 0.1, 0.0, 3.0, 0.1);
  EXPECT_TRUE(silent.stale);
  ASSERT_FALSE(silent.overrides.empty());
  EXPECT_NE(silent.overrides.front().detail.find("scanner silent"), std::string::npos);
  // Alive but delivering no complete turn (every turn missing a packet) for 450 ms: stale too.
  r = fresh(4.0);
  r.scan_stamp_s = 3.55;
  EXPECT_TRUE(layer.watchdog_fires(r, 4.0));
  EXPECT_NE(layer.apply(r, 0.1, 0.0, 4.0, 0.1).overrides.front().detail.find("no complete turn"), std::string::npos);
  EXPECT_DOUBLE_EQ(layer.watchdog_deadline(r, 4.0), 4.0);
  // Odometry alone going stale stops it as well; never-received data is stale.
  r = fresh(2.0);
  r.odometry_stamp_s = 1.7;
  EXPECT_TRUE(has(layer.apply(r, 0.1, 0.0, 2.0, 0.1), OverrideReason::watchdog_odometry));
  EXPECT_TRUE(layer.apply(Readings{}, 0.1, 0.0, 0.0, 0.1).stale);
}

TEST(Safety, ObstacleInTheDirectionOfMotionStopsTheLinearPart) {
  SafetyLayer layer(safety_options(nav::burger()));
  Readings r = fresh(0.0);
  r.scan.range_mm[10] = 150;  // 0.150 m at 10 degrees: 0.081 m from the front edge (< 0.10)
  SafeCommand c = layer.apply(r, 0.1, 0.5, 0.0, 10.0);
  EXPECT_TRUE(has(c, OverrideReason::obstacle_front));
  EXPECT_EQ(c.linear, 0.0);
  EXPECT_DOUBLE_EQ(c.angular, 0.5);  // turning away stays allowed
  // Backing away from it is fine; an obstacle behind stops backing up.
  c = layer.apply(r, -0.1, 0.0, 0.0, 10.0);
  EXPECT_FALSE(has(c, OverrideReason::obstacle_front));
  EXPECT_DOUBLE_EQ(c.linear, -0.1);
  r.scan.range_mm[185] = 140;
  c = layer.apply(r, -0.1, 0.0, 0.0, 10.0);
  EXPECT_TRUE(has(c, OverrideReason::obstacle_rear));
  EXPECT_EQ(c.linear, 0.0);
  // Outside the 30-degree cone, or farther than the gap, nothing happens.
  Readings side = fresh(0.0);
  side.scan.range_mm[45] = 150;
  side.scan.range_mm[0] = 200;  // 0.131 m from the edge
  EXPECT_TRUE(layer.apply(side, 0.1, 0.0, 0.0, 10.0).overrides.empty());
  EXPECT_DOUBLE_EQ(nearest_in_cone(side.scan, 0.0, std::numbers::pi / 6, 0.12, 3.5), 0.2);
  EXPECT_DOUBLE_EQ(nearest_in_cone(side.scan, 0.0, std::numbers::pi / 4, 0.12, 3.5), 0.15);
}

TEST(Safety, EstopZeroesEverything) {
  SafetyLayer layer(safety_options(nav::burger()));
  Readings r = fresh(0.0);
  r.estop = true;
  const SafeCommand c = layer.apply(r, 0.2, 1.0, 0.0, 10.0);
  EXPECT_TRUE(c.estop);
  EXPECT_TRUE(has(c, OverrideReason::estop));
  EXPECT_EQ(c.linear, 0.0);
  EXPECT_EQ(c.angular, 0.0);
}

TEST(Safety, ReasonsHaveNames) {
  for (int r = 0; r < kOverrideReasonCount; ++r)
    EXPECT_STRNE(override_reason_name(static_cast<OverrideReason>(r)), "unknown");
}

}  // namespace
}  // namespace cpo::deploy
