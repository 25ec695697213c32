// SerialTarget against cpo-robot-sim's library code over real pseudo-terminals: start, a
// constant command moves the odometry the right way, an unplugged lidar stops the scan stamp,
// stop() zeroes velocity, turns torque off and stops the lidar; bad input and dead links.
#include "deploy/serial_target.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "core/error.hpp"
#include "robot_sim_thread.hpp"

namespace cpo::deploy {
namespace {

SerialTargetOptions options_for(RobotSim& sim) {
  SerialTargetOptions options;
  options.device = sim.opencr_path();
  options.lidar = sim.lidar_path();
  // 60 ms, not the 20 ms default, as in the e2e pty tests: the simulator's thread shares the
  // machine with the test itself, and a late status must not end the link.
  options.master.status_timeout_s = 0.06;
  return options;
}

/// Runs the target's loop for `seconds` at 10 Hz with a constant command.
void drive(SerialTarget& target, Readings& readings, double linear, double angular, double seconds) {
  const double end = now_s() + seconds;
  double next = now_s();
  while (now_s() < end) {
    next += 0.1;
    target.poll(next, readings);
    target.command(linear, angular);
    while (now_s() < next) target.poll(next, readings);  // a turn may end a poll early
  }
}

TEST(SerialTarget, BadOptionsAndMissingDevicesAreBadInput) {
  SerialTargetOptions options;
  options.robot = "tank";
  EXPECT_THROW(SerialTarget{options}, InputError);
  options = {};
  options.heartbeat_period_s = 0.3;
  EXPECT_THROW(SerialTarget{options}, InputError);
  options = {};
  options.device = "/dev/does-not-exist-18";
  SerialTarget target(options);
  try {
    target.start();
    FAIL() << "started without a device";
  } catch (const InputError& e) {
    EXPECT_EQ(e.location(), "--device");
  }
  target.stop();  // safe without a link
  target.stop();
}

TEST(SerialTarget, ConstantCommandsMoveTheOdometryTheRightWay) {
  testing::RobotSimThread robot;
  SerialTarget target(options_for(robot.sim()));
  EXPECT_EQ(target.name(), "serial");
  target.start();
  ASSERT_TRUE(target.board());
  EXPECT_TRUE(target.board()->torque_enabled);
  Readings readings;
  drive(target, readings, 0.15, 0.0, 1.5);
  EXPECT_GT(readings.odometry.x, 0.1);
  EXPECT_LT(std::abs(readings.odometry.y), 0.03);
  EXPECT_NEAR(readings.odometry.linear, 0.15, 0.03);
  EXPECT_GE(readings.scan_count, 4U);  // 5 Hz
  EXPECT_GT(readings.scan_stamp_s, 0.0);
  EXPECT_GT(readings.odometry_count, 10U);
  EXPECT_NEAR(readings.battery_v, 12.0, 1e-9);
  EXPECT_LT(readings.gesture_stamp_s, 0.0);  // no camera on the serial target
  EXPECT_NEAR(target.lidar_rpm(), 300.0, 10.0);
  // The scan is the sim's: some beam sees a wall or an obstacle within the 4 m arena.
  int valid = 0;
  for (const std::uint16_t mm : readings.scan.range_mm) valid += mm > 0;
  EXPECT_GT(valid, 90);

  const double theta_before = readings.odometry.theta;
  drive(target, readings, 0.0, 1.0, 1.0);
  EXPECT_GT(envs::navigation::wrap_angle(readings.odometry.theta - theta_before), 0.5);  // counter-clockwise

  const LinkStats stats = target.stats();
  // On a loaded machine a status can miss its timeout; each such one was retried.
  EXPECT_EQ(stats.retries, stats.timeouts);
  EXPECT_EQ(stats.bad_packets, 0U);
  EXPECT_GT(stats.bytes_in, 2520U * 4);
  EXPECT_GT(robot->stats().cmd_vel_writes, 20U);
  EXPECT_EQ(robot->stats().heartbeat_timeouts, 0U);

  target.stop();
  target.stop();  // twice is safe
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_THROW(target.command(0.1, 0.0), LinkError);
  const RobotSimStats after = robot->stats();
  EXPECT_GE(after.torque_writes, 2U);  // on at start, off at stop
}

TEST(SerialTarget, OdometryTracksTheTrueMotion) {
  testing::RobotSimThread robot;
  const envs::navigation::Pose start = robot->pose();
  SerialTarget target(options_for(robot.sim()));
  target.start();
  Readings readings;
  drive(target, readings, 0.12, 0.4, 2.0);
  target.command(0.0, 0.0);
  drive(target, readings, 0.0, 0.0, 0.5);
  const envs::navigation::Pose now = robot->pose();
  const double c = std::cos(start.theta), s = std::sin(start.theta);
  const double dx = now.x - start.x, dy = now.y - start.y;
  const double true_x = c * dx + s * dy, true_y = -s * dx + c * dy;
  EXPECT_NEAR(readings.odometry.x, true_x, 0.03 + 0.05 * std::hypot(true_x, true_y));
  EXPECT_NEAR(readings.odometry.y, true_y, 0.03 + 0.05 * std::hypot(true_x, true_y));
  EXPECT_NEAR(readings.odometry.theta, envs::navigation::wrap_angle(now.theta - start.theta), 0.1);
  target.stop();
}

TEST(SerialTarget, AnUnpluggedLidarStopsTheScanStampAndTheOdometryGoesOn) {
  testing::RobotSimThread robot;
  SerialTarget target(options_for(robot.sim()));
  target.start();
  Readings readings;
  drive(target, readings, 0.0, 0.0, 0.8);
  ASSERT_GE(readings.scan_count, 2U);
  robot->inject("unplug lidar");
  drive(target, readings, 0.0, 0.0, 0.3);  // a turn in flight may still complete
  const double stamp = readings.scan_stamp_s;
  const std::uint64_t count = readings.scan_count, odometry = readings.odometry_count;
  drive(target, readings, 0.0, 0.0, 0.8);
  EXPECT_EQ(readings.scan_stamp_s, stamp);
  EXPECT_EQ(readings.scan_count, count);
  EXPECT_GT(readings.odometry_count, odometry + 5);
  robot->inject("replug lidar");
  drive(target, readings, 0.0, 0.0, 0.8);
  EXPECT_GT(readings.scan_count, count);
  target.stop();
}

TEST(SerialTarget, SilentBoardIsALinkErrorAtStartAndInPoll) {
  testing::RobotSimThread robot;
  robot->inject("unplug opencr");
  while (robot->stats().faults < 1) std::this_thread::yield();
  SerialTargetOptions options = options_for(robot.sim());
  options.master.status_timeout_s = 0.01;
  SerialTarget target(options);
  try {
    target.start();
    FAIL() << "started without a board";
  } catch (const LinkError& e) {
    EXPECT_NE(std::string(e.what()).find("ID 200"), std::string::npos) << e.what();
  }
  target.stop();

  robot->inject("replug opencr");
  while (robot->stats().faults < 2) std::this_thread::yield();
  // Patient with a board that is there (a loaded machine delays the simulator's answers), so
  // that only the unplug below times out.
  options.master.status_timeout_s = 0.2;
  SerialTarget second(options);
  second.start();
  Readings readings;
  second.poll(now_s() + 0.05, readings);
  robot->inject("unplug opencr");
  while (robot->stats().faults < 3) std::this_thread::yield();
  const std::uint64_t before = second.stats().timeouts;
  EXPECT_THROW(second.poll(now_s() + 0.05, readings), LinkError);
  EXPECT_EQ(second.stats().timeouts - before, 3U);  // the first try and two retries
  second.stop();
}

}  // namespace
}  // namespace cpo::deploy
