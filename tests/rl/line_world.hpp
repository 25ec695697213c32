#pragma once
/// A tiny deterministic env for the rl unit tests (test_rl links no env family): a point on a
/// line, pushed left/stay/right (discrete) or by a force in [-1, 1] (continuous). Reaching
/// x >= 1 terminates with reward +1, x <= -1 terminates with -1; otherwise -0.01 per step and
/// truncation after 25 steps. The start position is drawn from the reset seed.
#include <algorithm>
#include <bit>
#include <cmath>
#include <memory>

#include "core/rng.hpp"
#include "rl/env.hpp"

namespace cpo::rl::testing {

class LineWorld final : public Env {
 public:
  explicit LineWorld(bool continuous) {
    spec_.name = continuous ? "line_world_continuous" : "line_world";
    spec_.observation = {{"x", -1.0, 1.0, ""}, {"velocity", -1.0, 1.0, ""}};
    spec_.action_kind = continuous ? ActionKind::continuous : ActionKind::discrete;
    spec_.action = {{"push", -1.0, 1.0, ""}};
    spec_.action_count = continuous ? 0 : 3;
    spec_.max_episode_steps = 25;
    spec_.conditions = {"default", "slippery"};
    condition_ = "default";
  }
  const EnvSpec& spec() const override { return spec_; }
  Eigen::VectorXd reset(std::uint64_t seed) override {
    Rng rng(seed);
    x_ = rng.uniform(-0.3, 0.3);
    velocity_ = 0.0;
    steps_ = 0;
    return obs();
  }
  Step step(const Eigen::VectorXd& action) override {
    const double push = spec_.action_kind == ActionKind::discrete ? action(0) - 1.0 : std::clamp(action(0), -1.0, 1.0);
    const double friction = condition_ == "slippery" ? 0.95 : 0.7;
    velocity_ = std::clamp(friction * velocity_ + 0.05 * push, -1.0, 1.0);
    x_ += velocity_;
    ++steps_;
    Step result;
    result.terminated = std::abs(x_) >= 1.0;
    result.reward = result.terminated ? (x_ > 0 ? 1.0 : -1.0) : -0.01;
    result.truncated = !result.terminated && steps_ >= spec_.max_episode_steps;
    result.success = result.terminated && x_ > 0;
    result.obs = obs();
    return result;
  }
  void set_condition(const std::string& condition) override {
    require_condition(spec_, condition);
    condition_ = condition;
  }
  const std::string& condition() const override { return condition_; }
  std::uint64_t state_hash() const override {
    return splitmix64(std::bit_cast<std::uint64_t>(x_) ^ splitmix64(std::bit_cast<std::uint64_t>(velocity_) + static_cast<std::uint64_t>(steps_)));
  }
  std::unique_ptr<Env> clone() const override { return std::make_unique<LineWorld>(*this); }

 private:
  Eigen::VectorXd obs() const {
    Eigen::VectorXd o(2);
    o << std::clamp(x_, -1.0, 1.0), velocity_;
    return o;
  }
  EnvSpec spec_;
  std::string condition_;
  double x_ = 0.0, velocity_ = 0.0;
  int steps_ = 0;
};

/// Registers line_world and line_world_continuous once (safe to call from every test).
inline void register_line_world() {
  static const bool registered = [] {
    register_env("line_world", [](const nlohmann::json&) { return std::make_unique<LineWorld>(false); },
                 "test env: discrete pushes on a line");
    register_env("line_world_continuous", [](const nlohmann::json&) { return std::make_unique<LineWorld>(true); },
                 "test env: continuous pushes on a line");
    return true;
  }();
  (void)registered;
}

}  // namespace cpo::rl::testing
