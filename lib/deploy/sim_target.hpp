#pragma once
/// The sim target: the navigation env's physics core (NavigationSim) in-process as the robot's
/// stand-in, on a virtual clock. poll(until) advances the simulation in control steps of
/// WorldParams::control_dt up to `until` with the last command (as cmd_vel through the
/// firmware's wheel limits), so a run takes no wall time beyond its computation; readings are
/// what the robot's sensors report: the latest LDS-01 turn (5 Hz), the tick odometry (10 Hz) and
/// the camera pipeline's gesture report (sim.camera_observation). Faults for tests: the lidar or
/// the odometry stops reporting at a given time.
#include <cstdint>
#include <string>

#include "deploy/target.hpp"
#include "envs/navigation/params.hpp"
#include "envs/navigation/sim.hpp"

namespace cpo::deploy {

struct SimTargetOptions {
  std::string condition = "train";  ///< a navigation condition (InputError otherwise)
  std::uint64_t seed = 1;           ///< the episode's seed (layout, start, goal, person)
  envs::navigation::RobotModel robot = envs::navigation::burger();
  double lidar_unplugged_at_s = -1.0;     ///< >= 0: no scan after this time (s, sim clock)
  double odometry_unplugged_at_s = -1.0;  ///< >= 0: no odometry after this time
  double estop_at_s = -1.0;               ///< >= 0: the e-stop input is raised at this time
};

class SimTarget final : public Target {
 public:
  explicit SimTarget(SimTargetOptions options);
  std::string name() const override { return "sim"; }
  void start() override;
  void poll(double until_s, Readings& readings) override;
  void command(double linear_mps, double angular_rps) override;
  void stop() noexcept override;
  double clock_s() const override { return clock_s_; }
  LinkStats stats() const override { return stats_; }

  const envs::navigation::NavigationSim& sim() const { return sim_; }
  /// The episode's goal (world frame, which is the sim's odometry frame).
  double goal_x() const { return sim_.goal_x(); }
  double goal_y() const { return sim_.goal_y(); }
  int collisions() const { return collisions_; }       ///< steps that ended in contact
  bool reached_goal() const { return reached_goal_; }  ///< the axle came within the goal tolerance
  bool torque_on() const { return torque_on_; }
  double commanded_linear() const { return linear_; }
  double commanded_angular() const { return angular_; }
  int stops() const { return stops_; }                 ///< stop() calls

 private:
  void report(Readings& readings) const;

  SimTargetOptions options_;
  envs::navigation::NavigationSim sim_;
  double clock_s_ = 0.0;  ///< virtual time: the last poll's `until` (physics steps at control_dt)
  double linear_ = 0.0, angular_ = 0.0;
  bool torque_on_ = false;
  int collisions_ = 0, stops_ = 0;
  bool reached_goal_ = false;
  LinkStats stats_;
};

}  // namespace cpo::deploy
