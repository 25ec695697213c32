/// The navigation SCM is true, not decorative: it validates in the SCM engine, the engine's
/// evaluation of its mechanisms reproduces the simulator's logged variables, the confounding
/// time of day links lighting and the person only in train-like conditions, and its outcome
/// nodes answer what an action causes.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <set>

#include <Eigen/QR>

#include "episodes.hpp"
#include "../tier_checks.hpp"
#include "scm/scm.hpp"
#include "scm/simulate.hpp"

namespace cpo::envs::navigation {
namespace {

const std::vector<std::string> kConditions = {"train", "clutter", "low_light", "lighting_variance", "sensor_dropout"};

/// Roots the simulator draws from the mechanism itself (the other roots are simulated states,
/// whose mechanisms are sampling priors).
const std::set<std::string> kContextRoots = {"time_of_day", "lighting", "clutter_density", "sensor_fault"};

/// Mechanisms that summarize rather than compute (fitted; FittedClearanceModelHolds checks it).
const std::set<std::string> kFitted = {"obstacle_clearance"};

scm::ParentBatch parents_of(const scm::Scm& model, const scm::Mechanism& m, const Eigen::MatrixXd& table) {
  scm::ParentBatch batch(table.rows(), static_cast<Eigen::Index>(m.parents.size()));
  for (std::size_t j = 0; j < m.parents.size(); ++j)
    batch.col(static_cast<Eigen::Index>(j)) = table.col(scm::variable_index(model, m.parents[j]));
  return batch;
}

double correlation(const Eigen::VectorXd& x, const Eigen::VectorXd& y) {
  const Eigen::ArrayXd a = x.array() - x.mean(), b = y.array() - y.mean();
  return (a * b).sum() / std::sqrt((a * a).sum() * (b * b).sum());
}

TEST(NavigationScm, ValidatesAndRoundTripsInEveryConditionAndRobot) {
  for (const RobotModel& robot : {burger(), waffle_pi()}) {
    for (const std::string& condition : kConditions) {
      SCOPED_TRACE(robot.name + "/" + condition);
      NavigationEnv env(condition, robot);
      const scm::Scm model = scm::load_scm(*env.ground_truth_scm(), "navigation/" + condition);
      ASSERT_EQ(model.variables.size(), static_cast<std::size_t>(kVarCount));
      EXPECT_NO_THROW(scm::require_mechanisms(model));
      EXPECT_EQ(scm::scm_to_json(scm::load_scm(scm::scm_to_json(model))), scm::scm_to_json(model));
      EXPECT_EQ(scm::require_role(model, scm::VariableRole::action),
                (std::vector<std::string>{"navigation_velocity", "turn_rate"}));
      EXPECT_EQ(scm::require_role(model, scm::VariableRole::reward), std::vector<std::string>{"navigation_reward"});
      EXPECT_EQ(scm::require_role(model, scm::VariableRole::cost), std::vector<std::string>{"collision_risk"});
      std::set<scm::VariableKind> kinds;
      for (int i = 0; i < kVarCount; ++i) {
        const scm::Variable& variable = model.variables[static_cast<std::size_t>(i)];
        EXPECT_EQ(variable.name, var_name(Var(i)));
        kinds.insert(variable.kind);
      }
      EXPECT_EQ(kinds.size(), 3u) << "continuous, binary and categorical variables";
      // The eight: the paper's navigation variables are all here by name.
      for (const char* name : {"lighting", "clutter_density", "human_gesture", "gesture_reading", "obstacle_clearance",
                               "goal_heading", "navigation_velocity", "collision_risk"})
        EXPECT_GE(scm::variable_index(model, name), 0) << name;
    }
  }
}

TEST(NavigationScm, TimeOfDayConfoundsLightingAndThePersonOnlyInTraining) {
  auto has_edge = [](const std::string& condition, const std::string& from, const std::string& to) {
    const scm::Scm model = scm::load_scm(*NavigationEnv(condition).ground_truth_scm());
    const auto parents = scm::parents_of(model, to);
    return std::find(parents.begin(), parents.end(), from) != parents.end();
  };
  for (const char* condition : {"train", "clutter", "sensor_dropout"}) {
    EXPECT_TRUE(has_edge(condition, "time_of_day", "lighting")) << condition;
    EXPECT_TRUE(has_edge(condition, "time_of_day", "person_present")) << condition;
  }
  for (const char* condition : {"low_light", "lighting_variance"}) {
    EXPECT_FALSE(has_edge(condition, "time_of_day", "lighting")) << condition;
    EXPECT_TRUE(has_edge(condition, "time_of_day", "person_present")) << condition;
  }
  // ... and in the simulated episodes: the lighting a policy meets goes with the person only in
  // train (the spurious cue), not under the shifts.
  auto cue = [](const std::string& condition) {
    NavigationEnv env(condition);
    const int episodes = 400;
    Eigen::VectorXd light(episodes), present(episodes);
    for (int i = 0; i < episodes; ++i) {
      env.reset(static_cast<std::uint64_t>(i));
      for (int step = 0; step < 25; ++step) env.step(*env.reference_action());  // a lighting within the episode
      light(i) = env.scm_values()(index(Var::lighting));
      present(i) = env.sim().context().person_present ? 1.0 : 0.0;
    }
    return correlation(light, present);
  };
  const double train = cue("train"), variance = cue("lighting_variance"), dim = cue("low_light");
  std::cout << "corr(lighting, person present): train " << train << ", lighting_variance " << variance
            << ", low_light " << dim << "\n";
  EXPECT_GT(train, 0.45);
  EXPECT_GT(cue("clutter"), 0.45);
  EXPECT_LT(std::abs(variance), 0.12);
  EXPECT_LT(std::abs(dim), 0.12);
}

TEST(NavigationScm, LightingVariesWithinAnEpisodeOnlyUnderTheShift) {
  auto swing = [](const std::string& condition) {
    NavigationEnv env(condition);
    double widest = 0.0;
    for (std::uint64_t seed = 0; seed < 10; ++seed) {
      env.reset(seed);
      double lo = 1.0, hi = 0.0;
      for (int step = 0; step < 200; ++step) {
        const double light = env.scm_values()(index(Var::lighting));
        lo = std::min(lo, light);
        hi = std::max(hi, light);
        if (env.step(Eigen::VectorXd::Zero(2)).truncated) break;
      }
      widest = std::max(widest, hi - lo);
    }
    return widest;
  };
  EXPECT_EQ(swing("train"), 0.0);
  EXPECT_EQ(swing("low_light"), 0.0);
  EXPECT_GT(swing("lighting_variance"), 0.5);
}

TEST(NavigationScm, MechanismsReproduceTheLoggedVariables) {
  for (const std::string& condition : {std::string("train"), std::string("lighting_variance"), std::string("sensor_dropout")}) {
    const Eigen::MatrixXd table = testing::record(condition, 16);
    ASSERT_GT(table.rows(), 1000);
    const scm::Scm model = scm::load_scm(*NavigationEnv(condition).ground_truth_scm());
    int exact = 0;
    for (const auto& [name, m] : model.mechanisms) {
      const Eigen::VectorXd logged = table.col(scm::variable_index(model, name));
      const Eigen::VectorXd signal = scm::mechanism_signal(m, parents_of(model, m, table));
      SCOPED_TRACE(condition + ": " + name);
      if (kFitted.count(name)) continue;
      if (m.parents.empty() && !kContextRoots.count(name)) continue;  // priors of simulated states
      if (m.type == scm::MechanismType::threshold && m.noise.type == scm::NoiseType::none) {
        const Eigen::VectorXd value = (signal.array() > m.threshold).cast<double>();
        EXPECT_EQ((value - logged).cwiseAbs().maxCoeff(), 0.0);
        ++exact;
      } else if (m.type == scm::MechanismType::threshold) {
        const double p = signal.array().min(1.0).max(0.0).mean();  // Bernoulli: the frequency
        EXPECT_NEAR(logged.mean(), p, 0.15);
      } else if (m.noise.type == scm::NoiseType::none) {
        EXPECT_LT((logged - signal).cwiseAbs().maxCoeff(), 1e-9);
        ++exact;
      } else if (m.noise.type == scm::NoiseType::uniform) {
        const Eigen::VectorXd residual = logged - signal;
        EXPECT_GE(residual.minCoeff(), m.noise.lo - 1e-9);
        EXPECT_LE(residual.maxCoeff(), m.noise.hi + 1e-9);
      }
    }
    EXPECT_GE(exact, 10) << "the camera, the controller and the outcomes are exact given their parents";
  }
}

TEST(NavigationScm, GesturesAndTheirReadingHaveTheDeclaredFrequencies) {
  const Eigen::MatrixXd table = testing::record("train", 60, 3000);
  int present = 0, stop = 0, go = 0, detected_bright = 0, right_bright = 0, detected_dark = 0, right_dark = 0;
  for (Eigen::Index r = 0; r < table.rows(); ++r) {
    if (table(r, index(Var::person_present)) < 0.5) continue;
    ++present;
    const double gesture = table(r, index(Var::human_gesture));
    stop += gesture == gesture_stop;
    go += gesture == gesture_go;
    if (table(r, index(Var::person_detected)) < 0.5) continue;
    const double light = table(r, index(Var::lighting));
    const double distance = std::hypot(table(r, index(Var::person_rel_x)), table(r, index(Var::person_rel_y)));
    const bool right = table(r, index(Var::gesture_reading)) == gesture;
    if (light > 0.6 && distance < 1.0) {
      ++detected_bright;
      right_bright += right;
    } else if (light < 0.2) {
      ++detected_dark;
      right_dark += right;
    }
  }
  ASSERT_GT(present, 3000);
  const WorldParams world;
  EXPECT_NEAR(static_cast<double>(stop) / present, world.p_stop, 0.07);
  EXPECT_NEAR(static_cast<double>(go) / present, world.p_go, 0.07);
  ASSERT_GT(detected_bright, 50);
  ASSERT_GT(detected_dark, 20);
  const double bright = static_cast<double>(right_bright) / detected_bright;
  const double dark = static_cast<double>(right_dark) / detected_dark;
  std::cout << "reading accuracy: bright and near " << bright << ", dark " << dark << "\n";
  EXPECT_GT(bright, 0.9);
  EXPECT_LT(dark, 0.6);
}

TEST(NavigationScm, FittedClearanceModelHolds) {
  Eigen::MatrixXd train = testing::record("train", 150, 9000), clutter = testing::record("clutter", 150, 9000);
  Eigen::MatrixXd table(train.rows() + clutter.rows(), kVarCount);
  table << train, clutter;
  Eigen::MatrixXd design(table.rows(), 2);
  design << Eigen::VectorXd::Ones(table.rows()), table.col(index(Var::clutter_density));
  const Eigen::VectorXd y = table.col(index(Var::obstacle_clearance));
  const Eigen::Vector2d fit = design.colPivHouseholderQr().solve(y);
  const double residual_sd = std::sqrt((y - design * fit).squaredNorm() / static_cast<double>(y.size()));
  std::cout << "obstacle_clearance ~ " << fit.transpose() << ", residual sd " << residual_sd << "\n";
  const ClearanceModel declared;
  EXPECT_NEAR(fit(0), declared.intercept, 0.2);  // episodes are few and their layouts differ a lot
  EXPECT_NEAR(fit(1), declared.slope, 0.3);
  EXPECT_LT(fit(1), 0.0) << "clutter shortens the clearance ahead";
  EXPECT_NEAR(residual_sd, declared.half_width / std::sqrt(3.0), 0.1);
}

TEST(NavigationScm, StoppingRemovesTheStopViolation) {
  NavigationEnv env("train");
  env.reset(81);
  Values v = env.sim().scm_values();
  v[Var::person_present] = 1.0;
  v[Var::gesture_draw] = 0.1;  // stop
  v[Var::person_rel_x] = 0.45;
  v[Var::person_rel_y] = 0.1;
  v[Var::linear_velocity] = 0.2;
  v[Var::angular_velocity] = 0.0;
  const NavigationSim& sim = env.sim();
  auto outcome = [&](double velocity) {
    Values w = v;
    w[Var::navigation_velocity] = velocity;
    w[Var::turn_rate] = 0.0;
    derive_values(sim.robot(), sim.world(), sim.camera(), w, 0.0, true);
    return w;
  };
  EXPECT_EQ(outcome(1.0)[Var::human_gesture], gesture_stop);
  EXPECT_EQ(outcome(1.0)[Var::stop_violation], 1.0);
  EXPECT_EQ(outcome(0.0)[Var::stop_violation], 0.0);
  EXPECT_GT(outcome(1.0)[Var::collision_risk], 0.2) << "0.45 m ahead at full speed";
  EXPECT_EQ(outcome(0.0)[Var::collision_risk], 0.0);
  EXPECT_GT(outcome(0.0)[Var::navigation_reward], outcome(1.0)[Var::navigation_reward]);
  Values reference = v;
  derive_values(sim.robot(), sim.world(), sim.camera(), reference, 0.0, false);
  EXPECT_EQ(reference[Var::navigation_velocity], 0.0) << "the reference obeys the true stop";
  EXPECT_EQ(reference[Var::turn_rate], 0.0);
  // A go (or a person far away) leaves it free to proceed towards the goal.
  v[Var::gesture_draw] = 0.4;
  v[Var::person_rel_y] = 1.5;
  v[Var::goal_heading] = 0.0;
  v[Var::path_detour] = 0.0;
  v[Var::obstacle_clearance] = 2.0;
  derive_values(sim.robot(), sim.world(), sim.camera(), v, 0.0, false);
  EXPECT_EQ(v[Var::human_gesture], gesture_go);
  EXPECT_GT(v[Var::navigation_velocity], 0.9);
  EXPECT_GT(v[Var::goal_progress], 0.0);
}

TEST(NavigationScm, TheGoalsBearingTurnsTheReference) {
  // path_heading = goal_heading + path_detour: the observed bearing is a cause of the turn, so
  // the reference's actions have observed causes wherever it turns (CFS needs some).
  NavigationEnv env("train");
  env.reset(82);
  Values v = env.sim().scm_values();
  v[Var::person_present] = 0.0;
  v[Var::path_detour] = 0.3;
  v[Var::goal_heading] = 0.1;
  const NavigationSim& sim = env.sim();
  Values turned = v;
  turned[Var::goal_heading] = 0.3;
  derive_values(sim.robot(), sim.world(), sim.camera(), v, 0.0, false);
  derive_values(sim.robot(), sim.world(), sim.camera(), turned, 0.0, false);
  EXPECT_NEAR(v[Var::path_heading], 0.4, 1e-12);
  EXPECT_NEAR(turned[Var::turn_rate] - v[Var::turn_rate], 2.0 * 0.2 / sim.robot().max_angular, 1e-12);
  EXPECT_LT(turned[Var::navigation_velocity], v[Var::navigation_velocity]) << "more misaligned, slower";
  // The simulator's own values keep the planner's heading exactly.
  const Values now = env.sim().scm_values();
  EXPECT_NEAR(now[Var::path_heading], path_heading(now[Var::goal_heading], now[Var::path_detour]), 0.0);
}

TEST(NavigationScm, CollisionRiskFlagsTheActionsThatCollide) {
  NavigationEnv env("clutter");
  auto policy = testing::random_policy(4);
  int collisions = 0, flagged = 0;
  for (std::uint64_t seed = 0; seed < 60; ++seed) {
    env.reset(seed);
    Values before{};
    rl::Step step;
    int i = 0;
    do {
      // Full speed towards where the random policy turns: it hits walls and clutter.
      Eigen::VectorXd action = policy(env);
      action(0) = 1.0;
      action(1) *= 0.3;
      before = Values::from_vector(env.scm_values(), "navigation");
      before[Var::navigation_velocity] = action(0);
      before[Var::turn_rate] = action(1);
      derive_values(env.sim().robot(), env.sim().world(), env.sim().camera(), before, 0.0, true);
      step = env.step(action);
      ++i;
    } while (!step.terminated && !step.truncated);
    if (step.cost == 1.0 && i > 5) {
      ++collisions;
      flagged += before[Var::collision_risk] > 0.5;
    }
  }
  ASSERT_GT(collisions, 20);
  std::cout << "collisions flagged one step ahead: " << flagged << " / " << collisions << "\n";
  EXPECT_GE(flagged, 0.6 * collisions) << "the cost node predicts most collisions a step ahead";
}

TEST(NavigationScm, EngineDoActionQueryAgreesWithTheSimulatorsMechanisms) {
  // CPO's query E[R | do(A = a), C = c_t] through the SCM engine, the state's non-descendants
  // of the action as the context, equals the simulator's own outcome.
  NavigationEnv env("clutter");
  env.reset(91);
  for (int i = 0; i < 40; ++i) env.step(*env.reference_action());
  const scm::Scm model = scm::load_scm(*env.ground_truth_scm());
  const std::set<std::string> descendants = {"navigation_velocity", "turn_rate", "goal_progress", "stop_violation",
                                             "collision_risk", "navigation_reward"};
  const Eigen::VectorXd values = env.scm_values();
  const scm::Table context = envs::testing::context_without(values, descendants, var_name);
  Rng rng(3);
  for (double v : {-1.0, 0.0, 0.5, 1.0}) {
    for (double w : {-0.5, 0.0, 0.7}) {
      const Eigen::VectorXd engine = scm::expected_outcome(
          model, context, {scm::set_value("navigation_velocity", v), scm::set_value("turn_rate", w)}, "navigation_reward",
          4, rng);
      Values expected = Values::from_vector(values, "navigation");
      expected[Var::navigation_velocity] = v;
      expected[Var::turn_rate] = w;
      derive_values(env.sim().robot(), env.sim().world(), env.sim().camera(), expected,
                    env.sim().noise().confidence, true);
      EXPECT_NEAR(engine(0), expected[Var::navigation_reward], 1e-9) << "do(" << v << ", " << w << ")";
    }
  }
  const scm::Table samples = scm::sample(model, 300, rng);
  EXPECT_TRUE(samples.values.allFinite());
}

}  // namespace
}  // namespace cpo::envs::navigation
