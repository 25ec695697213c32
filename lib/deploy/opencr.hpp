#pragma once
/// The OpenCR board running the TurtleBot3 ROS 2 firmware (OpenCR repo, turtlebot3_ros2) as a
/// DYNAMIXEL Protocol 2.0 slave at ID 200, model number 0x5000: its control table (the
/// addresses of turtlebot3_node's control_table.hpp), the codec of the block cpo-deploy reads
/// each cycle (10..181) and of the cmd_velocity block it writes (150..173), and a model of the
/// firmware's side (control-table memory, access rules, the heartbeat timeout, torque enable)
/// that cpo-robot-sim plays over a pseudo-terminal. Plain code over bytes.
///
/// Note: DESIGN.md §5 puts angular z at 162; the firmware and turtlebot3_node put it at 170
/// (150 + 5 x 4: linear x, y, z, angular x, y, z); 162 is angular x. This code follows the
/// firmware.
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "deploy/dynamixel.hpp"

namespace cpo::deploy::opencr {

inline constexpr std::uint8_t kId = 200;
inline constexpr std::uint16_t kModelNumber = 0x5000;
inline constexpr std::uint8_t kFirmwareVersion = 1;
inline constexpr double kHeartbeatTimeoutS = 0.5;  ///< HEARTBEAT_TIMEOUT_MS of the firmware

/// Control-table addresses (bytes; multi-byte items little-endian).
enum Address : std::uint16_t {
  addr_model_number = 0,          ///< uint16
  addr_model_information = 2,     ///< uint32
  addr_firmware_version = 6,      ///< uint8
  addr_id = 7,
  addr_baud_rate = 8,
  addr_millis = 10,               ///< uint32, ms since boot
  addr_device_ready = 17,
  addr_device_status = 18,        ///< int8: 0 running, -2 motors not connected
  addr_heartbeat = 19,            ///< uint8, written by the master; must change every < 500 ms
  addr_user_led = 20,             ///< 4 x uint8 (20..23)
  addr_button = 26,               ///< 2 x uint8
  addr_bumper = 28,               ///< 2 x uint8
  addr_illumination = 30,
  addr_ir = 34,
  addr_sonar = 38,                ///< float32
  addr_battery_voltage = 42,      ///< uint32, V x 100
  addr_battery_percentage = 46,   ///< uint32, % x 100
  addr_sound = 50,
  addr_imu_recalibration = 59,
  addr_imu_angular_velocity = 60, ///< 3 x float32 rad/s (x, y, z)
  addr_imu_linear_acceleration = 72,  ///< 3 x float32 m/s^2
  addr_imu_magnetic = 84,         ///< 3 x float32
  addr_imu_orientation = 96,      ///< 4 x float32 quaternion w, x, y, z
  addr_present_current = 120,     ///< 2 x int32 (left, right)
  addr_present_velocity = 128,    ///< 2 x int32, units of 0.229 rpm
  addr_present_position = 136,    ///< 2 x int32, ticks (4096 per revolution)
  addr_torque_enable = 149,       ///< uint8
  addr_cmd_velocity = 150,        ///< 6 x int32 x 100: linear x, y, z (m/s), angular x, y, z (rad/s)
  addr_profile_acceleration = 174,  ///< 2 x uint32
  addr_analog = 350,              ///< 6 x uint16 (A0..A5)
};
inline constexpr std::size_t kTableSize = 362;
inline constexpr std::uint16_t kReadStart = addr_millis;  ///< the block read each cycle
inline constexpr std::uint16_t kReadLength = 182 - kReadStart;  ///< 172 bytes: 10..181
inline constexpr std::uint16_t kCmdVelocityLength = 24;

/// The decoded read block (10..181).
struct BoardState {
  std::uint32_t millis = 0;
  std::uint8_t heartbeat = 0;
  std::int8_t device_status = 0;
  double battery_v = 0.0;
  double battery_percent = 0.0;
  std::array<float, 3> angular_velocity{};     ///< rad/s
  std::array<float, 3> linear_acceleration{};  ///< m/s^2
  std::array<float, 4> orientation{1.0F, 0.0F, 0.0F, 0.0F};  ///< w, x, y, z
  std::array<std::int32_t, 2> present_current{};
  std::array<std::int32_t, 2> present_velocity{};  ///< 0.229 rpm units, left, right
  std::array<std::int32_t, 2> present_position{};  ///< ticks, left, right
  bool torque_enabled = false;
  std::array<std::int32_t, 6> cmd_velocity{};       ///< as written (x 100)
  bool operator==(const BoardState&) const = default;
};

/// Parses the 172 bytes of a read of kReadStart..181; nullopt when the size is not exactly that.
std::optional<BoardState> decode_read_block(std::span<const std::uint8_t> block);
/// Writes `state` into a control table (kTableSize bytes) at the read block's addresses.
void encode_board_state(const BoardState& state, std::span<std::uint8_t, kTableSize> table);

/// The 24 bytes written at 150: linear x and angular z times 100, truncated towards zero as
/// turtlebot3_node's static_cast does (0.219 m/s is sent as 21); the other four are 0.
std::array<std::uint8_t, kCmdVelocityLength> encode_cmd_velocity(double linear_mps, double angular_rps);

/// What the firmware drives its wheels with after a control step.
struct MotorCommand {
  double linear_mps = 0.0;
  double angular_rps = 0.0;
  bool torque = false;
};

struct FirmwareStats {
  std::uint64_t instructions = 0;     ///< addressed to this board
  std::uint64_t reads = 0, writes = 0, pings = 0;
  std::uint64_t error_statuses = 0;   ///< answered with a non-zero error byte
  std::uint64_t heartbeat_timeouts = 0;  ///< connected -> disconnected transitions
};

/// The board's firmware as a slave model: the control table as memory, the master's writes
/// applied with the firmware's access rules (read-only items answer an access error, writes
/// out of the table a data-range error), and its control step: velocity from cmd_vel only while
/// the connection with the master is up, i.e. the heartbeat byte changed less than 500 ms ago
/// (it starts down: nothing moves before the first heartbeat change); torque enable written to
/// the motors. With torque off the model drives zero velocity (the real motors go limp).
class Firmware {
 public:
  Firmware();
  /// Answers one instruction received at `now_s`: the status packet to send, or nothing (a
  /// broadcast, another ID). Unknown instructions answer an instruction error.
  std::vector<std::uint8_t> handle(const dxl::Packet& instruction, double now_s);
  /// The firmware's control period: updates the connection state and returns the command.
  MotorCommand control(double now_s);
  /// Publishes the sensors (present position/velocity, IMU, battery, millis) into the table.
  void publish(const BoardState& sensors);

  bool connected() const { return connected_; }
  bool torque_enabled() const { return table_[addr_torque_enable] != 0; }
  /// The cmd_vel the master last wrote (m/s, rad/s), before the connection check.
  std::array<double, 2> commanded() const { return {cmd_linear_, cmd_angular_}; }
  std::span<const std::uint8_t, kTableSize> table() const { return table_; }
  const FirmwareStats& stats() const { return stats_; }

  /// Write observers (cpo-robot-sim's wire log): called after a write that touched cmd_velocity
  /// (linear x / angular z) or torque enable.
  struct WriteEvent {
    bool cmd_velocity = false, torque = false;
  };
  WriteEvent last_write() const { return last_write_; }

 private:
  std::uint8_t write(std::uint16_t address, std::span<const std::uint8_t> data);

  std::array<std::uint8_t, kTableSize> table_{};
  double cmd_linear_ = 0.0, cmd_angular_ = 0.0;
  bool connected_ = false;
  std::uint8_t last_heartbeat_ = 0;
  double heartbeat_changed_s_ = 0.0;
  WriteEvent last_write_;
  FirmwareStats stats_;
};

}  // namespace cpo::deploy::opencr
