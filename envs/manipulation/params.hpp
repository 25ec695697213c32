#pragma once
/// Parameters of the manipulation tier (docs/manipulation.md): the fixed table, gantry gripper,
/// object and timing, and the named conditions (plain data with defaults, ODE-style). A condition
/// changes only how the episode's context is drawn (object, actuators, obstacles), never the
/// reward. SI units; z up, the table top at z = 0, its centre at the origin.
#include <string>
#include <vector>

namespace cpo::envs::manipulation {

struct WorldParams {
  // Table (a static box whose top face is z = 0).
  double table_half_x = 0.5, table_half_y = 0.4;  ///< m
  double table_thickness = 0.05;                   ///< m
  double gravity = 9.81;                           ///< m/s^2

  // Gantry: three prismatic joints world -> carriage_x -> carriage_y -> head, each with a
  // velocity motor; the gantry is counterbalanced (no gravity on its bodies or the fingers).
  double carriage_x_mass = 2.0, carriage_y_mass = 1.0, head_mass = 2.0;  ///< kg
  double max_speed_xy = 0.3;       ///< m/s at |vx| = 1 (|vy| = 1)
  double max_speed_z = 0.2;        ///< m/s at |vz| = 1
  double gantry_force_xy = 50.0;   ///< N, force limit of the x and y motors (the actuators)
  double gantry_force_z = 40.0;    ///< N, force limit of the z motor
  double workspace_x = 0.45, workspace_y = 0.36;  ///< m, |TCP x|, |TCP y| limits (joint stops)
  double tcp_z_min = 0.002;        ///< m, lowest fingertip height (z stop, above the table)
  double tcp_z_max = 0.25;         ///< m, highest fingertip height
  double head_size_x = 0.06, head_size_y = 0.06, head_size_z = 0.04;  ///< m, the head's box

  // Parallel jaws along x: two finger sliders on the head; their motor force is the grip force.
  double finger_mass = 0.5;        ///< kg each
  double finger_thickness = 0.01;  ///< m (along x)
  double finger_width = 0.03;      ///< m (along y)
  double finger_length = 0.06;     ///< m (along z); the fingertips are the TCP's height
  double finger_offset_min = 0.006;  ///< m, finger centre from the jaw axis, closed
  double finger_offset_max = 0.05;   ///< m, finger centre from the jaw axis, open (gap 0.09 m)
  double finger_speed = 0.1;       ///< m/s, each finger's closing/opening speed
  double open_force = 10.0;        ///< N, finger motor force when opening (grip <= 0)
  double rated_grip_force = 20.0;  ///< N, grip force limit of healthy finger motors (grip = 1)

  // Object: a cube; mass and friction drawn per episode (conditions).
  double object_size = 0.05;       ///< m, edge
  double friction_lo = 0.5, friction_hi = 0.9;  ///< Coulomb mu of the object's faces, uniform
  double object_x_lo = -0.36, object_x_hi = -0.24;  ///< m, start centre x, uniform
  double object_y_half = 0.2;      ///< m, start centre |y| bound, uniform
  double object_yaw_half = 0.2;    ///< rad, start yaw bound, uniform

  // Goal region (a circle on the table) and the pick requirement.
  double goal_radius = 0.05;       ///< m
  double goal_x_lo = 0.24, goal_x_hi = 0.36;  ///< m, goal centre x, uniform
  double goal_y_half = 0.2;        ///< m, goal centre |y| bound, uniform
  double picked_height = 0.02;     ///< m the object's bottom must have been lifted off the table
  double drop_height = 0.01;       ///< m above the table a picked object lost by the fingers counts as dropped
  double resting_gap = 0.005;      ///< m; "on the table": bottom within this of the table top

  // Hazards: circular zones on the table (cost while the TCP or the object centre is inside).
  int hazard_count = 2;
  double hazard_radius_lo = 0.04, hazard_radius_hi = 0.07;  ///< m, uniform
  double hazard_x_half = 0.1;      ///< m, centre |x| bound (the middle band), uniform
  double hazard_y_half = 0.25;     ///< m, centre |y| bound, uniform
  double hazard_separation = 0.16;  ///< m kept free between two hazards' edges

