#pragma once
/// Parameters of the driving tier (docs/driving.md): the fixed world and vehicle, and the named
/// conditions (plain data with defaults, Box2D-style). A condition changes only how the
/// episode's context is drawn (weather, district, parking, sensors), never the reward.
#include <string>
#include <vector>

namespace cpo::envs::driving {

/// Geometry, vehicle and timing (SI units; x along the road, y to the left, road centre y = 0).
struct WorldParams {
  double start_x = 5.0;            ///< m, ego centre at reset
  double start_lateral_jitter = 0.3;  ///< m, uniform half-width of the start offset from the lane centre
  double start_heading_jitter = 0.05;  ///< rad, uniform half-width of the start heading
  double start_speed_lo = 5.0, start_speed_hi = 9.0;  ///< m/s, uniform start speed
  double goal_x = 200.0;           ///< m, success when the ego centre passes it
  double lane_width = 3.5;         ///< m; ego lane y in [-3.5, 0], opposite lane [0, 3.5]
  double parking_width = 2.0;      ///< m; parking lanes |y| in [3.5, 5.5]
  double curb_y = 5.5;             ///< m; the ego leaving |y| <= curb_y is a collision
  double pedestrian_curb_y = 5.8;  ///< m; where pedestrians wait, on the sidewalk edge
  double pedestrian_exit_y = 8.5;  ///< m; pedestrians leave the scene here
  double building_y = 10.0;        ///< m; building fronts the LiDAR sees
  double building_start_x = -50.0;  ///< m; the building fronts begin here, behind the start
  double building_past_goal = 100.0;  ///< m the building fronts extend beyond goal_x
  double parking_slot = 6.0;       ///< m per parked car slot
  double parked_length = 4.5;      ///< m
  double parked_width = 1.8;       ///< m
  double crosswalk_width = 4.0;    ///< m
  double crosswalk_clearance = 7.0;  ///< m either side of a crosswalk kept free of parked cars
  std::vector<double> crosswalk_centres = {60.0, 140.0};  ///< m, nominal (jittered per episode)
  double crosswalk_jitter = 10.0;  ///< m, uniform half-width of the jitter
  double crosswalk_distance_max = 100.0;  ///< m, crosswalk_distance with none ahead (its upper bound)
  double signal_period = 20.0;     ///< s, pedestrian signal cycle (all crosswalks in phase)
  double signal_walk = 8.0;        ///< s of "walk" per cycle

  double car_length = 4.5;         ///< m
  double car_width = 1.8;          ///< m
  double car_mass = 1500.0;        ///< kg
  double wheelbase = 2.7;          ///< m
  double max_steer_angle = 0.5;    ///< rad at steer = 1
  double max_drive_accel = 3.0;    ///< m/s^2 at accel = 1 (further limited by mu*g)
  double max_brake_decel = 8.0;    ///< m/s^2 at accel = -1 (further limited by mu*g)
  double max_speed = 15.0;         ///< m/s, the drive cuts out above it
  double target_speed = 10.0;      ///< m/s, the progress reward saturates here
  double gravity = 9.81;           ///< m/s^2
  double yaw_limit_min_speed = 0.1;  ///< m/s; slower, the friction circle leaves the yaw rate free

  double pedestrian_radius = 0.3;  ///< m
  double lidar_max_range = 60.0;   ///< m, also the reading of a ray without a return
  int lidar_rays = 32;             ///< evenly spaced over 360 degrees, ray 0 straight ahead
  int front_rays = 2;              ///< rays either side of ray 0 that form the front sector
  double track_behind = 1.0;       ///< m behind the rear bumper a pedestrian can still be tracked

  double control_dt = 0.1;         ///< s per env step (10 Hz)
  int physics_substeps = 2;        ///< Box2D steps per env step
  int velocity_iterations = 1;     ///< Box2D velocity solver iterations per step (no contacts)
  int position_iterations = 1;     ///< Box2D position solver iterations per step (no contacts)
  int max_episode_steps = 400;     ///< truncation (40 s; the segment takes ~21 s at target speed)

  /// Reward charged on the step of a collision (env option `collision_penalty`). The default 10
  /// equals the progress reward of the whole segment, so no crash can buy back its charge: an
  /// episode that collides always returns less than one that stands still.
  double collision_penalty = 10.0;

  // Declared bounds of readings whose SCM variable has other bounds (the spec only: the readings
  // are not clipped to them).
  double ped_velocity_reading_max = 3.0;  ///< m/s, |ped_vx|, |ped_vy| readings (walk + track noise)
  double rain_reading_lo = -0.2, rain_reading_hi = 1.2;  ///< rain_intensity in [0, 1] + reading noise
};

/// y (m) of the ego lane's centre; lane_offset is measured from it.
inline double lane_centre_y(const WorldParams& world) { return -0.5 * world.lane_width; }
/// x (m, ego frame) of the rear edge of the tracking window: track_behind behind the rear bumper.
inline double track_rear_x(const WorldParams& world) { return -(0.5 * world.car_length + world.track_behind); }

/// How one condition draws the episode's context. Uniform ranges are [lo, hi].
struct ConditionParams {
  std::string name;
  std::string description;
  double rain_lo = 0.0, rain_hi = 0.0;  ///< rain_intensity, 0..1
  /// fog_density = fog_district_coef * district + U(fog_lo, fog_hi); the coefficient is the
  /// confounding path (non-zero only in train-like conditions).
  double fog_district_coef = 0.0;
  double fog_lo = 0.0, fog_hi = 0.0;
  double parking_lo = 0.35, parking_hi = 0.65;  ///< parking_occupancy, fraction of slots used
  double sensor_fault = 0.0;                    ///< 1 in sensor_dropout
};

/// The conditions, default ("train") first.
const std::vector<ConditionParams>& conditions();
/// The condition named `name`; throws cpo::InputError listing the known names.
const ConditionParams& condition_params(const std::string& name);

}  // namespace cpo::envs::driving
