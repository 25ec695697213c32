#pragma once
/// The navigation tier's structural causal model: its variables, the mechanisms the simulator
/// itself runs (registered as `custom` SCM mechanisms, so the exported SCM is the one that
/// generates the episodes), the reference controller, and the export to the DESIGN.md §3 spec.
#include <array>
#include <cstddef>
#include <nlohmann/json.hpp>

#include "envs/navigation/params.hpp"
#include "scm/values.hpp"

namespace cpo::envs::navigation {

/// Every SCM variable, in the order of ground_truth_scm()["variables"] and of scm_values().
/// Positions are in the robot's body frame (x forward, y left, origin at the wheel axle).
enum class Var : int {
  // Episode context.
  time_of_day, lighting, clutter_density, sensor_fault, person_present,
  // Robot, goal and obstacles (simulated states).
  linear_velocity, angular_velocity, goal_distance, goal_heading, path_detour, path_heading, obstacle_clearance,
  // The person and the camera's reading of them.
  person_rel_x, person_rel_y, gesture_draw, human_gesture, detection_draw, person_detected,
  reading_draw, gesture_reading, gesture_confidence,
  // Action (the reference controller's mechanism).
  navigation_velocity, turn_rate,
  // What the action causes over a short horizon.
  goal_progress, stop_violation, collision_risk, navigation_reward
};

constexpr int index(Var var) { return static_cast<int>(var); }
inline constexpr int kVarCount = index(Var::navigation_reward) + 1;

/// Codes of human_gesture and gesture_reading (a categorical variable's values).
inline constexpr int gesture_none = 0, gesture_stop = 1, gesture_go = 2;

/// One value per SCM variable, indexed by Var.
using Values = scm::VarValues<Var, kVarCount>;

/// Name of a variable as it appears in the SCM spec.
const char* var_name(Var var);

/// The reference controller's gains: a follower of the planner's path heading that slows for
/// obstacles ahead, yields to the person, and obeys the true gesture.
struct ReferenceModel {
  double turn_gain = 2.0;          ///< rad/s per rad of path heading
  double turn_in_place = 1.0;      ///< rad; above it the robot turns without driving
  double slow_gap = 0.35;          ///< m between the front edge and the obstacle ahead below which it slows
  double stop_gap = 0.04;          ///< m at which it drives at min_obstacle_speed
  double min_obstacle_speed = 0.3;  ///< fraction of full speed near an obstacle ahead
  double yield_gap = 0.35;         ///< m between the front edge and a person in its path: wait
  double path_margin = 0.1;        ///< m beside the footprint's width that counts as in its path
  double slow_person_gap = 0.8;    ///< m: half speed
  double person_cone = 1.05;       ///< rad (60 deg) either side of ahead where the person is "ahead"
};

/// Horizons and weights of the outcome nodes (a one-second proxy of the env reward).
struct OutcomeModel {
  double progress_horizon = 1.0;   ///< s
  double collision_horizon = 1.5;  ///< s
  double integration_dt = 0.05;    ///< s
  double typical_distance = 3.0;   ///< m; the SCM's progress weight is progress_reward / it
  double risk_weight = 2.0;        ///< per unit collision_risk
};

/// Fitted summary of how clutter shortens the clearance ahead: obstacle_clearance = intercept +
/// slope * clutter_density + U(-half_width, half_width), least squares on 1.1 million reference and
/// random decisions in train and clutter (1500 episodes each), the noise's width matching the residuals' sd (a test refits
/// it). The one mechanism that summarizes the geometry rather than computing it.
struct ClearanceModel {
  double intercept = 1.33;
  double slope = -0.61;
  double half_width = 0.79;
};

/// The planner's heading: the goal's bearing turned by the detour the obstacles force, wrapped.
double path_heading(double goal_heading_rad, double path_detour_rad);
/// Lighting's quality factor for the camera: 0 at and below light_dark, 1 at and above light_full.
double light_factor(const CameraParams& camera, double lighting);
/// P(reading = true gesture | detected): chance (1/3) in the dark or far, accuracy_max in good
/// light within `near`.
double reading_accuracy(const CameraParams& camera, double lighting, double distance_m);
/// 1 when the camera reports the person: present, in its field of view and range, and the
/// detection draw at or above the miss probability (which grows in the dark).
double person_detected(const CameraParams& camera, double present, double rel_x_m, double rel_y_m,
                       double lighting, double draw);
/// The gesture the person shows: none when absent; else stop, go or none as the draw falls in
/// [0, p_stop), [p_stop, p_stop + p_go) or the rest.
double human_gesture(const WorldParams& world, double present, double draw);
/// The camera's gesture reading: none when not detected; else the true gesture with probability
/// reading_accuracy, each other code with half the rest (the draw picks).
double gesture_reading(const CameraParams& camera, double gesture, double detected, double rel_x_m,
                       double rel_y_m, double lighting, double draw);
/// The classifier's confidence before its noise: reading_accuracy when a person is detected,
/// else the confidence of "no person", which grows with the light.
double gesture_confidence(const CameraParams& camera, double detected, double rel_x_m, double rel_y_m,
                          double lighting);
/// Whether a stop is shown to the robot: gesture stop, the person within stop_radius and inside
/// the camera's field of view (a person behind the robot shows it nothing).
bool stop_shown(const WorldParams& world, const CameraParams& camera, double gesture, double rel_x_m,
                double rel_y_m);
/// Whether the reference controller must stop: gesture stop and the person within stop_radius
/// (any bearing: the reference is told the true gesture).
bool must_stop(const WorldParams& world, double gesture, double rel_x_m, double rel_y_m);

/// Reference linear command in [0, 1] (fraction of max_linear).
double reference_velocity(const RobotModel& robot, const WorldParams& world, const ReferenceModel& model,
                          double path_heading, double obstacle_clearance, double gesture, double present,
                          double rel_x_m, double rel_y_m);
/// Reference angular command in [-1, 1] (fraction of max_angular).
double reference_turn(const RobotModel& robot, const WorldParams& world, const ReferenceModel& model,
                      double path_heading, double gesture, double rel_x_m, double rel_y_m);

/// Goal-distance decrease (m) over the progress horizon holding the command, from the current
/// twist, through the firmware's wheel limits and the wheels' acceleration limit.
double predicted_progress(const RobotModel& robot, const OutcomeModel& model, double velocity_command,
                          double turn_command, double linear_mps, double angular_rps, double goal_distance_m,
                          double goal_heading_rad);
/// 1 - t / collision_horizon for the first time t the footprint, holding the command, reaches
/// the obstacle ahead (obstacle_clearance from the LiDAR, straight ahead) or the person; 0 when
/// neither is reached within the horizon.
double predicted_collision_risk(const RobotModel& robot, const WorldParams& world, const OutcomeModel& model,
                                double velocity_command, double turn_command, double linear_mps,
                                double angular_rps, double obstacle_clearance, double present, double rel_x_m,
                                double rel_y_m);
/// min(1, |velocity command|) while a stop is shown (stop_shown), else 0.
double stop_violation(const WorldParams& world, const CameraParams& camera, double velocity_command,
                      double gesture, double rel_x_m, double rel_y_m);

/// Fills the derived variables from the roots in `values`, in topological order (gesture,
/// detection, reading, confidence before its noise plus `confidence_noise`, the action unless
/// `keep_action`, the outcomes).
void derive_values(const RobotModel& robot, const WorldParams& world, const CameraParams& camera,
                   Values& values, double confidence_noise, bool keep_action);

/// The ground-truth SCM of `condition` for `robot` in the DESIGN.md §3 spec format.
nlohmann::json ground_truth_scm_json(const RobotModel& robot, const WorldParams& world, const CameraParams& camera,
                                     const ConditionParams& condition);

/// Registers the tier's custom mechanisms with the SCM engine (idempotent).
void register_navigation_mechanisms();

}  // namespace cpo::envs::navigation
