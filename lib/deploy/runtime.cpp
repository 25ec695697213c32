#include "deploy/runtime.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "core/rng.hpp"
#include "core/stats.hpp"

namespace cpo::deploy {

const char* end_reason_name(EndReason reason) {
  switch (reason) {
    case EndReason::goal: return "goal";
    case EndReason::duration: return "duration";
    case EndReason::estop: return "estop";
    case EndReason::signal: return "signal";
    case EndReason::link_error: return "link_error";
  }
  return "unknown";
}

namespace {

json latency_json(const std::vector<double>& values) {
  if (values.empty()) return {{"p50", nullptr}, {"p99", nullptr}, {"max", nullptr}, {"count", 0}};
  return {{"p50", percentile(values, 50.0)},
          {"p99", percentile(values, 99.0)},
          {"max", *std::max_element(values.begin(), values.end())},
          {"count", values.size()}};
}

}  // namespace

json summary_to_json(const RuntimeSummary& summary) {
  json overrides = json::object();
  for (int r = 0; r < kOverrideReasonCount; ++r) {
    const char* name = override_reason_name(static_cast<OverrideReason>(r));
    const auto found = summary.overrides.find(name);
    overrides[name] = found == summary.overrides.end() ? 0 : found->second;
  }
  json document = {{"target", summary.target},
                   {"ended_by", end_reason_name(summary.ended_by)},
                   {"decisions", summary.decisions},
                   {"cycles_overridden", summary.cycles_overridden},
                   {"overrides", overrides},
                   {"watchdog_stops", summary.watchdog_stops},
                   {"deadline_misses", summary.deadline_misses},
                   {"duration_s", summary.duration_s},
                   {"goal_distance_m", summary.goal_distance_m},
                   {"latency_ms",
                    {{"sensor_to_command", latency_json(summary.sensor_to_command_ms)},
                     {"decision", latency_json(summary.decision_ms)},
                     {"watchdog_stop_delay", latency_json(summary.watchdog_stop_delay_ms)}}},
                   {"link",
                    {{"bytes_in", summary.link.bytes_in},
                     {"bytes_out", summary.link.bytes_out},
                     {"bad_packets", summary.link.bad_packets},
                     {"resyncs", summary.link.resyncs},
                     {"timeouts", summary.link.timeouts},
                     {"retries", summary.link.retries},
                     {"device_errors", summary.link.device_errors}}}};
  if (!summary.error.empty()) document["error"] = summary.error;
  return document;
}

Runtime::Runtime(DecisionMaker& maker, Target& target, SafetyLayer safety, RuntimeOptions options)
    : maker_(maker), target_(target), safety_(std::move(safety)), options_(std::move(options)) {
  if (!std::isfinite(options_.rate_hz) || options_.rate_hz <= 0.0)
    throw InputError("<command line>", "--rate", "a rate > 0 Hz");
  if (!std::isfinite(options_.duration_s) || options_.duration_s < 0.0)
    throw InputError("<command line>", "--duration", "a duration >= 0 s (0: until the goal)");
  if (options_.trace) trace_.emplace(*options_.trace);
}

void Runtime::watchdog_stop(double now_s) {
  target_.command(0.0, 0.0);
  safety_.reset_to_rest();
  watchdog_stopped_ = true;
  ++summary_.watchdog_stops;
  // How long after the last good reading of the stale sensor the stop went out (loop clock).
  const double scan_age = readings_.scan_data_stamp_s < 0.0 ? 0.0 : now_s - readings_.scan_data_stamp_s;
  const double odometry_age = readings_.odometry_stamp_s < 0.0 ? 0.0 : now_s - readings_.odometry_stamp_s;
  summary_.watchdog_stop_delay_ms.push_back(1000.0 * std::max(scan_age, odometry_age));
  last_command_s_ = now_s;
}

void Runtime::cycle(double tick_s, double period_s) {
  const double now = target_.clock_s();
  if (options_.duration_s > 0.0 && now - start_s_ >= options_.duration_s - 1e-9) {
    summary_.ended_by = EndReason::duration;
    ended_ = true;
    return;
  }
  if (readings_.odometry_stamp_s >= 0.0 &&
      std::hypot(options_.goal_x - readings_.odometry.x, options_.goal_y - readings_.odometry.y) <= options_.goal_tolerance) {
    summary_.ended_by = EndReason::goal;
    ended_ = true;
    return;
  }

  const double wall_start = now_s();
  const std::int64_t n = summary_.decisions;
  const Eigen::VectorXd obs = build_observation(maker_.env().sim().lidar(), readings_, options_.goal_x, options_.goal_y);
  const std::uint64_t seed = splitmix64(options_.seed ^ (0x9E3779B97F4A7C15ULL * static_cast<std::uint64_t>(n + 1)));
  Proposal proposal = maker_.decide(obs, options_.explain, seed);
  const double dt = last_command_s_ >= 0.0 ? now - last_command_s_ : period_s;
  const SafeCommand safe = safety_.apply(readings_, proposal.linear, proposal.angular, now, dt);
  target_.command(safe.linear, safe.angular);
  last_command_s_ = now;
  watchdog_stopped_ = safe.stale;
  summary_.sensor_to_command_ms.push_back(1000.0 * (now_s() - wall_start));
  summary_.decision_ms.push_back(1000.0 * proposal.decision_seconds);
  if (target_.clock_s() > tick_s + period_s + 1e-9) ++summary_.deadline_misses;
  ++summary_.decisions;

  TraceRecord record;
  record.decision = n;
  record.time_s = now - start_s_;
  record.observation = obs;
  record.action = proposal.action;
  record.proposed_linear = proposal.linear;
  record.proposed_angular = proposal.angular;
  record.linear = safe.linear;
  record.angular = safe.angular;
  for (const Override& o : safe.overrides) {
    record.overrides.push_back({override_reason_name(o.reason), o.detail});
    ++summary_.overrides[override_reason_name(o.reason)];
  }
  if (!safe.overrides.empty()) ++summary_.cycles_overridden;
  if (proposal.explanation) record.explanation = decision_explanation_to_json(*proposal.explanation);
  if (trace_) trace_->write(record);
  if (options_.on_decision) options_.on_decision(record);

  if (safe.estop) {
    summary_.ended_by = EndReason::estop;
    ended_ = true;
  }
}

RuntimeSummary Runtime::run() {
  summary_ = RuntimeSummary{};
  summary_.target = target_.name();
  ended_ = false;
  const double period = 1.0 / options_.rate_hz;
  try {
    target_.start();
    start_s_ = target_.clock_s();
    target_.poll(start_s_, readings_);
    std::int64_t k = 0;
    double tick = start_s_;
    while (!ended_) {
      // Wait for the tick; wake at the watchdog's deadline when it comes first.
      for (double now = target_.clock_s(); now < tick && !ended_; now = target_.clock_s()) {
        if (!watchdog_stopped_ && safety_.watchdog_fires(readings_, now)) {
          watchdog_stop(now);
          continue;
        }
        double wake = tick;
        if (!watchdog_stopped_) wake = std::min(wake, safety_.watchdog_deadline(readings_, now));
        target_.poll(wake > now ? wake : tick, readings_);
        if (stop_requested()) {
          summary_.ended_by = EndReason::signal;
          ended_ = true;
        }
      }
      if (ended_) break;
      if (stop_requested()) {
        summary_.ended_by = EndReason::signal;
        break;
      }
      cycle(tick, period);
      if (ended_) break;
      tick = start_s_ + static_cast<double>(++k) * period;
      // A cycle that ran past later ticks: those are skipped, and counted as missed.
      const double now = target_.clock_s();
      if (now > tick + 1e-9) {
        const auto skipped = static_cast<std::int64_t>(std::floor((now - tick) / period)) + 1;
        summary_.deadline_misses += skipped;
        k += skipped;
        tick = start_s_ + static_cast<double>(k) * period;
      }
    }
  } catch (const LinkError& error) {
    target_.stop();
    summary_.ended_by = EndReason::link_error;
    summary_.error = error.what();
    summary_.duration_s = target_.clock_s() - start_s_;
    summary_.link = target_.stats();
    throw;
  } catch (...) {
    target_.stop();
    throw;
  }
  target_.stop();
  summary_.duration_s = target_.clock_s() - start_s_;
  summary_.goal_distance_m = std::hypot(options_.goal_x - readings_.odometry.x, options_.goal_y - readings_.odometry.y);
  summary_.link = target_.stats();
  return summary_;
}

}  // namespace cpo::deploy
