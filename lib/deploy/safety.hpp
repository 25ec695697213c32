#pragma once
/// cpo-deploy's safety layer (docs/deploy.md "Safety layer"): what stands between the policy's
/// action and the robot, and what the policy cannot override. Per cycle, in this order: an e-stop
/// input zeroes the command (and the runtime then stops the robot); the watchdog zeroes it when
/// the scan or the odometry is older than the watchdog period; an obstacle nearer than the stop
/// gap in the direction of motion (the scan's forward or backward cone) zeroes the linear
/// velocity; then velocity and acceleration are clamped to the robot model's limits (and the
/// operator's --max-linear / --max-angular). Every change is recorded with its reason.
/// Reads only the target's readings and the previous command: the same code on any target.
#include <string>
#include <vector>

#include "deploy/target.hpp"
#include "envs/navigation/params.hpp"

namespace cpo::deploy {

/// Why the safety layer changed a command.
enum class OverrideReason { estop, watchdog_scan, watchdog_odometry, obstacle_front, obstacle_rear, linear_limit,
                            angular_limit, linear_acceleration, angular_acceleration };
inline constexpr int kOverrideReasonCount = 9;
/// The reason's name in traces and summaries ("watchdog_scan", ...).
const char* override_reason_name(OverrideReason reason);

struct SafetyOptions {
  double max_linear = 0.22;            ///< m/s, |linear| limit (the model's, or lower)
  double max_angular = 2.84;           ///< rad/s, |angular| limit
  double max_linear_accel = 0.5;       ///< m/s^2 (the wheels' rim acceleration)
  double max_angular_accel = 6.25;     ///< rad/s^2 (2 x rim acceleration / wheel separation)
  /// s: a scanner silent this long (Readings::scan_data_stamp_s), or odometry this old, stops the
  /// robot. 0.15 s leaves 50 ms of the 200 ms budget (last good data to the stop on the wire) for
  /// the write; the LDS-01 sends a packet every 3.3 ms, so 150 ms of silence is 45 lost packets.
  /// Links that carry whole scans only (LCM at 5 Hz) need more than their period (cpo-deploy
  /// sets 0.3 s there).
  double watchdog_s = 0.15;
  /// s: a last complete turn older than this stops the robot too (a sensor alive but delivering
  /// no complete turn: every turn missing a packet). Two turns and a half at 5 Hz.
  double scan_max_age_s = 0.45;
  double stop_gap = 0.10;              ///< m between the footprint's edge and an obstacle that stops motion
  double cone_half_angle = 0.5236;     ///< rad, half-width of the forward and backward cones (30 deg)
  double moving_threshold = 0.005;     ///< m/s: slower linear commands are not motion towards anything
  /// Footprint edges relative to the LDS-01 (m, body x axis): front edge ahead, rear edge behind.
  double front_edge_from_lidar = 0.069, rear_edge_from_lidar = 0.069;
  double range_min = 0.12, range_max = 3.5;  ///< m, the LDS-01's valid returns
};

/// The options of `robot` (its velocity limits, accelerations from its wheels, its footprint
/// around the LDS-01), with the velocity limits lowered to `max_linear` / `max_angular` when
/// those are > 0 and smaller. InputError(--max-linear / --max-angular) when one is above the
/// model's limit or not finite.
SafetyOptions safety_options(const envs::navigation::RobotModel& robot, double max_linear = 0.0,
                             double max_angular = 0.0);

/// One override of one cycle.
struct Override {
  OverrideReason reason;
  std::string detail;  ///< e.g. "scan 0.213 s old", "obstacle 0.142 m ahead", "0.300 -> 0.220 m/s"
};

/// A command after the safety layer.
struct SafeCommand {
  double linear = 0.0, angular = 0.0;  ///< m/s, rad/s: what is sent
  std::vector<Override> overrides;     ///< empty when the proposal went through unchanged
  bool stale = false;                  ///< the watchdog fired (a sensor is older than watchdog_s)
  bool estop = false;                  ///< an e-stop input is active
};

/// Range (m) of the nearest valid return of `scan` within the cone of half-width `half_angle`
/// around `centre_rad` (0 ahead, pi behind, counter-clockwise); +inf when none.
double nearest_in_cone(const envs::navigation::lds01::Scan& scan, double centre_rad, double half_angle,
                       double range_min, double range_max);

class SafetyLayer {
 public:
  explicit SafetyLayer(SafetyOptions options);
  const SafetyOptions& options() const { return options_; }

  /// Whether a reading stamped `stamp_s` is stale at `now_s` (never received, or watchdog_s old or
  /// older).
  bool stale(double stamp_s, double now_s) const;
  /// Whether the watchdog stops the robot at `now_s`: the scanner silent, its last complete turn
  /// older than scan_max_age_s, or the odometry stale.
  bool watchdog_fires(const Readings& readings, double now_s) const;
  /// The time (s, loop clock) at which the watchdog fires unless fresh data arrives first: the
  /// earliest of the scanner's data stamp and the odometry stamp plus watchdog_s and the last
  /// turn's stamp plus scan_max_age_s (now_s when one was never received).
  double watchdog_deadline(const Readings& readings, double now_s) const;

  /// Applies the layer to the policy's proposal (m/s, rad/s) at loop time `now_s`, `dt_s` after
  /// the previous command (the acceleration limits' interval; <= 0: the first command, from 0).
  SafeCommand apply(const Readings& readings, double proposed_linear, double proposed_angular, double now_s,
                    double dt_s);
  /// Records that a zero command was sent outside apply() (a stop): the next acceleration limit
  /// starts from rest.
  void reset_to_rest() { last_linear_ = last_angular_ = 0.0; }
  double last_linear() const { return last_linear_; }
  double last_angular() const { return last_angular_; }

 private:
  /// The scanner's watchdog state: fresh, never received, silent for watchdog_s, or no complete
  /// turn for scan_max_age_s (the one test apply() and watchdog_fires() share).
  enum class ScanState { fresh, never, silent, no_turn };
  ScanState scan_state(const Readings& readings, double now_s) const;
  SafetyOptions options_;
  double last_linear_ = 0.0, last_angular_ = 0.0;
};

}  // namespace cpo::deploy
