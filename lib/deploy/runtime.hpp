#pragma once
/// cpo-deploy's loop (docs/deploy.md "The loop"): at a fixed rate, read the target's sensors,
/// build the observation with the navigation env's feature code, let the policy propose, explain
/// the decision from the observation, pass it through the safety layer, send the command, and
/// append the decision to the trace. Between cycles it waits in target.poll, waking early when
/// the watchdog's deadline comes first, so a stale sensor stops the robot at the deadline rather
/// than at the next cycle. Every exit path (goal, duration, e-stop, signal, LinkError, any
/// exception) calls target.stop().
#include <csignal>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/json.hpp"
#include "deploy/decision.hpp"
#include "deploy/safety.hpp"
#include "deploy/target.hpp"
#include "deploy/trace.hpp"

namespace cpo::deploy {

struct RuntimeOptions {
  double rate_hz = 10.0;          ///< decisions per second
  double duration_s = 0.0;        ///< > 0: end after this long (loop clock); 0: until the goal
  double goal_x = 0.0, goal_y = 0.0;  ///< m, odometry frame
  double goal_tolerance = 0.2;    ///< m; the run ends when the odometry pose is this near the goal
  bool explain = true;            ///< explain every decision (--no-explain: not)
  std::uint64_t seed = 0;         ///< the explainer's streams: decision n uses Rng::stream(seed, n)
  std::optional<std::filesystem::path> trace;  ///< the audit trace file (absent: none)
  /// Set asynchronously (a signal handler) to end the run: checked after every poll.
  const volatile std::sig_atomic_t* stop_flag = nullptr;
  /// Called with each decision's trace record after its command was sent (the LCM target
  /// publishes it on the decision channel).
  std::function<void(const TraceRecord&)> on_decision;
};

/// Why a run ended.
enum class EndReason { goal, duration, estop, signal, link_error };
const char* end_reason_name(EndReason reason);

struct RuntimeSummary {
  EndReason ended_by = EndReason::duration;
  std::string error;                 ///< the LinkError's message (ended_by link_error)
  std::int64_t decisions = 0;
  std::int64_t cycles_overridden = 0;   ///< decisions the safety layer changed
  std::map<std::string, std::int64_t> overrides;  ///< by reason (a decision may have several)
  std::int64_t watchdog_stops = 0;   ///< zero commands sent at a watchdog deadline between cycles
  std::int64_t deadline_misses = 0;  ///< cycles whose command went out after the cycle's end, and skipped cycles
  double duration_s = 0.0;           ///< loop clock from start to end
  double goal_distance_m = 0.0;      ///< from the last odometry pose
  /// Wall-clock latencies (ms): from the cycle's readings to the command sent, and the decision
  /// (policy + explanation) alone.
  std::vector<double> sensor_to_command_ms, decision_ms;
  /// Per watchdog stop between cycles: ms on the loop clock from the stale sensor's last reading
  /// to the zero command.
  std::vector<double> watchdog_stop_delay_ms;
  LinkStats link;
  std::string target;
};
/// {"target", "ended_by", "decisions", "overrides": {reason: count}, "cycles_overridden",
/// "watchdog_stops", "deadline_misses", "duration_s", "goal_distance_m", "latency_ms":
/// {"sensor_to_command": {"p50", "p99", "max"}, "decision": {...}}, "link": {...}}.
json summary_to_json(const RuntimeSummary& summary);

class Runtime {
 public:
  /// `maker` and `target` must outlive the runtime. InputError for a rate that is not > 0.
  Runtime(DecisionMaker& maker, Target& target, SafetyLayer safety, RuntimeOptions options);
  /// Runs until the goal, the duration, an e-stop or the stop flag. A LinkError stops the robot
  /// and is rethrown after the summary is filled (summary() then says so); so is any exception.
  RuntimeSummary run();
  const RuntimeSummary& summary() const { return summary_; }

 private:
  void cycle(double tick_s, double previous_command_s);
  void watchdog_stop(double now_s);
  bool stop_requested() const { return options_.stop_flag && *options_.stop_flag != 0; }

  DecisionMaker& maker_;
  Target& target_;
  SafetyLayer safety_;
  RuntimeOptions options_;
  std::optional<TraceWriter> trace_;
  Readings readings_;
  RuntimeSummary summary_;
  double start_s_ = 0.0;
  double last_command_s_ = -1.0;
  bool watchdog_stopped_ = false;
  bool ended_ = false;
};

}  // namespace cpo::deploy
