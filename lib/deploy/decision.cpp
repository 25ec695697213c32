#include "deploy/decision.hpp"

#include <chrono>
#include <span>
#include <stdexcept>

#include "core/error.hpp"
#include "envs/navigation/features.hpp"
#include "envs/navigation/observation_edit.hpp"
#include "explain/attribution.hpp"
#include "scm/simulate.hpp"

namespace cpo::deploy {

namespace nav = envs::navigation;

Eigen::VectorXd build_observation(const nav::LidarParams& lidar, const Readings& readings, double goal_x, double goal_y) {
  const std::array<double, 2> goal = nav::goal_in_body_frame(readings.odometry, goal_x, goal_y);
  Eigen::VectorXd obs(nav::kObsSize);
  nav::observation_features(lidar, readings.scan, goal[0], goal[1], readings.odometry.linear,
                            readings.odometry.angular, readings.gesture,
                            std::span<double, nav::kObsSize>(obs.data(), nav::kObsSize));
  return obs;
}

explain::ExplainerOptions deploy_explainer_options(const rl::EnvSpec& spec) {
  explain::ExplainerOptions options = explain::default_explainer_options(spec);
  for (const rl::Feature& feature : spec.action) {
    if (feature.name == "velocity") {
      options.event = explain::ActionEvent{"velocity", 0.05, true, "stopping"};
      options.decisions.push_back({"velocity", 0.0, 0.05, "reversing", "holding still", "driving forward"});
    }
    // turn > 0 is counter-clockwise (left).
    if (feature.name == "turn") options.decisions.push_back({"turn", 0.0, 0.05, "turning right", "heading straight", "turning left"});
  }
  return options;
}

/// The explainer's env while explaining one real observation: observe() edits that observation
/// for the changed SCM values; everything else is the navigation env's fixed parameters.
class DecisionMaker::ObservedView final : public rl::Env {
 public:
  explicit ObservedView(const nav::NavigationEnv& env) : env_(env) {}

  void set_state(const Eigen::VectorXd& obs, const Eigen::VectorXd& estimated) {
    obs_ = obs;
    estimated_ = estimated;
    std::copy(estimated.data(), estimated.data() + nav::kVarCount, factual_.data());
  }

  const rl::EnvSpec& spec() const override { return env_.spec(); }
  Eigen::VectorXd reset(std::uint64_t) override { throw std::logic_error("deploy: the observed view does not step"); }
  rl::Step step(const Eigen::VectorXd&) override { throw std::logic_error("deploy: the observed view does not step"); }
  void set_condition(const std::string&) override { throw std::logic_error("deploy: the observed view has no condition"); }
  const std::string& condition() const override { return env_.condition(); }
  std::optional<nlohmann::json> ground_truth_scm() const override { return env_.ground_truth_scm(); }
  Eigen::VectorXd scm_values() const override { return estimated_; }
  Eigen::VectorXd observe(const Eigen::VectorXd& values) const override {
    if (values.size() != nav::kVarCount) throw std::invalid_argument("deploy: observe() takes the navigation SCM's values");
    nav::Values counterfactual;
    std::copy(values.data(), values.data() + nav::kVarCount, counterfactual.data());
    Eigen::VectorXd out(nav::kObsSize);
    nav::edit_observation(env_.sim().lidar(), std::span<const double, nav::kObsSize>(obs_.data(), nav::kObsSize),
                          factual_, counterfactual, std::span<double, nav::kObsSize>(out.data(), nav::kObsSize));
    return out;
  }
  std::map<std::string, double> read_observation(const Eigen::VectorXd& obs) const override {
    return env_.read_observation(obs);
  }
  std::uint64_t state_hash() const override { return 0; }
  std::unique_ptr<rl::Env> clone() const override { return std::make_unique<ObservedView>(*this); }

