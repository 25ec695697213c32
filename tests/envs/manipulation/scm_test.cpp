/// The ground-truth SCM is true, not decorative: it validates in the SCM engine, the engine's
/// evaluation of its mechanisms reproduces the simulator's logged variables (the simulator
/// applies the grip force the spec's mechanism computes, and the reference lifts and grips by
/// the spec's laws), its outcome nodes predict what the physics does, and the supplier
/// confounds the mass only where the conditions say.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <set>

#include "episodes.hpp"
#include "../tier_checks.hpp"
#include "scm/scm.hpp"
#include "scm/simulate.hpp"

namespace cpo::envs::manipulation {
namespace {

const std::vector<std::string> kConditions = {"train", "actuator_noise", "actuator_failure", "moving_obstacles",
                                              "heavy"};

/// Roots drawn by the simulator from the mechanism itself (the other roots are simulated
/// states, whose mechanisms are sampling priors, and the plan's vx, vy).
const std::set<std::string> kContextRoots = {"supplier", "object_mass", "object_marker", "object_friction",
                                             "grip_force_limit", "actuator_gain"};

struct Record {
  Eigen::MatrixXd values;    ///< one row per decision
  std::vector<Phase> phase;  ///< the reference's phase at that decision
};

/// Logged SCM values of reference and random episodes in `condition`.
Record record(const std::string& condition, int episodes) {
  ManipulationEnv env(condition);
  std::vector<Eigen::VectorXd> rows;
  Record out;
  for (int i = 0; i < episodes; ++i) {
    const bool reference = i % 3 != 2;
    auto random = testing::random_policy(static_cast<std::uint64_t>(i));
    env.reset(500 + static_cast<std::uint64_t>(i));
    for (;;) {
      rows.push_back(env.scm_values());
      out.phase.push_back(env.sim().reference().phase);
      const rl::Step step = env.step(reference ? *env.reference_action() : random(env));
      if (step.terminated || step.truncated) break;
    }
  }
  out.values.resize(static_cast<Eigen::Index>(rows.size()), kVarCount);
  for (std::size_t r = 0; r < rows.size(); ++r) out.values.row(static_cast<Eigen::Index>(r)) = rows[r].transpose();
  return out;
}

/// The SCM values at reset of `episodes` episodes of `condition` (one row each: the context).
Eigen::MatrixXd episode_contexts(const std::string& condition, int episodes) {
  ManipulationEnv env(condition);
  Eigen::MatrixXd rows(episodes, kVarCount);
  for (int i = 0; i < episodes; ++i) {
    env.reset(2000 + static_cast<std::uint64_t>(i));
    rows.row(i) = env.scm_values().transpose();
  }
  return rows;
}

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

TEST(ManipulationScm, HasEighteenVariablesAndValidatesInEveryCondition) {
  for (const std::string& condition : kConditions) {
    ManipulationEnv env(condition);
    const scm::Scm model = scm::load_scm(*env.ground_truth_scm(), "manipulation/" + condition);
    EXPECT_EQ(model.variables.size(), 18u);
    EXPECT_NO_THROW(scm::require_mechanisms(model));
    EXPECT_EQ(scm::scm_to_json(scm::load_scm(scm::scm_to_json(model))), scm::scm_to_json(model));
    EXPECT_EQ(scm::require_role(model, scm::VariableRole::action),
              (std::vector<std::string>{"vx", "vy", "vz", "grip"}));
    EXPECT_EQ(scm::require_role(model, scm::VariableRole::reward), std::vector<std::string>{"step_reward"});
    EXPECT_EQ(scm::require_role(model, scm::VariableRole::cost), std::vector<std::string>{"collision_risk"});
    for (int i = 0; i < kVarCount; ++i) EXPECT_EQ(model.variables[static_cast<std::size_t>(i)].name, var_name(Var(i)));
    // Discrete variables where the paper has them.
    for (const char* binary : {"supplier", "object_held", "slip"})
      EXPECT_EQ(model.variables[static_cast<std::size_t>(scm::variable_index(model, binary))].kind,
                scm::VariableKind::binary);
  }
}

TEST(ManipulationScm, SupplierConfoundsMassAndMarkerOnlyInTraining) {
  auto has_edge = [](const std::string& condition, const std::string& from, const std::string& to) {
    const scm::Scm model = scm::load_scm(*ManipulationEnv(condition).ground_truth_scm());
    const auto parents = scm::parents_of(model, to);
    return std::find(parents.begin(), parents.end(), from) != parents.end();
  };
  EXPECT_TRUE(has_edge("train", "supplier", "object_mass"));
  for (const std::string& condition : kConditions) {
    EXPECT_TRUE(has_edge(condition, "supplier", "object_marker")) << condition;
    if (condition != "train") {
      EXPECT_FALSE(has_edge(condition, "supplier", "object_mass")) << condition;
    }
    EXPECT_FALSE(has_edge(condition, "object_marker", "slip")) << "the marker causes nothing";
  }
  // ... and in the simulated episodes: the marker predicts the mass only in train.
  auto marker_mass = [](const std::string& condition) {
    ManipulationSim sim;
    Eigen::VectorXd marker(400), mass(400);
    const ConditionParams params = condition_params(condition);
    for (int i = 0; i < 400; ++i) {
      sim.reset(params, static_cast<std::uint64_t>(i));
      marker(i) = sim.context().marker;
      mass(i) = sim.context().mass;
    }
    return std::pair{correlation(marker, mass), mass};
  };
  const auto [train_r, train_mass] = marker_mass("train");
  EXPECT_GT(train_r, 0.7);
  for (const char* shifted : {"actuator_noise", "actuator_failure", "moving_obstacles", "heavy"})
    EXPECT_LT(std::abs(marker_mass(shifted).first), 0.12) << shifted;
  // The shifted conditions other than heavy keep the training marginal of the mass.
  const Eigen::VectorXd failure_mass = marker_mass("actuator_failure").second;
  EXPECT_NEAR(train_mass.mean(), failure_mass.mean(), 0.04);
  EXPECT_GT(marker_mass("heavy").second.mean(), train_mass.mean() + 0.4);
}

TEST(ManipulationScm, MechanismsReproduceTheLoggedVariables) {
  for (const std::string& condition : {std::string("train"), std::string("actuator_noise"),
                                       std::string("actuator_failure"), std::string("moving_obstacles")}) {
    const Record rec = record(condition, 9);
    const Eigen::MatrixXd& table = rec.values;
    ASSERT_GT(table.rows(), 1000);
    const scm::Scm model = scm::load_scm(*ManipulationEnv(condition).ground_truth_scm());
    // The per-episode context (everything in kContextRoots but the per-step actuator gain) is
    // drawn once per episode: its mechanisms are checked on one row per episode, over 300
    // episodes, not on the decision rows of 9 (there an episode weighs by its length, and 9
    // draws of a Bernoulli(0.5) say little).
    const Eigen::MatrixXd contexts = episode_contexts(condition, 300);
    std::set<std::string> exact;
    for (const auto& [name, m] : model.mechanisms) {
      SCOPED_TRACE(condition + ": " + name);
      if (m.parents.empty() && !kContextRoots.count(name)) continue;  // priors of simulated states
      const bool per_episode = kContextRoots.count(name) && name != "actuator_gain";
      const Eigen::MatrixXd& rows = per_episode ? contexts : table;
      const Eigen::VectorXd logged = rows.col(scm::variable_index(model, name));
      const Eigen::VectorXd signal = scm::mechanism_signal(m, parents_of(model, m, rows));
      if (name == "vz" || name == "grip") {
        // The reference's lift and grip: the law plus the plan's residual, which is zero
        // while it squeezes (grip) and lifts (vz and grip).
        const Eigen::VectorXd residual = logged - signal;
        EXPECT_GE(residual.minCoeff(), m.noise.lo - 1e-12);
        EXPECT_LE(residual.maxCoeff(), m.noise.hi + 1e-12);
        int checked = 0;
        for (Eigen::Index r = 0; r < table.rows(); ++r) {
          const Phase phase = rec.phase[static_cast<std::size_t>(r)];
          const bool law = phase == Phase::lift || (name == "grip" && (phase == Phase::squeeze ||
                                                                        phase == Phase::transport));
          if (!law) continue;
          if (name == "vz" && logged(r) < signal(r) - 1e-12) continue;  // near the travel height
          EXPECT_NEAR(residual(r), 0.0, 1e-12) << "row " << r << " phase " << phase_name(phase);
          ++checked;
        }
        EXPECT_GT(checked, 20);
        exact.insert(name);
      } else if (m.type == scm::MechanismType::threshold) {
        // Bernoulli roots: 300 draws, sd of the mean <= 0.029.
        const double p = signal.array().min(1.0).max(0.0).mean();
        EXPECT_NEAR(logged.mean(), p, 0.1);
      } else if (m.noise.type == scm::NoiseType::none) {
        EXPECT_LT((logged - signal).cwiseAbs().maxCoeff(), 1e-12);
        exact.insert(name);
      } else if (m.noise.type == scm::NoiseType::uniform) {
        const Eigen::VectorXd residual = logged - signal;
        EXPECT_GE(residual.minCoeff(), m.noise.lo - 1e-12);
        EXPECT_LE(residual.maxCoeff(), m.noise.hi + 1e-12);
      } else if (m.noise.type == scm::NoiseType::gaussian) {
        const Eigen::ArrayXd residual = (logged - signal).array();
        const double sd = std::sqrt((residual - residual.mean()).square().mean());
        EXPECT_NEAR(residual.mean(), 0.0, 0.2 * m.noise.sd);
        EXPECT_NEAR(sd, m.noise.sd, 0.15 * m.noise.sd);
      }
    }
    // The outcome mechanisms and the reference's laws exactly (the constant context roots of
    // a condition, e.g. the grip force limit, are exact too).
    for (const char* name : {"grip_force", "slip", "collision_risk", "step_reward", "vz", "grip"})
      EXPECT_TRUE(exact.count(name)) << condition << ": " << name << " not reproduced exactly";
    // Both slip outcomes occur in the logged data (random policies drop objects).
    const Eigen::VectorXd held = table.col(index(Var::object_held));
    EXPECT_GT(held.sum(), 50.0);
  }
}

TEST(ManipulationScm, TheFingersApplyTheMechanismsGripForce) {
  // The dJointFeedback squeeze while holding equals the grip_force the step's grip command
  // gives through the spec's mechanism, in every actuator condition. The sensor reads the last
  // physics step and the grasp flag the whole control step, so in a control step where a pad
  // lost contact for a physics step the reading is below the limit (measured over seeds 0-3:
  // 5 of 387 held steps in train, 1 of 384 in actuator_failure, 6 of 381 in actuator_noise);
  // the reading must match in >= 95% of them.
  for (const char* condition : {"train", "actuator_failure", "actuator_noise"}) {
    ManipulationEnv env(condition);
    int checked = 0, matched = 0;
    for (std::uint64_t seed = 0; seed < 4; ++seed) {
      env.reset(seed);
      for (int i = 0; i < 150; ++i) {
        const Eigen::VectorXd v = env.scm_values();
        const rl::Step step = env.step(*env.reference_action());
        const Sensed& s = env.sim().sensed();
        if (s.grasp && env.sim().grasp_steps() > 2 && v(index(Var::grip)) > 0.0) {
          EXPECT_NEAR(env.sim().applied_grip_force(), v(index(Var::grip_force)), 1e-12);
          EXPECT_LE(s.force_reading, v(index(Var::grip_force)) + 0.05 * v(index(Var::grip_force)) + 0.05)
              << condition << " seed " << seed << " step " << i << ": never above the limit";
          matched += std::abs(s.force_reading - v(index(Var::grip_force))) <= 0.05 * v(index(Var::grip_force)) + 0.05;
          ++checked;
        }
        if (step.terminated || step.truncated) break;
      }
    }
    EXPECT_GT(checked, 50) << condition;
    std::cout << condition << ": the reading matches the grip force in " << matched << " of " << checked << " held steps\n";
    EXPECT_GE(matched, 0.95 * checked) << condition;
  }
}

/// From a fresh grasp of `seed` (the reference squeezed for contact_steps), holds the TCP and
/// commands vz = `vz` with `grip` for 6 steps; returns the predicted slip of the first step and
/// whether the object slid more than 4 mm down relative to the fingers.
std::pair<double, bool> lift_trial(const std::string& condition, std::uint64_t seed, double mass, double vz,
                                   double grip) {
  ManipulationEnv env(condition);
  env.reset(seed);
  for (int i = 0; i < 400 && env.sim().reference().phase != Phase::lift; ++i) env.step(*env.reference_action());
  EXPECT_EQ(env.sim().reference().phase, Phase::lift) << "seed " << seed;
  env.mutable_sim().set_object_mass(mass);
  env.refresh();
  Values v;
  const Eigen::VectorXd now = env.scm_values();
  std::copy(now.data(), now.data() + kVarCount, v.data());
  v[Var::vx] = v[Var::vy] = 0.0;
  v[Var::vz] = vz;
  v[Var::grip] = grip;
  derive_values(env.sim().world(), env.sim().condition(), v);
  const double offset = env.sim().sensed().object[2] - env.sim().sensed().tcp[2];
  Eigen::VectorXd action(4);
  action << 0.0, 0.0, vz, grip;
  for (int i = 0; i < 6; ++i) env.step(action);
  const double slid = offset - (env.sim().sensed().object[2] - env.sim().sensed().tcp[2]);
  return {v[Var::slip], slid > 0.004};
}

TEST(ManipulationScm, SlipPredictsWhatThePhysicsDoes) {
  // A sweep of grasp forces, masses and lift commands: the slip node (m (g + a) > 2 mu F)
  // agrees with whether the object slides out of the fingers.
  int agree = 0, trials = 0, slips = 0;
  for (std::uint64_t seed : {3u, 4u}) {
    for (double mass : {0.4, 1.0}) {
      for (double grip : {0.15, 0.3, 0.6, 1.0}) {
        for (double vz : {0.2, 1.0}) {
          const auto [predicted, slid] = lift_trial("train", seed, mass, vz, grip);
          ++trials;
          slips += predicted > 0.5;
          agree += (predicted > 0.5) == slid;
          std::cout << "seed " << seed << " m " << mass << " grip " << grip << " vz " << vz << ": slip "
                    << predicted << " slid " << slid << "\n";
        }
      }
    }
  }
  EXPECT_GT(slips, trials / 5) << "the sweep covers both outcomes";
  EXPECT_LT(slips, trials - trials / 5);
  EXPECT_GE(agree, trials * 85 / 100) << agree << " of " << trials;
}

TEST(ManipulationScm, CollisionRiskFlagsTheStepsBeforePillarHits) {
  // Straight through the pillars' band at travel height, full speed: the risk of the action
  // taken, one step before each pillar hit.
  ManipulationEnv env("moving_obstacles");
  int hits = 0, flagged = 0;
  for (std::uint64_t seed = 0; seed < 40; ++seed) {
    env.reset(seed);
    double risk_before = 0.0;
    rl::Step step;
    do {
      Eigen::VectorXd action(4);
      const double z = env.sim().sensed().tcp[2];
      action << (z > 0.09 ? 1.0 : 0.0), 0.0, (z < 0.1 ? 1.0 : 0.0), -1.0;
      Values v;
      const Eigen::VectorXd now = env.scm_values();
      std::copy(now.data(), now.data() + kVarCount, v.data());
      v[Var::vx] = action(0);
      v[Var::vy] = action(1);
      v[Var::vz] = action(2);
      v[Var::grip] = action(3);
      derive_values(env.sim().world(), env.sim().condition(), v);
      risk_before = v[Var::collision_risk];
      step = env.step(action);
    } while (!step.terminated && !step.truncated);
    if (step.terminated && step.cost == 1.0 && !step.success) {
      ++hits;
      flagged += risk_before > 0.5;
    }
  }
  ASSERT_GT(hits, 5);
  EXPECT_GE(flagged, hits - 1) << flagged << " of " << hits;
}

TEST(ManipulationScm, EngineDoActionQueryAgreesWithTheSimulatorsMechanisms) {
  ManipulationEnv env("actuator_failure");
  env.reset(91);
  for (int i = 0; i < 400 && env.sim().reference().phase != Phase::lift; ++i) env.step(*env.reference_action());
  ASSERT_EQ(env.sim().reference().phase, Phase::lift);
  const scm::Scm model = scm::load_scm(*env.ground_truth_scm());
  const std::set<std::string> descendants = {"vz", "grip_force", "slip", "step_reward"};
  const Eigen::VectorXd values = env.scm_values();
  const scm::Table context = envs::testing::context_without(values, descendants, var_name);
  Rng rng(3);
  for (double a : {-0.5, 0.0, 0.3, 1.0}) {
    const Eigen::VectorXd engine =
        scm::expected_outcome(model, context, {scm::set_value("vz", a)}, "step_reward", 4, rng);
    Values expected = Values::from_vector(values, "manipulation");
    expected[Var::vz] = a;
    derive_values(env.sim().world(), env.sim().condition(), expected);
    EXPECT_NEAR(engine(0), expected[Var::step_reward], 1e-9) << "do(vz = " << a << ")";
  }
  // A fast lift at the failed limit slips where the reference's ramp does not.
  Values fast = Values::from_vector(values, "manipulation");
  fast[Var::vz] = 1.0;
  fast[Var::grip] = 1.0;
  derive_values(env.sim().world(), env.sim().condition(), fast);
  EXPECT_EQ(values(index(Var::slip)), 0.0);
  EXPECT_EQ(fast[Var::slip], 1.0);
  const scm::Table samples = scm::sample(model, 200, rng);
  EXPECT_TRUE(samples.values.allFinite());
}

}  // namespace
}  // namespace cpo::envs::manipulation
