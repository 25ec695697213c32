#include "envs/driving/driving_env.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "core/error.hpp"
#include "core/json.hpp"

namespace cpo::envs::driving {

namespace {

using nlohmann::json;

/// m and rad: a pose implied by SCM values this close to the ego's reuses the world's rays.
constexpr double kSamePoseTolerance = 1e-9;

rl::EnvSpec make_spec(const WorldParams& w) {
  using enum Var;
  rl::EnvSpec spec;
  spec.name = "driving";
  const double range = w.lidar_max_range;
  for (int k = 0; k < w.lidar_rays; ++k)
    spec.observation.push_back({"lidar_" + std::to_string(k), 0.0, range, var_name(lidar_clearance)});
  spec.observation.push_back({"ego_speed", 0.0, w.max_speed, var_name(ego_speed)});
  spec.observation.push_back({"lane_offset", -w.curb_y, w.curb_y, var_name(lane_offset)});
  spec.observation.push_back({"heading_error", -std::numbers::pi, std::numbers::pi, var_name(heading_error)});
  spec.observation.push_back({"ped_rel_x", -range, range, var_name(ped_rel_x)});
  spec.observation.push_back({"ped_rel_y", -range, range, var_name(ped_rel_y)});
  const double ped_v = w.ped_velocity_reading_max;
  spec.observation.push_back({"ped_vx", -ped_v, ped_v, var_name(ped_vx)});
  spec.observation.push_back({"ped_vy", -ped_v, ped_v, var_name(ped_vy)});
  spec.observation.push_back({"ped_detected", 0.0, 1.0, var_name(ped_detected)});
  spec.observation.push_back({"crosswalk_distance", 0.0, w.crosswalk_distance_max, var_name(crosswalk_distance)});
  spec.observation.push_back({"crosswalk_status", 0.0, 1.0, var_name(crosswalk_status)});
  spec.observation.push_back({"visibility_reading", 0.0, range, var_name(fog_density)});
  spec.observation.push_back({"rain_reading", w.rain_reading_lo, w.rain_reading_hi, var_name(rain_intensity)});
  spec.action_kind = rl::ActionKind::continuous;
  spec.action = {{"steer", -1.0, 1.0, var_name(steer)}, {"accel", -1.0, 1.0, var_name(accel)}};
  spec.max_episode_steps = w.max_episode_steps;
  // The reward's terms (DrivingSim::step) and the SCM nodes that measure them (the parents of
  // the reward node horizon_reward, docs/dac.md); order = RewardTermIndex.
  spec.reward_terms = {{"progress", {var_name(horizon_progress)}},
                       {"accel_effort", {var_name(accel_effort)}},
                       {"steer_effort", {var_name(steer_effort)}},
                       {"lane_error", {var_name(lane_error_sq)}},
                       {"collision", {var_name(collision_risk)}}};
  // The ways an episode fails (order = DrivingEnv's failure index): the SCM's collision risk
  // models the tracked pedestrian only, so curb, parked-car and time-limit failures have no node.
  spec.failure_modes = {{"pedestrian_collision", var_name(collision_risk)},
                        {"curb_collision", ""},
                        {"obstacle_collision", ""},
                        {"timeout", ""}};
  for (const ConditionParams& c : conditions()) spec.conditions.push_back(c.name);
  return spec;
}

}  // namespace

DrivingEnv::DrivingEnv(const std::string& condition, WorldParams world, std::optional<double> rain_intensity)
    : spec_(make_spec(world)), rain_intensity_(rain_intensity), sim_(std::move(world)) {
  register_driving_mechanisms();
  set_condition(condition);
}

void DrivingEnv::set_condition(const std::string& condition) {
  rl::require_condition(spec_, condition);
  condition_ = condition;
}

ConditionParams DrivingEnv::drawn_condition() const {
  ConditionParams params = condition_params(condition_);
  if (rain_intensity_) params.rain_lo = params.rain_hi = *rain_intensity_;
  return params;
}

Eigen::VectorXd DrivingEnv::reset(std::uint64_t seed) {
  sim_.reset(drawn_condition(), seed);
  values_ = sim_.scm_values();
  episode_over_ = false;
  return render(values_);
}

rl::Step DrivingEnv::step(const Eigen::VectorXd& action) {
  if (episode_over_) throw std::logic_error("driving: step() after the episode ended; call reset()");
  if (action.size() != 2) throw std::invalid_argument("driving: the action is [steer, accel]");
  const SimStep outcome = sim_.step(action(0), action(1));
  values_ = sim_.scm_values();
  rl::Step result;
  result.obs = render(values_);
  result.reward = outcome.reward;
  result.reward_terms.resize(kRewardTermCount);
  for (int k = 0; k < kRewardTermCount; ++k) result.reward_terms(k) = outcome.reward_terms[static_cast<std::size_t>(k)];
  result.cost = outcome.collided ? 1.0 : 0.0;
  result.terminated = outcome.collided || outcome.reached_goal;
  result.truncated = !result.terminated && sim_.steps() >= spec_.max_episode_steps;
  result.success = outcome.reached_goal;
  switch (outcome.collision) {
    case CollisionKind::pedestrian: result.failure = 0; break;
    case CollisionKind::curb: result.failure = 1; break;
    case CollisionKind::obstacle: result.failure = 2; break;
    case CollisionKind::none: result.failure = result.truncated ? 3 : -1; break;
  }
  episode_over_ = result.terminated || result.truncated;
  return result;
}

Eigen::VectorXd DrivingEnv::render(const Values& v) const {
  using enum Var;
  const WorldParams& w = sim_.world();
  const ContextModel ctx;
  const ObservationNoise& noise = sim_.noise();
  // Rays against everything but the tracked pedestrian come from the world; an assignment that
  // moves the ego re-casts them from the implied pose.
  const Pose pose = sim_.ego_pose();
  const Pose implied{pose.x, v[lane_offset] + lane_centre_y(w), v[heading_error]};
  const bool same_pose = std::abs(implied.y - pose.y) < kSamePoseTolerance &&
                         std::abs(implied.angle - wrap_angle(pose.angle)) < kSamePoseTolerance;
  const std::vector<double> recast = same_pose ? std::vector<double>{} : sim_.cast_rays(implied, sim_.tracked());
  const std::vector<double>& other = same_pose ? sim_.other_hits() : recast;

  Eigen::VectorXd obs(w.lidar_rays + kObsScalarCount);
  const double lidar_sd = ctx.lidar_noise_per_track_noise * v[perception_noise_sd];
  for (int k = 0; k < w.lidar_rays; ++k) {
    const auto i = static_cast<std::size_t>(k);
    double distance = std::min(other[i], v[visibility_range]);
    if (v[ped_present] > 0.5)
      distance = std::min(distance, ray_circle_distance(lidar_angle(w, k), v[ped_rel_x], v[ped_rel_y], w.pedestrian_radius));
    obs(k) = noise.ray_dropout[i] < v[lidar_dropout]
                 ? w.lidar_max_range
                 : std::clamp(distance + lidar_sd * noise.ray_noise[i], 0.0, w.lidar_max_range);
  }
  const int base = w.lidar_rays;
  obs(base + obs_ego_speed) = v[ego_speed];
  obs(base + obs_lane_offset) = v[lane_offset];
  obs(base + obs_heading_error) = v[heading_error];
  const bool detected = v[ped_detected] > 0.5;
  const double sd = v[perception_noise_sd];
  obs(base + obs_ped_rel_x) = detected ? v[ped_rel_x] + sd * noise.track[0] : 0.0;
  obs(base + obs_ped_rel_y) = detected ? v[ped_rel_y] + sd * noise.track[1] : 0.0;
  obs(base + obs_ped_vx) = detected ? v[ped_vx] + sd * noise.track[2] : 0.0;
  obs(base + obs_ped_vy) = detected ? v[ped_vy] + sd * noise.track[3] : 0.0;
  obs(base + obs_ped_detected) = detected ? 1.0 : 0.0;
  obs(base + obs_crosswalk_distance) = v[crosswalk_distance];
  obs(base + obs_crosswalk_status) = v[crosswalk_status];
  obs(base + obs_visibility_reading) = v[visibility_range] + ctx.visibility_reading_sd * noise.visibility;
  obs(base + obs_rain_reading) = v[rain_intensity] + ctx.rain_reading_sd * noise.rain;
  return obs;
}

std::optional<json> DrivingEnv::ground_truth_scm() const {
  return ground_truth_scm_json(sim_.world(), drawn_condition());
}

Eigen::VectorXd DrivingEnv::scm_values() const { return values_.vector(); }

Eigen::VectorXd DrivingEnv::observe(const Eigen::VectorXd& scm_values) const {
  return render(Values::from_vector(scm_values, "driving"));
}

std::map<std::string, double> DrivingEnv::read_observation(const Eigen::VectorXd& obs) const {
  const WorldParams& w = sim_.world();
  if (obs.size() != w.lidar_rays + kObsScalarCount)
    throw std::invalid_argument("driving: read_observation() takes an observation of " +
                                std::to_string(w.lidar_rays + kObsScalarCount) + " features");
  using enum Var;
  const ContextModel ctx;
  const int base = w.lidar_rays;
  const auto reading = [&](ObsFeature feature) { return obs(base + feature); };
  std::map<std::string, double> read;
  const auto set = [&](Var var, double value) { read[var_name(var)] = value; };
  set(ego_speed, reading(obs_ego_speed));
  set(lane_offset, reading(obs_lane_offset));
  set(heading_error, reading(obs_heading_error));
  set(crosswalk_distance, reading(obs_crosswalk_distance));
  set(crosswalk_status, reading(obs_crosswalk_status));
  const bool detected = reading(obs_ped_detected) > 0.5;
  set(ped_detected, detected ? 1.0 : 0.0);
  set(ped_present, detected ? 1.0 : 0.0);
  set(ped_rel_x, reading(obs_ped_rel_x));
  set(ped_rel_y, reading(obs_ped_rel_y));
  set(ped_vx, reading(obs_ped_vx));
  set(ped_vy, reading(obs_ped_vy));
  set(rain_intensity, std::clamp(reading(obs_rain_reading), 0.0, 1.0));
  const double visibility = std::clamp(reading(obs_visibility_reading), ctx.visibility_clear + ctx.visibility_per_fog,
                                       ctx.visibility_clear);
  set(visibility_range, visibility);
  set(fog_density, (visibility - ctx.visibility_clear) / ctx.visibility_per_fog);
  set(lidar_clearance, front_sector_min(w, [&obs](int ray) { return obs(ray); }));
  return read;
}

std::optional<Eigen::VectorXd> DrivingEnv::reference_action() const {
  Eigen::VectorXd action(2);
  action << values_[Var::steer], values_[Var::accel];
  return action;
}

std::uint64_t DrivingEnv::state_hash() const { return sim_.state_hash(); }

std::unique_ptr<rl::Env> DrivingEnv::clone() const { return std::make_unique<DrivingEnv>(*this); }

namespace {

std::unique_ptr<rl::Env> make_driving(const json& options) {
  reject_unknown_keys(options, "", {"condition", "collision_penalty", "rain_intensity"}, "");
  const std::string condition = rl::string_option(options, "condition", "train", "a condition name (string)");
  WorldParams world;
  if (const auto penalty = rl::number_option(options, "collision_penalty", 0.0, std::numeric_limits<double>::infinity(),
                                             "a number >= 0 (reward charged on a collision)"))
    world.collision_penalty = *penalty;
  const std::optional<double> rain_intensity = rl::number_option(
      options, "rain_intensity", 0.0, 1.0, "a number in [0, 1] (every episode's rain, instead of the condition's draw)");
  try {
    return std::make_unique<DrivingEnv>(condition, std::move(world), rain_intensity);
  } catch (const InputError& error) {
    throw InputError("", "/condition", error.expected());
  }
}

[[maybe_unused]] const bool mechanisms_registered = (register_driving_mechanisms(), true);

[[maybe_unused]] const bool env_registered = rl::register_env(
    "driving", make_driving,
    "Box2D urban crossing: two-lane road, crosswalks, parked cars, pedestrians, rain/fog; ground-truth SCM");

}  // namespace

}  // namespace cpo::envs::driving