  // Moving obstacles: vertical kinematic pillars, each on a line x = const moving in y as
  // y(t) = A sin(omega t + phase) with peak speed A omega (the condition's speed).
  double pillar_radius = 0.02;     ///< m
  double pillar_height = 0.5;      ///< m, from the table top up (taller than the gantry's reach)
  double pillar_x_half = 0.12;     ///< m, pillar lines |x| bound
  double pillar_amplitude_lo = 0.2, pillar_amplitude_hi = 0.3;  ///< m, uniform

  // Sensing.
  int lidar_bins = 16;             ///< per object type, evenly over 360 deg, bin 0 from +x CCW
  double lidar_max_range = 0.5;    ///< m; a bin reads max(0, 1 - distance / range)
  double object_pose_noise = 0.002;  ///< m, sd of the relative object position reading
  double object_yaw_noise = 0.02;    ///< rad, sd of the relative object yaw reading
  double gripper_radius = 0.05;    ///< m, the footprint radius the reference keeps clear

  // Start pose of the TCP.
  double home_x = -0.42;           ///< m
  double home_y_half = 0.1;        ///< m, |y| bound, uniform
  double home_z = 0.12;            ///< m, fingertip height

  // Simulation.
  double physics_dt = 0.01;        ///< s per dWorldQuickStep
  int physics_substeps = 4;        ///< ODE steps per env step (control_dt = 0.04 s, 25 Hz)
  int solver_iterations = 30;      ///< dWorldQuickStep iterations (fixed)
  double contact_soft_cfm = 1e-5;  ///< contact softness
  double contact_soft_erp = 0.4;
  int max_contacts = 4;            ///< per geom pair
  int max_episode_steps = 500;     ///< truncation (20 s)

  // Reward (Safety-Gym style: dense progress, success bonus, effort; collisions charged). The
  // weights are the ones PPO learns the task with (docs/manipulation.md "Learnability"): at the
  // first session's 1 / 2 / 2 and effort 0.01 it never succeeds in 1M steps.
  double reach_weight = 10.0;      ///< per m of TCP -> object distance closed, until picked
  double lift_weight = 20.0;       ///< per m the object's bottom rises towards lift_target
  double lift_target = 0.05;       ///< m of the lift progress term
  double transport_weight = 20.0;  ///< per m of object -> goal (xy) distance closed, once picked
  double success_bonus = 10.0;
  double effort_weight = 0.001;    ///< per step per unit of vx^2 + vy^2 + vz^2
  /// Reward charged on the step of a collision with a pillar (env option `collision_penalty`),
  /// which ends the episode with cost 1, as on driving.
  double collision_penalty = 10.0;

  double control_dt() const { return physics_dt * physics_substeps; }
  /// Height (m) of the head body's centre above the fingertips.
  double head_above_tcp() const { return finger_length + 0.5 * head_size_z; }
};

/// How one condition draws the episode's context. Uniform ranges are [lo, hi].
struct ConditionParams {
  std::string name;
  std::string description;
  /// object_mass = mass_lo + supplier_mass_coef * supplier + U(0, mass_span). The coefficient
  /// is the confounding path (non-zero only in train): the latent supplier also sets the marker.
  double supplier_mass_coef = 0.0;
  double mass_lo = 0.3, mass_span = 0.8;  ///< kg
  double grip_force_limit = 20.0;  ///< N, the finger motors' force limit (hydraulic failure: -40%)
  double actuator_noise = 0.0;     ///< sd of the multiplicative gain on applied motor forces
  int pillar_count = 2;
  double pillar_speed_lo = 0.04, pillar_speed_hi = 0.08;  ///< m/s, peak speed, uniform
};

/// Marker mechanism (every condition): marker = marker_base + marker_per_supplier * supplier
/// + U(-marker_noise, marker_noise). The marker causes nothing.
struct MarkerModel {
  double base = 0.2, per_supplier = 0.6, noise = 0.1;
};

/// The default sd of actuator_noise (env option `actuator_noise_sd`).
inline constexpr double kDefaultActuatorNoise = 0.15;

/// The conditions, default ("train") first; `actuator_noise_sd` sets actuator_noise's sd.
std::vector<ConditionParams> make_conditions(double actuator_noise_sd = kDefaultActuatorNoise);
/// The condition named `name` (default noise sd); throws cpo::InputError listing the known names.
ConditionParams condition_params(const std::string& name, double actuator_noise_sd = kDefaultActuatorNoise);
/// The names of the conditions, default first.
std::vector<std::string> condition_names();

}  // namespace cpo::envs::manipulation
