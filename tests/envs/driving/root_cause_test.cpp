/// Root-cause attribution of failed episodes (explain/root_cause.hpp) on the driving tier: the
/// env reports how an episode failed; a late braker's pedestrian collision on a wet road is
/// attributed to the road by counterfactual necessity, and a driver that never brakes is told to.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <optional>

#include "envs/driving/driving_env.hpp"
#include "explain/attribution.hpp"
#include "explain/root_cause.hpp"
#include "../failed_episode.hpp"

namespace cpo::envs::driving {
namespace {

using testing::FailedEpisode;

/// Drives an episode with the reference controller's steering and the throttle `accel(values)`,
/// recording every decision.
template <typename Throttle>
FailedEpisode drive(DrivingEnv& env, std::uint64_t seed, Throttle accel) {
  return testing::record_episode(env, seed, [&](const DrivingEnv& e) {
    Eigen::VectorXd action = *e.reference_action();
    action(1) = accel(e.scm_values());
    return action;
  });
}

FailedEpisode drive(DrivingEnv& env, std::uint64_t seed, double accel) {
  return drive(env, seed, [accel](const Eigen::VectorXd&) { return accel; });
}

/// A late braker: full throttle until a pedestrian is within `reach` m ahead, then
/// full brake — enough on a dry road, too late on a wet one.
double late_braking(const Eigen::VectorXd& v, double reach) {
  const bool ahead =
      v[index(Var::ped_present)] > 0.5 && v[index(Var::ped_rel_x)] > 0.0 && v[index(Var::ped_rel_x)] < reach;
  return ahead ? -1.0 : 1.0;
}

/// The first episode (seeds 1, 2, ...) of the late braker that ends in a pedestrian collision.
FailedEpisode pedestrian_collision(DrivingEnv& env, double reach) {
  for (std::uint64_t seed = 1; seed <= 300; ++seed) {
    FailedEpisode episode = drive(env, seed, [reach](const Eigen::VectorXd& v) { return late_braking(v, reach); });
    if (episode.failure == 0) return episode;
  }
  ADD_FAILURE() << "no pedestrian collision in 300 late-braking episodes";
  return {};
}

TEST(DrivingFailureModes, TheEnvNamesHowAnEpisodeFailed) {
  DrivingEnv env("train");
  const std::vector<rl::FailureMode>& modes = env.spec().failure_modes;
  ASSERT_EQ(modes.size(), 4u);
  EXPECT_EQ(modes[0].name, "pedestrian_collision");
  EXPECT_EQ(modes[0].scm_variable, "collision_risk");
  EXPECT_TRUE(modes[1].scm_variable.empty() && modes[2].scm_variable.empty() && modes[3].scm_variable.empty());
  // Full throttle hits something in most episodes; holding still times out.
  int failures = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) failures += drive(env, seed, 1.0).failure >= 0 ? 1 : 0;
  EXPECT_GT(failures, 0);
  EXPECT_EQ(drive(env, 3, -1.0).failure, 3) << "standing still until the time limit is a timeout";
}

TEST(DrivingRootCause, ALateBrakersCollisionOnAWetRoadIsAttributedToTheRoad) {
  DrivingEnv env("monsoon");
  const FailedEpisode episode = pedestrian_collision(env, 26.0);
  ASSERT_FALSE(episode.decisions.empty());
  const explain::RootCauseAnalyzer analyzer(explain::ground_truth_scm(env), explain::nominal_scm(env), env.spec());
  Rng rng(11);
  const explain::FailureAnalysis analysis =
      analyzer.analyze(episode.decisions, episode.failure, static_cast<int>(episode.decisions.size()) - 1, rng);
  EXPECT_EQ(analysis.event, "pedestrian_collision");
  ASSERT_TRUE(analysis.attributed) << analysis.sentence;
  EXPECT_GE(analysis.probability, 0.5) << "the analyzed decision is the onset of the likely-collision run";
  EXPECT_LE(analysis.analyzed_step, analysis.step);

  double phi = 0.0;
  std::optional<explain::CauseEstimate> friction, fog;
  for (const explain::CauseEstimate& cause : analysis.causes) {
    EXPECT_GE(cause.necessity, 0.0);
    EXPECT_LE(cause.necessity, 1.0);
    EXPECT_NEAR(cause.necessity, std::max(0.0, 1.0 - cause.probability_after / analysis.probability), 1e-12);
    phi += cause.phi;
    if (cause.variable == "road_friction") friction = cause;
    if (cause.variable == "fog_density") fog = cause;
    EXPECT_NE(cause.variable, "accel") << "actions are the strategy's, not causes";
    EXPECT_NE(cause.variable, "time_to_collision") << "effects of the actions are not causes";
  }
  EXPECT_NEAR(phi, 1.0, 1e-9);
  for (std::size_t k = 1; k < analysis.causes.size(); ++k) EXPECT_GE(analysis.causes[k - 1].phi, analysis.causes[k].phi);
  ASSERT_TRUE(friction.has_value());
  EXPECT_LT(friction->value, friction->nominal) << "monsoon friction 0.4-0.5 against the training condition's mean";
  EXPECT_GT(friction->necessity, 0.0) << "the brakes of a dry road would have stopped the car sooner";
  if (fog) {
    EXPECT_EQ(fog->necessity, 0.0) << "with the taken actions held, fog changes nothing of the collision";
  }

  // It was braking fully already: no single action change lowers the risk.
  EXPECT_FALSE(analysis.strategy.has_value()) << analysis.sentence;
  EXPECT_NE(analysis.sentence.find("No single action change lowers it."), std::string::npos) << analysis.sentence;

  // The same analysis from the same seed.
  Rng again(11);
  const json repeated = explain::failure_analysis_to_json(
      analyzer.analyze(episode.decisions, episode.failure, static_cast<int>(episode.decisions.size()) - 1, again));
  EXPECT_EQ(repeated, explain::failure_analysis_to_json(analysis));
}

TEST(DrivingRootCause, AFullThrottleCollisionHasBrakingAsTheCompensatoryStrategy) {
  DrivingEnv env("train");
  std::optional<FailedEpisode> collision;
  for (std::uint64_t seed = 1; seed <= 300 && !collision; ++seed) {
    FailedEpisode episode = drive(env, seed, 1.0);
    if (episode.failure == 0) collision = std::move(episode);
  }
  ASSERT_TRUE(collision.has_value()) << "no pedestrian collision in 300 full-throttle episodes";
  const explain::RootCauseAnalyzer analyzer(explain::ground_truth_scm(env), explain::nominal_scm(env), env.spec());
  Rng rng(5);
  const explain::FailureAnalysis analysis =
      analyzer.analyze(collision->decisions, 0, static_cast<int>(collision->decisions.size()) - 1, rng);
  ASSERT_TRUE(analysis.attributed) << analysis.sentence;
  ASSERT_TRUE(analysis.strategy.has_value()) << analysis.sentence;
  EXPECT_EQ(analysis.strategy->action, "accel");
  EXPECT_EQ(analysis.strategy->taken, 1.0);
  EXPECT_EQ(analysis.strategy->value, -1.0) << "full braking lowers the risk the most";
  EXPECT_EQ(analysis.strategy->decision, "braking");
  EXPECT_GT(analysis.strategy->beta, 0.0);
  EXPECT_LE(analysis.strategy->beta, 1.0);
  EXPECT_NEAR(analysis.strategy->beta, 1.0 - analysis.strategy->probability_after / analysis.probability, 1e-12);
  for (const explain::CauseEstimate& cause : analysis.causes) {
    if (cause.variable == "road_friction") {
      EXPECT_EQ(cause.necessity, 0.0) << "friction limits braking, not full throttle";
    }
  }
  EXPECT_NE(analysis.sentence.find("Compensatory strategy: accel = -1.00 (braking) instead of 1.00"), std::string::npos)
      << analysis.sentence;
}

TEST(DrivingRootCause, AFailureWithoutAnScmNodeIsRecordedButNotAttributed) {
  DrivingEnv env("train");
  const FailedEpisode episode = drive(env, 3, -1.0);
  ASSERT_EQ(episode.failure, 3);
  const explain::RootCauseAnalyzer analyzer(explain::ground_truth_scm(env), explain::nominal_scm(env), env.spec());
  Rng rng(1);
  const explain::FailureAnalysis analysis =
      analyzer.analyze(episode.decisions, episode.failure, static_cast<int>(episode.decisions.size()) - 1, rng);
  EXPECT_EQ(analysis.event, "timeout");
  EXPECT_FALSE(analysis.attributed);
  EXPECT_TRUE(analysis.causes.empty());
  EXPECT_FALSE(analysis.strategy.has_value());
  EXPECT_EQ(explain::failure_analysis_to_json(analysis)["type"], "failure");
}

TEST(DrivingRootCause, NominalValuesAreTheTrainingConditionsAndOverridable) {
  DrivingEnv monsoon("monsoon");
  const explain::RootCauseAnalyzer analyzer(explain::ground_truth_scm(monsoon), explain::nominal_scm(monsoon),
                                            monsoon.spec());
  EXPECT_LT(analyzer.nominal_values().at("rain_intensity"), 0.8) << "the nominal rain is train's, not monsoon's";
  explain::RootCauseOptions options;
  options.nominal_values["road_friction"] = 0.9;
  const explain::RootCauseAnalyzer rated(explain::ground_truth_scm(monsoon), explain::nominal_scm(monsoon),
                                         monsoon.spec(), options);
  EXPECT_EQ(rated.nominal_values().at("road_friction"), 0.9);
  options.nominal_values["no_such_variable"] = 1.0;
  EXPECT_THROW(explain::RootCauseAnalyzer(explain::ground_truth_scm(monsoon), explain::nominal_scm(monsoon),
                                          monsoon.spec(), options),
               std::invalid_argument);
}

}  // namespace
}  // namespace cpo::envs::driving
