/// Root-cause attribution of failed episodes (explain/root_cause.hpp) on the manipulation tier:
/// the env names how an episode failed, and the tier's checks (issue 16): in actuator_failure the
/// top cause of a slip is the grip force limit, in heavy the object's mass, in train never the
/// marker. The policies are the reference controller with one belief wrong (deterministic and
/// fast): it plans with the rated grip force limit in actuator_failure, with the training mean
/// mass in heavy, and squeezes with half its grip in train.
#include <gtest/gtest.h>

#include <iostream>
#include <map>
#include <optional>

#include "envs/manipulation/manipulation_env.hpp"
#include "explain/attribution.hpp"
#include "explain/root_cause.hpp"

namespace cpo::envs::manipulation {
namespace {

struct Belief {
  std::optional<double> grip_force_limit, mass;  ///< what the policy believes instead of the truth
  double grip_scale = 1.0;                       ///< multiplies its grip command while holding
};

/// The reference command from the sim's true state, with the beliefs of `belief`.
Eigen::VectorXd believing_reference(const ManipulationEnv& env, const Belief& belief) {
  const ManipulationSim& sim = env.sim();
  const Sensed& s = sim.sensed();
  SceneView view;
  view.tcp = s.tcp;
  view.tcp_v = s.tcp_v;
  view.gap = s.gap;
  view.grasp = s.grasp;
  view.grasp_steps = sim.grasp_steps();
  view.object_on_table = s.object_on_table;
  view.object = s.object;
  view.goal = sim.goal();
  view.time = sim.time();
  view.mass = belief.mass.value_or(sim.context().mass);
  view.friction = sim.context().friction;
  view.grip_force_limit = belief.grip_force_limit.value_or(sim.context().grip_force_limit);
  view.hazards = &sim.hazards();
  view.pillars = &sim.pillars();
  const ReferenceCommand command = reference_command(sim.world(), ReferenceModel{}, view);
  Eigen::VectorXd action(4);
  action << command.action[0], command.action[1], command.action[2],
      s.grasp && command.action[3] > 0.0 ? belief.grip_scale * command.action[3] : command.action[3];
  return action;
}

struct Episode {
  std::vector<explain::RecordedDecision> decisions;
  int failure = -1;
  int drop_decision = -1;  ///< the decision whose step lost the picked object (the first drop)
};

Episode run(ManipulationEnv& env, std::uint64_t seed, const Belief& belief) {
  Episode episode;
  env.reset(seed);
  for (;;) {
    const Eigen::VectorXd action = believing_reference(env, belief);
    episode.decisions.push_back({env.scm_values(), action});
    const rl::Step step = env.step(action);
    if (episode.drop_decision < 0 && env.sim().drop_step() > 0)
      episode.drop_decision = static_cast<int>(episode.decisions.size()) - 1;
    if (step.terminated || step.truncated) {
      episode.failure = step.failure;
      EXPECT_EQ(step.failure < 0, step.success) << "an episode fails exactly when it does not succeed";
      return episode;
    }
    EXPECT_EQ(step.failure, -1) << "only the last step carries the failure";
  }
}

/// The top causes of the slips (analyzed at the decision whose step lost the object) over
/// `episodes` episodes of `condition` with `belief`: top cause -> count, and the slips analyzed.
std::pair<std::map<std::string, int>, int> slip_top_causes(const std::string& condition, const Belief& belief,
                                                           int episodes) {
  ManipulationEnv env(condition);
  const explain::RootCauseAnalyzer analyzer(explain::ground_truth_scm(env), explain::nominal_scm(env), env.spec());
  std::map<std::string, int> top;
  int slips = 0;
  Rng rng(3);
  for (int i = 0; i < episodes; ++i) {
    Episode episode = run(env, 100 + static_cast<std::uint64_t>(i), belief);
    if (episode.drop_decision < 0) continue;
    ++slips;
    std::vector<explain::RecordedDecision> upto(episode.decisions.begin(),
                                                episode.decisions.begin() + episode.drop_decision + 1);
    const explain::FailureAnalysis analysis = analyzer.analyze(upto, failure_slip, episode.drop_decision, rng);
    EXPECT_EQ(analysis.event, "slip");
    if (!analysis.attributed) {
      ++top["(not attributed)"];
      continue;
    }
    // The first cause of the ranking (the slip node is a 0/1 event: several causes can each be
    // necessary, PN = 1, and tie in Φ; the ranking puts the most abnormal of them first), and,
    // as "tied:NAME", every cause with the largest Φ.
    ++top[analysis.causes.front().variable];
    for (const explain::CauseEstimate& cause : analysis.causes)
      if (cause.phi >= analysis.causes.front().phi - 1e-12) ++top["tied:" + cause.variable];
    ++top["(attributed)"];
    EXPECT_EQ(top.count("tied:object_held"), 0u) << "the slip's precondition is not ranked as its cause";
  }
  std::cout << condition << ": " << slips << " slips of " << episodes << " episodes; top causes:";
  for (const auto& [name, count] : top) std::cout << " " << name << " " << count;
  std::cout << "\n";
  return {top, slips};
}

TEST(ManipulationFailureModes, TheEnvNamesHowAnEpisodeFailed) {
  ManipulationEnv env("train");
  const std::vector<rl::FailureMode>& modes = env.spec().failure_modes;
  ASSERT_EQ(modes.size(), 5u);
  EXPECT_EQ(modes[failure_slip].name, "slip");
  EXPECT_EQ(modes[failure_slip].scm_variable, "slip");
  EXPECT_EQ(modes[failure_hazard_entry].scm_variable, "collision_risk");
  EXPECT_EQ(modes[failure_obstacle_collision].scm_variable, "collision_risk");
  EXPECT_TRUE(modes[failure_object_off_table].scm_variable.empty());
  EXPECT_TRUE(modes[failure_timeout].scm_variable.empty());
  // Holding still is a timeout; the reference mostly succeeds (no failure).
  env.reset(3);
  rl::Step step;
  for (int i = 0; i < 600 && !(step.terminated || step.truncated); ++i) step = env.step(Eigen::Vector4d(0, 0, 0, -1));
  EXPECT_TRUE(step.truncated);
  EXPECT_EQ(step.failure, failure_timeout);
  int successes = 0;
  for (std::uint64_t seed = 0; seed < 5; ++seed) successes += run(env, seed, {}).failure < 0;
  EXPECT_GE(successes, 4);
  // A policy that plans with the rated grip force limit under the hydraulic failure drops
  // objects; an episode with a drop that then fails at the time limit is a slip.
  ManipulationEnv failure("actuator_failure");
  int drops = 0;
  for (std::uint64_t seed = 100; seed < 110; ++seed) {
    const Episode episode = run(failure, seed, {.grip_force_limit = 20.0, .mass = {}, .grip_scale = 1.0});
    if (episode.drop_decision < 0) continue;
    ++drops;
    EXPECT_NE(episode.failure, failure_timeout) << "a drop is not a plain timeout";
    if (episode.failure >= 0 && episode.failure != failure_obstacle_collision &&
        episode.failure != failure_object_off_table) {
      EXPECT_EQ(episode.failure, failure_slip);
    }
  }
  EXPECT_GT(drops, 2);
}

int count(const std::map<std::string, int>& top, const std::string& name) {
  return top.count(name) ? top.at(name) : 0;
}

// Measured (60 episodes each): actuator_failure 20 slips, 19 attributed, grip_force_limit first
// in all 19 (tied in Φ with object_mass in 9 and object_friction in 5: the rated limit, constant
// in training, is the abnormal one); heavy 25 slips, 22 attributed, object_mass first in all 22;
// train (half grip) 5 slips, 1 attributed (gripper_vz): the agent's own grip is the cause, and
// actions are not candidates. The unattributed slips are those the slip node never predicted
// (p < 0.5 at every decision before the drop).
TEST(ManipulationRootCause, ActuatorFailureSlipsAreAttributedToTheGripForceLimit) {
  const auto [top, slips] =
      slip_top_causes("actuator_failure", {.grip_force_limit = 20.0, .mass = {}, .grip_scale = 1.0}, 60);
  ASSERT_GE(slips, 10);
  const int attributed = count(top, "(attributed)");
  EXPECT_GE(attributed, 0.8 * slips);
  EXPECT_GE(count(top, "grip_force_limit"), 0.9 * attributed)
      << "the grip force limit is among the top causes of >= 90% of the attributed slips";
}

TEST(ManipulationRootCause, HeavyObjectSlipsAreAttributedToTheMass) {
  const auto [top, slips] = slip_top_causes("heavy", {.grip_force_limit = {}, .mass = 0.7, .grip_scale = 1.0}, 60);
  ASSERT_GE(slips, 10);
  const int attributed = count(top, "(attributed)");
  EXPECT_GE(attributed, 0.6 * slips);
  EXPECT_GE(count(top, "object_mass"), 0.9 * attributed)
      << "the object's mass is among the top causes of >= 90% of the attributed slips";
  EXPECT_EQ(count(top, "grip_force_limit"), 0) << "heavy keeps the rated limit";
}

TEST(ManipulationRootCause, TrainSlipsAreNeverAttributedToTheMarker) {
  const auto [top, slips] = slip_top_causes("train", {.grip_force_limit = {}, .mass = {}, .grip_scale = 0.5}, 60);
  ASSERT_GE(slips, 5);
  EXPECT_EQ(top.count("object_marker"), 0u) << "the marker causes nothing";
  EXPECT_EQ(top.count("supplier"), 0u) << "the supplier acts through the mass only";
}

}  // namespace
}  // namespace cpo::envs::manipulation
