#pragma once
/// cpo-deploy's `serial` target: a TurtleBot3 without ROS. The OpenCR board (ROS 2 firmware,
/// Protocol 2.0 ID 200, 1 Mbps) on one port, the LDS-01 (230400 baud) on another.
///   start():   opens both ports (a missing device or a non-tty is cpo::InputError, exit 2),
///              sends the LDS-01 its start byte 'b', pings ID 200 (no answer: LinkError), changes
///              the heartbeat, torque on, zero cmd_vel, and reads the first block (the odometry's
///              origin: the pose at start is (0, 0, 0) in the odometry frame).
///   poll():    reads the lidar until a turn completes or `until_s`, changing the heartbeat
///              every heartbeat_period_s meanwhile; then reads the block 10..181 and integrates
///              odometry from the wheels' present positions (envs::navigation::update_odometry).
///   command(): one write of the 24-byte cmd_velocity block at 150.
///   stop():    zero cmd_vel, torque off, lidar stop byte 'e'; never throws.
/// The serial target has no camera pipeline: Readings::gesture stays "none" and gesture_stamp_s
/// stays < 0. estop stays false (the OpenCR's buttons are not an e-stop).
#include <memory>
#include <optional>
#include <string>

#include "deploy/dynamixel.hpp"
#include "deploy/lds_stream.hpp"
#include "deploy/opencr.hpp"
#include "deploy/serial_port.hpp"
#include "deploy/target.hpp"
#include "envs/navigation/params.hpp"

namespace cpo::deploy {

struct SerialTargetOptions {
  std::string device = "/dev/ttyACM0";  ///< the OpenCR (--device)
  std::string lidar = "/dev/ttyUSB0";   ///< the LDS-01 (--lidar)
  std::string robot = "burger";         ///< burger | waffle_pi (wheel radius and separation for odometry)
  int device_baud = 1000000;
  int lidar_baud = 230400;
  dxl::MasterOptions master;            ///< status timeout and retries
  double heartbeat_period_s = 0.05;     ///< <= 0.1 (the firmware stops after 0.5 s without a change)
};

/// Default options: the ports of a TurtleBot3 as ROBOTIS ships it.
SerialTargetOptions default_serial_target_options();

class SerialTarget : public Target {
 public:
  /// Validates the options (robot model, heartbeat period) and opens nothing yet.
  explicit SerialTarget(SerialTargetOptions options);
  ~SerialTarget() override;

  std::string name() const override { return "serial"; }
  void start() override;
  void poll(double until_s, Readings& readings) override;
  void command(double linear_mps, double angular_rps) override;
  void stop() noexcept override;
  LinkStats stats() const override;

  /// The last decoded read block (battery, IMU, wheels), once one was read.
  const std::optional<opencr::BoardState>& board() const { return board_; }
  /// Turret speed (rpm) of the last lidar packet.
  double lidar_rpm() const { return lidar_reader_.rpm(); }
  const LdsStreamStats& lidar_stats() const { return lidar_reader_.stats(); }
  const dxl::MasterStats& master_stats() const;

 private:
  void beat();
  void read_board();

  SerialTargetOptions options_;
  envs::navigation::RobotModel robot_;
  envs::navigation::FirmwareParams firmware_;
  SerialPort device_, lidar_;
  std::unique_ptr<dxl::Master> master_;
  LdsStreamReader lidar_reader_;
  std::uint64_t scans_seen_ = 0;
  std::optional<opencr::BoardState> board_;
  envs::navigation::Odometry odometry_;
  double odometry_time_s_ = -1.0;
  std::uint8_t heartbeat_ = 0;
  double last_beat_s_ = -1.0;
  bool started_ = false;
};

/// The serial target (cpo-deploy --target serial).
std::unique_ptr<Target> make_serial_target(const SerialTargetOptions& options);

}  // namespace cpo::deploy
