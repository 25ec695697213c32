#include "deploy/safety.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>

#include "core/error.hpp"

namespace cpo::deploy {

namespace {

std::string format(const char* pattern, double a, double b = 0.0) {
  char text[96];
  std::snprintf(text, sizeof text, pattern, a, b);
  return text;
}

double limit_option(double requested, double model_limit, const char* flag, const char* unit) {
  if (!std::isfinite(requested) || requested < 0.0)
    throw InputError("<command line>", flag, std::string("a finite limit > 0 in ") + unit);
  if (requested == 0.0) return model_limit;
  if (requested > model_limit)
    throw InputError("<command line>", flag,
                     format("a limit <= the robot model's %.3g ", model_limit) + unit + format(", got %.3g", requested));
  return requested;
}

}  // namespace

const char* override_reason_name(OverrideReason reason) {
  switch (reason) {
    case OverrideReason::estop: return "estop";
    case OverrideReason::watchdog_scan: return "watchdog_scan";
    case OverrideReason::watchdog_odometry: return "watchdog_odometry";
    case OverrideReason::obstacle_front: return "obstacle_front";
    case OverrideReason::obstacle_rear: return "obstacle_rear";
    case OverrideReason::linear_limit: return "linear_limit";
    case OverrideReason::angular_limit: return "angular_limit";
    case OverrideReason::linear_acceleration: return "linear_acceleration";
    case OverrideReason::angular_acceleration: return "angular_acceleration";
  }
  return "unknown";
}

SafetyOptions safety_options(const envs::navigation::RobotModel& robot, double max_linear, double max_angular) {
  SafetyOptions options;
  options.max_linear = limit_option(max_linear, robot.max_linear, "--max-linear", "m/s");
  options.max_angular = limit_option(max_angular, robot.max_angular, "--max-angular", "rad/s");
  options.max_linear_accel = robot.wheel_accel;
  options.max_angular_accel = 2.0 * robot.wheel_accel / robot.wheel_separation;
  options.front_edge_from_lidar = robot.footprint_x_max - robot.lidar_x;
  options.rear_edge_from_lidar = robot.lidar_x - robot.footprint_x_min;
  const envs::navigation::LidarParams lidar;
  options.range_min = lidar.range_min;
  options.range_max = lidar.range_max;
  return options;
}

double nearest_in_cone(const envs::navigation::lds01::Scan& scan, double centre_rad, double half_angle,
                       double range_min, double range_max) {
  double nearest = std::numeric_limits<double>::infinity();
  const int centre = static_cast<int>(std::lround(centre_rad * 180.0 / std::numbers::pi));
  const int half = static_cast<int>(std::floor(half_angle * 180.0 / std::numbers::pi + 1e-9));
  for (int offset = -half; offset <= half; ++offset) {
    const int beam = ((centre + offset) % envs::navigation::lds01::kBeams + envs::navigation::lds01::kBeams) %
                     envs::navigation::lds01::kBeams;
    const std::uint16_t mm = scan.range_mm[static_cast<std::size_t>(beam)];
    if (mm == 0) continue;  // no valid return (the LDS-01 reads 0 below range_min and beyond range_max)
    const double range = mm / 1000.0;
    if (range < range_min || range > range_max) continue;
    nearest = std::min(nearest, range);
  }
  return nearest;
}

SafetyLayer::SafetyLayer(SafetyOptions options) : options_(options) {}

bool SafetyLayer::stale(double stamp_s, double now_s) const {
  return stamp_s < 0.0 || now_s - stamp_s >= options_.watchdog_s - 1e-9;  // 1 ns: clock arithmetic
}

SafetyLayer::ScanState SafetyLayer::scan_state(const Readings& readings, double now_s) const {
  if (readings.scan_stamp_s < 0.0) return ScanState::never;
  if (stale(readings.scan_data_stamp_s, now_s)) return ScanState::silent;
  if (now_s - readings.scan_stamp_s >= options_.scan_max_age_s - 1e-9) return ScanState::no_turn;
  return ScanState::fresh;
}

bool SafetyLayer::watchdog_fires(const Readings& readings, double now_s) const {
  return scan_state(readings, now_s) != ScanState::fresh || stale(readings.odometry_stamp_s, now_s);
}

double SafetyLayer::watchdog_deadline(const Readings& readings, double now_s) const {
  if (readings.scan_stamp_s < 0.0 || readings.scan_data_stamp_s < 0.0 || readings.odometry_stamp_s < 0.0) return now_s;
  return std::min({readings.scan_data_stamp_s + options_.watchdog_s, readings.odometry_stamp_s + options_.watchdog_s,
                   readings.scan_stamp_s + options_.scan_max_age_s});
}

SafeCommand SafetyLayer::apply(const Readings& readings, double proposed_linear, double proposed_angular, double now_s,
                               double dt_s) {
  SafeCommand out;
  out.linear = std::isfinite(proposed_linear) ? proposed_linear : 0.0;
  out.angular = std::isfinite(proposed_angular) ? proposed_angular : 0.0;
  const auto zero = [&out] { out.linear = out.angular = 0.0; };

  if (readings.estop) {
    out.estop = true;
    out.overrides.push_back({OverrideReason::estop, "e-stop input"});
    zero();
  }
  const ScanState scan = scan_state(readings, now_s);
  out.stale = scan != ScanState::fresh;
  switch (scan) {
    case ScanState::fresh:
      break;
    case ScanState::never:
      out.overrides.push_back({OverrideReason::watchdog_scan, "no scan received"});
      break;
    case ScanState::silent:
      out.overrides.push_back({OverrideReason::watchdog_scan,
                               format("scanner silent for %.3f s", now_s - readings.scan_data_stamp_s)});
      break;
    case ScanState::no_turn:
      out.overrides.push_back({OverrideReason::watchdog_scan,
                               format("no complete turn for %.3f s", now_s - readings.scan_stamp_s)});
      break;
  }
  if (stale(readings.odometry_stamp_s, now_s)) {
    out.stale = true;
    out.overrides.push_back({OverrideReason::watchdog_odometry,
                             readings.odometry_stamp_s < 0.0
                                 ? std::string("no odometry received")
                                 : format("odometry %.3f s old", now_s - readings.odometry_stamp_s)});
  }
  if (out.stale) zero();

  // Motion towards an obstacle nearer than the stop gap: the linear part stops, turning in place
  // stays allowed so the policy can turn away.
  if (!out.stale && std::abs(out.linear) > options_.moving_threshold) {
    const bool forward = out.linear > 0.0;
    const double edge = forward ? options_.front_edge_from_lidar : options_.rear_edge_from_lidar;
    const double nearest = nearest_in_cone(readings.scan, forward ? 0.0 : std::numbers::pi, options_.cone_half_angle,
                                           options_.range_min, options_.range_max);
    if (nearest - edge < options_.stop_gap) {
      out.overrides.push_back({forward ? OverrideReason::obstacle_front : OverrideReason::obstacle_rear,
                               format(forward ? "obstacle %.3f m ahead of the footprint" : "obstacle %.3f m behind the footprint",
                                      nearest - edge)});
      out.linear = 0.0;
    }
  }

  const auto clamp_to = [&out](double& value, double limit, OverrideReason reason, const char* unit) {
    if (std::abs(value) <= limit) return;
    const double clamped = std::clamp(value, -limit, limit);
    out.overrides.push_back({reason, format("%.3f -> %.3f ", value, clamped) + unit});
    value = clamped;
  };
  clamp_to(out.linear, options_.max_linear, OverrideReason::linear_limit, "m/s");
  clamp_to(out.angular, options_.max_angular, OverrideReason::angular_limit, "rad/s");

  // Acceleration: towards the new command by at most accel x dt from the last command sent. A stop
  // (e-stop, watchdog) is exempt: zero velocity is always allowed at once.
  if (!out.estop && !out.stale) {
    const double dt = dt_s > 0.0 ? dt_s : 0.0;
    const auto ramp_to = [&out, dt](double& value, double last, double accel, OverrideReason reason, const char* unit) {
      const double step = accel * dt;
      if (std::abs(value - last) <= step + 1e-12) return;
      const double ramped = value > last ? last + step : last - step;
      // Slowing down towards zero is never limited (braking to rest is what safety wants).
      if (std::abs(value) < std::abs(last) && value * last >= 0.0) return;
      out.overrides.push_back({reason, format("%.3f -> %.3f ", value, ramped) + unit});
      value = ramped;
    };
    ramp_to(out.linear, last_linear_, options_.max_linear_accel, OverrideReason::linear_acceleration, "m/s");
    ramp_to(out.angular, last_angular_, options_.max_angular_accel, OverrideReason::angular_acceleration, "rad/s");
  }
  last_linear_ = out.linear;
  last_angular_ = out.angular;
  return out;
}

}  // namespace cpo::deploy
