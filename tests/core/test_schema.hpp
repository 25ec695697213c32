#pragma once
/// The config schema the core tests validate against: one key of every type, with ranges.
#include "core/config.hpp"

namespace cpo::test {

inline const ConfigSchema& test_schema() {
  static const ConfigSchema schema = [] {
    ConfigSchema s;
    s.section("/ppo", "PPO hyper-parameters");
    s.integer("/seed", 1, "base random seed (1)").at_least(0);
    s.string("/env/name", "", "registered environment name").required();
    s.choice("/env/condition", {"clear", "fog"}, "clear", "named env condition");
    s.object("/env/options", "env-specific options, validated by the env");
    s.number("/ppo/clip_coef", 0.2, "surrogate clip range epsilon (1)").above(0).at_most(1);
    s.number("/ppo/learning_rate", 3e-4, "Adam step size (1)").above(0);
    s.integer("/ppo/num_envs", 8, "parallel environments (1)").in(1, 1024);
    s.boolean("/ppo/anneal_lr", true, "decay the learning rate linearly to 0");
    s.integer_array("/policy/hidden", {64, 64}, "hidden layer widths (units)").length(1, 4).at_least(1);
    s.number_array("/eval/quantiles", {0.5, 0.99}, "latency quantiles to report (1)").in(0, 1);
    s.string_array("/eval/conditions", {"clear"}, "conditions to evaluate in");
    return s;
  }();
  return schema;
}

}  // namespace cpo::test
