#pragma once
/// The `navigation` env (docs/navigation.md): the Env adapter over NavigationSim. Observations
/// are rendered from SCM values (plus the step's stored noise draws and the latest LiDAR turn)
/// through the feature code a robot runs (features.hpp), so observe(values) is the function
/// the simulator uses for its own observations.
#include <memory>
#include <optional>
#include <string>

#include "envs/navigation/features.hpp"
#include "envs/navigation/sim.hpp"
#include "rl/env.hpp"

namespace cpo::envs::navigation {

class NavigationEnv final : public rl::Env {
 public:
  /// An env in `condition` (InputError for an unknown name) with `robot`.
  /// `sector_dropout` (in [0, 1], env option `sector_dropout`) replaces the probability that a
  /// 15-degree sector of a scan is missing under a LiDAR fault (condition sensor_dropout; 0.25
  /// otherwise): the strength axis of reproduce.sh figure3.
  explicit NavigationEnv(const std::string& condition = "train", RobotModel robot = burger(), WorldParams world = {},
                         std::optional<double> sector_dropout = std::nullopt);

  const rl::EnvSpec& spec() const override { return spec_; }
  Eigen::VectorXd reset(std::uint64_t seed) override;
  rl::Step step(const Eigen::VectorXd& action) override;
  void set_condition(const std::string& condition) override;
  const std::string& condition() const override { return condition_; }
  std::optional<nlohmann::json> ground_truth_scm() const override;
  Eigen::VectorXd scm_values() const override;
  Eigen::VectorXd observe(const Eigen::VectorXd& scm_values) const override;
  /// Readings at face value (odometry twist, goal, the detection and its position, the
  /// reading and its confidence; person_present = person_detected), obstacle_clearance as the
  /// nearest of the five front sectors, the lighting by inverting the confidence.
  std::map<std::string, double> read_observation(const Eigen::VectorXd& obs) const override;
  std::optional<Eigen::VectorXd> reference_action() const override;
  std::uint64_t state_hash() const override;
  std::unique_ptr<rl::Env> clone() const override;

  const NavigationSim& sim() const { return sim_; }
  NavigationSim& mutable_sim() { return sim_; }
  /// Re-reads the SCM values and the odometry errors after the sim was changed directly (tests).
  void refresh();

 private:
  Eigen::VectorXd render(const Values& values) const;
  /// The selected condition's parameters with the sector_dropout option applied.
  ConditionParams drawn_condition() const;

  rl::EnvSpec spec_;
  std::string condition_;
  std::optional<double> sector_dropout_;
  NavigationSim sim_;
  Values values_{};
  /// The odometry's readings less the true values they measure, at the current step.
  double linear_error_ = 0.0, angular_error_ = 0.0, goal_distance_error_ = 0.0, goal_heading_error_ = 0.0;
  bool episode_over_ = true;
};

}  // namespace cpo::envs::navigation
