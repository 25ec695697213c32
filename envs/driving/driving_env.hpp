#pragma once
/// The `driving` env (docs/driving.md): the Env adapter over DrivingSim. Observations are
/// rendered from SCM values (plus the step's stored noise draws and the world's geometry), so
/// observe(values) is the same function the simulator uses for its own observations.
#include <memory>
#include <optional>
#include <string>

#include "envs/driving/sim.hpp"
#include "rl/env.hpp"

namespace cpo::envs::driving {

/// Observation layout: LiDAR rays first (ray 0 straight ahead, counter-clockwise), then these.
enum ObsFeature : int {
  obs_ego_speed, obs_lane_offset, obs_heading_error, obs_ped_rel_x, obs_ped_rel_y, obs_ped_vx,
  obs_ped_vy, obs_ped_detected, obs_crosswalk_distance, obs_crosswalk_status, obs_visibility_reading,
  obs_rain_reading, kObsScalarCount
};

class DrivingEnv final : public rl::Env {
 public:
  /// An env in `condition` (InputError for an unknown name). `rain_intensity` (in [0, 1], env
  /// option `rain_intensity`) fixes every episode's rain instead of the condition's draw (the
  /// strength axis of reproduce.sh figure3); the rest of the condition is unchanged.
  explicit DrivingEnv(const std::string& condition = "train", WorldParams world = {},
                      std::optional<double> rain_intensity = std::nullopt);

  const rl::EnvSpec& spec() const override { return spec_; }
  Eigen::VectorXd reset(std::uint64_t seed) override;
  rl::Step step(const Eigen::VectorXd& action) override;
  void set_condition(const std::string& condition) override;
  const std::string& condition() const override { return condition_; }
  std::optional<nlohmann::json> ground_truth_scm() const override;
  Eigen::VectorXd scm_values() const override;
  Eigen::VectorXd observe(const Eigen::VectorXd& scm_values) const override;
  /// Readings taken at face value (speed, lane, heading, crosswalk, the track when detected,
  /// ped_present = ped_detected), rain from its reading, fog and visibility from the visibility
  /// reading, the front LiDAR clearance from the front rays. Undetected pedestrians are absent.
  std::map<std::string, double> read_observation(const Eigen::VectorXd& obs) const override;
  std::optional<Eigen::VectorXd> reference_action() const override;
  std::uint64_t state_hash() const override;
  std::unique_ptr<rl::Env> clone() const override;

  /// The physics core (tests and benchmarks read it).
  const DrivingSim& sim() const { return sim_; }
  DrivingSim& mutable_sim() { return sim_; }
  /// Index of a scalar feature in the observation vector.
  int obs_index(ObsFeature feature) const { return sim_.world().lidar_rays + feature; }

 private:
  Eigen::VectorXd render(const Values& values) const;
  /// The selected condition's parameters with the rain_intensity option applied.
  ConditionParams drawn_condition() const;

  rl::EnvSpec spec_;
  std::string condition_;  // selected (rl::Env::condition()); the sim took its parameters at reset
  std::optional<double> rain_intensity_;
  DrivingSim sim_;
  Values values_{};
  bool episode_over_ = true;
};

}  // namespace cpo::envs::driving
