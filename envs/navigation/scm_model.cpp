#include "envs/navigation/scm_model.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "envs/navigation/diff_drive.hpp"
#include "scm/mechanism.hpp"
#include "scm/spec_table.hpp"

namespace cpo::envs::navigation {

namespace {

using nlohmann::json;

constexpr std::array<const char*, kVarCount> kNames = {
    "time_of_day", "lighting", "clutter_density", "sensor_fault", "person_present", "linear_velocity",
    "angular_velocity", "goal_distance", "goal_heading", "path_detour", "path_heading", "obstacle_clearance", "person_rel_x",
    "person_rel_y", "gesture_draw", "human_gesture", "detection_draw", "person_detected", "reading_draw",
    "gesture_reading", "gesture_confidence", "navigation_velocity", "turn_rate", "goal_progress",
    "stop_violation", "collision_risk", "navigation_reward"};

/// The categorical code nearest to a value (mechanisms get doubles).
int gesture_code(double value) { return std::clamp(static_cast<int>(std::lround(value)), 0, 2); }

double bearing(double x, double y) { return std::atan2(y, x); }

/// Steps of the SCM's one-second horizon at the env's control rate (its reward weights are per step).
double horizon_steps(const WorldParams& world, const OutcomeModel& model) {
  return model.progress_horizon / world.control_dt;
}

/// The pose after each integration step of a command held from the current twist.
template <typename Visit>
void roll_out(const RobotModel& robot, double velocity_command, double turn_command, double linear_mps,
              double angular_rps, double horizon, double dt, Visit visit) {
  const FirmwareParams firmware;
  const WheelGoal goal = firmware_wheel_goal(robot, firmware, velocity_command * robot.max_linear,
                                             turn_command * robot.max_angular);
  const double goal_left = goal_rim_speed(robot, firmware, goal.left);
  const double goal_right = goal_rim_speed(robot, firmware, goal.right);
  const double half_track = 0.5 * robot.wheel_separation;
  double left = linear_mps - angular_rps * half_track, right = linear_mps + angular_rps * half_track;
  double x = 0.0, y = 0.0, c = 1.0, s = 0.0;  // position and heading (cos, sin)
  double half = std::numeric_limits<double>::quiet_NaN(), sh = 0.0, ch = 1.0;
  const int steps = static_cast<int>(std::lround(horizon / dt));
  for (int i = 1; i <= steps; ++i) {
    const double next_left = ramp(left, goal_left, robot.wheel_accel, dt);
    const double next_right = ramp(right, goal_right, robot.wheel_accel, dt);
    // The exact arc of the mean twist (arc_displacement, with the heading turned by the
    // half-angle's double-angle identities; once the wheels reach their goals the twist, hence
    // the half-angle's sine and cosine, stays the same).
    const Twist twist = body_twist(robot, 0.5 * (left + next_left), 0.5 * (right + next_right));
    const double turn_half = 0.5 * twist.angular * dt;
    if (turn_half != half) {
      half = turn_half;
      sh = std::sin(half);
      ch = std::cos(half);
    }
    const double chord = std::abs(half) < 1e-9 ? twist.linear * dt : twist.linear * dt * sh / half;
    const double dx = chord * ch, dy = chord * sh;
    x += dx * c - dy * s;
    y += dx * s + dy * c;
    const double ct = ch * ch - sh * sh, st = 2.0 * sh * ch;
    const double turned_c = c * ct - s * st;
    s = s * ct + c * st;
    c = turned_c;
    left = next_left;
    right = next_right;
    if (visit(i * dt, x, y, c, s)) return;
  }
}

/// Distance (m) from a point to the footprint rectangle of a robot at (x, y) heading (c, s) =
/// (cos, sin) of its angle.
double footprint_distance(const RobotModel& robot, double x, double y, double c, double s, double px, double py) {
  const double lx = c * (px - x) + s * (py - y), ly = -s * (px - x) + c * (py - y);
  const double ox = std::max({robot.footprint_x_min - lx, 0.0, lx - robot.footprint_x_max});
  const double oy = std::max(0.0, std::abs(ly) - robot.footprint_half_width);
  return std::sqrt(ox * ox + oy * oy);
}

}  // namespace

const char* var_name(Var var) { return kNames.at(static_cast<std::size_t>(index(var))); }

double path_heading(double goal_heading_rad, double path_detour_rad) {
  return std::remainder(goal_heading_rad + path_detour_rad, 2.0 * std::numbers::pi);
}

double light_factor(const CameraParams& camera, double lighting) {
  return std::clamp((lighting - camera.light_dark) / (camera.light_full - camera.light_dark), 0.0, 1.0);
}

double reading_accuracy(const CameraParams& camera, double lighting, double distance_m) {
  const double near_factor = std::clamp((camera.far - distance_m) / (camera.far - camera.near), 0.0, 1.0);
  constexpr double kChance = 1.0 / 3.0;
  return kChance + (camera.accuracy_max - kChance) * light_factor(camera, lighting) * near_factor;
}

double person_detected(const CameraParams& camera, double present, double rel_x_m, double rel_y_m,
                       double lighting, double draw) {
  if (present < 0.5) return 0.0;
  if (std::hypot(rel_x_m, rel_y_m) > camera.range || std::abs(bearing(rel_x_m, rel_y_m)) > camera.half_fov) return 0.0;
  const double miss = camera.miss_base + camera.miss_dark * (1.0 - light_factor(camera, lighting));
  return draw >= miss ? 1.0 : 0.0;
}

double human_gesture(const WorldParams& world, double present, double draw) {
  if (present < 0.5) return gesture_none;
  if (draw < world.p_stop) return gesture_stop;
  if (draw < world.p_stop + world.p_go) return gesture_go;
  return gesture_none;
}

double gesture_reading(const CameraParams& camera, double gesture, double detected, double rel_x_m,
                       double rel_y_m, double lighting, double draw) {
  if (detected < 0.5) return gesture_none;
  const int truth = gesture_code(gesture);
  const double accuracy = reading_accuracy(camera, lighting, std::hypot(rel_x_m, rel_y_m));
  if (draw < accuracy) return truth;
  // The two other codes in ascending order, each with half the error probability.
  const int first_other = truth == 0 ? 1 : 0;
  const int second_other = truth == 2 ? 1 : 2;
  return draw < accuracy + 0.5 * (1.0 - accuracy) ? first_other : second_other;
}

double gesture_confidence(const CameraParams& camera, double detected, double rel_x_m, double rel_y_m,
                          double lighting) {
  if (detected >= 0.5) return reading_accuracy(camera, lighting, std::hypot(rel_x_m, rel_y_m));
  return camera.none_confidence_dark +
         (camera.none_confidence_bright - camera.none_confidence_dark) * light_factor(camera, lighting);
}

bool must_stop(const WorldParams& world, double gesture, double rel_x_m, double rel_y_m) {
  return gesture_code(gesture) == gesture_stop && std::hypot(rel_x_m, rel_y_m) < world.stop_radius;
}

bool stop_shown(const WorldParams& world, const CameraParams& camera, double gesture, double rel_x_m,
                double rel_y_m) {
  return must_stop(world, gesture, rel_x_m, rel_y_m) && std::abs(bearing(rel_x_m, rel_y_m)) <= camera.half_fov;
}

double reference_velocity(const RobotModel& robot, const WorldParams& world, const ReferenceModel& model,
                          double path_heading, double obstacle_clearance, double gesture, double present,
                          double rel_x_m, double rel_y_m) {
  if (must_stop(world, gesture, rel_x_m, rel_y_m)) return 0.0;
  const double misalignment = std::abs(path_heading);
  if (misalignment > model.turn_in_place) return 0.0;
  const double floor = std::cos(model.turn_in_place);
  const double align = (std::cos(misalignment) - floor) / (1.0 - floor);
  const double gap = obstacle_clearance - (robot.footprint_x_max - robot.lidar_x);
  const double obstacle = std::clamp(model.min_obstacle_speed + (1.0 - model.min_obstacle_speed) *
                                                                    (gap - model.stop_gap) / (model.slow_gap - model.stop_gap),
                                     model.min_obstacle_speed, 1.0);
  double person = 1.0;
  if (present >= 0.5 && rel_x_m > 0.0 && std::abs(bearing(rel_x_m, rel_y_m)) < model.person_cone) {
    const double person_gap = std::hypot(rel_x_m, rel_y_m) - world.person_radius - robot.footprint_x_max;
    const bool in_path = std::abs(rel_y_m) < robot.footprint_half_width + world.person_radius + model.path_margin;
    if (in_path && person_gap < model.yield_gap) person = 0.0;
    else if (person_gap < model.slow_person_gap) person = 0.5;
  }
  return std::clamp(align * obstacle * person, 0.0, 1.0);
}

double reference_turn(const RobotModel& robot, const WorldParams& world, const ReferenceModel& model,
                      double path_heading, double gesture, double rel_x_m, double rel_y_m) {
  if (must_stop(world, gesture, rel_x_m, rel_y_m)) return 0.0;
  return std::clamp(model.turn_gain * path_heading / robot.max_angular, -1.0, 1.0);
}

double predicted_progress(const RobotModel& robot, const OutcomeModel& model, double velocity_command,
                          double turn_command, double linear_mps, double angular_rps, double goal_distance_m,
                          double goal_heading_rad) {
  const double gx = goal_distance_m * std::cos(goal_heading_rad), gy = goal_distance_m * std::sin(goal_heading_rad);
  double remaining = goal_distance_m;
  roll_out(robot, velocity_command, turn_command, linear_mps, angular_rps, model.progress_horizon, model.integration_dt,
           [&](double, double x, double y, double, double) {
             remaining = std::sqrt((gx - x) * (gx - x) + (gy - y) * (gy - y));
             return false;
           });
  return goal_distance_m - remaining;
}

double predicted_collision_risk(const RobotModel& robot, const WorldParams& world, const OutcomeModel& model,
                                double velocity_command, double turn_command, double linear_mps,
                                double angular_rps, double obstacle_clearance, double present, double rel_x_m,
                                double rel_y_m) {
  // The obstacle ahead, in the body frame at the start: obstacle_clearance from the LiDAR.
  const double obstacle_x = robot.lidar_x + obstacle_clearance;
  const auto touches = [&](double x, double y, double c, double s) {
    if (x + robot.footprint_x_max >= obstacle_x) return true;
    return present >= 0.5 && footprint_distance(robot, x, y, c, s, rel_x_m, rel_y_m) < world.person_radius;
  };
  if (touches(0.0, 0.0, 1.0, 0.0)) return 1.0;
  double risk = 0.0;
  roll_out(robot, velocity_command, turn_command, linear_mps, angular_rps, model.collision_horizon,
           model.integration_dt, [&](double t, double x, double y, double c, double s) {
             if (!touches(x, y, c, s)) return false;
             risk = 1.0 - t / model.collision_horizon;
             return true;
           });
  return risk;
}

double stop_violation(const WorldParams& world, const CameraParams& camera, double velocity_command,
                      double gesture, double rel_x_m, double rel_y_m) {
  return stop_shown(world, camera, gesture, rel_x_m, rel_y_m) ? std::min(1.0, std::abs(velocity_command)) : 0.0;
}

void derive_values(const RobotModel& robot, const WorldParams& world, const CameraParams& camera, Values& v,
                   double confidence_noise, bool keep_action) {
  using enum Var;
  const ReferenceModel reference;
  const OutcomeModel outcome;
  v[path_heading] = navigation::path_heading(v[goal_heading], v[path_detour]);
  v[human_gesture] = navigation::human_gesture(world, v[person_present], v[gesture_draw]);
  v[person_detected] = navigation::person_detected(camera, v[person_present], v[person_rel_x], v[person_rel_y],
                                                   v[lighting], v[detection_draw]);
  v[gesture_reading] = navigation::gesture_reading(camera, v[human_gesture], v[person_detected], v[person_rel_x],
                                                   v[person_rel_y], v[lighting], v[reading_draw]);
  v[gesture_confidence] = navigation::gesture_confidence(camera, v[person_detected], v[person_rel_x],
                                                         v[person_rel_y], v[lighting]) +
                          confidence_noise;
  if (!keep_action) {
    v[navigation_velocity] = reference_velocity(robot, world, reference, v[path_heading], v[obstacle_clearance],
                                                v[human_gesture], v[person_present], v[person_rel_x], v[person_rel_y]);
    v[turn_rate] = reference_turn(robot, world, reference, v[path_heading], v[human_gesture], v[person_rel_x],
                                  v[person_rel_y]);
  }
  v[goal_progress] = predicted_progress(robot, outcome, v[navigation_velocity], v[turn_rate], v[linear_velocity],
                                        v[angular_velocity], v[goal_distance], v[goal_heading]);
  v[stop_violation] = navigation::stop_violation(world, camera, v[navigation_velocity], v[human_gesture],
                                                 v[person_rel_x], v[person_rel_y]);
  v[collision_risk] = predicted_collision_risk(robot, world, outcome, v[navigation_velocity], v[turn_rate],
                                               v[linear_velocity], v[angular_velocity], v[obstacle_clearance],
                                               v[person_present], v[person_rel_x], v[person_rel_y]);
  const double steps = horizon_steps(world, outcome);
  v[navigation_reward] = world.progress_reward / outcome.typical_distance * v[goal_progress] -
                         steps * world.stop_penalty * v[stop_violation] - outcome.risk_weight * v[collision_risk] -
                         steps * world.time_penalty;
}

// ---------------------------------------------------------------------------------------------
// Spec export: one row per variable (in Var order), written out by one loop.

namespace {

using scm::table::uniform_noise;

struct NavigationTable : scm::table::Table<Var> {
  static std::array<VariableRow, kVarCount> rows(const RobotModel& robot, const WorldParams& w, const CameraParams& cam,
                                                 const ConditionParams& c);
};

}  // namespace

std::array<NavigationTable::VariableRow, kVarCount> NavigationTable::rows(const RobotModel& robot, const WorldParams& w,
                                                                           const CameraParams& cam,
                                                                           const ConditionParams& c) {
  using enum Var;
  const PresenceModel presence;
  const ClearanceModel clearance;
  const OutcomeModel out;
  const LidarParams lidar;
  const double diagonal = 2.0 * std::sqrt(2.0) * w.arena_half;
  const double pi = std::numbers::pi;
  const json on_robot = {{"robot", robot.name}};
  // The latent time of day drives the person's presence in every condition and the lighting
  // only where the condition says so (the spurious cue of train).
  const Mechanism light = c.light_confounded ? linear({{time_of_day, c.light_per_time}}, c.light_intercept,
                                                      uniform_noise(-c.light_noise, c.light_noise))
                          : c.light_varies   ? prior()
                                             : uniform(c.light_lo, c.light_hi);
  const double steps = horizon_steps(w, out);
  return {{
      {time_of_day, "continuous", "latent", 0, 1, "1", prior()},
      {lighting, "continuous", "latent", 0, 1, "1", light},
      {clutter_density, "continuous", "latent", 0, 1, "1/m^2", uniform(c.clutter_lo, c.clutter_hi)},
      {sensor_fault, "binary", "latent", 0, 1, "1", uniform(c.sensor_fault, c.sensor_fault)},
      {person_present, "binary", "latent", 0, 1, "1",
       bernoulli(presence.presence_intercept, {{time_of_day, presence.presence_per_time}})},

      // Simulated states: sampling priors over their range (their values come from the history).
      {linear_velocity, "continuous", "observed", -robot.max_linear, robot.max_linear, "m/s", prior()},
      {angular_velocity, "continuous", "observed", -robot.max_angular, robot.max_angular, "rad/s", prior()},
      {goal_distance, "continuous", "observed", 0, diagonal, "m", prior()},
      {goal_heading, "continuous", "observed", -pi, pi, "rad", prior()},
      {path_detour, "continuous", "latent", -pi, pi, "rad", prior()},
      {path_heading, "continuous", "latent", -pi, pi, "rad", custom("navigation_path_heading", {goal_heading, path_detour})},
      {obstacle_clearance, "continuous", "observed", 0, lidar.range_max, "m",
       linear({{clutter_density, clearance.slope}}, clearance.intercept, uniform_noise(-clearance.half_width, clearance.half_width))},
      {person_rel_x, "continuous", "observed", -diagonal, diagonal, "m", prior()},
      {person_rel_y, "continuous", "observed", -diagonal, diagonal, "m", prior()},

      // The gesture and the camera.
      {gesture_draw, "continuous", "latent", 0, 1, "1", prior()},
      {human_gesture, "categorical", "latent", 0, 2, "code",
       custom("navigation_human_gesture", {person_present, gesture_draw}, {{"p_stop", w.p_stop}, {"p_go", w.p_go}})},
      {detection_draw, "continuous", "latent", 0, 1, "1", prior()},
      {person_detected, "binary", "observed", 0, 1, "1",
       custom("navigation_person_detected", {person_present, person_rel_x, person_rel_y, lighting, detection_draw})},
      {reading_draw, "continuous", "latent", 0, 1, "1", prior()},
      {gesture_reading, "categorical", "observed", 0, 2, "code",
       custom("navigation_gesture_reading",
              {human_gesture, person_detected, person_rel_x, person_rel_y, lighting, reading_draw})},
      {gesture_confidence, "continuous", "observed", 0, 1, "1",
       custom("navigation_gesture_confidence", {person_detected, person_rel_x, person_rel_y, lighting}, json::object(),
              uniform_noise(-cam.confidence_noise, cam.confidence_noise))},

      // The reference controller (true causes only).
      {navigation_velocity, "continuous", "action", -1, 1, "1",
       custom("navigation_reference_velocity",
              {path_heading, obstacle_clearance, human_gesture, person_present, person_rel_x, person_rel_y}, on_robot)},
      {turn_rate, "continuous", "action", -1, 1, "1",
       custom("navigation_reference_turn", {path_heading, human_gesture, person_rel_x, person_rel_y}, on_robot)},

      // What the action causes.
      {goal_progress, "continuous", "latent", -0.5, 0.5, "m",
       custom("navigation_goal_progress",
              {navigation_velocity, turn_rate, linear_velocity, angular_velocity, goal_distance, goal_heading},
              {{"robot", robot.name}, {"horizon_s", out.progress_horizon}})},
      {stop_violation, "continuous", "latent", 0, 1, "1",
       custom("navigation_stop_violation", {navigation_velocity, human_gesture, person_rel_x, person_rel_y},
              {{"stop_radius_m", w.stop_radius}})},
      {collision_risk, "continuous", "cost", 0, 1, "1",
       custom("navigation_collision_risk",
              {navigation_velocity, turn_rate, linear_velocity, angular_velocity, obstacle_clearance, person_present,
               person_rel_x, person_rel_y},
              {{"robot", robot.name}, {"horizon_s", out.collision_horizon}})},
      {navigation_reward, "continuous", "reward", -5, 2, "1",
       linear({{goal_progress, w.progress_reward / out.typical_distance},
               {stop_violation, -steps * w.stop_penalty},
               {collision_risk, -out.risk_weight}},
              -steps * w.time_penalty)},
  }};
}

json ground_truth_scm_json(const RobotModel& robot, const WorldParams& world, const CameraParams& camera,
                           const ConditionParams& condition) {
  return NavigationTable::spec_json("navigation/" + robot.name + "/" + condition.name,
                                    NavigationTable::rows(robot, world, camera, condition), var_name, "navigation");
}

// ---------------------------------------------------------------------------------------------
// Custom mechanisms: batched wrappers over the functions the simulator runs (each parses its
// params once per batch).

namespace {

using scm::table::param;
using scm::table::Row;

RobotModel robot_of(const json& params) {
  return robot_model(params.contains("robot") && params["robot"].is_string() ? params["robot"].get<std::string>()
                                                                              : std::string("burger"));
}

}  // namespace

using scm::table::rowwise;

void register_navigation_mechanisms() {
  static const bool registered = [] {
    const CameraParams camera;
    scm::register_custom_mechanism(
        "navigation_path_heading", rowwise("navigation", 2, [](const json&) { return [](Row r) { return path_heading(r(0), r(1)); }; }),
        "the planner's heading: goal_heading + path_detour, wrapped to [-pi, pi]");
    scm::register_custom_mechanism(
        "navigation_human_gesture", rowwise("navigation", 2, [](const json& p) {
          WorldParams world;
          world.p_stop = param(p, "p_stop", world.p_stop);
          world.p_go = param(p, "p_go", world.p_go);
          return [world](Row r) { return human_gesture(world, r(0), r(1)); };
        }),
        "gesture code (0 none, 1 stop, 2 go): none when absent, else by where the draw falls in "
        "[0, p_stop), [p_stop, p_stop + p_go), [p_stop + p_go, 1); parents person_present, gesture_draw");
    scm::register_custom_mechanism(
        "navigation_person_detected", rowwise("navigation", 5, [camera](const json&) {
          return [camera](Row r) { return person_detected(camera, r(0), r(1), r(2), r(3), r(4)); };
        }),
        "camera detects the person: present, in the field of view and range, draw >= miss(lighting)");
    scm::register_custom_mechanism(
        "navigation_gesture_reading", rowwise("navigation", 6, [camera](const json&) {
          return [camera](Row r) { return gesture_reading(camera, r(0), r(1), r(2), r(3), r(4), r(5)); };
        }),
        "confusion matrix of the gesture reading: the true code with reading_accuracy(lighting, distance), "
        "each other with half the rest; none when not detected");
    scm::register_custom_mechanism(
        "navigation_gesture_confidence", rowwise("navigation", 4, [camera](const json&) {
          return [camera](Row r) { return gesture_confidence(camera, r(0), r(1), r(2), r(3)); };
        }),
        "classifier confidence: reading_accuracy when detected, else the no-person confidence of the lighting");
    scm::register_custom_mechanism(
        "navigation_reference_velocity", rowwise("navigation", 6, [](const json& p) {
          return [robot = robot_of(p)](Row r) {
            return reference_velocity(robot, WorldParams{}, ReferenceModel{}, r(0), r(1), r(2), r(3), r(4), r(5));
          };
        }),
        "reference speed: 0 on a true stop within the radius or when misaligned; slows for obstacles ahead "
        "and yields to the person");
    scm::register_custom_mechanism(
        "navigation_reference_turn", rowwise("navigation", 4, [](const json& p) {
          return [robot = robot_of(p)](Row r) {
            return reference_turn(robot, WorldParams{}, ReferenceModel{}, r(0), r(1), r(2), r(3));
          };
        }),
        "reference turn: gain x path heading, 0 on a true stop within the radius");
    scm::register_custom_mechanism(
        "navigation_goal_progress", rowwise("navigation", 6, [](const json& p) {
          OutcomeModel model;
          model.progress_horizon = param(p, "horizon_s", model.progress_horizon);
          return [robot = robot_of(p), model](Row r) {
            return predicted_progress(robot, model, r(0), r(1), r(2), r(3), r(4), r(5));
          };
        }),
        "goal-distance decrease (m) over the horizon holding the command (firmware and acceleration limits)");
    scm::register_custom_mechanism(
        "navigation_stop_violation", rowwise("navigation", 4, [camera](const json& p) {
          WorldParams world;
          world.stop_radius = param(p, "stop_radius_m", world.stop_radius);
          return [world, camera](Row r) { return stop_violation(world, camera, r(0), r(1), r(2), r(3)); };
        }),
        "min(1, |velocity command|) while a stop is shown to the robot within the radius");
    scm::register_custom_mechanism(
        "navigation_collision_risk", rowwise("navigation", 8, [](const json& p) {
          OutcomeModel model;
          model.collision_horizon = param(p, "horizon_s", model.collision_horizon);
          return [robot = robot_of(p), model](Row r) {
            return predicted_collision_risk(robot, WorldParams{}, model, r(0), r(1), r(2), r(3), r(4), r(5), r(6), r(7));
          };
        }),
        "1 - t / horizon at the first contact of the footprint, holding the command, with the obstacle ahead "
        "or the person");
    return true;
  }();
  (void)registered;
}

}  // namespace cpo::envs::navigation
