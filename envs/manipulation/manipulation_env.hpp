#pragma once
/// The `manipulation` env (docs/manipulation.md): the Env adapter over ManipulationSim. The
/// features that measure SCM variables are rendered from SCM values (plus the step's stored
/// sensor state and noise draws), so observe(values) is the function the env's own observations
/// come from.
#include <memory>
#include <string>

#include "envs/manipulation/sim.hpp"
#include "rl/env.hpp"

namespace cpo::envs::manipulation {

/// Observation layout: these scalars first, then the hazard LiDAR bins, then the pillar bins.
enum ObsFeature : int {
  obs_tcp_x, obs_tcp_y, obs_tcp_z, obs_tcp_vx, obs_tcp_vy, obs_tcp_vz, obs_finger_gap, obs_grip_force,
  obs_last_grip, obs_object_x, obs_object_y, obs_object_z, obs_object_yaw, obs_goal_x, obs_goal_y, obs_marker,
  obs_grasp_contact, obs_table_contact, kObsScalarCount
};

/// The env's failure modes (EnvSpec::failure_modes, Step::failure).
enum FailureIndex : int {
  failure_slip, failure_hazard_entry, failure_obstacle_collision, failure_object_off_table, failure_timeout
};

class ManipulationEnv final : public rl::Env {
 public:
  /// An env in `condition` (InputError for an unknown name).
  explicit ManipulationEnv(const std::string& condition = "train", WorldParams world = {},
                           double actuator_noise_sd = kDefaultActuatorNoise);

  const rl::EnvSpec& spec() const override { return spec_; }
  Eigen::VectorXd reset(std::uint64_t seed) override;
  rl::Step step(const Eigen::VectorXd& action) override;
  void set_condition(const std::string& condition) override;
  const std::string& condition() const override { return condition_; }
  std::optional<nlohmann::json> ground_truth_scm() const override;
  Eigen::VectorXd scm_values() const override;
  Eigen::VectorXd observe(const Eigen::VectorXd& scm_values) const override;
  /// The marker, the grasp contact (object_held), the TCP's vz, the nearest pillar and hazard
  /// from the LiDAR's strongest bins, and the grip force limit from the force reading divided by
  /// the last grip command (when the fingers squeeze the object).
  std::map<std::string, double> read_observation(const Eigen::VectorXd& obs) const override;
  std::optional<Eigen::VectorXd> reference_action() const override;
  std::uint64_t state_hash() const override;
  std::unique_ptr<rl::Env> clone() const override;

  const ManipulationSim& sim() const { return sim_; }
  ManipulationSim& mutable_sim() { return sim_; }
  /// Index of the first hazard and pillar LiDAR bin.
  int hazard_lidar_index() const { return kObsScalarCount; }
  int pillar_lidar_index() const { return kObsScalarCount + sim_.world().lidar_bins; }
  /// Refreshes the cached SCM values after a test changed the sim's state.
  void refresh() { values_ = sim_.scm_values(); }

 private:
  Eigen::VectorXd render(const Values& values) const;

  rl::EnvSpec spec_;
  std::string condition_;
  double actuator_noise_sd_;
  ManipulationSim sim_;
  Values values_{};
  bool episode_over_ = true;
};

}  // namespace cpo::envs::manipulation
