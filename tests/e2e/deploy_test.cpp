/// cpo-deploy from the command line: the sim target drives the shipped policy to the goal and the
/// trace it writes replays to the same explanations; bad input exits 2 naming what was wrong; on
/// a private LCM bus (udpm inside `unshare -n`), a sensor log recorded with lcm-logger is played
/// into cpo-deploy with lcm-logplayer, its decisions and commands are recorded by lcm-logger,
/// SIGTERM mid-log ends it with zero velocity on the wire, and the recorded LCM log replays.
#include <gtest/gtest.h>
#include <pty.h>
#include <sched.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "core/json.hpp"
#include "deploy/trace.hpp"
#include "run_binary.hpp"

#if CPO_WITH_LCM
#include <lcm/lcm-cpp.hpp>

#include "deploy/lcm_messages.hpp"
#include "deploy/sim_target.hpp"
#endif

namespace {

using cpo::json;
using Result = cpo::e2e::BinaryRun;
constexpr auto& run = cpo::e2e::run_binary;
const std::string kRun = std::string(CPO_TEST_DATA_DIR) + "/deploy/navigation_ppo";
const std::string kDeploy = "cpo-deploy --run " + kRun;

TEST(DeployCli, SimDrivesTheShippedPolicyToTheGoalAndTheTraceReplays) {
  const std::string trace = cpo::e2e::scratch_path("deploy", "sim.jsonl").string();
  const Result result = run(kDeploy + " --target sim --seed 2 --trace " + trace + " --json");
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const json summary = json::parse(result.out);
  EXPECT_EQ(summary["ended_by"], "goal");
  EXPECT_TRUE(summary["sim"]["reached_goal"].get<bool>());
  EXPECT_EQ(summary["sim"]["collisions"], 0);
  EXPECT_LE(summary["goal_distance_m"].get<double>(), 0.2);
  EXPECT_EQ(summary["deadline_misses"], 0);
  EXPECT_GT(summary["latency_ms"]["decision"]["p99"].get<double>(), 0.0);
  const auto records = cpo::deploy::read_trace(trace);
  EXPECT_EQ(static_cast<std::int64_t>(records.size()), summary["decisions"].get<std::int64_t>());
  // Every decision is explained; where an output is saturated (|action| = 1) no small intervention
  // moves it, and the sentence says so instead of naming causes.
  int with_causes = 0;
  for (const auto& record : records) {
    ASSERT_TRUE(record.explanation);
    const std::string sentence = record.explanation->at("sentence").get<std::string>();
    EXPECT_TRUE(sentence.find("driven by") != std::string::npos ||
                sentence.find("no observed variable changes it") != std::string::npos)
        << sentence;
    with_causes += sentence.find("driven by") != std::string::npos;
  }
  EXPECT_GT(with_causes, 0);

  const Result replay = run(kDeploy + " --replay " + trace + " --json");
  ASSERT_EQ(replay.exit_code, 0) << replay.err;
  const json replayed = json::parse(replay.out);
  EXPECT_EQ(replayed["format"], "trace");
  EXPECT_EQ(replayed["decisions"], records.size());
  EXPECT_EQ(replayed["reproduced"], records.size());
  const Result text = run(kDeploy + " --replay " + trace);
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_NE(text.out.find("reproduced exactly"), std::string::npos);

  // The same command, the same run: deterministic.
  const std::string again = cpo::e2e::scratch_path("deploy", "again.jsonl").string();
  ASSERT_EQ(run(kDeploy + " --target sim --seed 2 --trace " + again).exit_code, 0);
  const auto first = cpo::deploy::read_trace(trace), second = cpo::deploy::read_trace(again);
  ASSERT_EQ(first.size(), second.size());
  for (std::size_t k = 0; k < first.size(); ++k) EXPECT_EQ(first[k].observation, second[k].observation) << k;
}

void expect_input_error(const std::string& args, const std::string& named) {
  const Result result = run(kDeploy + " " + args);
  EXPECT_EQ(result.exit_code, 2) << args << "\n" << result.err;
  EXPECT_NE(result.err.find(named), std::string::npos) << args << "\n" << result.err;
}

TEST(DeployCli, BadInputExits2NamingWhatWasWrong) {
  expect_input_error("--target sim --goal 3,0", "--goal");
  expect_input_error("--target sim --goal 1", "--goal");
  expect_input_error("--target sim --max-linear 0.5", "--max-linear");
  expect_input_error("--target sim --condition moon", "--condition");
  expect_input_error("--target serial --device /nonexistent/ttyACM0 --lidar /dev/null --goal 1,1", "--device");
  expect_input_error("--target serial --device /dev/null --lidar /dev/null --goal 1,1", "terminal");
  expect_input_error("--target serial --status-timeout 0 --goal 1,1", "--status-timeout");
  const std::string regular = cpo::e2e::scratch_path("deploy", "not_a_port").string();
  std::ofstream(regular) << "x";
  expect_input_error("--target serial --device " + regular + " --lidar " + regular + " --goal 1,1", "terminal");
  expect_input_error("--target lcm --lcm-url 'bogus://239.255.76.67:7667' --goal 1,1", "--lcm-url");
  expect_input_error("--target lcm --goal 1,1 --lcm-channel wheels=W", "--lcm-channel");
  expect_input_error("--target lcm", "--goal");
  expect_input_error("--target sim --replay x", "excludes");
  expect_input_error("--target sim --rate 0", "--rate");
  expect_input_error("--replay /nonexistent.jsonl", "/nonexistent.jsonl");
  const std::string bad_trace = cpo::e2e::scratch_path("deploy", "bad.jsonl").string();
  std::ofstream(bad_trace) << "{\"decision\": 0}\n";
  expect_input_error("--replay " + bad_trace, "line 1");

  // Ports that are terminals pass the check (a pseudo-terminal) and reach the serial target: with
  // nobody answering on the other side, that is a runtime link failure (exit 1), not bad input.
  int master = -1, slave = -1;
  char name[256];
  ASSERT_EQ(openpty(&master, &slave, name, nullptr, nullptr), 0);
  const Result silent = run(kDeploy + " --target serial --device " + name + " --lidar " + name + " --goal 1,1");
  EXPECT_EQ(silent.exit_code, 1) << silent.err;
  EXPECT_NE(silent.err.find("no OpenCR board answered at ID 200"), std::string::npos) << silent.err;
  close(master);
  close(slave);

  // A run of another env.
  const std::string cartpole = cpo::e2e::scratch_path("deploy", "cartpole").string();
  const Result trained = run("cpo-train --config " + std::string(CPO_SOURCE_DIR) +
                             "/configs/cartpole_ppo.json --set /train/total_steps=512 --set /train/num_envs=1 "
                             "--set /ppo/num_steps=256 --out " + cartpole);
  ASSERT_EQ(trained.exit_code, 0) << trained.err;
  const Result other = run("cpo-deploy --run " + cartpole + " --target sim");
  EXPECT_EQ(other.exit_code, 2) << other.err;
  EXPECT_NE(other.err.find("/env/name"), std::string::npos) << other.err;
  EXPECT_NE(other.err.find("navigation"), std::string::npos) << other.err;
}

#if CPO_WITH_LCM

namespace nav = cpo::envs::navigation;
namespace msg = cpo::deploy::lcm_messages;

/// Publishes a sim robot's sensors at 10 Hz for `seconds` (real time) on `url`.
void publish_sim_sensors(const std::string& url, double seconds) {
  lcm::LCM bus(url);
  cpo::deploy::SimTargetOptions options;
  options.seed = 2;
  cpo::deploy::SimTarget sim(options);
  cpo::deploy::Readings readings;
  sim.start();
  sim.command(0.1, 0.0);
  std::uint64_t scans = 0;
  const auto start = std::chrono::steady_clock::now();
  for (int k = 0; k < static_cast<int>(seconds * 10); ++k) {
    sim.poll(0.1 * k, readings);
    const auto utime = static_cast<std::int64_t>(k) * 100000;
    const cpo_deploy::odometry_t odometry = msg::odometry_message(readings.odometry, utime);
    bus.publish("ODOMETRY", &odometry);
    if (readings.scan_count != scans) {
      scans = readings.scan_count;
      const cpo_deploy::scan_t scan = msg::scan_message(readings.scan, utime);
      bus.publish("SCAN", &scan);
    }
    const cpo_deploy::gesture_t gesture = msg::gesture_message(readings.gesture, utime);
    bus.publish("GESTURE", &gesture);
    std::this_thread::sleep_until(start + std::chrono::milliseconds(100 * (k + 1)));
  }
}

int sh(const std::string& command) {
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(DeployLcm, LoggedSensorsPlayedIntoCpoDeployOnAPrivateBus) {
  const std::filesystem::path dir = cpo::e2e::scratch_path("deploy", "lcm");
  std::filesystem::create_directories(dir);
  const std::string url = "udpm://239.255.76.67:7667?ttl=0";
  const std::string sensors = (dir / "sensors.lcmlog").string(), decisions = (dir / "decisions.lcmlog").string();
  const std::string trace = (dir / "trace.jsonl").string(), summary_path = (dir / "summary.json").string();
  const std::string bin = CPO_BIN_DIR;

  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // A private network namespace: its own loopback, multicast routed to it, nothing leaves it.
    if (unshare(CLONE_NEWNET) != 0) _exit(77);
    if (sh("ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo") != 0) _exit(78);
    // 1. Record the robot's sensors with lcm-logger.
    if (sh("lcm-logger -q -f --lcm-url='" + url + "' " + sensors + " & echo $! > " + (dir / "logger1.pid").string()) != 0) _exit(79);
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    publish_sim_sensors(url, 3.0);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    sh("kill -INT $(cat " + (dir / "logger1.pid").string() + "); sleep 0.3");
    // 2. cpo-deploy on the bus, the log played into it, its output recorded; then SIGTERM.
    const std::string script =
        "lcm-logger -q -f --lcm-url='" + url + "' -c 'DECISION|CMD_VEL' " + decisions + " & L=$!; sleep 0.5; " + bin +
        "/cpo-deploy --run " + kRun + " --target lcm --lcm-url '" + url + "' --goal 1.5,0.5 --trace " + trace +
        " --json > " + summary_path + " 2>" + (dir / "deploy.err").string() + " & D=$!; sleep 0.5; lcm-logplayer --lcm-url='" +
        url + "' " + sensors + " & P=$!; sleep 2; kill -TERM $D; wait $D; E=$?; wait $P; sleep 0.3; kill -INT $L; wait $L; "
        "exit $E";
    _exit(sh(script));
  }
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  if (WEXITSTATUS(status) == 77) GTEST_SKIP() << "unshare(CLONE_NEWNET) is not permitted here (needs CAP_SYS_ADMIN)";
  if (WEXITSTATUS(status) == 78) GTEST_SKIP() << "ip could not set up loopback multicast in the private namespace";
  ASSERT_NE(WEXITSTATUS(status), 79) << "lcm-logger did not start";
  ASSERT_EQ(WEXITSTATUS(status), 0) << "cpo-deploy's exit code; stderr: " << cpo::read_file(dir / "deploy.err");

  // The sensor log holds what was published.
  int scans = 0, odometry = 0;
  {
    lcm::LogFile log(sensors, "r");
    ASSERT_TRUE(log.good());
    for (const lcm::LogEvent* e = log.readNextEvent(); e; e = log.readNextEvent()) {
      scans += e->channel == "SCAN";
      odometry += e->channel == "ODOMETRY";
    }
  }
  EXPECT_GE(scans, 12);
  EXPECT_GE(odometry, 25);

  const json summary = json::parse(cpo::read_file(summary_path));
  EXPECT_EQ(summary["ended_by"], "signal");
  EXPECT_EQ(summary["target"], "lcm");
  EXPECT_GE(summary["decisions"].get<int>(), 15);
  EXPECT_EQ(summary["link"]["bad_packets"], 0);
  // Before the log played, nothing had arrived: the watchdog held the robot.
  EXPECT_GE(summary["watchdog_stops"].get<int>() + summary["overrides"]["watchdog_scan"].get<int>(), 1);
  // While it played, the readings were fresh: decisions went through without the watchdog, up to
  // the SIGTERM, which came mid-log.
  const auto records = cpo::deploy::read_trace(trace);
  ASSERT_EQ(static_cast<int>(records.size()), summary["decisions"].get<int>());
  const auto watchdog = [](const cpo::deploy::TraceRecord& r) {
    for (const auto& o : r.overrides)
      if (o.reason.rfind("watchdog", 0) == 0) return true;
    return false;
  };
  int fresh = 0;
  for (const auto& r : records) fresh += !watchdog(r);
  EXPECT_GE(fresh, 10);
  EXPECT_FALSE(watchdog(records.back()));

  // What went on the wire: start()'s zero, the watchdog's zeros, a command and a decision_t per
  // decision, then stop()'s two zeros after the last decision (SIGTERM).
  int decision_events = 0;
  std::vector<cpo_deploy::twist_t> twists;
  {
    lcm::LogFile log(decisions, "r");
    ASSERT_TRUE(log.good());
    for (const lcm::LogEvent* e = log.readNextEvent(); e; e = log.readNextEvent()) {
      if (e->channel == "DECISION") ++decision_events;
      if (e->channel == "CMD_VEL") {
        const auto twist = msg::decode_twist(e->data, static_cast<std::size_t>(e->datalen));
        ASSERT_TRUE(twist);
        twists.push_back(*twist);
      }
    }
  }
  EXPECT_EQ(decision_events, summary["decisions"].get<int>());
  ASSERT_EQ(static_cast<int>(twists.size()),
            1 + summary["watchdog_stops"].get<int>() + summary["decisions"].get<int>() + 2);
  for (std::size_t k = twists.size() - 2; k < twists.size(); ++k) {
    EXPECT_EQ(twists[k].linear[0], 0.0);
    EXPECT_EQ(twists[k].angular[2], 0.0);
  }
  EXPECT_DOUBLE_EQ(twists[twists.size() - 3].linear[0], records.back().linear);
  bool moved = false;
  for (const auto& t : twists) moved = moved || t.linear[0] != 0.0 || t.angular[2] != 0.0;
  EXPECT_TRUE(moved);

  // The recorded LCM log replays to the explanations cpo-deploy published.
  const Result replay = run(kDeploy + " --replay " + decisions + " --json");
  ASSERT_EQ(replay.exit_code, 0) << replay.err;
  const json replayed = json::parse(replay.out);
  EXPECT_EQ(replayed["format"], "lcm-log");
  EXPECT_EQ(replayed["decisions"], decision_events);
  EXPECT_EQ(replayed["reproduced"], decision_events);
}

#endif

}  // namespace
