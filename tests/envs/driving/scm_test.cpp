/// The ground-truth SCM is true, not decorative: it validates in the SCM engine, the engine's
/// evaluation of its mechanisms reproduces the simulator's logged variables, its outcome nodes
/// predict what the physics does, and the confounding is where the conditions say it is.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <set>

#include <Eigen/QR>

#include "episodes.hpp"
#include "../tier_checks.hpp"
#include "scm/scm.hpp"
#include "scm/simulate.hpp"

namespace cpo::envs::driving {
namespace {

/// Roots drawn by the simulator from the mechanism itself (the other roots are simulated states,
/// whose mechanisms are sampling priors).
const std::set<std::string> kContextRoots = {"district", "rain_intensity", "fog_density", "parking_occupancy",
                                             "sensor_fault", "detection_draw", "crosswalk_status"};

const std::vector<std::string> kConditions = {"train", "clear", "fog", "monsoon", "decoy", "sensor_dropout", "occlusion"};

/// Logged SCM values (rows) of reference and random episodes in `condition`.
Eigen::MatrixXd record(const std::string& condition, int episodes) {
  DrivingEnv env(condition);
  std::vector<Eigen::VectorXd> rows;
  for (int i = 0; i < episodes; ++i) {
    const bool reference = i % 2 == 0;
    const testing::Episode e = testing::run_episode(
        env, 500 + static_cast<std::uint64_t>(i),
        reference ? testing::Policy(testing::reference_policy) : testing::random_policy(i), true);
    rows.insert(rows.end(), e.scm_values.begin(), e.scm_values.end());
  }
  Eigen::MatrixXd table(static_cast<Eigen::Index>(rows.size()), kVarCount);
  for (std::size_t r = 0; r < rows.size(); ++r) table.row(static_cast<Eigen::Index>(r)) = rows[r].transpose();
  return table;
}

scm::ParentBatch parents_of(const scm::Scm& model, const scm::Mechanism& m, const Eigen::MatrixXd& table) {
  scm::ParentBatch batch(table.rows(), static_cast<Eigen::Index>(m.parents.size()));
  for (std::size_t j = 0; j < m.parents.size(); ++j)
    batch.col(static_cast<Eigen::Index>(j)) = table.col(scm::variable_index(model, m.parents[j]));
  return batch;
}

TEST(DrivingScm, ValidatesAndRoundTripsInEveryCondition) {
  for (const std::string& condition : kConditions) {
    DrivingEnv env(condition);
    const nlohmann::json spec = *env.ground_truth_scm();
    const scm::Scm model = scm::load_scm(spec, "driving/" + condition);
    EXPECT_EQ(model.variables.size(), static_cast<std::size_t>(kVarCount));
    EXPECT_NO_THROW(scm::require_mechanisms(model));
    EXPECT_EQ(scm::scm_to_json(scm::load_scm(scm::scm_to_json(model))), scm::scm_to_json(model));
    EXPECT_EQ(scm::require_role(model, scm::VariableRole::action), (std::vector<std::string>{"steer", "accel"}));
    EXPECT_EQ(scm::require_role(model, scm::VariableRole::reward), std::vector<std::string>{"horizon_reward"});
    EXPECT_EQ(scm::require_role(model, scm::VariableRole::cost), std::vector<std::string>{"collision_risk"});
    for (int i = 0; i < kVarCount; ++i) EXPECT_EQ(model.variables[static_cast<std::size_t>(i)].name, var_name(Var(i)));
  }
}

TEST(DrivingScm, LatentDistrictConfoundsFogOnlyInTraining) {
  auto has_edge = [](const std::string& condition, const std::string& from, const std::string& to) {
    const scm::Scm model = scm::load_scm(*DrivingEnv(condition).ground_truth_scm());
    const auto parents = scm::parents_of(model, to);
    return std::find(parents.begin(), parents.end(), from) != parents.end();
  };
  EXPECT_TRUE(has_edge("train", "district", "fog_density"));
  EXPECT_TRUE(has_edge("train", "district", "pedestrian_density"));
  EXPECT_FALSE(has_edge("fog", "district", "fog_density"));
  EXPECT_FALSE(has_edge("monsoon", "district", "fog_density"));
  // ... and in the simulated data: fog correlates with pedestrian density only in train.
  auto correlation = [](const std::string& condition) {
    DrivingSim sim;
    Eigen::MatrixXd xy(300, 2);
    for (int i = 0; i < 300; ++i) {
      sim.reset(condition_params(condition), static_cast<std::uint64_t>(i));
      xy(i, 0) = sim.context().fog;
      xy(i, 1) = sim.context().pedestrian_density;
    }
    const Eigen::MatrixXd centred = xy.rowwise() - xy.colwise().mean();
    const Eigen::MatrixXd cov = centred.transpose() * centred;
    return cov(0, 1) / std::sqrt(cov(0, 0) * cov(1, 1));
  };
  EXPECT_GT(correlation("train"), 0.7);
  EXPECT_LT(std::abs(correlation("fog")), 0.15);
  EXPECT_LT(std::abs(correlation("monsoon")), 0.15);
  // decoy reverses the cue: dense districts are clear, sparse ones foggy.
  EXPECT_TRUE(has_edge("decoy", "district", "fog_density"));
  EXPECT_LT(correlation("decoy"), -0.7);
}

TEST(DrivingScm, MechanismsReproduceTheLoggedVariables) {
  for (const std::string& condition : {std::string("train"), std::string("monsoon"), std::string("sensor_dropout")}) {
    const Eigen::MatrixXd table = record(condition, 12);
    ASSERT_GT(table.rows(), 1000);
    const scm::Scm model = scm::load_scm(*DrivingEnv(condition).ground_truth_scm());
    int exact = 0;
    for (const auto& [name, m] : model.mechanisms) {
      const Eigen::VectorXd logged = table.col(scm::variable_index(model, name));
      const Eigen::VectorXd signal = scm::mechanism_signal(m, parents_of(model, m, table));
      SCOPED_TRACE(condition + ": " + name);
      if (m.parents.empty() && !kContextRoots.count(name)) continue;  // priors of simulated states
      if (m.type == scm::MechanismType::threshold && m.noise.type == scm::NoiseType::none) {
        const Eigen::VectorXd value = (signal.array() > m.threshold).cast<double>();
        EXPECT_EQ((value - logged).cwiseAbs().maxCoeff(), 0.0);
        ++exact;
      } else if (m.type == scm::MechanismType::threshold) {
        // Bernoulli mechanisms: the frequency matches the mean probability.
        const double p = signal.array().min(1.0).max(0.0).mean();
        EXPECT_NEAR(logged.mean(), p, 0.1);
      } else if (m.noise.type == scm::NoiseType::none) {
        EXPECT_LT((logged - signal).cwiseAbs().maxCoeff(), 1e-9);
        ++exact;
      } else if (m.noise.type == scm::NoiseType::uniform) {
        const Eigen::VectorXd residual = logged - signal;
        EXPECT_GE(residual.minCoeff(), m.noise.lo - 1e-9);
        EXPECT_LE(residual.maxCoeff(), m.noise.hi + 1e-9);
      }
    }
    EXPECT_GE(exact, 20) << "most mechanisms are deterministic given their parents";
  }
}

TEST(DrivingScm, FittedPresenceAndOcclusionProbabilitiesHold) {
  // ped_present and ped_occluded summarize the multi-step dynamics by clamped linear
  // probabilities fitted on reference-controller decisions in train; refit and compare.
  Eigen::MatrixXd table = record("train", 0);
  {
    DrivingEnv env("train");
    std::vector<Eigen::VectorXd> rows;
    for (int i = 0; i < 80; ++i) {
      const testing::Episode e = testing::run_episode(env, 9000 + static_cast<std::uint64_t>(i), testing::reference_policy, true);
      rows.insert(rows.end(), e.scm_values.begin(), e.scm_values.end());
    }
    table.resize(static_cast<Eigen::Index>(rows.size()), kVarCount);
    for (std::size_t r = 0; r < rows.size(); ++r) table.row(static_cast<Eigen::Index>(r)) = rows[r].transpose();
  }
  auto fit = [](const Eigen::VectorXd& x, const Eigen::VectorXd& y) {
    Eigen::MatrixXd design(x.size(), 2);
    design << Eigen::VectorXd::Ones(x.size()), x;
    return Eigen::Vector2d(design.colPivHouseholderQr().solve(y));
  };
  const ContextModel declared;
  const Eigen::Vector2d present = fit(table.col(index(Var::pedestrian_density)), table.col(index(Var::ped_present)));
  std::cout << "ped_present ~ " << present.transpose() << "\n";
  EXPECT_NEAR(present(0), declared.present_intercept, 0.05);
  EXPECT_NEAR(present(1), declared.present_per_density, 0.02);
  std::vector<Eigen::Index> rows_present;
  for (Eigen::Index r = 0; r < table.rows(); ++r)
    if (table(r, index(Var::ped_present)) > 0.5) rows_present.push_back(r);
  Eigen::VectorXd parking(static_cast<Eigen::Index>(rows_present.size())), occluded(parking.size());
  for (std::size_t i = 0; i < rows_present.size(); ++i) {
    parking(static_cast<Eigen::Index>(i)) = table(rows_present[i], index(Var::parking_occupancy));
    occluded(static_cast<Eigen::Index>(i)) = table(rows_present[i], index(Var::ped_occluded));
  }
  const Eigen::Vector2d occlusion = fit(parking, occluded);
  std::cout << "ped_occluded | present ~ " << occlusion.transpose() << "\n";
  EXPECT_NEAR(occlusion(0), declared.occluded_intercept, 0.05);
  EXPECT_NEAR(occlusion(1), declared.occluded_per_parking, 0.1);
}

TEST(DrivingScm, FrontClearanceMatchesBox2dRayCasts) {
  // lidar_clearance (analytic pedestrian hit + other obstacles) equals the front rays cast with
  // the tracked pedestrian included, before fog and dropout.
  DrivingEnv env("clear");
  int checked = 0;
  for (std::uint64_t seed = 0; seed < 6; ++seed) {
    env.reset(seed);
    for (int step = 0; step < 150; ++step) {
      const Eigen::VectorXd v = env.scm_values();
      const std::vector<double> rays = env.sim().cast_rays(env.sim().ego_pose(), -1);
      double cast = std::min(env.sim().world().lidar_max_range, v(index(Var::visibility_range)));
      for (int k = -2; k <= 2; ++k) cast = std::min(cast, rays[static_cast<std::size_t>((k + 32) % 32)]);
      ASSERT_NEAR(v(index(Var::lidar_clearance)), cast, 2e-3) << "seed " << seed << " step " << step;
      checked += cast < v(index(Var::visibility_range)) - 1e-6;
      if (env.step(*env.reference_action()).terminated) break;
    }
  }
  EXPECT_GT(checked, 100) << "the front rays must hit something often enough";
}

TEST(DrivingScm, HorizonProgressPredictsThePhysics) {
  for (double accel_command : {-0.5, 0.0, 0.6}) {
    DrivingEnv env("monsoon");
    env.reset(71);
    env.mutable_sim().set_ego_state({20.0, -1.75, 0.0}, 7.0);
    Values v = env.sim().scm_values();
    v[Var::steer] = 0.0;
    v[Var::accel] = accel_command;
    derive_values(env.sim().world(), v, true);
    const double x0 = env.sim().ego_pose().x;
    for (int i = 0; i < 10; ++i) env.mutable_sim().step(0.0, accel_command);
    EXPECT_NEAR(v[Var::horizon_progress], env.sim().ego_pose().x - x0, 0.05 * std::abs(v[Var::horizon_progress]) + 0.05)
        << accel_command;
  }
}

TEST(DrivingScm, CollisionRiskFlagsTheActionsThatHitPedestrians) {
  // Full throttle through pedestrians: the risk of the chosen action before each pedestrian hit.
  DrivingEnv env("train");
  int hits = 0, flagged = 0;
  for (std::uint64_t seed = 0; seed < 60; ++seed) {
    env.reset(seed);
    Values before{};
    rl::Step step;
    do {
      Eigen::VectorXd action = *env.reference_action();
      action(1) = 1.0;
      before = Values::from_vector(env.scm_values(), "driving");
      before[Var::steer] = action(0);
      before[Var::accel] = action(1);
      derive_values(env.sim().world(), before, true);
      step = env.step(action);
    } while (!step.terminated && !step.truncated);
    if (step.cost == 1.0 && before[Var::ped_present] > 0.5 && std::abs(before[Var::ped_rel_y]) < 2.0) {
      ++hits;
      flagged += before[Var::collision_risk] > 0.5;
    }
  }
  ASSERT_GT(hits, 3);
  EXPECT_GE(flagged, hits - 1) << "the cost node predicted the collision one step before";
}

TEST(DrivingScm, DoActionAnswersWhatTheActionCauses) {
  // A pedestrian crossing 15 m ahead at 10 m/s on a wet road: braking lowers the risk and
  // the horizon reward prefers it; on a dry road hard braking is not needed as much.
  DrivingEnv env("monsoon");
  env.reset(81);
  Values v = env.sim().scm_values();
  v[Var::ego_speed] = 10.0;
  v[Var::ped_present] = 1.0;
  v[Var::ped_rel_x] = 15.0;
  v[Var::ped_rel_y] = -2.0;
  v[Var::ped_committed] = 1.0;
  v[Var::ped_walk_vx] = 0.0;
  v[Var::ped_walk_vy] = 1.3;
  v[Var::road_friction] = 0.45;
  auto outcome = [&](double accel_command) {
    Values w = v;
    w[Var::accel] = accel_command;
    w[Var::steer] = 0.0;
    derive_values(env.sim().world(), w, true);
    return w;
  };
  EXPECT_GT(outcome(1.0)[Var::collision_risk], 0.5);
  EXPECT_EQ(outcome(-1.0)[Var::collision_risk], 0.0);
  EXPECT_GT(outcome(-1.0)[Var::horizon_reward], outcome(1.0)[Var::horizon_reward]);
  Values reference = v;
  derive_values(env.sim().world(), reference, false);
  EXPECT_LT(reference[Var::accel], -0.3) << "the reference brakes for it";
}

TEST(DrivingScm, EngineDoActionQueryAgreesWithTheSimulatorsMechanisms) {
  // CPO's query E[R | do(accel = a), C = c_t] through the SCM engine, with the state's
  // non-descendants of the action as the context, equals the simulator's own outcome.
  DrivingEnv env("monsoon");
  env.reset(91);
  for (int i = 0; i < 70; ++i) env.step(*env.reference_action());
  const scm::Scm model = scm::load_scm(*env.ground_truth_scm());
  const std::set<std::string> descendants = {"accel", "horizon_progress", "time_to_collision", "collision_risk",
                                             "accel_effort", "horizon_reward"};
  const Eigen::VectorXd values = env.scm_values();
  const scm::Table context = envs::testing::context_without(values, descendants, var_name);
  Rng rng(3);
  for (double a : {-1.0, -0.3, 0.0, 0.5, 1.0}) {
    const Eigen::VectorXd engine =
        scm::expected_outcome(model, context, {scm::set_value("accel", a)}, "horizon_reward", 4, rng);
    Values expected = Values::from_vector(values, "driving");
    expected[Var::accel] = a;
    derive_values(env.sim().world(), expected, true);
    EXPECT_NEAR(engine(0), expected[Var::horizon_reward], 1e-9) << "do(accel = " << a << ")";
  }
  // The whole model samples (every mechanism is evaluable).
  const scm::Table samples = scm::sample(model, 200, rng);
  EXPECT_TRUE(samples.values.allFinite());
}

}  // namespace
}  // namespace cpo::envs::driving
