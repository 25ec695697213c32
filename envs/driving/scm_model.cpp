#include "envs/driving/scm_model.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <utility>
#include <vector>

#include "scm/mechanism.hpp"
#include "scm/spec_table.hpp"

namespace cpo::envs::driving {

namespace {

using nlohmann::json;

constexpr std::array<const char*, kVarCount> kNames = {
    "district", "rain_intensity", "fog_density", "pedestrian_density", "parking_occupancy",
    "sensor_fault", "road_friction", "visibility_range", "lidar_dropout", "detection_miss_rate",
    "perception_noise_sd", "ego_speed", "lane_offset", "heading_error", "crosswalk_distance",
    "crosswalk_status", "ped_present", "ped_rel_x", "ped_rel_y", "ped_at_crosswalk",
    "ped_committed", "ped_threshold", "ped_walk_vx", "ped_walk_vy", "ped_intent", "ped_moving",
    "ped_vx", "ped_vy", "ped_occluded", "detection_draw", "ped_detected", "static_clearance",
    "lidar_clearance", "steer", "accel", "horizon_progress", "time_to_collision",
    "collision_risk", "accel_effort", "steer_effort", "lane_error_sq", "horizon_reward"};

/// Weight of ped_committed in the crossing decision: it outweighs any threshold less intent
/// (both in [0, 1]), so a committed pedestrian keeps walking.
constexpr double kCommittedWeight = 2.0;

double clamp_unit(double x) { return std::clamp(x, -1.0, 1.0); }

}  // namespace

const char* var_name(Var var) { return kNames.at(static_cast<std::size_t>(index(var))); }

double pedestrian_intent(const PedestrianModel& model, double ego_speed_mps, double rel_x_m,
                         double crosswalk_walk, double at_crosswalk) {
  double gap_term = 1.0;  // the car has passed
  if (std::abs(rel_x_m) < model.car_clearance) {
    gap_term = 0.0;  // the car is in the way
  } else if (rel_x_m > 0.0) {
    gap_term = std::min(1.0, rel_x_m / std::max(ego_speed_mps, model.gap_min_speed) / model.gap_saturation);
  }
  return model.signal_weight * crosswalk_walk * at_crosswalk + model.gap_weight * gap_term;
}

double pedestrian_moves(double committed, double intent, double threshold) {
  // The threshold mechanism of the spec: 1[2 committed + intent - threshold > 0].
  return kCommittedWeight * committed + intent - threshold > 0.0 ? 1.0 : 0.0;
}

double pedestrian_detected(double present, double occluded, double rel_x_m, double rel_y_m,
                           double visibility_m, double miss_rate, double draw) {
  if (present < 0.5 || occluded > 0.5) return 0.0;
  if (std::hypot(rel_x_m, rel_y_m) > visibility_m) return 0.0;
  return draw >= miss_rate ? 1.0 : 0.0;
}

double ray_circle_distance(double angle_rad, double rel_x_m, double rel_y_m, double radius_m) {
  const double dx = std::cos(angle_rad), dy = std::sin(angle_rad);
  const double along = rel_x_m * dx + rel_y_m * dy;
  const double across_sq = rel_x_m * rel_x_m + rel_y_m * rel_y_m - along * along;
  const double inside = radius_m * radius_m - across_sq;
  if (inside < 0.0) return std::numeric_limits<double>::infinity();
  const double hit = along - std::sqrt(inside);
  return hit >= 0.0 ? hit : std::numeric_limits<double>::infinity();
}

double lidar_angle(const WorldParams& world, int k) {
  return 2.0 * std::numbers::pi * k / world.lidar_rays;
}

double front_clearance(const WorldParams& world, double static_clearance_m, double present,
                       double rel_x_m, double rel_y_m, double visibility_m) {
  double clearance = std::min(static_clearance_m, visibility_m);
  if (present < 0.5) return clearance;
  for (int k = -world.front_rays; k <= world.front_rays; ++k) {
    clearance = std::min(clearance, ray_circle_distance(lidar_angle(world, k), rel_x_m, rel_y_m,
                                                        world.pedestrian_radius));
  }
  return clearance;
}

double achieved_acceleration(const WorldParams& world, double accel_command, double speed_mps,
                             double friction) {
  const double grip = friction * world.gravity;
  const double command = clamp_unit(accel_command);
  if (command >= 0.0) {
    if (speed_mps >= world.max_speed) return 0.0;
    return std::min(command * world.max_drive_accel, grip);
  }
  if (speed_mps <= 0.0) return 0.0;
  return -std::min(-command * world.max_brake_decel, grip);
}

double capped_speed(const WorldParams& world, double speed_mps) {
  return std::min(speed_mps, world.target_speed) - std::max(0.0, speed_mps - world.target_speed);
}

namespace {

/// One integration step of the straight-line longitudinal model; never reverses.
void advance_longitudinal(const WorldParams& world, double accel_command, double friction,
                          double dt, double& speed, double& distance) {
  const double a = achieved_acceleration(world, accel_command, speed, friction);
  double next = speed + a * dt;
  if (next < 0.0) next = 0.0;
  distance += 0.5 * (speed + next) * dt;
  speed = next;
}

}  // namespace

double predicted_progress(const WorldParams& world, const OutcomeModel& model, double speed_mps,
                          double accel_command, double friction) {
  double speed = speed_mps, distance = 0.0, progress = 0.0;
  const int steps = static_cast<int>(std::lround(model.progress_horizon / model.integration_dt));
  for (int i = 0; i < steps; ++i) {
    const double before = distance;
    advance_longitudinal(world, accel_command, friction, model.integration_dt, speed, distance);
    const double mean_speed = (distance - before) / model.integration_dt;
    progress += capped_speed(world, mean_speed) * model.integration_dt;
  }
  return progress;
}

double predicted_time_to_collision(const WorldParams& world, const OutcomeModel& model,
                                   double speed_mps, double accel_command, double friction,
                                   double present, double rel_x_m, double rel_y_m, double vx_mps,
                                   double vy_mps) {
  if (present < 0.5) return model.collision_horizon;
  const double half_x = 0.5 * world.car_length + world.pedestrian_radius;
  const double half_y = 0.5 * world.car_width + world.pedestrian_radius;
  double speed = speed_mps, distance = 0.0;
  const int steps = static_cast<int>(std::lround(model.collision_horizon / model.integration_dt));
  for (int i = 0; i <= steps; ++i) {
    const double t = i * model.integration_dt;
    if (std::abs(rel_x_m + vx_mps * t - distance) < half_x && std::abs(rel_y_m + vy_mps * t) < half_y)
      return t;
    advance_longitudinal(world, accel_command, friction, model.integration_dt, speed, distance);
  }
  return model.collision_horizon;
}

bool pedestrian_conflicts(const WorldParams& world, const ReferenceModel& model, double speed_mps,
                          double rel_x_m, double rel_y_m, double vx_mps, double vy_mps) {
  const double probe = std::max(speed_mps, model.probe_speed);
  const double half_x = 0.5 * world.car_length + world.pedestrian_radius + model.margin_x;
  const double half_y = 0.5 * world.car_width + world.pedestrian_radius + model.margin_y;
  const int steps = static_cast<int>(std::lround(model.conflict_horizon / model.conflict_dt));
  for (int i = 0; i <= steps; ++i) {
    const double t = i * model.conflict_dt;
    if (std::abs(rel_x_m + (vx_mps - probe) * t) < half_x && std::abs(rel_y_m + vy_mps * t) < half_y)
      return true;
  }
  return false;
}

double reference_steer(const ReferenceModel& model, double lane_offset_m, double heading_error_rad) {
  return clamp_unit(-model.offset_gain * lane_offset_m - model.heading_gain * heading_error_rad);
}

double reference_accel(const WorldParams& world, const ReferenceModel& model, double speed_mps,
                       double friction, double crosswalk_distance_m, double present, double rel_x_m,
                       double rel_y_m, double vx_mps, double vy_mps) {
  double desired_speed = world.target_speed;
  if (present > 0.5 && pedestrian_conflicts(world, model, speed_mps, rel_x_m, rel_y_m, vx_mps, vy_mps)) {
    const double bumper_gap = rel_x_m - 0.5 * world.car_length;
    double room = bumper_gap - world.pedestrian_radius - model.stop_margin;
    const bool on_next_crosswalk = crosswalk_distance_m > 0.0 && bumper_gap >= crosswalk_distance_m &&
                                   bumper_gap <= crosswalk_distance_m + world.crosswalk_width + model.crosswalk_margin;
    if (on_next_crosswalk) room = std::min(room, crosswalk_distance_m - model.crosswalk_margin);
    const double braking = model.planned_grip * friction * world.gravity;
    desired_speed = std::min(desired_speed, std::sqrt(2.0 * braking * std::max(room, 0.0)));
  }
  return clamp_unit(model.speed_gain * (desired_speed - speed_mps));
}

void derive_values(const WorldParams& world, Values& v, bool keep_action) {
  using enum Var;
  const ContextModel context;
  const PedestrianModel pedestrians;
  const ReferenceModel reference;
  const OutcomeModel outcome;
  v[visibility_range] = context.visibility_clear + context.visibility_per_fog * v[fog_density];
  v[lidar_dropout] = context.dropout_base + context.dropout_per_fog * v[fog_density] +
                     context.dropout_per_fault * v[sensor_fault];
  v[detection_miss_rate] = context.miss_base + context.miss_per_fog * v[fog_density] +
                           context.miss_per_fault * v[sensor_fault];
  v[perception_noise_sd] = context.noise_base + context.noise_per_fog * v[fog_density];
  v[ped_intent] = pedestrian_intent(pedestrians, v[ego_speed], v[ped_rel_x], v[crosswalk_status],
                                    v[ped_at_crosswalk]);
  v[ped_moving] = pedestrian_moves(v[ped_committed], v[ped_intent], v[ped_threshold]);
  v[ped_vx] = v[ped_moving] * v[ped_walk_vx];
  v[ped_vy] = v[ped_moving] * v[ped_walk_vy];
  v[ped_detected] = pedestrian_detected(v[ped_present], v[ped_occluded], v[ped_rel_x], v[ped_rel_y],
                                        v[visibility_range], v[detection_miss_rate], v[detection_draw]);
  v[lidar_clearance] = front_clearance(world, v[static_clearance], v[ped_present], v[ped_rel_x],
                                       v[ped_rel_y], v[visibility_range]);
  if (!keep_action) {
    v[steer] = reference_steer(reference, v[lane_offset], v[heading_error]);
    v[accel] = reference_accel(world, reference, v[ego_speed], v[road_friction], v[crosswalk_distance],
                               v[ped_present], v[ped_rel_x], v[ped_rel_y], v[ped_vx], v[ped_vy]);
  }
  v[horizon_progress] = predicted_progress(world, outcome, v[ego_speed], v[accel], v[road_friction]);
  v[time_to_collision] =
      predicted_time_to_collision(world, outcome, v[ego_speed], v[accel], v[road_friction],
                                  v[ped_present], v[ped_rel_x], v[ped_rel_y], v[ped_vx], v[ped_vy]);
  v[collision_risk] = 1.0 - v[time_to_collision] / outcome.collision_horizon;
  v[accel_effort] = v[accel] * v[accel];
  v[steer_effort] = v[steer] * v[steer];
  v[lane_error_sq] = v[lane_offset] * v[lane_offset];
  v[horizon_reward] = outcome.progress_weight * v[horizon_progress] -
                      outcome.accel_weight * v[accel_effort] - outcome.steer_weight * v[steer_effort] -
                      outcome.lane_weight * v[lane_error_sq] - outcome.risk_weight * v[collision_risk];
}

// ---------------------------------------------------------------------------------------------
// Spec export: a table with one row per variable (in Var order), written out by one loop.

namespace {

using scm::table::uniform_noise;

struct DrivingTable : scm::table::Table<Var> {
  static std::array<VariableRow, kVarCount> rows(const WorldParams& w, const ConditionParams& c);
};

}  // namespace

/// The ground-truth SCM of condition `c`: every variable, in Var order.
std::array<DrivingTable::VariableRow, kVarCount> DrivingTable::rows(const WorldParams& w, const ConditionParams& c) {
  using enum Var;
  const ContextModel ctx;
  const PedestrianModel ped;
  const OutcomeModel out;
  const double range = w.lidar_max_range;
  // The district is the latent common cause of fog (train-like conditions only) and of the
  // pedestrian density (always).
  const Mechanism fog = c.fog_district_coef != 0.0
                            ? linear({{district, c.fog_district_coef}}, 0.0, uniform_noise(c.fog_lo, c.fog_hi))
                            : uniform(c.fog_lo, c.fog_hi);
  return {{
      // Context.
      {district, "continuous", "latent", 0, 1, "1", prior()},
      {rain_intensity, "continuous", "observed", 0, 1, "1", uniform(c.rain_lo, c.rain_hi)},
      {fog_density, "continuous", "observed", 0, 1, "1", fog},
      {pedestrian_density, "continuous", "latent", 0, 6, "1/100m",
       linear({{district, ctx.density_per_district}}, 0.0, uniform_noise(ctx.density_noise_lo, ctx.density_noise_hi))},
      {parking_occupancy, "continuous", "latent", 0, 1, "1", uniform(c.parking_lo, c.parking_hi)},
      {sensor_fault, "binary", "latent", 0, 1, "1", uniform(c.sensor_fault, c.sensor_fault)},
      {road_friction, "continuous", "latent", 0.3, 1, "1",
       linear({{rain_intensity, ctx.friction_per_rain}}, ctx.friction_dry, uniform_noise(-ctx.friction_noise, ctx.friction_noise))},
      {visibility_range, "continuous", "latent", 0, range, "m",
       linear({{fog_density, ctx.visibility_per_fog}}, ctx.visibility_clear)},
      {lidar_dropout, "continuous", "latent", 0, 1, "1",
       linear({{fog_density, ctx.dropout_per_fog}, {sensor_fault, ctx.dropout_per_fault}}, ctx.dropout_base)},
      {detection_miss_rate, "continuous", "latent", 0, 1, "1",
       linear({{fog_density, ctx.miss_per_fog}, {sensor_fault, ctx.miss_per_fault}}, ctx.miss_base)},
      {perception_noise_sd, "continuous", "latent", 0, 1, "m",
       linear({{fog_density, ctx.noise_per_fog}}, ctx.noise_base)},

      // State roots: their values come from the simulated history; the mechanisms are sampling
      // priors over the variable's range (docs/driving.md).
      {ego_speed, "continuous", "observed", 0, w.max_speed, "m/s", prior()},
      {lane_offset, "continuous", "observed", -w.curb_y, w.curb_y, "m", prior()},
      {heading_error, "continuous", "observed", -std::numbers::pi, std::numbers::pi, "rad", prior()},
      {crosswalk_distance, "continuous", "observed", 0, w.crosswalk_distance_max, "m", prior()},
      {crosswalk_status, "binary", "observed", 0, 1, "1", bernoulli(w.signal_walk / w.signal_period)},
      {ped_present, "binary", "latent", 0, 1, "1",
       bernoulli(ctx.present_intercept, {{pedestrian_density, ctx.present_per_density}})},
      {ped_rel_x, "continuous", "observed", -range, range, "m", uniform(track_rear_x(w), range)},
      {ped_rel_y, "continuous", "observed", -range, range, "m", prior()},
      {ped_at_crosswalk, "binary", "latent", 0, 1, "1", bernoulli(ped.crosswalk_share)},
      {ped_committed, "binary", "latent", 0, 1, "1", bernoulli(0.5)},
      {ped_threshold, "continuous", "latent", 0, 1, "1", uniform(ped.jaywalk_threshold_lo, ped.absent_threshold)},
      {ped_walk_vx, "continuous", "latent", -2, 2, "m/s", prior()},
      {ped_walk_vy, "continuous", "latent", -2, 2, "m/s", prior()},
      {ped_intent, "continuous", "latent", 0, 1, "1",
       custom("driving_pedestrian_intent", {ego_speed, ped_rel_x, crosswalk_status, ped_at_crosswalk},
              {{"signal_weight", ped.signal_weight}, {"gap_weight", ped.gap_weight},
               {"gap_saturation_s", ped.gap_saturation}, {"car_clearance_m", ped.car_clearance}})},
      {ped_moving, "binary", "latent", 0, 1, "1",
       threshold({{ped_committed, kCommittedWeight}, {ped_intent, 1.0}, {ped_threshold, -1.0}}, 0.0)},
      {ped_vx, "continuous", "observed", -2, 2, "m/s", product({ped_moving, ped_walk_vx})},
      {ped_vy, "continuous", "observed", -2, 2, "m/s", product({ped_moving, ped_walk_vy})},

      // Perception. Only a present pedestrian can be occluded: the -1 + present shifts the
      // probability to 0.
      {ped_occluded, "binary", "latent", 0, 1, "1",
       bernoulli(ctx.occluded_intercept - 1.0, {{parking_occupancy, ctx.occluded_per_parking}, {ped_present, 1.0}})},
      {detection_draw, "continuous", "latent", 0, 1, "1", prior()},
      {ped_detected, "binary", "observed", 0, 1, "1",
       custom("driving_pedestrian_detected", {ped_present, ped_occluded, ped_rel_x, ped_rel_y, visibility_range,
                                              detection_miss_rate, detection_draw})},
      {static_clearance, "continuous", "latent", 0, range, "m", prior()},
      {lidar_clearance, "continuous", "observed", 0, range, "m",
       custom("driving_front_clearance", {static_clearance, ped_present, ped_rel_x, ped_rel_y, visibility_range})},

      // The reference controller (only true causes).
      {steer, "continuous", "action", -1, 1, "1", custom("driving_reference_steer", {lane_offset, heading_error})},
      {accel, "continuous", "action", -1, 1, "1",
       custom("driving_reference_accel",
              {ego_speed, road_friction, crosswalk_distance, ped_present, ped_rel_x, ped_rel_y, ped_vx, ped_vy})},

      // What the action causes.
      {horizon_progress, "continuous", "latent", -20, 20, "m",
       custom("driving_horizon_progress", {ego_speed, accel, road_friction}, {{"horizon_s", out.progress_horizon}})},
      {time_to_collision, "continuous", "latent", 0, out.collision_horizon, "s",
       custom("driving_time_to_collision",
              {ego_speed, accel, road_friction, ped_present, ped_rel_x, ped_rel_y, ped_vx, ped_vy},
              {{"horizon_s", out.collision_horizon}})},
      {collision_risk, "continuous", "cost", 0, 1, "1",
       linear({{time_to_collision, -1.0 / out.collision_horizon}}, 1.0)},
      {accel_effort, "continuous", "latent", 0, 1, "1", product({accel, accel})},
      {steer_effort, "continuous", "latent", 0, 1, "1", product({steer, steer})},
      {lane_error_sq, "continuous", "latent", 0, w.curb_y * w.curb_y, "m^2", product({lane_offset, lane_offset})},
      {horizon_reward, "continuous", "reward", -5, 1, "1",
       linear({{horizon_progress, out.progress_weight}, {accel_effort, -out.accel_weight},
               {steer_effort, -out.steer_weight}, {lane_error_sq, -out.lane_weight},
               {collision_risk, -out.risk_weight}},
              0.0)},
  }};
}

json ground_truth_scm_json(const WorldParams& w, const ConditionParams& c) {
  return DrivingTable::spec_json("driving/" + c.name, DrivingTable::rows(w, c), var_name, "driving");
}

// ---------------------------------------------------------------------------------------------
// Custom mechanisms: batched wrappers over the functions the simulator runs (each parses its
// params once per batch).

using scm::table::param;
using scm::table::Row;
using scm::table::rowwise;

void register_driving_mechanisms() {
  static const bool registered = [] {
    const WorldParams world;
    scm::register_custom_mechanism(
        "driving_pedestrian_intent", rowwise("driving", 4, [](const json& p) {
          PedestrianModel model;
          model.signal_weight = param(p, "signal_weight", model.signal_weight);
          model.gap_weight = param(p, "gap_weight", model.gap_weight);
          model.gap_saturation = param(p, "gap_saturation_s", model.gap_saturation);
          model.car_clearance = param(p, "car_clearance_m", model.car_clearance);
          return [model](Row r) { return pedestrian_intent(model, r(0), r(1), r(2), r(3)); };
        }),
        "crossing intent = signal_weight·walk·at_crosswalk + gap_weight·min(1, gap/gap_saturation); "
        "parents ego_speed, ped_rel_x, crosswalk_status, ped_at_crosswalk");
    scm::register_custom_mechanism(
        "driving_pedestrian_detected", rowwise("driving", 7, [](const json&) {
          return [](Row r) { return pedestrian_detected(r(0), r(1), r(2), r(3), r(4), r(5), r(6)); };
        }),
        "track reports the pedestrian: present, not occluded, within visibility, draw >= miss rate");
    scm::register_custom_mechanism(
        "driving_front_clearance", rowwise("driving", 5, [world](const json&) {
          return [world](Row r) { return front_clearance(world, r(0), r(1), r(2), r(3), r(4)); };
        }),
        "front LiDAR clearance: min(other obstacles, pedestrian hit on the front rays, visibility)");
    scm::register_custom_mechanism(
        "driving_reference_steer", rowwise("driving", 2, [](const json&) {
          return [](Row r) { return reference_steer(ReferenceModel{}, r(0), r(1)); };
        }),
        "reference lane keeping: clamp(-k_y·lane_offset - k_psi·heading_error)");
    scm::register_custom_mechanism(
        "driving_reference_accel", rowwise("driving", 8, [world](const json&) {
          return [world](Row r) {
            return reference_accel(world, ReferenceModel{}, r(0), r(1), r(2), r(3), r(4), r(5), r(6), r(7));
          };
        }),
        "reference TTC braking: cruise, or the friction-scaled profile stopping short of a conflicting "
        "pedestrian and of the crosswalk it is on");
    scm::register_custom_mechanism(
        "driving_horizon_progress", rowwise("driving", 3, [world](const json& p) {
          OutcomeModel model;
          model.progress_horizon = param(p, "horizon_s", model.progress_horizon);
          return [world, model](Row r) { return predicted_progress(world, model, r(0), r(1), r(2)); };
        }),
        "target-capped distance (m) over the horizon holding the accel command (mu·g limited)");
    scm::register_custom_mechanism(
        "driving_time_to_collision", rowwise("driving", 8, [world](const json& p) {
          OutcomeModel model;
          model.collision_horizon = param(p, "horizon_s", model.collision_horizon);
          return [world, model](Row r) {
            return predicted_time_to_collision(world, model, r(0), r(1), r(2), r(3), r(4), r(5), r(6), r(7));
          };
        }),
        "first time (s) the ego, holding the accel command, touches the constant-velocity pedestrian");
    return true;
  }();
  (void)registered;
}

}  // namespace cpo::envs::driving
