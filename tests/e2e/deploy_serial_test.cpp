// cpo-deploy --target serial against cpo-robot-sim over two pseudo-terminals: hardware in the
// loop without hardware (issue 18). The shipped policy drives the simulated TurtleBot3 to its
// goal through the Protocol 2.0 link and the LDS-01 stream; an unplugged lidar puts a zero
// velocity on the wire within 200 ms of the last good sensor data, 20 times out of 20; garbage and
// truncated packets are resynchronized and counted; SIGTERM leaves the robot stopped with its
// torque off. Every figure is measured on the far side of the link (the simulator's wire log).
#include <signal.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "child_process.hpp"
#include "core/fs.hpp"
#include "core/json.hpp"
#include "run_binary.hpp"

namespace cpo::e2e {
namespace {

const std::string kRun = std::string(CPO_TEST_DATA_DIR) + "/deploy/navigation_ppo";

std::vector<json> wire_events(const std::filesystem::path& log) {
  std::vector<json> events;
  std::istringstream lines(read_file(log));
  for (std::string line; std::getline(lines, line);) events.push_back(json::parse(line));
  return events;
}

std::vector<std::string> deploy_args(const json& ports, std::vector<std::string> more) {
  std::vector<std::string> args{"--run", kRun, "--target", "serial", "--device", ports.at("opencr").get<std::string>(),
                                "--lidar", ports.at("lidar").get<std::string>(), "--goal",
                                std::to_string(ports.at("goal")[0].get<double>()) + "," +
                                    std::to_string(ports.at("goal")[1].get<double>()),
                                "--json",
                                // 60 ms, not the 20 ms default: the simulator shares two cores with
                                // the rest of the suite, and a late status must not end the run.
                                "--status-timeout", "60"};
  args.insert(args.end(), more.begin(), more.end());
  return args;
}

TEST(DeploySerial, DrivesTheShippedPolicyToTheGoalOverThePtys) {
  const std::filesystem::path log = scratch_path("deploy_serial", "goal.jsonl");
  Child sim("cpo-robot-sim", {"--seed", "2", "--wire-log", log.string()});
  const json ports = json::parse(sim.read_line(10.0));
  Child deploy("cpo-deploy", deploy_args(ports, {"--duration", "90"}));
  ASSERT_EQ(deploy.wait(120.0), 0);
  const json summary = json::parse(deploy.read_rest(5.0));
  EXPECT_EQ(summary.at("target"), "serial");
  EXPECT_EQ(summary.at("ended_by"), "goal") << summary.dump();
  EXPECT_GT(summary.at("decisions").get<int>(), 20);
  EXPECT_EQ(summary.at("link").at("bad_packets"), 0) << summary.dump();
  ASSERT_EQ(sim.stop(SIGTERM), 0);
  const json stats = json::parse(sim.read_line(5.0)).at("stats");
  // cpo-deploy stops where its odometry is within the goal tolerance (0.2 m); the robot's true
  // position differs by the odometry's drift, so the truth is checked against the tolerance plus
  // the drift SerialTarget.OdometryTracksTheTrueMotion allows (3 cm + 5% of the path): asking the
  // simulator's own 0.2 m test instead fails whenever the drift points away from the goal.
  const double path = stats.at("path_m").get<double>();
  EXPECT_LE(stats.at("true_goal_distance_m").get<double>(), 0.2 + 0.03 + 0.05 * path) << stats.dump();
  // Contact steps are reported, not asserted: the real-time run is not deterministic, and the
  // shipped policy touches clutter in 5 of 100 sim episodes too (docs/deploy.md).
  std::printf("[ figure ] serial run to the goal: %d decisions, %.2f m travelled, %.3f m from the goal "
              "(odometry: %.3f m), %d contact steps in the simulator\n",
              summary.at("decisions").get<int>(), path, stats.at("true_goal_distance_m").get<double>(),
              summary.at("goal_distance_m").get<double>(), stats.at("collisions").get<int>());
  EXPECT_EQ(stats.at("heartbeat_timeouts"), 0) << "the heartbeat kept the board alive";
  // On every exit path the last writes are a zero velocity and torque off.
  const std::vector<json> events = wire_events(log);
  const auto last_cmd = std::find_if(events.rbegin(), events.rend(), [](const json& e) { return e.at("event") == "cmd_vel"; });
  ASSERT_NE(last_cmd, events.rend());
  EXPECT_EQ(last_cmd->at("linear").get<double>(), 0.0);
  EXPECT_EQ(last_cmd->at("angular").get<double>(), 0.0);
  const auto last_torque = std::find_if(events.rbegin(), events.rend(), [](const json& e) { return e.at("event") == "torque"; });
  ASSERT_NE(last_torque, events.rend());
  EXPECT_FALSE(last_torque->at("enable").get<bool>());
}

TEST(DeploySerial, AnUnpluggedLidarStopsTheRobotWithin200msEveryTime) {
  const std::filesystem::path log = scratch_path("deploy_serial", "unplug.jsonl");
  Child sim("cpo-robot-sim", {"--seed", "2", "--wire-log", log.string()});
  const json ports = json::parse(sim.read_line(10.0));
  // Slowed to 2 cm/s so that it is still on its way after the 20 trials.
  Child deploy("cpo-deploy", deploy_args(ports, {"--duration", "60", "--max-linear", "0.02"}));
  constexpr int kTrials = 20;
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // running, with scans
  for (int trial = 0; trial < kTrials; ++trial) {
    sim.send("unplug lidar");
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    sim.send("replug lidar");
    std::this_thread::sleep_for(std::chrono::milliseconds(700));  // fresh turns again, moving again
  }
  ASSERT_EQ(deploy.stop(SIGTERM), 0);
  const json summary = json::parse(deploy.read_rest(5.0));
  EXPECT_EQ(summary.at("ended_by"), "signal") << summary.dump();
  ASSERT_EQ(sim.stop(SIGTERM), 0);

  // For each unplug: the last lidar packet before it, and the first zero cmd_vel after that
  // packet, both stamped by the simulator.
  const std::vector<json> events = wire_events(log);
  int measured = 0;
  double worst = 0.0;
  for (std::size_t i = 0; i < events.size(); ++i) {
    if (events[i].at("event") != "fault" || events[i].value("command", "") != "unplug lidar") continue;
    double last_packet = -1.0;
    for (std::size_t j = i; j-- > 0;) {
      if (events[j].at("event") == "lidar_packet") {
        last_packet = events[j].at("t");
        break;
      }
    }
    ASSERT_GE(last_packet, 0.0) << "no lidar packet before unplug " << measured;
    double zero = -1.0;
    for (std::size_t j = i + 1; j < events.size(); ++j) {
      const json& e = events[j];
      if (e.at("event") == "cmd_vel" && e.at("linear").get<double>() == 0.0 && e.at("angular").get<double>() == 0.0) {
        zero = e.at("t");
        break;
      }
    }
    ASSERT_GE(zero, 0.0) << "no zero velocity after unplug " << measured;
    worst = std::max(worst, zero - last_packet);
    EXPECT_LE(zero - last_packet, 0.2) << "unplug " << measured << ": the stop reached the wire "
                                       << (zero - last_packet) * 1e3 << " ms after the last lidar packet";
    ++measured;
  }
  EXPECT_EQ(measured, kTrials);
  std::printf("[ figure ] zero velocity on the wire after an unplugged lidar: worst %.1f ms over %d trials\n",
              worst * 1e3, measured);
}

TEST(DeploySerial, GarbageAndTruncatedPacketsAreResynchronizedAndCounted) {
  const std::filesystem::path log = scratch_path("deploy_serial", "garbage.jsonl");
  Child sim("cpo-robot-sim", {"--seed", "2", "--wire-log", log.string()});
  const json ports = json::parse(sim.read_line(10.0));
  Child deploy("cpo-deploy", deploy_args(ports, {"--duration", "4"}));
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  sim.send("garbage 500");
  sim.send("drop-byte");
  sim.send("garbage 64 opencr");
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  sim.send("drop-byte");
  ASSERT_EQ(deploy.wait(30.0), 0);
  const json summary = json::parse(deploy.read_rest(5.0));
  EXPECT_EQ(summary.at("ended_by"), "duration") << summary.dump();
  EXPECT_GE(summary.at("link").at("resyncs").get<int>(), 2) << summary.dump();
  EXPECT_GE(summary.at("link").at("bad_packets").get<int>(), 1) << summary.dump();
  EXPECT_GT(summary.at("decisions").get<int>(), 20);
  ASSERT_EQ(sim.stop(SIGTERM), 0);
}

TEST(DeploySerial, SigtermZeroesTheVelocityAndTurnsTheTorqueOffBeforeExit) {
  const std::filesystem::path log = scratch_path("deploy_serial", "sigterm.jsonl");
  Child sim("cpo-robot-sim", {"--seed", "2", "--wire-log", log.string()});
  const json ports = json::parse(sim.read_line(10.0));
  Child deploy("cpo-deploy", deploy_args(ports, {"--duration", "60"}));
  std::this_thread::sleep_for(std::chrono::milliseconds(2000));
  const double signalled = deploy::now_s();
  ASSERT_EQ(deploy.stop(SIGTERM), 0);
  const double exited = deploy::now_s();
  EXPECT_EQ(json::parse(deploy.read_rest(5.0)).at("ended_by"), "signal");
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  ASSERT_EQ(sim.stop(SIGTERM), 0);
  bool moving_before = false, zero_after = false, torque_off_after = false;
  for (const json& e : wire_events(log)) {
    const double t = e.at("t");
    if (e.at("event") == "cmd_vel" && t < signalled && e.at("linear").get<double>() != 0.0) moving_before = true;
    if (t < signalled || t > exited) continue;
    if (e.at("event") == "cmd_vel" && e.at("linear").get<double>() == 0.0 && e.at("angular").get<double>() == 0.0)
      zero_after = true;
    if (e.at("event") == "torque" && !e.at("enable").get<bool>() && zero_after) torque_off_after = true;
  }
  EXPECT_TRUE(moving_before) << "the policy was driving when the signal came";
  EXPECT_TRUE(zero_after) << "zero velocity on the wire between the signal and the exit";
  EXPECT_TRUE(torque_off_after) << "then torque off, before the exit";
}

}  // namespace
}  // namespace cpo::e2e
