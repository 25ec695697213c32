#pragma once
/// The manipulation tier's structural causal model (18 variables): context (the latent supplier,
/// the object's mass, marker and friction, the actuators), the state an agent senses, the action,
/// and what the action causes within one step (grip force, slip, collision risk, reward). The
/// mechanisms are the functions the simulator runs: the applied grip force is computed by
/// grip_force() and handed to ODE's finger motors, the reference controller's lift and grip laws
/// are reference_lift() / reference_grip(); the same functions are registered as `custom` SCM
/// mechanisms, so the exported SCM is the one that generates the episodes.
#include <array>
#include <cstddef>
#include <nlohmann/json.hpp>

#include "envs/manipulation/params.hpp"
#include "scm/values.hpp"

namespace cpo::envs::manipulation {

/// Every SCM variable, in the order of ground_truth_scm()["variables"] and of scm_values().
enum class Var : int {
  // Context, drawn at reset (actuator_gain: every step).
  supplier, object_mass, object_marker, object_friction, grip_force_limit, actuator_gain,
  // State at the decision (simulated; their mechanisms are sampling priors).
  object_held, gripper_vz, obstacle_distance, hazard_distance,
  // Action.
  vx, vy, vz, grip,
  // What the action causes over the next step.
  grip_force, slip, collision_risk, step_reward
};

constexpr int index(Var var) { return static_cast<int>(var); }
inline constexpr int kVarCount = index(Var::step_reward) + 1;

/// One value per SCM variable, indexed by Var.
using Values = scm::VarValues<Var, kVarCount>;

/// Name of a variable as it appears in the SCM spec.
const char* var_name(Var var);

/// The reference controller's laws (it knows the object and the force limits: true causes only).
struct ReferenceModel {
  double grip_safety = 1.5;     ///< the grip squeezes this many times the force the lift needs
  double lift_accel = 3.0;      ///< m/s^2, nominal lift (and carry) acceleration
  double lift_safety = 1.3;     ///< the lift's acceleration keeps this margin to slipping
  double grip_min = 0.4;        ///< lowest grip command while holding
  double accel_min = 0.2;       ///< m/s^2, the slowest ramp (a lift that cannot be made safe)
  double approach_accel = 3.0;  ///< m/s^2, planar ramp when not carrying
  double cruise = 0.8;          ///< planar speed, fraction of max_speed_xy
  double position_gain = 4.0;   ///< 1/s, planar and vertical P gain on the target error
  double grasp_height = 0.008;  ///< m, TCP height when closing on the object
  double approach_height = 0.075;  ///< m, TCP height for moves without the object
  double travel_height = 0.1;   ///< m, TCP height while carrying
  double lift_clearance = 0.03;  ///< m the object's bottom rises before moving sideways
  double place_speed = 0.25;    ///< fraction of max_speed_z when lowering the object
  double align_tolerance = 0.006;  ///< m, xy error to descend / close / place
  double open_margin = 0.02;    ///< m of jaw gap beyond the object's size before descending
  int contact_steps = 5;        ///< steps of contact with both fingers before the lift
  /// The jaws are seated when their gap is within this of the object's size: a cube grasped
  /// turned about z (up to 0.2 rad at the start) is held across its edges, gap > size, and
  /// snaps square in the fingers later, losing the grasp in the air. The reference keeps
  /// closing at full force until seated.
  double seat_tolerance = 0.002;  ///< m
  int seat_steps = 25;          ///< steps of closing without seating before it opens and grasps again
  double place_hold = 0.02;     ///< m, xy error up to which a descent to place continues
  double hazard_margin = 0.02;  ///< m kept between the footprint and a hazard
  double pillar_margin = 0.015;  ///< m kept between the footprint and a pillar
  double pillar_horizon = 2.0;  ///< s a planned path is checked against the pillars
  double pillar_dt = 0.04;      ///< s, time step of the check
  double waypoint_reached = 0.02;  ///< m
};

/// Horizon, weights and nominal speeds of the outcome nodes.
struct OutcomeModel {
  double risk_horizon = 1.0;    ///< s of the collision risk's time-to-contact
  double slip_penalty = 2.0;    ///< step_reward per slip
  double risk_weight = 2.0;     ///< step_reward per unit collision_risk
};

/// Applied grip force (N): max(grip, 0) x limit x max(gain, 0). The simulator sets the finger
/// motors' force limit to exactly this.
double grip_force(double grip, double limit_n, double gain);
/// Vertical acceleration (m/s^2) of the head in the substep that takes it from `gripper_vz` to
/// the commanded vz (velocity motors reach their target in one step), capped by the z motor.
double lift_acceleration(const WorldParams& world, double vz_command, double gripper_vz, double mass_kg);
/// 1 when the held object needs more friction than the fingers give: m (g + a) > 2 mu F.
double slip(const WorldParams& world, double held, double grip_force_n, double mass_kg, double friction,
            double gripper_vz, double vz_command);
/// The reference grip while holding: the force grip_safety m (g + lift_accel) / (2 mu) as a
/// fraction of the limit, within [grip_min, 1]; 0 (the plan decides) while not holding.
double reference_grip(const ReferenceModel& model, const WorldParams& world, double held, double limit_n,
                      double mass_kg, double friction);
/// The largest lift acceleration (m/s^2) the reference grip holds with margin lift_safety,
/// within [accel_min, lift_accel].
double safe_lift_acceleration(const ReferenceModel& model, const WorldParams& world, double limit_n,
                              double mass_kg, double friction);
/// The reference lift while holding: vz ramps from gripper_vz by safe_lift_acceleration per
/// physics step, up to 1; 0 (the plan decides) while not holding.
double reference_lift(const ReferenceModel& model, const WorldParams& world, double held, double gripper_vz,
                      double limit_n, double mass_kg, double friction);
/// Risk (0..1) of a cost event within the horizon: the larger of 1 - time-to-contact / horizon
/// for the nearest pillar (closing at the planar speed plus the pillars' peak speed) and for
/// the nearest hazard (1 inside it). Distances are from the TCP axis; the footprint is
/// gripper_radius for pillars and the TCP for hazards.
double collision_risk(const WorldParams& world, const OutcomeModel& model, double pillar_speed, double vx,
                      double vy, double obstacle_distance_m, double hazard_distance_m);
/// The SCM's step reward: effort, slip and risk charges (the task progress lies outside it).
double step_reward(const WorldParams& world, const OutcomeModel& model, double vx, double vy, double vz,
                   double slip_value, double risk);

/// Fills grip_force, slip, collision_risk and step_reward from the other variables (the action
/// as given), with the condition's nominal pillar speed.
void derive_values(const WorldParams& world, const ConditionParams& condition, Values& values);

/// The ground-truth SCM of `condition` in the DESIGN.md §3 spec format.
nlohmann::json ground_truth_scm_json(const WorldParams& world, const ConditionParams& condition);

/// Registers the tier's custom mechanisms with the SCM engine (idempotent).
void register_manipulation_mechanisms();

}  // namespace cpo::envs::manipulation
