/// Env adapters (DESIGN.md §3) over the plain physics cores of cartpole.hpp and pendulum.hpp,
/// registered by name. Calibration envs have no SCM.
#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "core/error.hpp"
#include "core/json.hpp"
#include "envs/classic/cartpole.hpp"
#include "envs/classic/pendulum.hpp"
#include "rl/env.hpp"

namespace cpo::envs::classic {

namespace {

using nlohmann::json;

std::uint64_t hash_values(std::initializer_list<double> values, std::uint64_t steps) {
  std::uint64_t hash = splitmix64(steps);
  for (double value : values) hash = splitmix64(hash ^ std::bit_cast<std::uint64_t>(value));
  return hash;
}

void require_running(bool episode_over, const std::string& name) {
  if (episode_over) throw std::logic_error(name + ": step() after the episode ended; call reset()");
}

constexpr double kFloatMax = std::numeric_limits<float>::max();

class CartPoleEnv final : public rl::Env {
 public:
  explicit CartPoleEnv(bool sutton_barto_reward) : sutton_barto_reward_(sutton_barto_reward) {
    spec_.name = "cartpole";
    const CartPoleParams defaults;
    spec_.observation = {{"cart_position", -2.0 * defaults.x_threshold, 2.0 * defaults.x_threshold, ""},
                         {"cart_velocity", -kFloatMax, kFloatMax, ""},
                         {"pole_angle", -2.0 * defaults.theta_threshold, 2.0 * defaults.theta_threshold, ""},
                         {"pole_angular_velocity", -kFloatMax, kFloatMax, ""}};
    spec_.action_kind = rl::ActionKind::discrete;
    spec_.action = {{"push_right", 0.0, 1.0, ""}};
    spec_.action_count = 2;
    spec_.max_episode_steps = defaults.max_episode_steps;
    spec_.conditions = {"default", "long_pole", "heavy_pole"};
    set_condition("default");
  }

  const rl::EnvSpec& spec() const override { return spec_; }

  Eigen::VectorXd reset(std::uint64_t seed) override {
    params_ = pending_params_;
    Rng rng(seed);
    state_ = cartpole_reset(rng);
    steps_ = 0;
    episode_over_ = false;
    return observation();
  }

  rl::Step step(const Eigen::VectorXd& action) override {
    require_running(episode_over_, spec_.name);
    const int push = static_cast<int>(action(0));
    if (push != 0 && push != 1) throw std::invalid_argument("cartpole: action must be 0 or 1");
    state_ = cartpole_step(params_, state_, push);
    ++steps_;
    rl::Step result;
    result.obs = observation();
    result.terminated = cartpole_terminated(params_, state_);
    result.truncated = steps_ >= params_.max_episode_steps;
    if (sutton_barto_reward_) {
      result.reward = result.terminated ? -1.0 : 0.0;
    } else {
      result.reward = 1.0;
    }
    result.success = result.truncated && !result.terminated;
    episode_over_ = result.terminated || result.truncated;
    return result;
  }

  void set_condition(const std::string& condition) override {
    rl::require_condition(spec_, condition);
    condition_ = condition;
    pending_params_ = CartPoleParams{};
    if (condition == "long_pole") pending_params_.length = 0.75;
    if (condition == "heavy_pole") pending_params_.mass_pole = 0.3;
  }
  const std::string& condition() const override { return condition_; }

  std::uint64_t state_hash() const override {
    return hash_values({state_.x, state_.x_dot, state_.theta, state_.theta_dot}, static_cast<std::uint64_t>(steps_));
  }
  std::unique_ptr<rl::Env> clone() const override { return std::make_unique<CartPoleEnv>(*this); }

 private:
  Eigen::VectorXd observation() const {
    Eigen::VectorXd obs(4);
    obs << state_.x, state_.x_dot, state_.theta, state_.theta_dot;
    return obs;
  }

