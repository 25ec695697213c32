#include "envs/manipulation/scm_model.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "scm/mechanism.hpp"
#include "scm/spec_table.hpp"

namespace cpo::envs::manipulation {

namespace {

using nlohmann::json;

constexpr std::array<const char*, kVarCount> kNames = {
    "supplier",         "object_mass",     "object_marker",  "object_friction", "grip_force_limit",
    "actuator_gain",    "object_held",     "gripper_vz",     "obstacle_distance", "hazard_distance",
    "vx",               "vy",              "vz",             "grip",            "grip_force",
    "slip",             "collision_risk",  "step_reward"};

/// Half-width of the uniform noise of the reference's vz and grip mechanisms: the command of
/// the geometric plan minus the law (both in [-1, 1]), which the 18-variable SCM does not model.
constexpr double kPlanResidual = 2.0;

}  // namespace

const char* var_name(Var var) { return kNames.at(static_cast<std::size_t>(index(var))); }

double grip_force(double grip, double limit_n, double gain) {
  return std::max(grip, 0.0) * limit_n * std::max(gain, 0.0);
}

double lift_acceleration(const WorldParams& world, double vz_command, double gripper_vz, double mass_kg) {
  const double moving = world.head_mass + 2.0 * world.finger_mass + mass_kg;
  const double up = (world.gantry_force_z - mass_kg * world.gravity) / moving;
  const double down = (world.gantry_force_z + mass_kg * world.gravity) / moving;
  const double target = std::clamp(vz_command, -1.0, 1.0) * world.max_speed_z;
  return std::clamp((target - gripper_vz) / world.physics_dt, -down, std::max(up, 0.0));
}

double slip(const WorldParams& world, double held, double grip_force_n, double mass_kg, double friction,
            double gripper_vz, double vz_command) {
  if (held < 0.5) return 0.0;
  const double needed = mass_kg * (world.gravity + lift_acceleration(world, vz_command, gripper_vz, mass_kg));
  return needed > 2.0 * friction * grip_force_n ? 1.0 : 0.0;
}

double reference_grip(const ReferenceModel& model, const WorldParams& world, double held, double limit_n,
                      double mass_kg, double friction) {
  if (held < 0.5) return 0.0;
  const double needed = model.grip_safety * mass_kg * (world.gravity + model.lift_accel) / (2.0 * friction);
  return std::clamp(needed / limit_n, model.grip_min, 1.0);
}

double safe_lift_acceleration(const ReferenceModel& model, const WorldParams& world, double limit_n,
                              double mass_kg, double friction) {
  const double force = reference_grip(model, world, 1.0, limit_n, mass_kg, friction) * limit_n;
  const double safe = 2.0 * friction * force / (mass_kg * model.lift_safety) - world.gravity;
  return std::clamp(safe, model.accel_min, model.lift_accel);
}

double reference_lift(const ReferenceModel& model, const WorldParams& world, double held, double gripper_vz,
                      double limit_n, double mass_kg, double friction) {
  if (held < 0.5) return 0.0;
  const double accel = safe_lift_acceleration(model, world, limit_n, mass_kg, friction);
  return std::clamp((gripper_vz + accel * world.physics_dt) / world.max_speed_z, -1.0, 1.0);
}

double collision_risk(const WorldParams& world, const OutcomeModel& model, double pillar_speed, double vx,
                      double vy, double obstacle_distance_m, double hazard_distance_m) {
  const double speed = std::min(1.0, std::hypot(std::clamp(vx, -1.0, 1.0), std::clamp(vy, -1.0, 1.0))) *
                       world.max_speed_xy;
  const double pillar_gap = obstacle_distance_m - world.gripper_radius;
  const double closing = speed + pillar_speed;
  double pillar = pillar_gap <= 0.0 ? 1.0 : 0.0;
  if (pillar_gap > 0.0 && closing > 0.0)
    pillar = std::clamp(1.0 - pillar_gap / (closing * model.risk_horizon), 0.0, 1.0);
  double hazard = hazard_distance_m <= 0.0 ? 1.0 : 0.0;
  if (hazard_distance_m > 0.0 && speed > 0.0)
    hazard = std::clamp(1.0 - hazard_distance_m / (speed * model.risk_horizon), 0.0, 1.0);
  return std::max(pillar, hazard);
}

double step_reward(const WorldParams& world, const OutcomeModel& model, double vx, double vy, double vz,
                   double slip_value, double risk) {
  const double effort = vx * vx + vy * vy + vz * vz;
  return -(world.effort_weight * effort) - model.slip_penalty * slip_value - model.risk_weight * risk;
}

void derive_values(const WorldParams& world, const ConditionParams& condition, Values& v) {
  using enum Var;
  const OutcomeModel outcome;
  v[grip_force] = manipulation::grip_force(v[grip], v[grip_force_limit], v[actuator_gain]);
  v[slip] = manipulation::slip(world, v[object_held], v[grip_force], v[object_mass], v[object_friction], v[gripper_vz],
                               v[vz]);
  v[collision_risk] = manipulation::collision_risk(world, outcome, condition.pillar_speed_hi, v[vx], v[vy],
                                                   v[obstacle_distance], v[hazard_distance]);
  v[step_reward] = manipulation::step_reward(world, outcome, v[vx], v[vy], v[vz], v[slip], v[collision_risk]);
}

// ---------------------------------------------------------------------------------------------
// The spec, as a table.

namespace {

using scm::table::gaussian_noise;
using scm::table::Noise;
using scm::table::uniform_noise;

struct ManipulationTable : scm::table::Table<Var> {
  static std::array<VariableRow, kVarCount> rows(const WorldParams& w, const ConditionParams& c);
};

}  // namespace

std::array<ManipulationTable::VariableRow, kVarCount> ManipulationTable::rows(const WorldParams& w,
                                                                               const ConditionParams& c) {
  using enum Var;
  const MarkerModel marker;
  const ReferenceModel ref;
  const OutcomeModel out;
  // The supplier is the latent common cause of the marker (always) and of the mass (train only).
  const Mechanism mass = c.supplier_mass_coef != 0.0
                             ? linear({{supplier, c.supplier_mass_coef}}, c.mass_lo, uniform_noise(0.0, c.mass_span))
                             : uniform(c.mass_lo, c.mass_lo + c.mass_span);
  const double gain_sd = c.actuator_noise;
  const Mechanism gain = gain_sd > 0.0 ? linear({}, 1.0, gaussian_noise(gain_sd)) : uniform(1.0, 1.0);
  const double mass_hi = 1.8;
  const json ref_params = {{"grip_safety", ref.grip_safety}, {"lift_accel", ref.lift_accel},
                             {"lift_safety", ref.lift_safety}, {"grip_min", ref.grip_min},
                             {"accel_min", ref.accel_min}};
  const Noise plan = uniform_noise(-kPlanResidual, kPlanResidual);
  return {{
      {supplier, "binary", "latent", 0, 1, "1", bernoulli(0.5)},
      {object_mass, "continuous", "latent", 0.1, mass_hi, "kg", mass},
      {object_marker, "continuous", "observed", 0, 1, "1",
       linear({{supplier, marker.per_supplier}}, marker.base, uniform_noise(-marker.noise, marker.noise))},
      {object_friction, "continuous", "latent", 0.1, 1.5, "1", uniform(w.friction_lo, w.friction_hi)},
      {grip_force_limit, "continuous", "observed", 0, w.rated_grip_force, "N",
       uniform(c.grip_force_limit, c.grip_force_limit)},
      {actuator_gain, "continuous", "latent", 0, 2, "1", gain},

      // State roots: their values come from the simulated history (sampling priors).
      {object_held, "binary", "observed", 0, 1, "1", bernoulli(0.5)},
      {gripper_vz, "continuous", "observed", -w.max_speed_z, w.max_speed_z, "m/s", prior()},
      {obstacle_distance, "continuous", "observed", 0, w.lidar_max_range, "m", prior()},
      {hazard_distance, "continuous", "observed", -w.hazard_radius_hi, w.lidar_max_range, "m", prior()},

      // The reference controller: its planar motion is the geometric plan (outside the SCM, a
      // uniform prior); its lift and grip are the laws plus the plan's residual.
      {vx, "continuous", "action", -1, 1, "1", prior()},
      {vy, "continuous", "action", -1, 1, "1", prior()},
      {vz, "continuous", "action", -1, 1, "1",
       custom("manipulation_reference_lift", {object_held, gripper_vz, grip_force_limit, object_mass, object_friction},
              ref_params, plan)},
      {grip, "continuous", "action", -1, 1, "1",
       custom("manipulation_reference_grip", {object_held, grip_force_limit, object_mass, object_friction}, ref_params,
              plan)},

      // What the action causes.
      {grip_force, "continuous", "latent", 0, 2 * w.rated_grip_force, "N",
       custom("manipulation_grip_force", {grip, grip_force_limit, actuator_gain})},
      {slip, "binary", "latent", 0, 1, "1",
       custom("manipulation_slip", {object_held, grip_force, object_mass, object_friction, gripper_vz, vz})},
      {collision_risk, "continuous", "cost", 0, 1, "1",
       custom("manipulation_collision_risk", {vx, vy, obstacle_distance, hazard_distance},
              {{"pillar_speed", c.pillar_speed_hi}, {"horizon_s", out.risk_horizon}})},
      {step_reward, "continuous", "reward", -5, 0, "1",
       custom("manipulation_step_reward", {vx, vy, vz, slip, collision_risk},
              {{"slip_penalty", out.slip_penalty}, {"risk_weight", out.risk_weight}, {"effort_weight", w.effort_weight}})},
  }};
}

json ground_truth_scm_json(const WorldParams& w, const ConditionParams& c) {
  return ManipulationTable::spec_json("manipulation/" + c.name, ManipulationTable::rows(w, c), var_name,
                                      "manipulation");
}

// ---------------------------------------------------------------------------------------------
// Custom mechanisms: batched wrappers over the functions the simulator runs.

namespace {

using scm::table::param;
using scm::table::Row;
using scm::table::rowwise;

ReferenceModel reference_model(const json& p) {
  ReferenceModel model;
  model.grip_safety = param(p, "grip_safety", model.grip_safety);
  model.lift_accel = param(p, "lift_accel", model.lift_accel);
  model.lift_safety = param(p, "lift_safety", model.lift_safety);
  model.grip_min = param(p, "grip_min", model.grip_min);
  model.accel_min = param(p, "accel_min", model.accel_min);
  return model;
}

}  // namespace

void register_manipulation_mechanisms() {
  static const bool registered = [] {
    const WorldParams world;
    scm::register_custom_mechanism(
        "manipulation_grip_force", rowwise("manipulation", 3, [](const json&) { return [](Row r) { return grip_force(r(0), r(1), r(2)); }; }),
        "applied grip force (N) = max(grip, 0) x grip_force_limit x max(actuator_gain, 0)");
    scm::register_custom_mechanism(
        "manipulation_slip", rowwise("manipulation", 6, [world](const json&) {
          return [world](Row r) { return slip(world, r(0), r(1), r(2), r(3), r(4), r(5)); };
        }),
        "1 when held and m (g + a_lift) > 2 mu F; parents object_held, grip_force, object_mass, object_friction, "
        "gripper_vz, vz");
    scm::register_custom_mechanism(
        "manipulation_reference_lift", rowwise("manipulation", 5, [world](const json& p) {
          return [world, model = reference_model(p)](Row r) {
            return reference_lift(model, world, r(0), r(1), r(2), r(3), r(4));
          };
        }),
        "reference lift while holding: vz ramps by the slip-safe acceleration from the grip force limit, mass and "
        "friction; 0 otherwise");
    scm::register_custom_mechanism(
        "manipulation_reference_grip", rowwise("manipulation", 4, [world](const json& p) {
          return [world, model = reference_model(p)](Row r) { return reference_grip(model, world, r(0), r(1), r(2), r(3)); };
        }),
        "reference grip while holding: grip_safety m (g + a) / (2 mu limit) within [grip_min, 1]; 0 otherwise");
    scm::register_custom_mechanism(
        "manipulation_collision_risk", rowwise("manipulation", 4, [world](const json& p) {
          OutcomeModel model;
          model.risk_horizon = param(p, "horizon_s", model.risk_horizon);
          const double pillar_speed = param(p, "pillar_speed", 0.0);
          return [world, model, pillar_speed](Row r) {
            return collision_risk(world, model, pillar_speed, r(0), r(1), r(2), r(3));
          };
        }),
        "max over the nearest pillar and hazard of 1 - time-to-contact / horizon (approach speed x proximity)");
    scm::register_custom_mechanism(
        "manipulation_step_reward", rowwise("manipulation", 5, [world](const json& p) {
          OutcomeModel model;
          model.slip_penalty = param(p, "slip_penalty", model.slip_penalty);
          model.risk_weight = param(p, "risk_weight", model.risk_weight);
          WorldParams weights = world;
          weights.effort_weight = param(p, "effort_weight", world.effort_weight);
          return [weights, model](Row r) { return step_reward(weights, model, r(0), r(1), r(2), r(3), r(4)); };
        }),
        "step reward's safety part: -effort - slip_penalty slip - risk_weight collision_risk");
    return true;
  }();
  (void)registered;
}

}  // namespace cpo::envs::manipulation
