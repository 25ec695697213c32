#include "envs/navigation/navigation_env.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "core/error.hpp"
#include "core/json.hpp"
#include "envs/navigation/observation_edit.hpp"

namespace cpo::envs::navigation {

namespace {

using nlohmann::json;

rl::EnvSpec make_spec(const RobotModel& robot, const WorldParams& world) {
  using enum Var;
  const LidarParams lidar;
  const CameraParams camera;
  rl::EnvSpec spec;
  spec.name = "navigation";
  for (int s = 0; s < kSectors; ++s)
    spec.observation.push_back({"lidar_sector_" + std::to_string(s), 0.0, lidar.range_max, var_name(obstacle_clearance)});
  const double diagonal = 2.0 * std::sqrt(2.0) * world.arena_half;
  spec.observation.push_back({"goal_distance", 0.0, diagonal, var_name(goal_distance)});
  spec.observation.push_back({"goal_heading", -std::numbers::pi, std::numbers::pi, var_name(goal_heading)});
  spec.observation.push_back({"linear_velocity", -robot.max_linear, robot.max_linear, var_name(linear_velocity)});
  spec.observation.push_back({"angular_velocity", -robot.max_angular, robot.max_angular, var_name(angular_velocity)});
  spec.observation.push_back({"reading_stop", 0.0, 1.0, var_name(gesture_reading)});
  spec.observation.push_back({"reading_go", 0.0, 1.0, var_name(gesture_reading)});
  spec.observation.push_back({"gesture_confidence", 0.0, 1.0, var_name(gesture_confidence)});
  spec.observation.push_back({"person_detected", 0.0, 1.0, var_name(person_detected)});
  spec.observation.push_back({"person_x", -camera.range, camera.range, var_name(person_rel_x)});
  spec.observation.push_back({"person_y", -camera.range, camera.range, var_name(person_rel_y)});
  spec.action_kind = rl::ActionKind::continuous;
  spec.action = {{"velocity", -1.0, 1.0, var_name(navigation_velocity)}, {"turn", -1.0, 1.0, var_name(turn_rate)}};
  spec.max_episode_steps = world.max_episode_steps;
  // The reward's terms (NavigationSim::step) and the SCM nodes that measure them; order =
  // RewardTermIndex. The time charge measures no node of its own (the reward's).
  spec.reward_terms = {{"progress", {var_name(goal_progress)}},
                       {"time", {}},
                       {"stop", {var_name(stop_violation)}},
                       {"collision", {var_name(collision_risk)}}};
  // The ways an episode fails (order = the failure index step() reports): a collision (walls,
  // clutter or the person; the SCM's collision risk predicts the footprint's contact with the
  // obstacle ahead and with the person) and the time limit, which no node models.
  spec.failure_modes = {{"collision", var_name(collision_risk)}, {"timeout", ""}};
  for (const ConditionParams& c : conditions()) spec.conditions.push_back(c.name);
  return spec;
}

}  // namespace

NavigationEnv::NavigationEnv(const std::string& condition, RobotModel robot, WorldParams world,
                             std::optional<double> sector_dropout)
    : spec_(make_spec(robot, world)), sector_dropout_(sector_dropout), sim_(std::move(robot), world) {
  register_navigation_mechanisms();
  set_condition(condition);
}

void NavigationEnv::set_condition(const std::string& condition) {
  rl::require_condition(spec_, condition);
  condition_ = condition;
}

void NavigationEnv::refresh() {
  values_ = sim_.scm_values();
  const Odometry& odometry = sim_.odometry();
  const std::array<double, 2> goal = goal_in_body_frame(odometry, sim_.goal_x(), sim_.goal_y());
  linear_error_ = odometry.linear - values_[Var::linear_velocity];
  angular_error_ = odometry.angular - values_[Var::angular_velocity];
  goal_distance_error_ = goal[0] - values_[Var::goal_distance];
  goal_heading_error_ = wrap_angle(goal[1] - values_[Var::goal_heading]);
}

ConditionParams NavigationEnv::drawn_condition() const {
  ConditionParams params = condition_params(condition_);
  if (sector_dropout_) params.sector_dropout = *sector_dropout_;
  return params;
}

Eigen::VectorXd NavigationEnv::reset(std::uint64_t seed) {
  sim_.reset(drawn_condition(), seed);
  refresh();
  episode_over_ = false;
  return render(values_);
}

rl::Step NavigationEnv::step(const Eigen::VectorXd& action) {
  if (episode_over_) throw std::logic_error("navigation: step() after the episode ended; call reset()");
  if (action.size() != 2) throw std::invalid_argument("navigation: the action is [velocity, turn]");
  const SimStep outcome = sim_.step(action(0), action(1));
  refresh();
  rl::Step result;
  result.obs = render(values_);
  result.reward = outcome.reward;
  result.reward_terms.resize(kRewardTermCount);
  for (int k = 0; k < kRewardTermCount; ++k) result.reward_terms(k) = outcome.reward_terms[static_cast<std::size_t>(k)];
  result.cost = outcome.collided ? 1.0 : 0.0;
  result.terminated = outcome.collided || outcome.reached_goal;
  result.truncated = !result.terminated && sim_.steps() >= spec_.max_episode_steps;
  result.success = outcome.reached_goal;
  result.failure = outcome.collided ? 0 : (result.truncated ? 1 : -1);
  episode_over_ = result.terminated || result.truncated;
  return result;
}

Eigen::VectorXd NavigationEnv::render(const Values& v) const {
  using enum Var;
  const ScanRecord& record = sim_.scan_record();
  // The LiDAR turn: the person where the values put them (moved from where the turn saw them by
  // the values' change), the front returns moved by a change of obstacle_clearance.
  const bool as_sensed = v[person_present] == values_[person_present] && v[person_rel_x] == values_[person_rel_x] &&
                         v[person_rel_y] == values_[person_rel_y] && v[obstacle_clearance] == values_[obstacle_clearance];
  const std::array<double, kSectors> sectors =
      as_sensed ? sim_.latest_sectors()
                : scan_sectors(sim_.lidar(),
                               sim_.render_scan(record, v[person_present] > 0.5,
                                                record.person_x + (v[person_rel_x] - values_[person_rel_x]),
                                                record.person_y + (v[person_rel_y] - values_[person_rel_y]),
                                                v[obstacle_clearance] - values_[obstacle_clearance]));
  const GestureObservation gesture = sim_.camera_observation(v);
  Eigen::VectorXd obs(kObsSize);
  observation_features(sectors, v[goal_distance] + goal_distance_error_,
                       wrap_angle(v[goal_heading] + goal_heading_error_), v[linear_velocity] + linear_error_,
                       v[angular_velocity] + angular_error_, gesture, std::span<double, kObsSize>(obs.data(), kObsSize));
  return obs;
}

std::optional<json> NavigationEnv::ground_truth_scm() const {
  return ground_truth_scm_json(sim_.robot(), sim_.world(), sim_.camera(), drawn_condition());
}

Eigen::VectorXd NavigationEnv::scm_values() const { return values_.vector(); }

Eigen::VectorXd NavigationEnv::observe(const Eigen::VectorXd& scm_values) const {
  return render(Values::from_vector(scm_values, "navigation"));
}

std::map<std::string, double> NavigationEnv::read_observation(const Eigen::VectorXd& obs) const {
  if (obs.size() != kObsSize)
    throw std::invalid_argument("navigation: read_observation() takes an observation of " + std::to_string(kObsSize) +
                                " features");
  using enum Var;
  const CameraParams& camera = sim_.camera();
  const auto reading = [&obs](ObsFeature feature) { return obs(obs_index(feature)); };
  std::map<std::string, double> read;
  const auto set = [&read](Var var, double value) { read[var_name(var)] = value; };
  set(linear_velocity, reading(obs_linear_velocity));
  set(angular_velocity, reading(obs_angular_velocity));
  set(goal_distance, reading(obs_goal_distance));
  set(goal_heading, reading(obs_goal_heading));
  double clearance = sim_.lidar().range_max;
  for (int s : kFrontSectors) clearance = std::min(clearance, obs(s));
  set(obstacle_clearance, clearance);
  const bool detected = reading(obs_person_detected) > 0.5;
  set(person_detected, detected ? 1.0 : 0.0);
  set(person_present, detected ? 1.0 : 0.0);
  set(person_rel_x, reading(obs_person_x));
  set(person_rel_y, reading(obs_person_y));
  set(gesture_reading, reading(obs_reading_stop) > 0.5 ? gesture_stop
                       : reading(obs_reading_go) > 0.5 ? gesture_go
                                                       : gesture_none);
  const double confidence = reading(obs_gesture_confidence);
  set(gesture_confidence, confidence);
  // The confidence is a function of the lighting (and, when detected, the distance): invert it.
  double quality = 1.0;
  if (detected) {
    const double distance = std::hypot(reading(obs_person_x), reading(obs_person_y));
    const double near_factor = std::clamp((camera.far - distance) / (camera.far - camera.near), 0.0, 1.0);
    const double span = (camera.accuracy_max - 1.0 / 3.0) * near_factor;
    quality = span > 0.0 ? (confidence - 1.0 / 3.0) / span : 1.0;
  } else {
    quality = (confidence - camera.none_confidence_dark) / (camera.none_confidence_bright - camera.none_confidence_dark);
  }
  quality = std::clamp(quality, 0.0, 1.0);
  set(lighting, camera.light_dark + quality * (camera.light_full - camera.light_dark));
  return read;
}

std::optional<Eigen::VectorXd> NavigationEnv::reference_action() const {
  Eigen::VectorXd action(2);
  action << values_[Var::navigation_velocity], values_[Var::turn_rate];
  return action;
}

std::uint64_t NavigationEnv::state_hash() const { return sim_.state_hash(); }

std::unique_ptr<rl::Env> NavigationEnv::clone() const { return std::make_unique<NavigationEnv>(*this); }

namespace {

std::unique_ptr<rl::Env> make_navigation(const json& options) {
  reject_unknown_keys(options, "", {"condition", "robot", "collision_penalty", "sector_dropout"}, "");
  const std::string condition = rl::string_option(options, "condition", "train", "a condition name (string)");
  const RobotModel robot = robot_model(
      rl::string_option(options, "robot", "burger", "a TurtleBot3 model: burger or waffle_pi"));
  WorldParams world;
  if (const auto penalty = rl::number_option(options, "collision_penalty", 0.0, std::numeric_limits<double>::infinity(),
                                             "a number >= 0 (reward charged on a collision)"))
    world.collision_penalty = *penalty;
  const std::optional<double> sector_dropout = rl::number_option(
      options, "sector_dropout", 0.0, 1.0,
      "a number in [0, 1] (P(a 15-degree scan sector is missing) under the LiDAR fault of sensor_dropout)");
  try {
    return std::make_unique<NavigationEnv>(condition, std::move(robot), world, sector_dropout);
  } catch (const InputError& error) {
    throw InputError("", "/condition", error.expected());
  }
}

[[maybe_unused]] const bool mechanisms_registered = (register_navigation_mechanisms(), true);

[[maybe_unused]] const bool env_registered = rl::register_env(
    "navigation", make_navigation,
    "Box2D TurtleBot3 (burger | waffle_pi) in a cluttered 4 m arena: LDS-01 scans, a person's gestures read "
    "by a camera under varying light; ground-truth SCM");

}  // namespace

}  // namespace cpo::envs::navigation
