/// KernelSHAP and LIME on driving observations: players are the observed SCM variables (the
/// LiDAR fan is one), attributions land in the causal explainer's rows.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "envs/driving/driving_env.hpp"
#include "explain/attribution.hpp"
#include "explain/post_hoc.hpp"

namespace cpo::envs::driving {
namespace {

/// Acts with the env's reference controller (the background's rollouts).
class ReferenceActor : public explain::Agent {
 public:
  Eigen::VectorXd act(const Eigen::VectorXd&, const rl::Env& env) override { return *env.reference_action(); }
};

Eigen::Index column_of(const rl::EnvSpec& spec, const std::string& feature) {
  for (std::size_t c = 0; c < spec.observation.size(); ++c)
    if (spec.observation[c].name == feature) return static_cast<Eigen::Index>(c);
  return -1;
}

TEST(DrivingPostHoc, AttributionsLandOnTheVariablesThePolicyReads) {
  DrivingEnv env;
  const rl::EnvSpec& spec = env.spec();
  const Eigen::Index speed = column_of(spec, "ego_speed"), ped_x = column_of(spec, "ped_rel_x");
  ASSERT_GE(speed, 0);
  ASSERT_GE(ped_x, 0);
  // accel reads the speed and the pedestrian's distance, steer nothing.
  const explain::ExplainPolicy policy = explain::observation_policy(
      [=](const Eigen::VectorXd& obs) {
        Eigen::VectorXd action(2);
        action << 0.0, std::tanh(0.05 * obs(ped_x) - 0.2 * obs(speed));
        return action;
      },
      {"steer", "accel"});
  const explain::CausalExplainer causal(explain::ground_truth_scm(env), spec);
  ReferenceActor actor;
  const Eigen::MatrixXd background = explain::rollout_observations(env, actor, 2, 1);
  ASSERT_GT(background.rows(), 50);
  env.reset(7);
  for (int t = 0; t < 30; ++t) env.step(*env.reference_action());
  const Eigen::VectorXd obs = env.observe(env.scm_values());
  const auto& rows = causal.observed_variables();
  const auto row = [&](const std::string& v) { return std::find(rows.begin(), rows.end(), v) - rows.begin(); };

  for (const explain::ExplainerKind kind : {explain::ExplainerKind::shap, explain::ExplainerKind::lime}) {
    const explain::PostHocExplainer explainer(kind, spec, rows, background);
    Rng rng(3);
    nlohmann::json record;
    const Eigen::MatrixXd a = explainer.attribution(policy, obs, rng, &record);
    ASSERT_EQ(a.rows(), static_cast<Eigen::Index>(rows.size()));
    ASSERT_EQ(a.cols(), 2);
    EXPECT_EQ(record.at("explainer"), explain::to_string(kind));
    EXPECT_LT(a.col(0).maxCoeff(), 1e-9) << "steer reads nothing";
    const double read = a(row("ego_speed"), 1) + a(row("ped_rel_x"), 1);
    double unread = 0.0;
    for (std::size_t v = 0; v < rows.size(); ++v)
      if (rows[v] != "ego_speed" && rows[v] != "ped_rel_x") unread = std::max(unread, a(static_cast<Eigen::Index>(v), 1));
    std::printf("%s: mass on the variables read %.4f of %.4f, largest other %.2e\n", explain::to_string(kind).c_str(),
                read, a.col(1).sum(), unread);
    if (kind == explain::ExplainerKind::shap) {
      // Shapley values: exactly nothing outside the variables read (up to rounding).
      EXPECT_GT(read, 0.0);
      EXPECT_LT(unread, 1e-12);
      EXPECT_NEAR(record.at("fx")[1].get<double>(), policy.evaluate(obs.transpose(), Eigen::MatrixXd())(0, 1), 1e-12);
      EXPECT_LE(record.at("coalitions").get<long>(), 2L * static_cast<long>(rows.size()) + 2048);
    } else {
      // LIME's surrogate is fitted to samples: the twelve others get sampling noise (measured:
      // 82% of the mass on the two read, the largest other 3.1e-2 against 1.8e-2 for one read).
      EXPECT_GT(read, 0.75 * a.col(1).sum());
    }
  }
}

TEST(DrivingPostHoc, TheLidarFanIsOnePlayer) {
  DrivingEnv env;
  const explain::Players players = explain::observation_players(env.spec());
  const auto lidar = std::find(players.names.begin(), players.names.end(), "lidar_clearance");
  ASSERT_NE(lidar, players.names.end());
  EXPECT_EQ(players.columns[static_cast<std::size_t>(lidar - players.names.begin())].size(), 32u);
  EXPECT_EQ(std::count(players.names.begin(), players.names.end(), "lidar_clearance"), 1);
}

TEST(DrivingPostHoc, RefusesABackgroundSmallerThanK) {
  DrivingEnv env;
  const explain::CausalExplainer causal(explain::ground_truth_scm(env), env.spec());
  EXPECT_THROW(explain::PostHocExplainer(explain::ExplainerKind::shap, env.spec(), causal.observed_variables(),
                                         Eigen::MatrixXd::Zero(5, env.spec().observation_size())),
               cpo::InputError);
}

}  // namespace
}  // namespace cpo::envs::driving

namespace cpo::envs::driving {
namespace {

TEST(DrivingPostHoc, CfsOfAPostHocExplanationIsScoredAgainstTheSameTruth) {
  DrivingEnv env;
  const rl::EnvSpec& spec = env.spec();
  const Eigen::Index fog = column_of(spec, "visibility_reading");
  // A policy that brakes on the visibility reading alone: its SHAP attribution is all on
  // fog_density, which the reference's decisions do not depend on, so its CFS is low.
  const explain::ExplainPolicy policy = explain::observation_policy(
      [=](const Eigen::VectorXd& obs) {
        Eigen::VectorXd action(2);
        action << 0.0, std::tanh(0.05 * obs(fog) - 1.0);
        return action;
      },
      {"steer", "accel"});
  ReferenceActor actor;
  const explain::CausalExplainer causal(explain::ground_truth_scm(env), spec);
  const explain::PostHocExplainer shap(explain::ExplainerKind::shap, spec, causal.observed_variables(),
                                       explain::rollout_observations(env, actor, 2, 1));
  explain::CfsRunOptions options;
  options.episodes = 1;
  const explain::CfsReport post_hoc = explain::measure_cfs(env, policy, actor, options, "shap:fog", &shap);
  const explain::CfsReport causal_report = explain::measure_cfs(env, policy, actor, options, "causal:fog");
  EXPECT_EQ(post_hoc.states, causal_report.states);
  EXPECT_EQ(post_hoc.truth.values, causal_report.truth.values);  // the same E_SCM
  const auto& rows = post_hoc.policy.variables;
  const auto fog_row = std::find(rows.begin(), rows.end(), "fog_density") - rows.begin();
  EXPECT_NEAR(post_hoc.policy.values(fog_row, 1), 1.0, 1e-9);  // all of accel's mass on the cue
  EXPECT_LT(post_hoc.cfs.cfs, 0.3);
}

}  // namespace
}  // namespace cpo::envs::driving
