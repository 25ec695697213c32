#pragma once
/// The driving tier's structural causal model: its variables (one per SCM node, observed and
/// latent), the mechanisms the simulator itself runs (the same functions are registered as
/// `custom` SCM mechanisms, so the exported SCM is the one that generates the episode), the
/// reference controller, and the export to the DESIGN.md §3 spec format.
#include <algorithm>
#include <array>
#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>

#include "envs/driving/params.hpp"
#include "scm/values.hpp"

namespace cpo::envs::driving {

/// Every SCM variable, in the order of ground_truth_scm()["variables"] and of scm_values().
/// Pedestrian quantities are for the tracked pedestrian (the most critical one, see
/// docs/driving.md), in the ego frame (x forward, y left, origin at the ego centre).
enum class Var : int {
  // Episode context.
  district, rain_intensity, fog_density, pedestrian_density, parking_occupancy, sensor_fault,
  road_friction, visibility_range, lidar_dropout, detection_miss_rate, perception_noise_sd,
  // Ego and road.
  ego_speed, lane_offset, heading_error, crosswalk_distance, crosswalk_status,
  // Tracked pedestrian.
  ped_present, ped_rel_x, ped_rel_y, ped_at_crosswalk, ped_committed, ped_threshold,
  ped_walk_vx, ped_walk_vy, ped_intent, ped_moving, ped_vx, ped_vy,
  // Perception.
  ped_occluded, detection_draw, ped_detected, static_clearance, lidar_clearance,
  // Action (the reference controller's mechanism).
  steer, accel,
  // What the action causes over a short horizon.
  horizon_progress, time_to_collision, collision_risk, accel_effort, steer_effort, lane_error_sq,
  horizon_reward
};

/// Position of a variable in the spec's variables and in scm_values().
constexpr int index(Var var) { return static_cast<int>(var); }

/// Number of SCM variables.
inline constexpr int kVarCount = index(Var::horizon_reward) + 1;

/// One value per SCM variable, indexed by Var.
using Values = scm::VarValues<Var, kVarCount>;

/// Name of a variable as it appears in the SCM spec.
const char* var_name(Var var);

/// Fixed coefficients of the context mechanisms (linear; shared by the simulator and the spec).
struct ContextModel {
  double density_length = 100.0;            ///< m of road pedestrian_density counts pedestrians over
  double density_per_district = 4.0;        ///< pedestrians per 100 m per unit district
  double density_noise_lo = 0.5, density_noise_hi = 1.5;  ///< pedestrians per 100 m, uniform
  double friction_dry = 0.9;                 ///< mu at rain 0
  double friction_per_rain = -0.5;           ///< mu per unit rain
  double friction_noise = 0.03;              ///< uniform half-width
  double visibility_clear = 60.0;            ///< m at fog 0
  double visibility_per_fog = -45.0;         ///< m per unit fog
  double dropout_base = 0.02, dropout_per_fog = 0.3, dropout_per_fault = 0.35;  ///< P(ray dropped)
  double miss_base = 0.03, miss_per_fog = 0.35, miss_per_fault = 0.4;  ///< P(detection missed)
  double noise_base = 0.05, noise_per_fog = 0.6;  ///< m (velocities: m/s) of track noise sd
  double lidar_noise_per_track_noise = 0.3;  ///< LiDAR ranging sd / perception_noise_sd
  double visibility_reading_sd = 1.0;        ///< m
  double rain_reading_sd = 0.03;             ///< unit rain
  /// Fitted on recorded episodes (docs/driving.md): P(ped_present) and P(ped_occluded) as
  /// clamped linear probabilities; the only mechanisms that summarize multi-step dynamics.
  double present_intercept = 0.43, present_per_density = 0.076;
  double occluded_intercept = 0.04, occluded_per_parking = 0.46;  ///< given present
};

/// Pedestrian behaviour (intent and crossing decision).
struct PedestrianModel {
  double signal_weight = 0.3;   ///< intent from the walk signal (at a crosswalk)
  double gap_weight = 0.7;      ///< intent from the time gap to the ego
  double gap_saturation = 8.0;  ///< s, a gap this long gives the full gap term
  double gap_min_speed = 0.1;   ///< m/s; the gap is taken at no less than this ego speed
  /// m; within this distance of the ego centre (along the road) the car is in the pedestrian's
  /// way (no gap); farther behind it the gap is free.
  double car_clearance = 4.5;
  double crosswalk_threshold_lo = 0.6, crosswalk_threshold_hi = 0.95;  ///< intent, uniform
  double jaywalk_threshold_lo = 0.5, jaywalk_threshold_hi = 0.9;      ///< intent, uniform
  /// ped_threshold of an absent pedestrian: no intent reaches it (the upper end of its prior).
  double absent_threshold = 1.0;
  double crosswalk_share = 0.75;  ///< fraction of pedestrians that cross at a crosswalk
  double crosswalk_spread = 0.4;  ///< crossers wait within this fraction of crosswalk_width of its centre
  double jaywalk_start_gap = 30.0;  ///< m past start_x before the first jay-walking gap
  double left_share = 0.5;        ///< fraction of pedestrians that start on the left sidewalk
  /// s; a pedestrian reaches the curb U(lo, hi) before an ego at target speed from the start would.
  double arrival_lead_lo = 1.0, arrival_lead_hi = 10.0;
  double walk_speed_lo = 1.0, walk_speed_hi = 1.6;  ///< m/s
  double drift_max = 0.15;        ///< m/s along the road while crossing
};

/// The reference controller's gains (uses only true causes).
struct ReferenceModel {
  double speed_gain = 0.8;        ///< accel command per m/s of speed error
  double offset_gain = 0.06;      ///< steer per m of lane offset
  double heading_gain = 0.9;      ///< steer per rad of heading error
  double probe_speed = 4.0;       ///< m/s; conflicts are checked at no less than this speed
  double conflict_horizon = 6.0;  ///< s
  double conflict_dt = 0.1;       ///< s, time step of the conflict check over the horizon
  double margin_x = 1.5, margin_y = 0.8;  ///< m added to the collision box for conflicts
  double stop_margin = 2.0;       ///< m kept between the bumper and the pedestrian
  double crosswalk_margin = 2.0;  ///< m kept before a crosswalk the pedestrian is on
  double planned_grip = 0.45;     ///< fraction of mu*g the controller plans to brake with
};

/// Horizons and weights of the outcome nodes; the env reward charges the weights per control_dt.
struct OutcomeModel {
  double progress_horizon = 1.0;   ///< s
  double collision_horizon = 3.0;  ///< s
  double integration_dt = 0.05;    ///< s
  double progress_weight = 10.0 / 195.0;  ///< per m of target-capped progress (= env reward)
  double accel_weight = 0.2;       ///< per horizon second (env: 0.02 per step)
  double steer_weight = 0.1;       ///< per horizon second (env: 0.01 per step)
  double lane_weight = 0.1;        ///< per m^2 per horizon second (env: 0.01 per step)
  double risk_weight = 2.0;        ///< per unit collision_risk
};

/// Pedestrian crossing intent in [0, 1]: signal term at a walk signal plus a time-gap term
/// (gap = distance ahead / ego speed, s; none while the car is beside the pedestrian).
double pedestrian_intent(const PedestrianModel& model, double ego_speed_mps, double rel_x_m,
                         double crosswalk_walk, double at_crosswalk);
/// 1 when the pedestrian walks this step: already committed, or intent above its threshold.
double pedestrian_moves(double committed, double intent, double threshold);
/// 1 when the track reports the pedestrian: present, in line of sight, within the visibility
/// range, and the detection draw above the miss rate.
double pedestrian_detected(double present, double occluded, double rel_x_m, double rel_y_m,
                           double visibility_m, double miss_rate, double draw);
/// Distance (m) along the ray at `angle_rad` (ego frame, from the ego centre) to the
/// pedestrian's circle, or +infinity when the ray misses it.
double ray_circle_distance(double angle_rad, double rel_x_m, double rel_y_m, double radius_m);
/// Angle of LiDAR ray `k` in the ego frame, rad.
double lidar_angle(const WorldParams& world, int k);
/// The nearest of the front-sector ranges `range(ray)` (m; the rays -front_rays..front_rays
/// around ray 0, wrapped to 0..lidar_rays-1), capped at lidar_max_range.
template <typename RangeOfRay>
double front_sector_min(const WorldParams& world, RangeOfRay range) {
  double nearest = world.lidar_max_range;
  for (int k = -world.front_rays; k <= world.front_rays; ++k)
    nearest = std::min(nearest, range((k + world.lidar_rays) % world.lidar_rays));
  return nearest;
}
/// Front-sector clearance (m): the nearest of the other obstacles, the tracked pedestrian's
/// hit on the front rays, and the visibility range.
double front_clearance(const WorldParams& world, double static_clearance_m, double present,
                       double rel_x_m, double rel_y_m, double visibility_m);

/// Longitudinal acceleration (m/s^2) the car achieves for an accel command at a speed and
/// friction: drive or brake limits, mu*g, the drive cut-out at max speed, no reversing.
double achieved_acceleration(const WorldParams& world, double accel_command, double speed_mps,
                             double friction);
/// The speed (m/s) progress is counted at: the speed up to target_speed, less above it.
double capped_speed(const WorldParams& world, double speed_mps);
/// Target-capped progress (m) over the horizon holding the accel command.
double predicted_progress(const WorldParams& world, const OutcomeModel& model, double speed_mps,
                          double accel_command, double friction);
/// First time (s) within the collision horizon at which the ego box, holding the accel command
/// and going straight, touches the constant-velocity pedestrian; the horizon when it never does.
double predicted_time_to_collision(const WorldParams& world, const OutcomeModel& model,
                                   double speed_mps, double accel_command, double friction,
                                   double present, double rel_x_m, double rel_y_m, double vx_mps,
                                   double vy_mps);
/// Whether a pedestrian on a constant-velocity path enters the ego's margin box within the
/// conflict horizon, the ego going at max(speed, probe speed). Also ranks pedestrians.
bool pedestrian_conflicts(const WorldParams& world, const ReferenceModel& model, double speed_mps,
                          double rel_x_m, double rel_y_m, double vx_mps, double vy_mps);
/// Reference steering command in [-1, 1] (lane keeping).
double reference_steer(const ReferenceModel& model, double lane_offset_m, double heading_error_rad);
/// Reference accel command in [-1, 1]: cruise to the target speed, or, when the tracked
/// pedestrian conflicts, follow the speed profile that stops short of it (and before the
/// crosswalk it is on: others cross there too) braking with a friction-scaled deceleration.
double reference_accel(const WorldParams& world, const ReferenceModel& model, double speed_mps,
                       double friction, double crosswalk_distance_m, double present, double rel_x_m,
                       double rel_y_m, double vx_mps, double vy_mps);

/// Fills the derived variables (every variable with a mechanism other than the roots the
/// simulator sets) from the roots in `values`, in topological order. Sets the action to the
/// reference controller's unless `keep_action` (then steer/accel are taken as given).
void derive_values(const WorldParams& world, Values& values, bool keep_action);

/// The ground-truth SCM of `condition` in the DESIGN.md §3 spec format.
nlohmann::json ground_truth_scm_json(const WorldParams& world, const ConditionParams& condition);

/// Registers the tier's custom mechanisms with the SCM engine (idempotent).
void register_driving_mechanisms();

}  // namespace cpo::envs::driving
