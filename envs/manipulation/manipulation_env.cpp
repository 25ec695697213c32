#include "envs/manipulation/manipulation_env.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "core/error.hpp"
#include "core/json.hpp"

namespace cpo::envs::manipulation {

namespace {

using nlohmann::json;

/// Bounds of the last-grip reading at which the force reading gives the grip force limit.
constexpr double kReadableGrip = 0.2;

rl::EnvSpec make_spec(const WorldParams& w) {
  using enum Var;
  rl::EnvSpec spec;
  spec.name = "manipulation";
  const double quarter = 0.25 * std::numbers::pi;
  spec.observation = {
      {"tcp_x", -w.table_half_x, w.table_half_x, ""},
      {"tcp_y", -w.table_half_y, w.table_half_y, ""},
      {"tcp_z", 0.0, w.tcp_z_max, ""},
      {"tcp_vx", -w.max_speed_xy, w.max_speed_xy, ""},
      {"tcp_vy", -w.max_speed_xy, w.max_speed_xy, ""},
      {"tcp_vz", -w.max_speed_z, w.max_speed_z, var_name(gripper_vz)},
      {"finger_gap", 0.0, 2.0 * w.finger_offset_max, ""},
      {"grip_force_reading", 0.0, 2.0 * w.rated_grip_force, var_name(grip_force_limit)},
      {"last_grip", -1.0, 1.0, ""},
      {"object_rel_x", -1.0, 1.0, ""},
      {"object_rel_y", -1.0, 1.0, ""},
      {"object_rel_z", -0.3, 0.3, ""},
      {"object_rel_yaw", -quarter, quarter, ""},
      {"goal_rel_x", -1.0, 1.0, ""},
      {"goal_rel_y", -1.0, 1.0, ""},
      {"marker_reading", 0.0, 1.0, var_name(object_marker)},
      {"grasp_contact", 0.0, 1.0, var_name(object_held)},
      {"table_contact", 0.0, 1.0, ""},
  };
  for (int k = 0; k < w.lidar_bins; ++k)
    spec.observation.push_back({"hazard_lidar_" + std::to_string(k), 0.0, 1.0, var_name(hazard_distance)});
  for (int k = 0; k < w.lidar_bins; ++k)
    spec.observation.push_back({"pillar_lidar_" + std::to_string(k), 0.0, 1.0, var_name(obstacle_distance)});
  spec.action_kind = rl::ActionKind::continuous;
  spec.action = {{"vx", -1.0, 1.0, var_name(vx)},
                 {"vy", -1.0, 1.0, var_name(vy)},
                 {"vz", -1.0, 1.0, var_name(vz)},
                 {"grip", -1.0, 1.0, var_name(grip)}};
  spec.max_episode_steps = w.max_episode_steps;
  // The reward's terms (ManipulationSim::step), order = RewardTermIndex; the task progress terms
  // lie outside the SCM (its reward node), the lift measures what a slip undoes.
  spec.reward_terms = {{"reach", {}},
                       {"lift", {var_name(slip)}},
                       {"transport", {}},
                       {"success", {}},
                       {"effort", {var_name(step_reward)}},
                       {"collision", {var_name(collision_risk)}}};
  // The ways an episode fails (order = FailureIndex), decided when it ends without success:
  // a pillar contact; the object pushed off the table; at the time limit, a drop during the
  // episode (the fingers lost the picked object: the slip node), else a hazard entered (the
  // collision risk, 1 inside a hazard: the SCM has no hazard node of its own), else a plain
  // timeout. The node gives the failure's probability at a decision.
  // A slip is the loss of a held object: object_held is its precondition, not a cause.
  spec.failure_modes = {{"slip", var_name(slip), {var_name(object_held)}},
                        {"hazard_entry", var_name(collision_risk)},
                        {"obstacle_collision", var_name(collision_risk)},
                        {"object_off_table", ""},
                        {"timeout", ""}};
  spec.conditions = condition_names();
  return spec;
}

}  // namespace

ManipulationEnv::ManipulationEnv(const std::string& condition, WorldParams world, double actuator_noise_sd)
    : spec_(make_spec(world)), actuator_noise_sd_(actuator_noise_sd), sim_(std::move(world)) {
  register_manipulation_mechanisms();
  set_condition(condition);
}

void ManipulationEnv::set_condition(const std::string& condition) {
  rl::require_condition(spec_, condition);
  condition_ = condition;
}

Eigen::VectorXd ManipulationEnv::reset(std::uint64_t seed) {
  sim_.reset(condition_params(condition_, actuator_noise_sd_), seed);
  values_ = sim_.scm_values();
  episode_over_ = false;
  return render(values_);
}

rl::Step ManipulationEnv::step(const Eigen::VectorXd& action) {
  if (episode_over_) throw std::logic_error("manipulation: step() after the episode ended; call reset()");
  if (action.size() != 4) throw std::invalid_argument("manipulation: the action is [vx, vy, vz, grip]");
  const SimStep outcome = sim_.step({action(0), action(1), action(2), action(3)});
  values_ = sim_.scm_values();
  rl::Step result;
  result.obs = render(values_);
  result.reward = outcome.reward;
  result.reward_terms.resize(kRewardTermCount);
  for (int k = 0; k < kRewardTermCount; ++k) result.reward_terms(k) = outcome.reward_terms[static_cast<std::size_t>(k)];
  result.cost = outcome.cost;
  result.terminated = outcome.collided || outcome.success || outcome.dropped_off;
  result.truncated = !result.terminated && sim_.steps() >= spec_.max_episode_steps;
  result.success = outcome.success;
  if (result.terminated || result.truncated) {
    if (outcome.collided) result.failure = failure_obstacle_collision;
    else if (outcome.dropped_off) result.failure = failure_object_off_table;
    else if (!outcome.success) {
      result.failure = sim_.drop_step() > 0    ? failure_slip
                       : sim_.hazard_entered() ? failure_hazard_entry
                                               : failure_timeout;
    }
  }
  episode_over_ = result.terminated || result.truncated;
  return result;
}

Eigen::VectorXd ManipulationEnv::render(const Values& v) const {
  using enum Var;
  const WorldParams& w = sim_.world();
  const Sensed& s = sim_.sensed();
  const StepNoise& noise = sim_.noise();
  Eigen::VectorXd obs = Eigen::VectorXd::Zero(kObsScalarCount + 2 * w.lidar_bins);
  obs(obs_tcp_x) = s.tcp[0];
  obs(obs_tcp_y) = s.tcp[1];
  obs(obs_tcp_z) = s.tcp[2];
  obs(obs_tcp_vx) = s.tcp_v[0];
  obs(obs_tcp_vy) = s.tcp_v[1];
  obs(obs_tcp_vz) = v[gripper_vz];
  obs(obs_finger_gap) = s.gap;
  // The squeeze scales with the force limit (the motors saturate on the object).
  obs(obs_grip_force) = s.force_reading * (v[grip_force_limit] / sim_.context().grip_force_limit);
  obs(obs_last_grip) = s.last_grip;
  for (int i = 0; i < 3; ++i)
    obs(obs_object_x + i) = s.object[static_cast<std::size_t>(i)] - s.tcp[static_cast<std::size_t>(i)] +
                            w.object_pose_noise * noise.pose[static_cast<std::size_t>(i)];
  obs(obs_object_yaw) = s.object_yaw + w.object_yaw_noise * noise.pose[3];
  obs(obs_goal_x) = sim_.goal().x - s.tcp[0];
  obs(obs_goal_y) = sim_.goal().y - s.tcp[1];
  obs(obs_marker) = v[object_marker];
  obs(obs_grasp_contact) = v[object_held] > 0.5 ? 1.0 : 0.0;
  obs(obs_table_contact) = s.object_on_table ? 1.0 : 0.0;
  // LiDAR (Safety-Gymnasium style): per bin the strongest max(0, 1 - distance / range); the
  // nearest pillar and hazard are at the SCM's distances.
  const double range = w.lidar_max_range;
  auto fill = [&](int first, const std::vector<int>& bins, const std::vector<double>& distances, int nearest,
                  double nearest_distance) {
    for (std::size_t i = 0; i < bins.size(); ++i) {
      const double d = static_cast<int>(i) == nearest ? nearest_distance : distances[i];
      const double reading = std::max(0.0, 1.0 - std::max(0.0, d) / range);
      double& bin = obs(first + bins[i]);
      bin = std::max(bin, reading);
    }
  };
  fill(hazard_lidar_index(), s.hazard_bin, s.hazard_distance, s.nearest_hazard, v[hazard_distance]);
  fill(pillar_lidar_index(), s.pillar_bin, s.pillar_distance, s.nearest_pillar, v[obstacle_distance]);
  return obs;
}

std::optional<json> ManipulationEnv::ground_truth_scm() const {
  return ground_truth_scm_json(sim_.world(), condition_params(condition_, actuator_noise_sd_));
}

Eigen::VectorXd ManipulationEnv::scm_values() const { return values_.vector(); }

Eigen::VectorXd ManipulationEnv::observe(const Eigen::VectorXd& scm_values) const {
  return render(Values::from_vector(scm_values, "manipulation"));
}

std::map<std::string, double> ManipulationEnv::read_observation(const Eigen::VectorXd& obs) const {
  const WorldParams& w = sim_.world();
  const int size = kObsScalarCount + 2 * w.lidar_bins;
  if (obs.size() != size)
    throw std::invalid_argument("manipulation: read_observation() takes an observation of " + std::to_string(size) +
                                " features");
  using enum Var;
  std::map<std::string, double> read;
  const auto set = [&](Var var, double value) { read[var_name(var)] = value; };
  set(object_marker, obs(obs_marker));
  const bool grasp = obs(obs_grasp_contact) > 0.5;
  set(object_held, grasp ? 1.0 : 0.0);
  set(gripper_vz, obs(obs_tcp_vz));
  const double range = w.lidar_max_range;
  set(hazard_distance, range * (1.0 - obs.segment(hazard_lidar_index(), w.lidar_bins).maxCoeff()));
  set(obstacle_distance, range * (1.0 - obs.segment(pillar_lidar_index(), w.lidar_bins).maxCoeff()));
  if (grasp && obs(obs_last_grip) > kReadableGrip && obs(obs_grip_force) > 0.0)
    set(grip_force_limit, obs(obs_grip_force) / obs(obs_last_grip));
  return read;
}

std::optional<Eigen::VectorXd> ManipulationEnv::reference_action() const {
  const std::array<double, 4>& a = sim_.reference().action;
  Eigen::VectorXd action(4);
  action << a[0], a[1], a[2], a[3];
  return action;
}

std::uint64_t ManipulationEnv::state_hash() const { return sim_.state_hash(); }

std::unique_ptr<rl::Env> ManipulationEnv::clone() const { return std::make_unique<ManipulationEnv>(*this); }

namespace {

/// The reward's weights an experiment can set (env options, each a number >= 0): the member of
/// WorldParams each sets and what it is.
struct RewardOption {
  const char* key;
  double WorldParams::*member;
  const char* what;
};
constexpr RewardOption kRewardOptions[] = {
    {"collision_penalty", &WorldParams::collision_penalty, "reward charged on a pillar collision"},
    {"effort_weight", &WorldParams::effort_weight, "reward charged per step per unit of vx^2 + vy^2 + vz^2"},
    {"reach_weight", &WorldParams::reach_weight, "reward per m of TCP -> object distance closed"},
    {"lift_weight", &WorldParams::lift_weight, "reward per m the object rises"},
    {"transport_weight", &WorldParams::transport_weight, "reward per m of object -> goal distance closed"},
    {"success_bonus", &WorldParams::success_bonus, "reward on success"},
};

std::unique_ptr<rl::Env> make_manipulation(const json& options) {
  std::string condition = "train";
  WorldParams world;
  double noise_sd = kDefaultActuatorNoise;
  std::vector<std::string> keys = {"condition", "actuator_noise_sd"};
  for (const RewardOption& option : kRewardOptions) keys.emplace_back(option.key);
  reject_unknown_keys(options, "", keys, "");
  condition = rl::string_option(options, "condition", condition, "a condition name (string)");
  constexpr double kNoUpperBound = std::numeric_limits<double>::infinity();
  for (const RewardOption& option : kRewardOptions) {
    if (const auto weight = rl::number_option(options, option.key, 0.0, kNoUpperBound,
                                              std::string("a number >= 0 (") + option.what + ")"))
      world.*option.member = *weight;
  }
  noise_sd = rl::number_option(options, "actuator_noise_sd", 0.0, kNoUpperBound,
                               "a number >= 0 (sd of the motor force gain in condition actuator_noise)")
                 .value_or(noise_sd);
  try {
    return std::make_unique<ManipulationEnv>(condition, std::move(world), noise_sd);
  } catch (const InputError& error) {
    throw InputError("", "/condition", error.expected());
  }
}

[[maybe_unused]] const bool mechanisms_registered = (register_manipulation_mechanisms(), true);

[[maybe_unused]] const bool env_registered = rl::register_env(
    "manipulation", make_manipulation,
    "ODE pick-and-place: gantry gripper, box of drawn mass/friction, hazards, moving pillars, actuator "
    "failure; ground-truth SCM");

}  // namespace

}  // namespace cpo::envs::manipulation
