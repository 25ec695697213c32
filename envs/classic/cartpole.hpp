#pragma once
/// CartPole-v1 exactly as Gymnasium (classic_control/cartpole.py): Barto, Sutton & Anderson's
/// cart-pole with the Florian (2007) corrected dynamics, explicit Euler integration at 50 Hz,
/// reward 1 per step (including the terminating one), termination at |x| > 2.4 m or
/// |θ| > 12°, truncation at 500 steps, reset state uniform in [-0.05, 0.05]^4.
#include <cstdint>

#include "core/rng.hpp"

namespace cpo::envs::classic {

/// Physical constants (SI units). `length` is half the pole's length, as in Gymnasium.
struct CartPoleParams {
  double gravity = 9.8;           ///< m/s²
  double mass_cart = 1.0;         ///< kg
  double mass_pole = 0.1;         ///< kg
  double length = 0.5;            ///< m, half the pole length
  double force_mag = 10.0;        ///< N, force of either push
  double tau = 0.02;              ///< s, integration step
  double theta_threshold = 12.0 * 2.0 * 3.14159265358979323846 / 360.0;  ///< rad
  double x_threshold = 2.4;       ///< m
  int max_episode_steps = 500;
};

/// The full simulator state (plain data, trivially copyable).
struct CartPoleState {
  double x = 0.0;          ///< m, cart position
  double x_dot = 0.0;      ///< m/s
  double theta = 0.0;      ///< rad, pole angle from upright
  double theta_dot = 0.0;  ///< rad/s
};

/// Gymnasium's reset distribution: each state variable uniform in [-0.05, 0.05).
CartPoleState cartpole_reset(Rng& rng);
/// One Euler step of 'tau' seconds with a push to the right (action 1) or left (action 0).
CartPoleState cartpole_step(const CartPoleParams& params, const CartPoleState& state, int action);
/// True when the cart left [-x_threshold, x_threshold] or the pole left ±theta_threshold.
bool cartpole_terminated(const CartPoleParams& params, const CartPoleState& state);

}  // namespace cpo::envs::classic
