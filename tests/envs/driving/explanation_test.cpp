/// Explanations of driving decisions name the decision taken on both action dimensions.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "envs/driving/driving_env.hpp"
#include "explain/attribution.hpp"
#include "explain/explainer.hpp"

namespace cpo::envs::driving {
namespace {

std::vector<std::string> decisions_of(double steer_command, double accel_command) {
  DrivingEnv env;
  env.reset(2);
  explain::CausalExplainer explainer(explain::ground_truth_scm(env), env.spec(),
                                     explain::default_explainer_options(env.spec()));
  const explain::ExplainPolicy fixed = explain::observation_policy(
      [=](const Eigen::VectorXd&) {
        Eigen::VectorXd action(2);
        action << steer_command, accel_command;
        return action;
      },
      {"steer", "accel"});
  Rng rng(1);
  const explain::Explanation e = explainer.explain(env, env.scm_values(), fixed, rng);
  EXPECT_NE(e.sentence.find(e.decisions[0] + " (steer "), std::string::npos) << e.sentence;
  return e.decisions;
}

TEST(DrivingExplanation, NamesTheDecisionTakenOnEachDimension) {
  EXPECT_EQ(decisions_of(0.3, 0.14), (std::vector<std::string>{"steering left", "accelerating"}));
  EXPECT_EQ(decisions_of(-0.3, -0.6), (std::vector<std::string>{"steering right", "braking"}));
  EXPECT_EQ(decisions_of(0.01, 0.02), (std::vector<std::string>{"steering straight", "holding speed"}));
}

TEST(DrivingExplanation, TheReferenceControllersBrakingIsExplainedWithACounterfactualThatChangesIt) {
  DrivingEnv env;
  const scm::Scm scm = explain::ground_truth_scm(env);
  explain::CausalExplainer explainer(scm, env.spec(), explain::default_explainer_options(env.spec()));
  const explain::ExplainPolicy reference = explain::scm_controller_policy(scm, env.spec());
  Rng rng(1);
  int explained = 0, flipped = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    env.reset(seed);
    for (int t = 0; t < env.spec().max_episode_steps; ++t) {
      const Eigen::VectorXd action = *env.reference_action();
      if (action(1) < -0.2) {
        const explain::Explanation e = explainer.explain(env, env.scm_values(), reference, rng);
        ++explained;
        EXPECT_EQ(e.decisions[1], "braking");
        if (e.counterfactual.changes_decision) {
          ++flipped;
          EXPECT_NE(e.counterfactual.decision, "braking");
          EXPECT_NE(e.sentence.find(", it would be " + e.counterfactual.decision), std::string::npos) << e.sentence;
        } else {
          EXPECT_NE(e.sentence.find("no single cause changes it"), std::string::npos) << e.sentence;
        }
      }
      const rl::Step step = env.step(action);
      if (step.terminated || step.truncated) break;
    }
  }
  ASSERT_GT(explained, 10);
  EXPECT_GT(flipped, explained / 2) << "most braking decisions have a cause whose change lifts them";
}

}  // namespace
}  // namespace cpo::envs::driving
