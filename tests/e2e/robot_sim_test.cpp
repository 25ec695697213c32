// cpo-robot-sim as a user runs it: bad options exit 2; it prints its ptys, goal and seed; a
// SerialTarget drives it; faults typed on its stdin are applied and counted on both sides;
// SIGTERM ends it cleanly with its counters; the wire log records what crossed the link.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <sstream>
#include <thread>

#include "core/fs.hpp"
#include "core/json.hpp"
#include "deploy/serial_target.hpp"
#include "child_process.hpp"
#include "run_binary.hpp"

namespace cpo::e2e {
namespace {

/// cpo-robot-sim beside the test (child_process.hpp).
class Child : public e2e::Child {
 public:
  explicit Child(const std::vector<std::string>& args) : e2e::Child("cpo-robot-sim", args) {}
};

void drive(deploy::SerialTarget& target, deploy::Readings& readings, double seconds) {
  const double end = deploy::now_s() + seconds;
  while (deploy::now_s() < end) {
    const double next = deploy::now_s() + 0.1;
    while (deploy::now_s() < next) target.poll(next, readings);
    target.command(0.05, 0.0);
  }
}

TEST(RobotSimApp, BadOptionsExitTwoNamingTheFlag) {
  for (const auto& [args, flag] : std::vector<std::pair<std::string, std::string>>{
           {"--robot tank", "--robot"},
           {"--condition nowhere", "--condition"},
           {"--drop-status 2", "--drop-status"},
           {"--duration -1", "--duration"},
           {"--seed abc", "--seed"},
           {"--wire-log /nonexistent-dir/log.jsonl", "--wire-log"},
       }) {
    const BinaryRun run = run_binary("cpo-robot-sim --duration 0.1 " + args);
    EXPECT_EQ(run.exit_code, 2) << args << ": " << run.err;
    EXPECT_NE(run.err.find(flag), std::string::npos) << args << ": " << run.err;
  }
}

TEST(RobotSimApp, PrintsItsPortsGoalAndSeedDeterministically) {
  const BinaryRun a = run_binary("cpo-robot-sim --duration 0.2 --seed 5 --no-commands");
  const BinaryRun b = run_binary("cpo-robot-sim --duration 0.2 --seed 5 --no-commands");
  const BinaryRun c = run_binary("cpo-robot-sim --duration 0.2 --seed 6 --no-commands --robot waffle_pi");
  ASSERT_EQ(a.exit_code, 0) << a.err;
  ASSERT_EQ(c.exit_code, 0) << c.err;
  std::istringstream lines(a.out);
  std::string first, last;
  std::getline(lines, first);
  std::getline(lines, last);
  const json start = json::parse(first), end = json::parse(last);
  EXPECT_EQ(start.at("seed"), 5);
  EXPECT_EQ(start.at("robot"), "burger");
  EXPECT_TRUE(start.at("opencr").get<std::string>().starts_with("/dev/pts/"));
  EXPECT_TRUE(start.at("lidar").get<std::string>().starts_with("/dev/pts/"));
  ASSERT_EQ(start.at("goal").size(), 2U);
  EXPECT_GE(std::hypot(start["goal"][0].get<double>(), start["goal"][1].get<double>()), 2.0);  // goal_distance_min
  EXPECT_GE(end.at("stats").at("steps").get<int>(), 1);
  const json again = json::parse(b.out.substr(0, b.out.find('\n')));
  const json other = json::parse(c.out.substr(0, c.out.find('\n')));
  EXPECT_EQ(again.at("goal"), start.at("goal"));
  EXPECT_NE(other.at("goal"), start.at("goal"));
}

TEST(RobotSimApp, FaultsTypedOnStdinAreAppliedAndCountedAndSigtermEndsCleanly) {
  const std::filesystem::path log = scratch_path("robot_sim", "wire.jsonl");
  Child sim({"--seed", "3", "--wire-log", log.string()});
  const json ports = json::parse(sim.read_line(10.0));
  deploy::SerialTargetOptions options;
  options.device = ports.at("opencr");
  options.lidar = ports.at("lidar");
  deploy::SerialTarget target(options);
  target.start();
  deploy::Readings readings;
  drive(target, readings, 0.8);
  const std::uint64_t scans_before = readings.scan_count;
  ASSERT_GE(scans_before, 2U);
  const deploy::LinkStats clean = target.stats();
  EXPECT_EQ(clean.resyncs, 0U);

  sim.send("garbage 400");
  sim.send("drop-byte");
  sim.send("garbage 100 opencr");
  sim.send("warp 9");  // not a command: reported and counted, not fatal
  drive(target, readings, 1.5);
  const deploy::LinkStats faulty = target.stats();
  EXPECT_GE(faulty.resyncs, 2U);      // the lidar's garbage and the board's
  EXPECT_GE(faulty.bad_packets, 1U);  // the packet that lost a byte
  EXPECT_GE(target.lidar_stats().incomplete_turns, 1U);
  EXPECT_GT(readings.scan_count, scans_before + 3);  // back in step
  target.stop();
  // The pty hands the last bytes to the sim's side asynchronously: give them a moment.
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(sim.stop(SIGTERM), 0);
  const json stats = json::parse(sim.read_line(5.0)).at("stats");
  EXPECT_EQ(stats.at("faults"), 3);
  EXPECT_EQ(stats.at("bad_commands"), 1);
  EXPECT_EQ(stats.at("garbage_bytes"), 500);
  EXPECT_EQ(stats.at("dropped_bytes"), 1);
  EXPECT_EQ(stats.at("heartbeat_timeouts"), 0);

  // The wire log: every cmd_vel and torque write, lidar packets, start/stop, faults, the end.
  std::istringstream lines(read_file(log));
  std::map<std::string, int> events;
  double last_t = 0.0;
  bool torque_on = false, torque_off = false, final_zero = false;
  for (std::string line; std::getline(lines, line);) {
    const json event = json::parse(line);
    const std::string name = event.at("event");
    ++events[name];
    EXPECT_GE(event.at("t").get<double>(), last_t);
    last_t = event.at("t");
    if (name == "torque") (event.at("enable").get<bool>() ? torque_on : torque_off) = true;
    if (name == "cmd_vel") final_zero = event.at("linear").get<double>() == 0.0;
  }
  EXPECT_TRUE(torque_on);
  EXPECT_TRUE(torque_off);
  EXPECT_TRUE(final_zero);  // stop() zeroed the velocity
  EXPECT_GT(events["cmd_vel"], 15);
  EXPECT_GT(events["lidar_packet"], 60 * 8);
  EXPECT_EQ(events["lidar_start"], 1);
  EXPECT_EQ(events["lidar_stop"], 1);
  EXPECT_EQ(events["fault"], 3);
  EXPECT_EQ(events["end"], 1);
}

}  // namespace
}  // namespace cpo::e2e
