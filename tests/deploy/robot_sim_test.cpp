// cpo-robot-sim's library code: fault commands, option checks, the wire log and its stop-latency
// reading, on a synthetic log and on a real run behind ptys with a minimal watchdog.
#include "deploy/robot_sim.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <thread>

#include "core/error.hpp"
#include "core/fs.hpp"
#include "deploy/serial_target.hpp"
#include "robot_sim_thread.hpp"

namespace cpo::deploy {
namespace {

std::string bad_command(const std::string& line) {
  try {
    (void)parse_fault_command(line);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "'" << line << "' parsed";
  return {};
}

TEST(RobotSimCommands, ParsesEveryFaultAndRefusesTheRest) {
  EXPECT_EQ(parse_fault_command("unplug lidar").kind, FaultCommand::Kind::unplug);
  EXPECT_FALSE(parse_fault_command("replug opencr").lidar);
  const FaultCommand garbage = parse_fault_command("  garbage 250 opencr ");
  EXPECT_EQ(garbage.kind, FaultCommand::Kind::garbage);
  EXPECT_EQ(garbage.value, 250);
  EXPECT_FALSE(garbage.lidar);
  EXPECT_TRUE(parse_fault_command("garbage 3").lidar);
  EXPECT_EQ(parse_fault_command("delay 12.5").value, 12.5);
  EXPECT_EQ(parse_fault_command("drop-status 0.25").value, 0.25);
  EXPECT_EQ(parse_fault_command("drop-byte").kind, FaultCommand::Kind::drop_byte);
  EXPECT_EQ(parse_fault_command("quit").kind, FaultCommand::Kind::quit);
  EXPECT_NE(bad_command("").find("a command"), std::string::npos);
  EXPECT_NE(bad_command("unplug camera").find("lidar or opencr"), std::string::npos);
  EXPECT_NE(bad_command("garbage -4").find("[1, 1000000]"), std::string::npos);
  EXPECT_NE(bad_command("garbage 2.5").find("integer"), std::string::npos);
  EXPECT_NE(bad_command("drop-status 1.5").find("[0, 1]"), std::string::npos);
  EXPECT_NE(bad_command("delay soon").find("a number"), std::string::npos);
  EXPECT_NE(bad_command("quit now").find("nothing after"), std::string::npos);
  EXPECT_NE(bad_command("explode").find("one of"), std::string::npos);
}

TEST(RobotSimChecks, BadOptionsNameTheirFlag) {
  const auto flag_of = [](const RobotSimOptions& options) {
    try {
      RobotSim sim(options);
    } catch (const InputError& e) {
      return e.location();
    }
    return std::string("(none)");
  };
  RobotSimOptions options;
  options.robot = "tank";
  EXPECT_EQ(flag_of(options), "--robot");
  options = {};
  options.condition = "nowhere";
  EXPECT_EQ(flag_of(options), "--condition");
  options = {};
  options.drop_status = -0.1;
  EXPECT_EQ(flag_of(options), "--drop-status");
  options = {};
  options.wire_log = "/nonexistent-dir/wire.jsonl";
  EXPECT_EQ(flag_of(options), "--wire-log");
}

TEST(RobotSimWireLog, StopLatencyIsFromTheLastCompleteTurnToTheFirstZeroCommand) {
  const std::string log =
      R"({"event":"lidar_packet","index":59,"turn":0,"t":10.0})" "\n"
      R"({"event":"cmd_vel","linear":0.1,"angular":0.0,"t":10.05})" "\n"
      R"({"event":"lidar_packet","index":0,"turn":1,"t":10.1})" "\n"
      R"({"event":"fault","command":"unplug lidar","t":10.12})" "\n"
      R"({"event":"cmd_vel","linear":0.1,"angular":0.0,"t":10.15})" "\n"
      R"({"event":"cmd_vel","linear":0.0,"angular":0.0,"t":10.18})" "\n"
      R"({"event":"fault","command":"replug lidar","t":11.0})" "\n"
      R"({"event":"lidar_packet","index":59,"turn":5,"t":11.2})" "\n"
      R"({"event":"fault","command":"unplug lidar","t":11.3})" "\n";
  const std::vector<double> latencies = lidar_unplug_stop_latencies(log);
  ASSERT_EQ(latencies.size(), 2U);
  EXPECT_NEAR(latencies[0], 0.18, 1e-9);
  EXPECT_TRUE(std::isinf(latencies[1]));  // never stopped after the second unplug
  EXPECT_THROW(lidar_unplug_stop_latencies("{\"event\":\"cmd_vel\"}\n"), InputError);
}

// A real run: a SerialTarget with a minimal watchdog (zero velocity once the last turn is older
// than 150 ms) over the ptys; the wire log shows when the stop went out.
TEST(RobotSimWireLog, RecordsWhenTheStopWentOutAfterTheLidarWasUnplugged) {
  const std::filesystem::path log = std::filesystem::temp_directory_path() /
                                    ("cpo_robot_sim_test_" + std::to_string(::getpid()) + ".jsonl");
  RobotSimOptions options;
  options.wire_log = log.string();
  {
    testing::RobotSimThread robot(options);
    SerialTargetOptions target_options;
    target_options.device = robot->opencr_path();
    target_options.lidar = robot->lidar_path();
    SerialTarget target(target_options);
    target.start();
    Readings readings;
    bool unplugged = false;
    const double start = now_s();
    while (now_s() < start + 2.0) {
      target.poll(now_s() + 0.02, readings);
      if (!unplugged && readings.scan_count >= 3) {
        robot->inject("unplug lidar");
        unplugged = true;
      }
      const bool stale = readings.scan_stamp_s < 0 || now_s() - readings.scan_stamp_s > 0.15;
      target.command(stale ? 0.0 : 0.1, 0.0);
    }
    target.stop();
  }
  const std::vector<double> latencies = lidar_unplug_stop_latencies(read_file(log));
  std::filesystem::remove(log);
  ASSERT_EQ(latencies.size(), 1U);
  EXPECT_GE(latencies[0], 0.15);  // the watchdog's own threshold
  EXPECT_LT(latencies[0], 0.5);   // and a 20 ms loop on a possibly loaded machine
}

}  // namespace
}  // namespace cpo::deploy
