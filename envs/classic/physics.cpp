#include <algorithm>
#include <cmath>
#include <numbers>

#include "envs/classic/cartpole.hpp"
#include "envs/classic/pendulum.hpp"

namespace cpo::envs::classic {

CartPoleState cartpole_reset(Rng& rng) {
  CartPoleState state;
  state.x = rng.uniform(-0.05, 0.05);
  state.x_dot = rng.uniform(-0.05, 0.05);
  state.theta = rng.uniform(-0.05, 0.05);
  state.theta_dot = rng.uniform(-0.05, 0.05);
  return state;
}

CartPoleState cartpole_step(const CartPoleParams& p, const CartPoleState& s, int action) {
  const double force = action == 1 ? p.force_mag : -p.force_mag;
  const double cos_theta = std::cos(s.theta);
  const double sin_theta = std::sin(s.theta);
  const double total_mass = p.mass_cart + p.mass_pole;
  const double pole_mass_length = p.mass_pole * p.length;
  const double temp = (force + pole_mass_length * s.theta_dot * s.theta_dot * sin_theta) / total_mass;
  const double theta_acc =
      (p.gravity * sin_theta - cos_theta * temp) /
      (p.length * (4.0 / 3.0 - p.mass_pole * cos_theta * cos_theta / total_mass));
  const double x_acc = temp - pole_mass_length * theta_acc * cos_theta / total_mass;
  // Gymnasium's default "euler" integrator updates positions with the old velocities.
  CartPoleState next;
  next.x = s.x + p.tau * s.x_dot;
  next.x_dot = s.x_dot + p.tau * x_acc;
  next.theta = s.theta + p.tau * s.theta_dot;
  next.theta_dot = s.theta_dot + p.tau * theta_acc;
  return next;
}

bool cartpole_terminated(const CartPoleParams& p, const CartPoleState& s) {
  return s.x < -p.x_threshold || s.x > p.x_threshold || s.theta < -p.theta_threshold ||
         s.theta > p.theta_threshold;
}

PendulumState pendulum_reset(Rng& rng) {
  PendulumState state;
  state.theta = rng.uniform(-std::numbers::pi, std::numbers::pi);
  state.theta_dot = rng.uniform(-1.0, 1.0);
  return state;
}

double angle_normalize(double theta) {
  const double period = 2.0 * std::numbers::pi;
  const double shifted = theta + std::numbers::pi;
  return shifted - period * std::floor(shifted / period) - std::numbers::pi;
}

double pendulum_cost(const PendulumState& s, double torque) {
  const double theta = angle_normalize(s.theta);
  return theta * theta + 0.1 * s.theta_dot * s.theta_dot + 0.001 * torque * torque;
}

PendulumState pendulum_step(const PendulumParams& p, const PendulumState& s, double torque) {
  const double u = std::clamp(torque, -p.max_torque, p.max_torque);
  // Semi-implicit: the new velocity drives the new angle.
  const double theta_dot =
      std::clamp(s.theta_dot + (3.0 * p.gravity / (2.0 * p.length) * std::sin(s.theta) +
                                3.0 / (p.mass * p.length * p.length) * u) * p.dt,
                 -p.max_speed, p.max_speed);
  return {s.theta + theta_dot * p.dt, theta_dot};
}

}  // namespace cpo::envs::classic
