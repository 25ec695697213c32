#include "envs/navigation/observation_edit.hpp"

#include <gtest/gtest.h>

#include "envs/navigation/navigation_env.hpp"

namespace cpo::envs::navigation {
namespace {

namespace nav = cpo::envs::navigation;

TEST(ObservationEdit, IdentityAndConsistencyWithReadObservation) {
  nav::NavigationEnv env;
  const Eigen::VectorXd obs = env.reset(5);
  const auto readings = env.read_observation(obs);
  nav::Values factual;
  for (int v = 0; v < nav::kVarCount; ++v) factual.data()[v] = 0.0;
  for (const auto& [name, value] : readings)
    for (int v = 0; v < nav::kVarCount; ++v)
      if (name == nav::var_name(static_cast<nav::Var>(v))) factual.data()[v] = value;
  Eigen::VectorXd out(nav::kObsSize);
  const auto edit = [&](const nav::Values& cf) {
    nav::edit_observation(env.sim().lidar(), std::span<const double, nav::kObsSize>(obs.data(), nav::kObsSize), factual,
                          cf, std::span<double, nav::kObsSize>(out.data(), nav::kObsSize));
    return env.read_observation(out);
  };
  edit(factual);
  EXPECT_EQ(out, obs);
  nav::Values cf = factual;
  cf[nav::Var::goal_distance] += 0.3;
  cf[nav::Var::obstacle_clearance] -= 0.1;
  cf[nav::Var::linear_velocity] += 0.05;
  cf[nav::Var::person_detected] = 1.0;
  cf[nav::Var::person_rel_x] = 1.2;
  cf[nav::Var::person_rel_y] = -0.2;
  cf[nav::Var::gesture_reading] = nav::gesture_stop;
  cf[nav::Var::gesture_confidence] = 0.8;
  const auto read = edit(cf);
  for (nav::Var v : {nav::Var::goal_distance, nav::Var::obstacle_clearance, nav::Var::linear_velocity,
                     nav::Var::person_detected, nav::Var::person_rel_x, nav::Var::person_rel_y,
                     nav::Var::gesture_reading, nav::Var::gesture_confidence})
    EXPECT_NEAR(read.at(nav::var_name(v)), cf[v], 1e-12) << nav::var_name(v);
}

}  // namespace
}  // namespace cpo::envs::navigation