  rl::EnvSpec spec_;
  bool sutton_barto_reward_;
  std::string condition_;
  CartPoleParams params_, pending_params_;
  CartPoleState state_;
  int steps_ = 0;
  bool episode_over_ = true;
};

class PendulumEnv final : public rl::Env {
 public:
  explicit PendulumEnv(double gravity) : gravity_(gravity) {
    spec_.name = "pendulum";
    const PendulumParams defaults;
    spec_.observation = {{"cos_theta", -1.0, 1.0, ""},
                         {"sin_theta", -1.0, 1.0, ""},
                         {"theta_dot", -defaults.max_speed, defaults.max_speed, ""}};
    spec_.action_kind = rl::ActionKind::continuous;
    spec_.action = {{"torque", -defaults.max_torque, defaults.max_torque, ""}};
    spec_.max_episode_steps = defaults.max_episode_steps;
    spec_.conditions = {"default", "heavy", "long"};
    set_condition("default");
  }

  const rl::EnvSpec& spec() const override { return spec_; }

  Eigen::VectorXd reset(std::uint64_t seed) override {
    params_ = pending_params_;
    Rng rng(seed);
    state_ = pendulum_reset(rng);
    steps_ = 0;
    episode_over_ = false;
    return observation();
  }

  rl::Step step(const Eigen::VectorXd& action) override {
    require_running(episode_over_, spec_.name);
    if (action.size() != 1) throw std::invalid_argument("pendulum: action must have 1 entry");
    const double torque = std::clamp(action(0), -params_.max_torque, params_.max_torque);
    rl::Step result;
    result.reward = -pendulum_cost(state_, torque);
    state_ = pendulum_step(params_, state_, torque);
    ++steps_;
    result.obs = observation();
    result.truncated = steps_ >= params_.max_episode_steps;
    // Success: the pendulum is held upright (within 0.2 rad, slower than 1 rad/s) at the end.
    result.success = result.truncated && std::abs(angle_normalize(state_.theta)) < 0.2 &&
                     std::abs(state_.theta_dot) < 1.0;
    episode_over_ = result.truncated;
    return result;
  }

  void set_condition(const std::string& condition) override {
    rl::require_condition(spec_, condition);
    condition_ = condition;
    pending_params_ = PendulumParams{};
    pending_params_.gravity = gravity_;
    if (condition == "heavy") pending_params_.mass = 1.3;
    if (condition == "long") pending_params_.length = 1.2;
  }
  const std::string& condition() const override { return condition_; }

  std::uint64_t state_hash() const override {
    return hash_values({state_.theta, state_.theta_dot}, static_cast<std::uint64_t>(steps_));
  }
  std::unique_ptr<rl::Env> clone() const override { return std::make_unique<PendulumEnv>(*this); }

 private:
  Eigen::VectorXd observation() const {
    Eigen::VectorXd obs(3);
    obs << std::cos(state_.theta), std::sin(state_.theta), state_.theta_dot;
    return obs;
  }

  rl::EnvSpec spec_;
  double gravity_;
  std::string condition_;
  PendulumParams params_, pending_params_;
  PendulumState state_;
  int steps_ = 0;
  bool episode_over_ = true;
};

[[maybe_unused]] const bool cartpole_registered = rl::register_env(
    "cartpole",
    [](const json& options) -> std::unique_ptr<rl::Env> {
      reject_unknown_keys(options, "", {"sutton_barto_reward"}, "");
      const json flag = options.value("sutton_barto_reward", json(false));
      if (!flag.is_boolean()) throw InputError("", "/sutton_barto_reward", "a boolean");
      return std::make_unique<CartPoleEnv>(flag.get<bool>());
    },
    "CartPole-v1 (Gymnasium): balance a pole on a cart, 2 discrete pushes, 500 steps");

[[maybe_unused]] const bool pendulum_registered = rl::register_env(
    "pendulum",
    [](const json& options) -> std::unique_ptr<rl::Env> {
      reject_unknown_keys(options, "", {"g"}, "");
      const json gravity = options.value("g", json(10.0));
      if (!gravity.is_number() || gravity.get<double>() <= 0.0) {
        throw InputError("", "/g", "a positive number (m/s², default 10)");
      }
      return std::make_unique<PendulumEnv>(gravity.get<double>());
    },
    "Pendulum-v1 (Gymnasium): swing up and hold a pendulum, 1 torque in [-2, 2] N·m, 200 steps");

}  // namespace

}  // namespace cpo::envs::classic
