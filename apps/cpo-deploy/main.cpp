/// cpo-deploy: runs a trained navigation policy on a TurtleBot3-class robot (serial, LCM) or its
/// simulated stand-in, behind a safety layer, explaining every decision causally into an audit
/// trace; --replay re-explains a recorded trace or LCM log offline (docs/deploy.md).
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <memory>

#include "core/app.hpp"
#include "core/error.hpp"
#include "core/fs.hpp"
#include "deploy/decision.hpp"
#include "deploy/lcm_target.hpp"
#include "deploy/replay.hpp"
#include "deploy/runtime.hpp"
#include "deploy/safety.hpp"
#include "deploy/serial_target.hpp"
#include "deploy/sim_target.hpp"

namespace {

volatile std::sig_atomic_t g_stop = 0;

void on_signal(int) { g_stop = 1; }

void install_signal_handlers() {
  struct sigaction action {};
  action.sa_handler = on_signal;
  sigemptyset(&action.sa_mask);
  action.sa_flags = 0;  // no SA_RESTART: a blocking wait returns so the loop sees the flag
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

/// "X,Y" in metres.
std::array<double, 2> parse_goal(const std::string& text, double arena_half) {
  double x = 0.0, y = 0.0;
  char tail = 0;
  if (std::sscanf(text.c_str(), "%lf,%lf%c", &x, &y, &tail) != 2 || !std::isfinite(x) || !std::isfinite(y))
    throw cpo::InputError("<command line>", "--goal", "X,Y in metres (odometry frame), got '" + text + "'");
  if (std::abs(x) > arena_half || std::abs(y) > arena_half) {
    char expected[160];
    std::snprintf(expected, sizeof expected,
                  "a goal inside the map (the %.0f m x %.0f m arena: |x|, |y| <= %.1f m), got %s", 2 * arena_half,
                  2 * arena_half, arena_half, text.c_str());
    throw cpo::InputError("<command line>", "--goal", expected);
  }
  return {x, y};
}

/// A serial port option must name an existing terminal device.
void require_tty(const std::string& path, const char* flag) {
  if (path.empty()) throw cpo::InputError("<command line>", flag, "a serial device path (required with --target serial)");
  struct stat info {};
  if (stat(path.c_str(), &info) != 0)
    throw cpo::InputError(path, flag, std::string("an existing serial device (") + std::strerror(errno) + ")");
  const int fd = open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK);
  if (fd < 0) throw cpo::InputError(path, flag, std::string("a serial device we may open (") + std::strerror(errno) + ")");
  const bool tty = isatty(fd) == 1;
  close(fd);
  if (!tty) throw cpo::InputError(path, flag, "a terminal device (tty), not a regular file, pipe or other device");
}

void print_summary(const cpo::json& summary) {
  const cpo::json& latency = summary.at("latency_ms");
  const auto ms = [](const cpo::json& v) { return v.is_number() ? v.get<double>() : 0.0; };
  std::printf("cpo-deploy [%s]: ended by %s after %.1f s, %lld decisions, goal distance %.2f m\n",
              summary.at("target").get<std::string>().c_str(), summary.at("ended_by").get<std::string>().c_str(),
              summary.at("duration_s").get<double>(), static_cast<long long>(summary.at("decisions").get<std::int64_t>()),
              summary.at("goal_distance_m").get<double>());
  std::printf("  overrides:");
  bool any = false;
  for (const auto& [reason, count] : summary.at("overrides").items()) {
    if (count.get<std::int64_t>() == 0) continue;
    std::printf(" %s %lld", reason.c_str(), static_cast<long long>(count.get<std::int64_t>()));
    any = true;
  }
  std::printf("%s (in %lld decisions); watchdog stops %lld; deadline misses %lld\n", any ? "" : " none",
              static_cast<long long>(summary.at("cycles_overridden").get<std::int64_t>()),
              static_cast<long long>(summary.at("watchdog_stops").get<std::int64_t>()),
              static_cast<long long>(summary.at("deadline_misses").get<std::int64_t>()));
  std::printf("  latency: sensor-to-command p50 %.3f ms, p99 %.3f ms; decision + explanation p50 %.3f ms, p99 %.3f ms\n",
              ms(latency.at("sensor_to_command").at("p50")), ms(latency.at("sensor_to_command").at("p99")),
              ms(latency.at("decision").at("p50")), ms(latency.at("decision").at("p99")));
  const cpo::json& link = summary.at("link");
  std::printf("  link: %llu bytes in, %llu out, %llu bad packets, %llu resyncs, %llu timeouts, %llu retries\n",
              link.at("bytes_in").get<unsigned long long>(), link.at("bytes_out").get<unsigned long long>(),
              link.at("bad_packets").get<unsigned long long>(), link.at("resyncs").get<unsigned long long>(),
              link.at("timeouts").get<unsigned long long>(), link.at("retries").get<unsigned long long>());
  if (summary.contains("sim"))
    std::printf("  sim (ground truth): within the goal tolerance %s, final distance %.2f m, collision steps %d\n",
                summary["sim"]["reached_goal"].get<bool>() ? "yes" : "no",
                summary["sim"]["true_goal_distance_m"].get<double>(), summary["sim"]["collisions"].get<int>());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Run a trained navigation policy on a TurtleBot3-class robot (serial: OpenCR + LDS-01; lcm) or on the\n"
               "simulated robot (sim), behind a safety layer the policy cannot override, explaining every decision\n"
               "causally from what the robot observes. Prints a summary (--json: one JSON document) on exit.\n"
               "--replay FILE re-explains a recorded trace or LCM log offline. Exit codes: 0 success (goal, duration,\n"
               "e-stop, signal), 1 runtime failure (link lost; the robot is stopped first), 2 bad input."};
  cpo::CommonOptions common;
  cpo::add_common_options(app, common);
  cpo::describe_seed_default(app, "the run's /train/seed + 1: the sim episode and the explainer's streams");
  std::string run_path, target_name, device, lidar, lcm_url, goal_text, trace_path, replay_path, condition;
  std::vector<std::string> lcm_channels;
  double rate = 10.0, duration = 0.0, max_linear = 0.0, max_angular = 0.0, stop_gap = -1.0;
  double status_timeout_ms = cpo::deploy::dxl::MasterOptions{}.status_timeout_s * 1000.0;
  bool no_explain = false;
  app.add_option("--run", run_path, "run directory of a navigation policy trained by cpo-train")->type_name("DIR")->required();
  auto* target_option = app.add_option("--target", target_name, "the robot link: sim (in-process navigation physics), serial "
                                                                "(OpenCR + LDS-01), lcm")
                            ->check(CLI::IsMember({"sim", "serial", "lcm"}));
  app.add_option("--device", device, "serial: the OpenCR port (e.g. /dev/ttyACM0)")->type_name("TTY");
  app.add_option("--lidar", lidar, "serial: the LDS-01 port (e.g. /dev/ttyUSB0)")->type_name("TTY");
  app.add_option("--status-timeout", status_timeout_ms,
                 "serial: wait this long for each status packet before re-sending (ms; a USB adapter with a 16 ms "
                 "latency timer needs more than the default)")
      ->type_name("MS")
      ->check(cpo::number_above(0.0))
      ->capture_default_str();
  app.add_option("--lcm-url", lcm_url, "lcm: the LCM provider URL (default LCM's udpm://239.255.76.67:7667?ttl=0)")
      ->type_name("URL");
  app.add_option("--lcm-channel", lcm_channels,
                 "lcm: ROLE=CHANNEL for role scan (SCAN), odometry (ODOMETRY), gesture (GESTURE), estop (ESTOP), "
                 "command (CMD_VEL) or decision (DECISION); repeatable")
      ->type_name("ROLE=CHANNEL");
  app.add_option("--rate", rate, "decisions per second")->type_name("HZ")->check(cpo::number_above(0.0))->capture_default_str();
  app.add_option("--goal", goal_text, "the goal in the odometry frame, inside the 4 m x 4 m arena (default on sim: the "
                                      "episode's goal; required otherwise)")
      ->type_name("X,Y");
  app.add_option("--duration", duration, "end after this long (s; default: at the goal)")->type_name("S")->check(cpo::number_above(0.0));
  app.add_option("--trace", trace_path, "write the audit trace here (one JSON line per decision)")->type_name("FILE");
  app.add_option("--max-linear", max_linear, "lower the linear velocity limit (m/s; default the robot model's)")
      ->type_name("M/S")
      ->check(cpo::number_above(0.0));
  app.add_option("--max-angular", max_angular, "lower the angular velocity limit (rad/s; default the robot model's)")
      ->type_name("RAD/S")
      ->check(cpo::number_above(0.0));
  app.add_option("--stop-gap", stop_gap,
                 "emergency stop when an obstacle is nearer than this to the footprint in the direction of motion (m; "
                 "default 0.10)")
      ->type_name("M")
      ->check(cpo::number_above(0.0));
  app.add_flag("--no-explain", no_explain, "do not explain decisions (the trace then has no explanations)");
  app.add_option("--condition", condition, "sim: the navigation condition of the episode (default: the run's)")
      ->type_name("CONDITION");
  auto* replay_option =
      app.add_option("--replay", replay_path, "re-explain a recorded trace (JSON lines) or LCM log (its decision channel) "
                                              "offline and print the explanations; no robot")
          ->type_name("FILE");
  replay_option->excludes(target_option);

