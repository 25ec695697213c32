#include "deploy/runtime.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "core/rng.hpp"
#include "deploy/sim_target.hpp"
#include "../core/temp_dir.hpp"

namespace cpo::deploy {
namespace {

const std::filesystem::path kRun = std::filesystem::path(CPO_TEST_DATA_DIR) / "deploy" / "navigation_ppo";

/// A robot on a fake clock: poll(until) jumps the clock to `until`, delivering a scan and an
/// odometry reading at every multiple of `sample_period` up to `data_until` (then the sensors are
/// unplugged). Records every command with its time.
class FakeTarget final : public Target {
 public:
  double clock = 0.0, sample_period = 0.05, data_until = 1e9, next_sample = 0.0;
  double command_takes_s = 0.0;        ///< clock advance per command (a slow link)
  double estop_at = -1.0;              ///< raise the e-stop input at this time
  double fail_at = -1.0;               ///< command() throws LinkError from this time on
  struct Sent { double time, linear, angular; };
  std::vector<Sent> sent;
  int stops = 0, starts = 0;
  double last_sample = -1.0;

  std::string name() const override { return "fake"; }
  void start() override { ++starts; }
  void poll(double until_s, Readings& r) override {
    while (next_sample <= until_s + 1e-12 && next_sample <= data_until + 1e-12) {
      r.scan_stamp_s = r.scan_data_stamp_s = r.odometry_stamp_s = last_sample = next_sample;
      ++r.scan_count;
      ++r.odometry_count;
      next_sample += sample_period;
    }
    clock = std::max(clock, until_s);
    if (estop_at >= 0.0 && clock >= estop_at) r.estop = true;
  }
  void command(double linear, double angular) override {
    if (fail_at >= 0.0 && clock >= fail_at) throw LinkError("fake: write failed");
    sent.push_back({clock, linear, angular});
    clock += command_takes_s;
  }
  void stop() noexcept override { ++stops; }
  double clock_s() const override { return clock; }
};

class RuntimeTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { maker_ = new DecisionMaker(kRun); }
  static void TearDownTestSuite() { delete maker_; }
  static RuntimeOptions options(double duration) {
    RuntimeOptions o;
    o.duration_s = duration;
    o.goal_x = 1.5;  // straight ahead of the fake robot at the origin
    o.goal_y = 0.0;
    o.explain = false;
    return o;
  }
  static SafetyLayer safety() { return SafetyLayer(safety_options(maker_->robot())); }
  static DecisionMaker* maker_;
};
DecisionMaker* RuntimeTest::maker_ = nullptr;

TEST_F(RuntimeTest, RunsAtTheRateAndStopsAtTheEnd) {
  FakeTarget target;
  Runtime runtime(*maker_, target, safety(), options(2.0));
  const RuntimeSummary summary = runtime.run();
  EXPECT_EQ(summary.ended_by, EndReason::duration);
  EXPECT_EQ(summary.decisions, 20);  // 10 Hz for 2 s
  EXPECT_EQ(summary.deadline_misses, 0);
  EXPECT_EQ(summary.watchdog_stops, 0);
  EXPECT_EQ(target.stops, 1);
  ASSERT_EQ(target.sent.size(), 20u);
  for (std::size_t k = 0; k < target.sent.size(); ++k) EXPECT_NEAR(target.sent[k].time, 0.1 * static_cast<double>(k), 1e-9);
  EXPECT_EQ(summary.sensor_to_command_ms.size(), 20u);
  // The policy moves the robot (the acceleration limit lets it go from the first command on).
  double moved = 0.0;
  for (const auto& s : target.sent) moved += std::abs(s.linear) + std::abs(s.angular);
  EXPECT_GT(moved, 0.0);
}

TEST_F(RuntimeTest, WatchdogStopIsOnTheWireWithin200msEveryTime) {
  // 20 trials with the sensors unplugged at random times between cycles: the zero command goes out
  // at the watchdog deadline (watchdog_s = 150 ms after the last reading: within the 200 ms
  // budget), not at the next 10 Hz cycle.
  Rng rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    FakeTarget target;
    target.data_until = rng.uniform(0.5, 1.5);
    Runtime runtime(*maker_, target, safety(), options(2.0));
    const RuntimeSummary summary = runtime.run();
    // Between cycles (watchdog_stops), or by the cycle itself when the deadline falls on a tick.
    ASSERT_GE(summary.overrides.count("watchdog_scan"), 1u) << trial;
    const double deadline = target.last_sample + safety().options().watchdog_s;
    bool stopped = false;
    for (const auto& s : target.sent) {
      if (s.time < deadline - 1e-9) continue;
      if (!stopped) {
        EXPECT_LE(s.time - target.last_sample, 0.2 + 1e-9) << trial;
        stopped = true;
      }
      EXPECT_EQ(s.linear, 0.0) << trial << " at " << s.time;
      EXPECT_EQ(s.angular, 0.0) << trial << " at " << s.time;
    }
    EXPECT_TRUE(stopped) << trial;
    for (double delay : summary.watchdog_stop_delay_ms) EXPECT_LE(delay, 200.0 + 1e-6) << trial;
  }
}

