// The OpenCR control table: the read block's codec, cmd_velocity, and the firmware model's
// access rules, heartbeat timeout and torque enable (in memory and over a real pty).
#include "deploy/opencr.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "deploy/serial_port.hpp"
#include "robot_sim_thread.hpp"

namespace cpo::deploy::opencr {
namespace {

using Bytes = std::vector<std::uint8_t>;

dxl::Packet instruction(std::uint8_t inst, const Bytes& params, std::uint8_t id = kId) {
  dxl::PacketParser parser(dxl::PacketParser::Direction::instruction);
  parser.feed(dxl::encode_packet(id, inst, params));
  return *parser.next();
}

dxl::Packet status_of(const Bytes& bytes) {
  dxl::PacketParser parser;
  parser.feed(bytes);
  const std::optional<dxl::Packet> packet = parser.next();
  EXPECT_TRUE(packet);
  return packet.value_or(dxl::Packet{});
}

Bytes write_params(std::uint16_t address, const Bytes& data) {
  Bytes params;
  dxl::put_u16(params, address);
  params.insert(params.end(), data.begin(), data.end());
  return params;
}

Bytes cmd_bytes(double linear, double angular) {
  const auto bytes = encode_cmd_velocity(linear, angular);
  return {bytes.begin(), bytes.end()};
}

TEST(OpenCrTable, ReadBlockRoundTripsAtTheFirmwareAddresses) {
  BoardState state;
  state.millis = 123456;
  state.heartbeat = 9;
  state.device_status = -2;
  state.battery_v = 11.87;
  state.battery_percent = 76.5;
  state.angular_velocity = {0.01F, -0.02F, 0.75F};
  state.linear_acceleration = {0.3F, 0.0F, 9.81F};
  state.orientation = {0.9F, 0.0F, 0.0F, 0.43F};
  state.present_current = {12, -13};
  state.present_velocity = {-200, 215};
  state.present_position = {-40000, 123456789};
  state.torque_enabled = true;
  state.cmd_velocity = {21, 0, 0, 0, 0, -150};
  std::array<std::uint8_t, kTableSize> table{};
  encode_board_state(state, table);
  // Spot checks of the layout (little-endian, the addresses of control_table.hpp).
  EXPECT_EQ(table[addr_heartbeat], 9);
  EXPECT_EQ(dxl::get_u32(table, addr_battery_voltage), 1187U);
  EXPECT_EQ(static_cast<std::int32_t>(dxl::get_u32(table, addr_present_position + 4)), 123456789);
  EXPECT_EQ(static_cast<std::int32_t>(dxl::get_u32(table, addr_cmd_velocity + 20)), -150);
  EXPECT_EQ(table[addr_torque_enable], 1);

  const std::optional<BoardState> decoded = decode_read_block(std::span(table).subspan(kReadStart, kReadLength));
  ASSERT_TRUE(decoded);
  EXPECT_NEAR(decoded->battery_v, 11.87, 1e-9);
  BoardState expected = state;
  expected.battery_v = decoded->battery_v;  // x 100 as an integer
  expected.battery_percent = decoded->battery_percent;
  EXPECT_EQ(*decoded, expected);
  EXPECT_FALSE(decode_read_block(std::span(table).subspan(kReadStart, kReadLength - 1)));
  EXPECT_EQ(kReadStart + kReadLength, 182);
}

TEST(OpenCrTable, CmdVelocityIsSixInt32TimesAHundredTruncated) {
  const auto bytes = encode_cmd_velocity(0.219, -1.505);
  EXPECT_EQ(static_cast<std::int32_t>(dxl::get_u32(bytes, 0)), 21);     // linear x
  for (int i = 1; i < 5; ++i) EXPECT_EQ(dxl::get_u32(bytes, 4 * i), 0U);  // y, z, angular x, y
  EXPECT_EQ(static_cast<std::int32_t>(dxl::get_u32(bytes, 20)), -150);  // angular z at 170
}

TEST(OpenCrFirmware, AnswersPingReadAndWriteWithTheAccessRules) {
  Firmware board;
  const dxl::Packet ping = status_of(board.handle(instruction(dxl::inst_ping, {}), 0.0));
  EXPECT_EQ(ping.id, kId);
  EXPECT_EQ(dxl::get_u16(ping.params, 0), kModelNumber);

  EXPECT_EQ(status_of(board.handle(instruction(dxl::inst_write, write_params(addr_heartbeat, {5})), 0.0)).error, 0);
  Bytes read_params;
  dxl::put_u16(read_params, addr_heartbeat);
  dxl::put_u16(read_params, 1);
  EXPECT_EQ(status_of(board.handle(instruction(dxl::inst_read, read_params), 0.0)).params, Bytes{5});

  // Read-only items, the end of the table, an unknown instruction, another device.
  EXPECT_EQ(status_of(board.handle(instruction(dxl::inst_write, write_params(addr_present_position, {1, 2, 3, 4})), 0.0)).error,
            dxl::error_access);
  Bytes beyond;
  dxl::put_u16(beyond, kTableSize - 2);
  dxl::put_u16(beyond, 4);
  EXPECT_EQ(status_of(board.handle(instruction(dxl::inst_read, beyond), 0.0)).error, dxl::error_access);
  EXPECT_EQ(status_of(board.handle(instruction(dxl::inst_reboot, {}), 0.0)).error, dxl::error_instruction);
  EXPECT_TRUE(board.handle(instruction(dxl::inst_ping, {}, 1), 0.0).empty());
  EXPECT_EQ(board.stats().error_statuses, 3U);
}

TEST(OpenCrFirmware, ZeroesVelocityHalfASecondAfterTheLastHeartbeatChange) {
  Firmware board;
  board.handle(instruction(dxl::inst_write, write_params(addr_torque_enable, {1})), 0.0);
  board.handle(instruction(dxl::inst_write, write_params(addr_cmd_velocity, cmd_bytes(0.1, 0.5))), 0.0);
  EXPECT_EQ(board.control(0.0).linear_mps, 0.0);  // no heartbeat change yet: not connected, goal cleared
  board.handle(instruction(dxl::inst_write, write_params(addr_heartbeat, {1})), 0.0);
  EXPECT_EQ(board.control(0.005).linear_mps, 0.0);  // connected, but the early cmd_vel is gone
  board.handle(instruction(dxl::inst_write, write_params(addr_cmd_velocity, cmd_bytes(0.1, 0.5))), 0.005);
  MotorCommand command = board.control(0.01);
  EXPECT_TRUE(board.connected());
  EXPECT_DOUBLE_EQ(command.linear_mps, 0.1);
  EXPECT_DOUBLE_EQ(command.angular_rps, 0.5);
  board.handle(instruction(dxl::inst_write, write_params(addr_heartbeat, {1})), 0.3);  // written, unchanged
  EXPECT_DOUBLE_EQ(board.control(0.5).linear_mps, 0.1);
  command = board.control(0.51);
  EXPECT_FALSE(board.connected());
  EXPECT_EQ(command.linear_mps, 0.0);
  EXPECT_EQ(board.stats().heartbeat_timeouts, 1U);
  // A new heartbeat reconnects, but the old cmd_vel was cleared as the firmware does.
  board.handle(instruction(dxl::inst_write, write_params(addr_heartbeat, {2})), 0.6);
  EXPECT_EQ(board.control(0.6).linear_mps, 0.0);
  board.handle(instruction(dxl::inst_write, write_params(addr_cmd_velocity, cmd_bytes(0.05, 0.0))), 0.6);
  EXPECT_DOUBLE_EQ(board.control(0.65).linear_mps, 0.05);
  // Torque off: no motion, whatever the command.
  board.handle(instruction(dxl::inst_write, write_params(addr_torque_enable, {0})), 0.7);
  command = board.control(0.7);
  EXPECT_FALSE(command.torque);
  EXPECT_EQ(command.linear_mps, 0.0);
}

// Over the wire: cpo-robot-sim's board moves the robot while the heartbeat changes and stops it
// on its own about half a second after the master goes quiet.
TEST(OpenCrFirmware, HeartbeatTimeoutStopsTheRobotOverAPty) {
  testing::RobotSimThread board;
  SerialPort port = SerialPort::open(board->opencr_path(), 1000000);
  dxl::Master master(port);
  const envs::navigation::Pose start = board->pose();
  master.write(kId, addr_torque_enable, Bytes{1});
  master.write(kId, addr_cmd_velocity, cmd_bytes(0.15, 0.0));
  for (int beat = 1; beat <= 10; ++beat) {  // 1 s of heartbeats every 0.1 s
    master.write(kId, addr_heartbeat, Bytes{static_cast<std::uint8_t>(beat)});
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const envs::navigation::Pose moving = board->pose();
  EXPECT_GT(std::hypot(moving.x - start.x, moving.y - start.y), 0.05);
  EXPECT_EQ(board->stats().heartbeat_timeouts, 0U);
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));  // timeout at 0.5-0.6 s, then 0.5 s to stop
  EXPECT_EQ(board->stats().heartbeat_timeouts, 1U);
  const envs::navigation::Pose stopped = board->pose();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const envs::navigation::Pose later = board->pose();
  EXPECT_LT(std::hypot(later.x - stopped.x, later.y - stopped.y), 1e-3);
}

}  // namespace
}  // namespace cpo::deploy::opencr
