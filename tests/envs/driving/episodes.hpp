#pragma once
/// Episode runners shared by the driving tests.
#include <cstdint>
#include <functional>
#include <vector>

#include "core/rng.hpp"
#include "envs/driving/driving_env.hpp"

namespace cpo::envs::driving::testing {

struct Episode {
  double episode_return = 0.0;
  bool success = false;
  bool collided = false;
  int steps = 0;
  std::vector<Eigen::VectorXd> scm_values;  ///< per decision (before the step), when logged
};

using Policy = std::function<Eigen::VectorXd(const DrivingEnv&)>;

/// The env's reference controller.
inline Eigen::VectorXd reference_policy(const DrivingEnv& env) { return *env.reference_action(); }

/// A uniform random policy on [-1, 1]^2 with its own stream.
inline Policy random_policy(std::uint64_t seed) {
  auto rng = std::make_shared<Rng>(seed);
  return [rng](const DrivingEnv&) {
    Eigen::VectorXd action(2);
    action << rng->uniform(-1.0, 1.0), rng->uniform(-1.0, 1.0);
    return action;
  };
}

/// Runs one episode from `seed`; logs the SCM values of every decision when `log`.
inline Episode run_episode(DrivingEnv& env, std::uint64_t seed, const Policy& policy, bool log = false) {
  Episode episode;
  env.reset(seed);
  while (true) {
    if (log) episode.scm_values.push_back(env.scm_values());
    const rl::Step step = env.step(policy(env));
    episode.episode_return += step.reward;
    ++episode.steps;
    if (step.terminated || step.truncated) {
      episode.success = step.success;
      episode.collided = step.cost > 0.0;
      return episode;
    }
  }
}

struct Rates {
  double success = 0.0, collision = 0.0, mean_return = 0.0;
};

/// Success and collision rates over `episodes` seeds starting at `first_seed`.
inline Rates measure(const std::string& condition, const Policy& policy, int episodes, std::uint64_t first_seed) {
  DrivingEnv env(condition);
  Rates rates;
  for (int i = 0; i < episodes; ++i) {
    const Episode e = run_episode(env, first_seed + static_cast<std::uint64_t>(i), policy);
    rates.success += e.success;
    rates.collision += e.collided;
    rates.mean_return += e.episode_return;
  }
  rates.success /= episodes;
  rates.collision /= episodes;
  rates.mean_return /= episodes;
  return rates;
}

}  // namespace cpo::envs::driving::testing
