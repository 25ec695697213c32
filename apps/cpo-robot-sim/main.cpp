/// cpo-robot-sim: a TurtleBot3 behind two pseudo-terminals, for hardware-in-the-loop tests of
/// cpo-deploy --target serial without hardware (lib/deploy/robot_sim.hpp). Prints one JSON line
/// with the two slave paths, the goal in the odometry frame and the seed; reads fault commands
/// from stdin; on exit (quit, --duration, SIGINT/SIGTERM) prints one JSON line of counters.
#include <csignal>
#include <cstdio>
#include <iostream>

#include "core/app.hpp"
#include "core/json.hpp"
#include "deploy/robot_sim.hpp"

namespace {

cpo::deploy::RobotSim* g_sim = nullptr;

extern "C" void on_signal(int) {
  if (g_sim != nullptr) g_sim->request_stop();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Play a TurtleBot3's OpenCR board and LDS-01 over two pseudo-terminals, driven by the navigation sim"};
  cpo::CommonOptions common;
  cpo::add_common_options(app, common);
  cpo::describe_seed_default(app, "1");
  cpo::deploy::RobotSimOptions options;
  app.add_option("--robot", options.robot, "robot model: burger | waffle_pi")->capture_default_str();
  app.add_option("--condition", options.condition, "navigation condition of the episode (layout, lighting, sensor faults)")
      ->capture_default_str();
  app.add_option("--duration", options.duration_s, "seconds to run (0: until quit on stdin or a signal)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--wire-log", options.wire_log,
                 "JSONL of every cmd_vel/torque write received and every lidar packet sent (monotonic time t)");
  app.add_option("--drop-status", options.drop_status, "probability each status packet is dropped")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--delay", options.delay_ms, "milliseconds every status packet is late")->check(CLI::Range(0.0, 10000.0));
  app.add_option("--lidar-garbage", options.lidar_garbage_per_turn, "random bytes sent before each lidar turn")
      ->check(CLI::Range(0, 100000));
  app.add_option("--unplug-lidar-after", options.unplug_lidar_after_s, "seconds after which the lidar goes silent")
      ->check(CLI::NonNegativeNumber);
  bool no_commands = false;
  app.add_flag("--no-commands", no_commands, "ignore stdin (no runtime fault commands)");
  return cpo::run_app(argc, argv, app, [&] {
    options.seed = common.seed.value_or(1);
    cpo::deploy::RobotSim sim(options);
    g_sim = &sim;
    struct sigaction action{};
    action.sa_handler = on_signal;
    sigemptyset(&action.sa_mask);
    sigaction(SIGTERM, &action, nullptr);
    sigaction(SIGINT, &action, nullptr);
    std::signal(SIGPIPE, SIG_IGN);
    std::cout << sim.describe().dump() << std::endl;
    sim.run(no_commands ? -1 : 0);
    g_sim = nullptr;
    std::cout << cpo::json{{"stats", sim.stats_json()}}.dump() << std::endl;
  });
}
