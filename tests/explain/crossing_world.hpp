#pragma once
/// A tiny env with a ground-truth SCM for the explainer and CFS tests (test_explain links no env
/// family): a car approaching a pedestrian at distance ped_x moving across at ped_vy, in fog.
/// Fog lowers the visibility (latent); the pedestrian is detected when closer than the
/// visibility; the observation reports fog and, when detected, the pedestrian. The reference
/// controller reads the true causes only: accel = 0.01 ped_x − 0.3 ped_vy − 0.2.
#include <algorithm>
#include <bit>
#include <cmath>
#include <memory>

#include "core/rng.hpp"
#include "rl/env.hpp"

namespace cpo::explain::testing {

enum CrossingVar : int { fog, ped_x, ped_vy, visibility, detected, accel, reward, kCrossingVars };

/// The ground-truth SCM; `detection_sd` > 0 adds gaussian noise to the detection threshold.
inline nlohmann::json crossing_scm(double detection_sd = 0.0) {
  using nlohmann::json;
  const json none = {{"type", "none"}};
  // An explicit array: a list of 2-string lists would otherwise read as an object.
  const auto edge = [](const char* from, const char* to) { return json::array({from, to}); };
  const json detection_noise = detection_sd > 0.0 ? json{{"type", "gaussian"}, {"sd", detection_sd}} : none;
  return {
      {"name", "crossing"},
      {"variables",
       {{{"name", "fog"}, {"kind", "continuous"}, {"role", "observed"}, {"bounds", {0.0, 1.0}}},
        {{"name", "ped_x"}, {"kind", "continuous"}, {"role", "observed"}, {"bounds", {0.0, 50.0}}, {"units", "m"}},
        {{"name", "ped_vy"}, {"kind", "continuous"}, {"role", "observed"}, {"bounds", {-2.0, 2.0}}, {"units", "m/s"}},
        {{"name", "visibility"}, {"kind", "continuous"}, {"role", "latent"}, {"bounds", {0.0, 60.0}}, {"units", "m"}},
        {{"name", "detected"}, {"kind", "binary"}, {"role", "observed"}},
        {{"name", "accel"}, {"kind", "continuous"}, {"role", "action"}, {"bounds", {-1.0, 1.0}}},
        {{"name", "reward"}, {"kind", "continuous"}, {"role", "reward"}}}},
      {"edges", json::array({edge("fog", "visibility"), edge("visibility", "detected"), edge("ped_x", "detected"),
                             edge("ped_x", "accel"), edge("ped_vy", "accel"), edge("accel", "reward"),
                             edge("ped_vy", "reward")})},
      {"mechanisms",
       {{"fog", {{"type", "linear"}, {"intercept", 0.0}, {"noise", {{"type", "uniform"}, {"lo", 0.0}, {"hi", 1.0}}}}},
        {"ped_x", {{"type", "linear"}, {"intercept", 0.0}, {"noise", {{"type", "uniform"}, {"lo", 0.0}, {"hi", 50.0}}}}},
        {"ped_vy", {{"type", "linear"}, {"intercept", 0.0}, {"noise", {{"type", "uniform"}, {"lo", -2.0}, {"hi", 2.0}}}}},
        {"visibility", {{"type", "linear"}, {"coef", {{"fog", -45.0}}}, {"intercept", 60.0}, {"noise", none}}},
        {"detected",
         {{"type", "threshold"}, {"coef", {{"visibility", 1.0}, {"ped_x", -1.0}}}, {"intercept", 0.0},
          {"threshold", 0.0}, {"noise", detection_noise}}},
        {"accel", {{"type", "linear"}, {"coef", {{"ped_x", 0.01}, {"ped_vy", -0.3}}}, {"intercept", -0.2}, {"noise", none}}},
        {"reward", {{"type", "linear"}, {"coef", {{"accel", 0.5}, {"ped_vy", -0.1}}}, {"intercept", 0.0}, {"noise", none}}}}}};
}

/// The SCM values of a crossing-world state (what env.scm_values() reports there).
inline Eigen::VectorXd crossing_state(double fog_density, double distance, double lateral_speed) {
  Eigen::VectorXd v = Eigen::VectorXd::Zero(kCrossingVars);
  v(fog) = fog_density;
  v(ped_x) = distance;
  v(ped_vy) = lateral_speed;
  v(visibility) = 60.0 - 45.0 * fog_density;
  v(detected) = v(visibility) - distance > 0.0 ? 1.0 : 0.0;
  v(accel) = std::clamp(0.01 * distance - 0.3 * lateral_speed - 0.2, -1.0, 1.0);
  v(reward) = 0.5 * v(accel) - 0.1 * lateral_speed;
  return v;
}

class CrossingWorld final : public rl::Env {
 public:
  explicit CrossingWorld(double detection_sd = 0.0) : detection_sd_(detection_sd) {
    spec_.name = "crossing_world";
    spec_.observation = {{"fog_reading", 0.0, 1.0, "fog"},
                         {"ped_x", 0.0, 50.0, "ped_x"},
                         {"ped_vy", -2.0, 2.0, "ped_vy"},
                         {"ped_detected", 0.0, 1.0, "detected"}};
    spec_.action_kind = rl::ActionKind::continuous;
    spec_.action = {{"accel", -1.0, 1.0, "accel"}};
    spec_.max_episode_steps = 20;
    spec_.conditions = {"default"};
  }
  const rl::EnvSpec& spec() const override { return spec_; }
  Eigen::VectorXd reset(std::uint64_t seed) override {
    Rng rng(seed);
    values_.setZero(kCrossingVars);
    values_(fog) = rng.uniform();
    values_(ped_x) = rng.uniform(10.0, 50.0);
    values_(ped_vy) = rng.uniform(-2.0, 2.0);
    noise_rng_ = Rng::stream(seed, 1);
    steps_ = 0;
    derive();
    return observe(values_);
  }
  rl::Step step(const Eigen::VectorXd& action) override {
    const double a = std::clamp(action(0), -1.0, 1.0);
    rl::Step result;
    result.reward = 0.5 * a - 0.1 * values_(ped_vy);
    values_(ped_x) = std::clamp(values_(ped_x) - (2.0 + a), 0.0, 50.0);
    ++steps_;
    derive();
    result.truncated = steps_ >= spec_.max_episode_steps;
    result.obs = observe(values_);
    return result;
  }
  void set_condition(const std::string& condition) override { rl::require_condition(spec_, condition); }
  const std::string& condition() const override { return spec_.conditions.front(); }
  std::optional<nlohmann::json> ground_truth_scm() const override { return crossing_scm(detection_sd_); }
  Eigen::VectorXd scm_values() const override { return values_; }
  Eigen::VectorXd observe(const Eigen::VectorXd& v) const override {
    Eigen::VectorXd obs(4);
    obs << v(fog), v(detected) * v(ped_x), v(detected) * v(ped_vy), v(detected);
    return obs;
  }
  std::optional<Eigen::VectorXd> reference_action() const override {
    return Eigen::VectorXd::Constant(1, values_(accel));
  }
  std::uint64_t state_hash() const override {
    return splitmix64(std::bit_cast<std::uint64_t>(values_(ped_x)) + static_cast<std::uint64_t>(steps_));
  }
  std::unique_ptr<rl::Env> clone() const override { return std::make_unique<CrossingWorld>(*this); }

 private:
  void derive() {
    values_(visibility) = 60.0 - 45.0 * values_(fog);
    const double noise = detection_sd_ > 0.0 ? noise_rng_.normal(0.0, detection_sd_) : 0.0;
    values_(detected) = values_(visibility) - values_(ped_x) + noise > 0.0 ? 1.0 : 0.0;
    values_(accel) = std::clamp(0.01 * values_(ped_x) - 0.3 * values_(ped_vy) - 0.2, -1.0, 1.0);
    values_(reward) = 0.5 * values_(accel) - 0.1 * values_(ped_vy);
  }

  rl::EnvSpec spec_;
  double detection_sd_;
  Eigen::VectorXd values_ = Eigen::VectorXd::Zero(kCrossingVars);
  Rng noise_rng_;
  int steps_ = 0;
};

/// Registers the crossing world (default detection, no noise) as "crossing_world", once.
inline void register_crossing_world() {
  static const bool registered = rl::register_env(
      "crossing_world", [](const nlohmann::json&) { return std::make_unique<CrossingWorld>(); },
      "test env: a car and a crossing pedestrian in fog, with a ground-truth SCM");
  (void)registered;
}

}  // namespace cpo::explain::testing
