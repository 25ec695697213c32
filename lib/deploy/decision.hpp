#pragma once
/// One decision of cpo-deploy, from a robot's readings to a proposed command and its causal
/// explanation, computed from the observation alone (docs/deploy.md "Explanations on the
/// robot"): the observation is built with the navigation env's feature code; the SCM's observed
/// variables are estimated from it (env.read_observation completed by scm::complete_assignment:
/// latent variables at their prior, as the causal screen does); the explainer's counterfactual
/// observations are the real observation edited for the changed variables
/// (envs/navigation/observation_edit), never a re-render from simulator state. Shared by the
/// runtime loop, --replay and the latency benchmark.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "core/json.hpp"
#include "core/run_dir.hpp"
#include "deploy/target.hpp"
#include "envs/navigation/navigation_env.hpp"
#include "eval/episodes.hpp"
#include "explain/explainer.hpp"
#include "rl/trained_policy.hpp"

namespace cpo::deploy {

/// The policy's observation (kObsSize features) from a target's readings with the goal at
/// (goal_x, goal_y) m in the odometry frame: scan_sectors of the latest turn, the goal's distance
/// and bearing from the odometry pose, the odometry twist and the gesture reading.
Eigen::VectorXd build_observation(const envs::navigation::LidarParams& lidar, const Readings& readings, double goal_x,
                                  double goal_y);

/// The explainer options of cpo-deploy: the navigation actions read as decisions (velocity:
/// reversing / holding still / driving forward; turn: turning right / straight / left) and the
/// event "stopping" (velocity command < 0.05) reported as a probability.
explain::ExplainerOptions deploy_explainer_options(const rl::EnvSpec& spec);

/// The explanation of one decision, as the trace records it.
struct DecisionExplanation {
  explain::Explanation full;
  Eigen::VectorXd estimated;  ///< the SCM assignment estimated from the observation
  std::uint64_t seed = 0;     ///< the explainer's random stream (noise draws), for replay
  std::string cause;          ///< the sentence up to its counterfactual ("driving forward ... driven by ...")
  std::string counterfactual; ///< "if goal_heading were 0 instead of 1.2, it would be ..." ("" when none)
};
/// The trace's JSON of an explanation: seed, beta per observed variable and action output, top
/// causes, the explained action, the cause and counterfactual sentences and the whole sentence.
json decision_explanation_to_json(const DecisionExplanation& explanation);

/// The policy's proposal for one observation.
struct Proposal {
  Eigen::VectorXd action;                        ///< the policy's deterministic action, in [-1, 1]^2
  double linear = 0.0, angular = 0.0;            ///< m/s, rad/s: the action times the model's limits
  std::optional<DecisionExplanation> explanation;
  double decision_seconds = 0.0;                 ///< wall time of the policy and the explanation
};

/// A navigation run loaded for deployment. InputError naming the run when it is not a navigation
/// run (or its checkpoint does not load).
class DecisionMaker {
 public:
  explicit DecisionMaker(const std::filesystem::path& run);
  DecisionMaker(const DecisionMaker&) = delete;
  DecisionMaker& operator=(const DecisionMaker&) = delete;
  ~DecisionMaker();

  const envs::navigation::NavigationEnv& env() const { return *env_; }
  const envs::navigation::RobotModel& robot() const { return env_->sim().robot(); }
  const rl::EnvSpec& spec() const { return env_->spec(); }
  const rl::TrainedPolicy& trained() const { return trained_; }

  /// The policy's action for `obs` and, with `explain`, its explanation drawn from stream `seed`.
  Proposal decide(const Eigen::VectorXd& obs, bool explain, std::uint64_t seed);
  /// The explanation alone (replay): the same as decide()'s for the same observation and seed.
  DecisionExplanation explain(const Eigen::VectorXd& obs, std::uint64_t seed);

 private:
  class ObservedView;
  rl::TrainedPolicy trained_;
  std::unique_ptr<envs::navigation::NavigationEnv> env_;
  std::unique_ptr<ObservedView> view_;
  std::unique_ptr<eval::PolicyAgent> agent_;
  explain::ExplainPolicy policy_view_;
  std::unique_ptr<explain::CausalExplainer> explainer_;
  scm::Scm scm_;
};

}  // namespace cpo::deploy
