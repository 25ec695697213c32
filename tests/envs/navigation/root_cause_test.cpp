/// Root-cause attribution of failed episodes (explain/root_cause.hpp) on the navigation tier: the
/// env reports how an episode failed; a robot driving blind at full speed into what is ahead has
/// its collision attributed to the obstacle's nearness and is told to slow down.
#include <gtest/gtest.h>

#include <cmath>
#include <optional>

#include "envs/navigation/navigation_env.hpp"
#include "explain/attribution.hpp"
#include "explain/root_cause.hpp"
#include "../failed_episode.hpp"

namespace cpo::envs::navigation {
namespace {

using testing::FailedEpisode;

/// Drives an episode with a constant command, recording every decision.
FailedEpisode drive(NavigationEnv& env, std::uint64_t seed, double velocity, double turn) {
  Eigen::VectorXd action(2);
  action << velocity, turn;
  return testing::record_episode(env, seed, [&](const NavigationEnv&) { return action; });
}

TEST(NavigationFailureModes, TheEnvNamesHowAnEpisodeFailed) {
  NavigationEnv env("train");
  const std::vector<rl::FailureMode>& modes = env.spec().failure_modes;
  ASSERT_EQ(modes.size(), 2u);
  EXPECT_EQ(modes[0].name, "collision");
  EXPECT_EQ(modes[0].scm_variable, "collision_risk");
  EXPECT_EQ(modes[1].name, "timeout");
  EXPECT_TRUE(modes[1].scm_variable.empty());
  int collisions = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) collisions += drive(env, seed, 1.0, 0.0).failure == 0 ? 1 : 0;
  EXPECT_GE(collisions, 5) << "straight ahead at full speed meets a wall or clutter in most episodes";
  EXPECT_EQ(drive(env, 3, 0.0, 0.0).failure, 1) << "standing still until the time limit is a timeout";
}

TEST(NavigationRootCause, ABlindCollisionIsAttributedToTheObstacleAheadAndSlowingDownIsTheStrategy) {
  NavigationEnv env("train");
  std::optional<FailedEpisode> collision;
  for (std::uint64_t seed = 1; seed <= 50 && !collision; ++seed) {
    FailedEpisode episode = drive(env, seed, 1.0, 0.0);
    if (episode.failure == 0) collision = std::move(episode);
  }
  ASSERT_TRUE(collision.has_value()) << "no collision in 50 full-speed episodes";
  const explain::RootCauseAnalyzer analyzer(explain::ground_truth_scm(env), explain::nominal_scm(env), env.spec());
  Rng rng(7);
  const int last = static_cast<int>(collision->decisions.size()) - 1;
  const explain::FailureAnalysis analysis = analyzer.analyze(collision->decisions, 0, last, rng);
  EXPECT_EQ(analysis.event, "collision");
  ASSERT_TRUE(analysis.attributed) << analysis.sentence;
  EXPECT_GE(analysis.probability, 0.5) << analysis.sentence;
  ASSERT_FALSE(analysis.causes.empty()) << analysis.sentence;
  double phi = 0.0;
  for (const explain::CauseEstimate& cause : analysis.causes) {
    EXPECT_GE(cause.necessity, 0.0);
    EXPECT_LE(cause.necessity, 1.0);
    phi += cause.phi;
    EXPECT_NE(cause.variable, "navigation_velocity") << "actions are the strategy's, not causes";
    EXPECT_NE(cause.variable, "turn_rate") << "actions are the strategy's, not causes";
    EXPECT_NE(cause.variable, "goal_progress") << "effects of the actions are not causes";
  }
  EXPECT_NEAR(phi, 1.0, 1e-9);
  EXPECT_EQ(analysis.causes.front().variable, "obstacle_clearance") << analysis.sentence;
  EXPECT_LT(analysis.causes.front().value, analysis.causes.front().nominal)
      << "the obstacle was nearer than the training condition's typical clearance";
  ASSERT_TRUE(analysis.strategy.has_value()) << analysis.sentence;
  EXPECT_EQ(analysis.strategy->action, "navigation_velocity") << analysis.sentence;
  EXPECT_EQ(analysis.strategy->taken, 1.0);
  EXPECT_LT(analysis.strategy->value, 1.0) << "a lower speed, not a higher one, avoids what is ahead";
  EXPECT_GT(analysis.strategy->beta, 0.0);
  EXPECT_LE(analysis.strategy->beta, 1.0);
  EXPECT_NEAR(analysis.strategy->beta, 1.0 - analysis.strategy->probability_after / analysis.probability, 1e-12);
  EXPECT_NE(analysis.sentence.find("attributed to obstacle_clearance"), std::string::npos) << analysis.sentence;
  // The same analysis from the same seed.
  Rng again(7);
  EXPECT_EQ(explain::failure_analysis_to_json(analyzer.analyze(collision->decisions, 0, last, again)),
            explain::failure_analysis_to_json(analysis));
}

TEST(NavigationRootCause, ATimeoutIsRecordedButNotAttributed) {
  NavigationEnv env("train");
  const FailedEpisode episode = drive(env, 3, 0.0, 0.0);
  ASSERT_EQ(episode.failure, 1);
  const explain::RootCauseAnalyzer analyzer(explain::ground_truth_scm(env), explain::nominal_scm(env), env.spec());
  Rng rng(1);
  const explain::FailureAnalysis analysis =
      analyzer.analyze(episode.decisions, episode.failure, static_cast<int>(episode.decisions.size()) - 1, rng);
  EXPECT_EQ(analysis.event, "timeout");
  EXPECT_FALSE(analysis.attributed);
  EXPECT_TRUE(analysis.causes.empty());
}

}  // namespace
}  // namespace cpo::envs::navigation
