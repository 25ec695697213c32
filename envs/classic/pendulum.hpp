#pragma once
/// Pendulum-v1 exactly as Gymnasium (classic_control/pendulum.py): a torque-limited swing-up,
/// semi-implicit Euler at 20 Hz, reward −(θ² + 0.1 θ̇² + 0.001 u²) with θ normalized to
/// [−π, π), θ̇ clipped to ±8 rad/s, torque clipped to ±2 N·m, never terminates, truncation at
/// 200 steps, reset θ ~ U(−π, π), θ̇ ~ U(−1, 1).
#include "core/rng.hpp"

namespace cpo::envs::classic {

/// Physical constants (SI units).
struct PendulumParams {
  double gravity = 10.0;    ///< m/s² (Gymnasium's `g`)
  double mass = 1.0;        ///< kg
  double length = 1.0;      ///< m
  double dt = 0.05;         ///< s
  double max_speed = 8.0;   ///< rad/s
  double max_torque = 2.0;  ///< N·m
  int max_episode_steps = 200;
};

/// The full simulator state (plain data).
struct PendulumState {
  double theta = 0.0;      ///< rad, 0 = upright
  double theta_dot = 0.0;  ///< rad/s
};

/// Gymnasium's reset distribution: θ ~ U(−π, π), θ̇ ~ U(−1, 1) (drawn in that order).
PendulumState pendulum_reset(Rng& rng);
/// θ wrapped to [−π, π) as Python's ((θ + π) % 2π) − π.
double angle_normalize(double theta);
/// The per-step cost for state `state` and torque `torque` (already clipped); reward = −cost.
double pendulum_cost(const PendulumState& state, double torque);
/// One step with torque `torque` (N·m; clipped to ±max_torque here).
PendulumState pendulum_step(const PendulumParams& params, const PendulumState& state, double torque);

}  // namespace cpo::envs::classic