 private:
  const nav::NavigationEnv& env_;
  Eigen::VectorXd obs_, estimated_;
  nav::Values factual_;
};

namespace {

rl::TrainedPolicy load_navigation_run(const std::filesystem::path& run) {
  rl::TrainedPolicy trained = rl::load_trained_policy(RunDir{run});
  if (trained.config.env.name != "navigation")
    throw InputError((run / "config.json").string(), "/env/name",
                     "a run trained on the navigation env (cpo-deploy drives a TurtleBot3), got '" +
                         trained.config.env.name + "'");
  return trained;
}

}  // namespace

DecisionMaker::DecisionMaker(const std::filesystem::path& run) : trained_(load_navigation_run(run)) {
  std::unique_ptr<rl::Env> env = rl::make_experiment_env(trained_.config);
  env_.reset(dynamic_cast<nav::NavigationEnv*>(env.get()));
  if (!env_) throw std::logic_error("deploy: the navigation env is not a NavigationEnv");
  env.release();
  view_ = std::make_unique<ObservedView>(*env_);
  agent_ = std::make_unique<eval::PolicyAgent>(trained_, /*deterministic=*/true, 0);
  agent_->begin_episode();
  policy_view_ = agent_->explain_policy(env_->spec());
  scm_ = explain::ground_truth_scm(*env_);
  explainer_ = std::make_unique<explain::CausalExplainer>(scm_, env_->spec(), deploy_explainer_options(env_->spec()));
}

DecisionMaker::~DecisionMaker() = default;

DecisionExplanation DecisionMaker::explain(const Eigen::VectorXd& obs, std::uint64_t seed) {
  if (obs.size() != nav::kObsSize) throw std::invalid_argument("deploy: an observation has " + std::to_string(nav::kObsSize) + " features");
  DecisionExplanation result;
  result.seed = seed;
  result.estimated = scm::complete_assignment(scm_, env_->read_observation(obs));
  view_->set_state(obs, result.estimated);
  Rng rng(seed);
  result.full = explainer_->explain(*view_, result.estimated, policy_view_, rng);
  const std::string& sentence = result.full.sentence;
  const std::string marker = "; counterfactual: ";
  if (const std::size_t at = sentence.find(marker); at != std::string::npos) {
    result.cause = sentence.substr(0, at);
    result.counterfactual = sentence.substr(at + marker.size());
  } else {
    result.cause = sentence;
  }
  return result;
}

Proposal DecisionMaker::decide(const Eigen::VectorXd& obs, bool explain_it, std::uint64_t seed) {
  const auto start = std::chrono::steady_clock::now();
  Proposal proposal;
  // An explanation is of the decision act() then takes (PolicyAgent's contract: explain first).
  if (explain_it) proposal.explanation = explain(obs, seed);
  proposal.action = agent_->act(obs, *env_);
  proposal.linear = proposal.action(0) * robot().max_linear;
  proposal.angular = proposal.action(1) * robot().max_angular;
  proposal.decision_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return proposal;
}

json decision_explanation_to_json(const DecisionExplanation& explanation) {
  const explain::Explanation& full = explanation.full;
  json beta = json::object();
  for (std::size_t o = 0; o < full.effects.size(); ++o) {
    json row = json::object();
    for (std::size_t j = 0; j < full.outputs.size(); ++j)
      row[full.outputs[j]] = full.beta(static_cast<Eigen::Index>(o), static_cast<Eigen::Index>(j));
    beta[full.effects[o].variable] = row;
  }
  json causes = json::array();
  for (const auto& [variable, b] : full.top_causes) causes.push_back({{"variable", variable}, {"beta", b}});
  return {{"seed", explanation.seed},
          {"beta", beta},
          {"top_causes", causes},
          {"cause", explanation.cause},
          {"counterfactual", explanation.counterfactual},
          {"sentence", full.sentence},
          {"explained_action", full.outputs[static_cast<std::size_t>(full.explained_output)]}};
}

}  // namespace cpo::deploy