  return cpo::run_app(argc, argv, app, [&] {
    cpo::deploy::DecisionMaker maker(run_path);
    const std::uint64_t seed = common.seed.value_or(static_cast<std::uint64_t>(maker.trained().config.train.seed) + 1);
    cpo::deploy::LcmChannels channels;
    for (const std::string& assignment : lcm_channels) cpo::deploy::set_lcm_channel(channels, assignment);

    if (!replay_path.empty()) {
      const cpo::json result = cpo::deploy::replay_file(maker, replay_path, channels.decision);
      if (common.json) {
        cpo::print_json(result);
      } else {
        for (const cpo::json& line : result.at("explanations"))
          std::printf("decision %lld at %.2f s: %s%s\n", static_cast<long long>(line.at("decision").get<std::int64_t>()),
                      line.at("time_s").get<double>(), line.at("sentence").get<std::string>().c_str(),
                      line.at("matches_recorded").is_boolean() && !line.at("matches_recorded").get<bool>()
                          ? " [differs from the recorded explanation]"
                          : "");
        std::printf("replayed %lld decisions of %s: %lld with a recorded explanation, %lld reproduced exactly\n",
                    static_cast<long long>(result.at("decisions").get<std::int64_t>()), replay_path.c_str(),
                    static_cast<long long>(result.at("recorded").get<std::int64_t>()),
                    static_cast<long long>(result.at("reproduced").get<std::int64_t>()));
      }
      return;
    }
    if (target_name.empty()) throw cpo::InputError("<command line>", "--target", "sim, serial or lcm (or --replay FILE)");

    const double arena_half = cpo::envs::navigation::WorldParams{}.arena_half;
    cpo::deploy::RuntimeOptions options;
    options.rate_hz = rate;
    options.duration_s = duration;
    options.explain = !no_explain;
    options.seed = seed;
    options.goal_tolerance = cpo::envs::navigation::WorldParams{}.goal_tolerance;
    if (!trace_path.empty()) options.trace = trace_path;
    std::optional<std::array<double, 2>> goal;
    if (!goal_text.empty()) goal = parse_goal(goal_text, arena_half);
    cpo::deploy::SafetyOptions safety = cpo::deploy::safety_options(maker.robot(), max_linear, max_angular);
    if (stop_gap > 0.0) safety.stop_gap = stop_gap;

    std::unique_ptr<cpo::deploy::Target> target;
    cpo::deploy::SimTarget* sim = nullptr;
    const std::string sim_condition = condition.empty() ? maker.env().condition() : condition;
    if (target_name == "sim") {
      cpo::deploy::SimTargetOptions sim_options;
      sim_options.condition = sim_condition;
      sim_options.seed = seed;
      sim_options.robot = maker.robot();
      try {
        cpo::envs::navigation::condition_params(sim_options.condition);
      } catch (const cpo::InputError& error) {
        throw cpo::InputError("<command line>", "--condition", error.expected());
      }
      auto owned = std::make_unique<cpo::deploy::SimTarget>(sim_options);
      sim = owned.get();
      target = std::move(owned);
      if (!goal) goal = std::array<double, 2>{sim->goal_x(), sim->goal_y()};
    } else if (target_name == "serial") {
      require_tty(device, "--device");
      require_tty(lidar, "--lidar");
      if (!goal) throw cpo::InputError("<command line>", "--goal", "X,Y (required with --target serial)");
      cpo::deploy::SerialTargetOptions serial_options = cpo::deploy::default_serial_target_options();
      serial_options.device = device;
      serial_options.lidar = lidar;
      serial_options.robot = maker.robot().name;
      serial_options.master.status_timeout_s = status_timeout_ms / 1000.0;
      target = cpo::deploy::make_serial_target(serial_options);
    } else {
      if (!goal) throw cpo::InputError("<command line>", "--goal", "X,Y (required with --target lcm)");
      cpo::deploy::LcmTargetOptions lcm_options;
      lcm_options.url = lcm_url;
      lcm_options.channels = channels;
      // An LCM scan is a whole turn (5 Hz): the watchdog must allow more than one period.
      safety.watchdog_s = std::max(safety.watchdog_s, 0.3);
      target = cpo::deploy::make_lcm_target(lcm_options);
      options.on_decision = [&target](const cpo::deploy::TraceRecord& record) {
        cpo::deploy::publish_decision(*target, record);
      };
    }
    options.goal_x = (*goal)[0];
    options.goal_y = (*goal)[1];

    install_signal_handlers();
    options.stop_flag = &g_stop;
    cpo::deploy::Runtime runtime(maker, *target, cpo::deploy::SafetyLayer(safety), options);
    const auto report = [&](const cpo::deploy::RuntimeSummary& summary) {
      cpo::json document = cpo::deploy::summary_to_json(summary);
      document["goal"] = {options.goal_x, options.goal_y};
      if (options.trace) document["trace"] = options.trace->string();
      if (sim) {
        // The simulator's ground truth, which the robot does not know (the loop ends on odometry).
        const cpo::envs::navigation::Pose pose = sim->sim().pose();
        document["sim"] = {{"reached_goal", sim->reached_goal()},
                           {"true_goal_distance_m", std::hypot(sim->goal_x() - pose.x, sim->goal_y() - pose.y)},
                           {"collisions", sim->collisions()},
                           {"seed", seed},
                           {"condition", sim_condition}};
      }
      if (common.json) {
        cpo::print_json(document);
      } else {
        print_summary(document);
      }
    };
    try {
      report(runtime.run());
    } catch (const cpo::deploy::LinkError&) {
      report(runtime.summary());  // the robot is stopped; the summary says why, exit 1
      throw;
    }
  });
}