TEST_F(RuntimeTest, EstopInputZeroesAndStops) {
  FakeTarget target;
  target.estop_at = 0.55;
  Runtime runtime(*maker_, target, safety(), options(5.0));
  const RuntimeSummary summary = runtime.run();
  EXPECT_EQ(summary.ended_by, EndReason::estop);
  ASSERT_FALSE(target.sent.empty());
  EXPECT_EQ(target.sent.back().linear, 0.0);
  EXPECT_EQ(target.sent.back().angular, 0.0);
  EXPECT_NEAR(target.sent.back().time, 0.6, 1e-9);
  EXPECT_EQ(summary.overrides.at("estop"), 1);
  EXPECT_EQ(target.stops, 1);
}

TEST_F(RuntimeTest, LinkErrorStopsTheRobotAndIsRethrown) {
  FakeTarget target;
  target.fail_at = 0.3;
  Runtime runtime(*maker_, target, safety(), options(5.0));
  EXPECT_THROW(runtime.run(), LinkError);
  EXPECT_EQ(target.stops, 1);
  EXPECT_EQ(runtime.summary().ended_by, EndReason::link_error);
  EXPECT_EQ(runtime.summary().error, "fake: write failed");
  EXPECT_EQ(runtime.summary().decisions, 3);
}

TEST_F(RuntimeTest, StopFlagEndsTheRunWithAStop) {
  FakeTarget target;
  volatile std::sig_atomic_t flag = 0;
  RuntimeOptions o = options(5.0);
  o.stop_flag = &flag;
  o.on_decision = [&flag](const TraceRecord& record) {
    if (record.decision == 4) flag = 1;
  };
  Runtime runtime(*maker_, target, safety(), o);
  const RuntimeSummary summary = runtime.run();
  EXPECT_EQ(summary.ended_by, EndReason::signal);
  EXPECT_EQ(summary.decisions, 5);
  EXPECT_EQ(target.stops, 1);
}

TEST_F(RuntimeTest, SlowCyclesAreCountedAsDeadlineMisses) {
  FakeTarget target;
  target.command_takes_s = 0.15;  // every command overruns its 100 ms cycle
  Runtime runtime(*maker_, target, safety(), options(1.0));
  const RuntimeSummary summary = runtime.run();
  EXPECT_GT(summary.deadline_misses, 0);
  EXPECT_LT(summary.decisions, 10);
}

TEST_F(RuntimeTest, ShippedPolicyReachesTheGoalInTheSim) {
  SimTargetOptions sim_options;
  sim_options.seed = 3;
  sim_options.robot = maker_->robot();
  SimTarget target(sim_options);
  RuntimeOptions o = options(0.0);
  o.goal_x = target.goal_x();
  o.goal_y = target.goal_y();
  o.explain = true;
  test::TempDir dir;
  o.trace = dir.path() / "trace.jsonl";
  Runtime runtime(*maker_, target, safety(), o);
  const RuntimeSummary summary = runtime.run();
  EXPECT_EQ(summary.ended_by, EndReason::goal);
  EXPECT_LE(summary.goal_distance_m, 0.2);
  EXPECT_EQ(target.collisions(), 0);
  EXPECT_FALSE(target.torque_on());
  const std::vector<TraceRecord> records = read_trace(*o.trace);
  ASSERT_EQ(static_cast<std::int64_t>(records.size()), summary.decisions);
  for (const TraceRecord& r : records) ASSERT_TRUE(r.explanation.has_value());
}

TEST_F(RuntimeTest, RejectsABadRate) {
  FakeTarget target;
  RuntimeOptions o = options(1.0);
  o.rate_hz = 0.0;
  EXPECT_THROW(Runtime(*maker_, target, safety(), o), InputError);
}

}  // namespace
}  // namespace cpo::deploy
