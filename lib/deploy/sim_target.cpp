#include "deploy/sim_target.hpp"

#include <algorithm>

namespace cpo::deploy {

namespace nav = envs::navigation;

SimTarget::SimTarget(SimTargetOptions options) : options_(std::move(options)), sim_(options_.robot) {
  nav::register_navigation_mechanisms();
  sim_.reset(nav::condition_params(options_.condition), options_.seed);
}

void SimTarget::start() {
  linear_ = angular_ = 0.0;
  torque_on_ = true;
}

void SimTarget::report(Readings& readings) const {
  const double now = sim_.time();
  if (options_.odometry_unplugged_at_s < 0.0 || now < options_.odometry_unplugged_at_s) {
    readings.odometry = sim_.odometry();
    readings.odometry_stamp_s = now;
    ++readings.odometry_count;
  }
  const bool lidar_alive = options_.lidar_unplugged_at_s < 0.0 || now < options_.lidar_unplugged_at_s;
  // The turret streams the turn in progress all the time (a real LDS-01 sends a packet every
  // 3.3 ms); the simulator completes a whole turn every other step.
  if (lidar_alive) readings.scan_data_stamp_s = now;
  if (sim_.new_scan() && lidar_alive) {
    readings.scan = sim_.latest_scan();
    readings.scan_stamp_s = now;
    ++readings.scan_count;
  }
  readings.gesture = sim_.camera_observation(sim_.scm_values());
  readings.gesture_stamp_s = now;
  if (options_.estop_at_s >= 0.0 && now >= options_.estop_at_s) readings.estop = true;
}

void SimTarget::poll(double until_s, Readings& readings) {
  // The sensors' state at the start (the reset's scan and odometry) is reported once.
  if (readings.odometry_count == 0 && readings.scan_count == 0 && sim_.steps() == 0) report(readings);
  const double dt = sim_.world().control_dt;
  clock_s_ = std::max(clock_s_, until_s);
  while (sim_.time() + dt <= clock_s_ + 1e-9) {
    const nav::SimStep step = sim_.step_cmd_vel(torque_on_ ? linear_ : 0.0, torque_on_ ? angular_ : 0.0);
    if (step.collided) ++collisions_;
    if (step.reached_goal) reached_goal_ = true;
    report(readings);
  }
}

void SimTarget::command(double linear_mps, double angular_rps) {
  linear_ = linear_mps;
  angular_ = angular_rps;
  stats_.bytes_out += 2 * sizeof(double);
}

void SimTarget::stop() noexcept {
  linear_ = angular_ = 0.0;
  torque_on_ = false;
  ++stops_;
}

}  // namespace cpo::deploy
