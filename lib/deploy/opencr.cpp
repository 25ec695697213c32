#include "deploy/opencr.hpp"

#include <bit>
#include <cmath>
#include <cstring>

namespace cpo::deploy::opencr {

namespace {

/// Bytes the master may write (the firmware's READ_WRITE items).
bool writable(std::size_t address) {
  return address == addr_heartbeat || (address >= addr_user_led && address < addr_user_led + 4) ||
         address == addr_sound || address == addr_imu_recalibration || address == addr_torque_enable ||
         (address >= addr_cmd_velocity && address < addr_profile_acceleration + 8);
}

template <class T>
void put(std::span<std::uint8_t, kTableSize> table, std::size_t address, T value) {
  static_assert(std::endian::native == std::endian::little, "the control table is little-endian, as this host");
  std::memcpy(table.data() + address, &value, sizeof(T));
}

template <class T>
T get(std::span<const std::uint8_t> bytes, std::size_t at) {
  T value{};
  std::memcpy(&value, bytes.data() + at, sizeof(T));
  return value;
}

std::int32_t get_i32(std::span<const std::uint8_t> table, std::size_t address) { return get<std::int32_t>(table, address); }

}  // namespace

std::optional<BoardState> decode_read_block(std::span<const std::uint8_t> block) {
  if (block.size() != kReadLength) return std::nullopt;
  const auto at = [](std::size_t address) { return address - kReadStart; };
  BoardState s;
  s.millis = get<std::uint32_t>(block, at(addr_millis));
  s.device_status = static_cast<std::int8_t>(block[at(addr_device_status)]);
  s.heartbeat = block[at(addr_heartbeat)];
  s.battery_v = 0.01 * get<std::uint32_t>(block, at(addr_battery_voltage));
  s.battery_percent = 0.01 * get<std::uint32_t>(block, at(addr_battery_percentage));
  for (int i = 0; i < 3; ++i) {
    s.angular_velocity[i] = get<float>(block, at(addr_imu_angular_velocity) + 4 * i);
    s.linear_acceleration[i] = get<float>(block, at(addr_imu_linear_acceleration) + 4 * i);
  }
  for (int i = 0; i < 4; ++i) s.orientation[i] = get<float>(block, at(addr_imu_orientation) + 4 * i);
  for (int i = 0; i < 2; ++i) {
    s.present_current[i] = get_i32(block, at(addr_present_current) + 4 * i);
    s.present_velocity[i] = get_i32(block, at(addr_present_velocity) + 4 * i);
    s.present_position[i] = get_i32(block, at(addr_present_position) + 4 * i);
  }
  s.torque_enabled = block[at(addr_torque_enable)] != 0;
  for (int i = 0; i < 6; ++i) s.cmd_velocity[i] = get_i32(block, at(addr_cmd_velocity) + 4 * i);
  return s;
}

void encode_board_state(const BoardState& s, std::span<std::uint8_t, kTableSize> table) {
  put(table, addr_millis, s.millis);
  table[addr_device_status] = static_cast<std::uint8_t>(s.device_status);
  table[addr_heartbeat] = s.heartbeat;
  put(table, addr_battery_voltage, static_cast<std::uint32_t>(std::lround(s.battery_v * 100.0)));
  put(table, addr_battery_percentage, static_cast<std::uint32_t>(std::lround(s.battery_percent * 100.0)));
  for (int i = 0; i < 3; ++i) {
    put(table, addr_imu_angular_velocity + 4 * i, s.angular_velocity[i]);
    put(table, addr_imu_linear_acceleration + 4 * i, s.linear_acceleration[i]);
  }
  for (int i = 0; i < 4; ++i) put(table, addr_imu_orientation + 4 * i, s.orientation[i]);
  for (int i = 0; i < 2; ++i) {
    put(table, addr_present_current + 4 * i, s.present_current[i]);
    put(table, addr_present_velocity + 4 * i, s.present_velocity[i]);
    put(table, addr_present_position + 4 * i, s.present_position[i]);
  }
  table[addr_torque_enable] = s.torque_enabled ? 1 : 0;
  for (int i = 0; i < 6; ++i) put(table, addr_cmd_velocity + 4 * i, s.cmd_velocity[i]);
}

std::array<std::uint8_t, kCmdVelocityLength> encode_cmd_velocity(double linear_mps, double angular_rps) {
  const std::array<std::int32_t, 6> words{static_cast<std::int32_t>(linear_mps * 100.0), 0, 0, 0, 0,
                                          static_cast<std::int32_t>(angular_rps * 100.0)};
  std::array<std::uint8_t, kCmdVelocityLength> bytes{};
  std::memcpy(bytes.data(), words.data(), bytes.size());
  return bytes;
}

Firmware::Firmware() {
  const std::span<std::uint8_t, kTableSize> table(table_);
  put(table, addr_model_number, kModelNumber);
  table_[addr_firmware_version] = kFirmwareVersion;
  table_[addr_id] = kId;
  table_[addr_baud_rate] = 3;  // 1 Mbps in the DYNAMIXEL baud-rate code
  table_[addr_device_ready] = 1;
}

void Firmware::publish(const BoardState& sensors) {
  // The master owns the heartbeat, torque and cmd_velocity items: keep what it wrote.
  BoardState s = sensors;
  s.heartbeat = table_[addr_heartbeat];
  s.torque_enabled = torque_enabled();
  for (int i = 0; i < 6; ++i) s.cmd_velocity[i] = get_i32(table_, addr_cmd_velocity + 4 * i);
  encode_board_state(s, table_);
}

std::uint8_t Firmware::write(std::uint16_t address, std::span<const std::uint8_t> data) {
  if (data.empty()) return dxl::error_data_length;
  if (address + data.size() > kTableSize) return dxl::error_access;
  for (std::size_t i = 0; i < data.size(); ++i) {
    if (!writable(address + i)) return dxl::error_access;
  }
  std::memcpy(table_.data() + address, data.data(), data.size());
  const auto touches = [&](std::size_t item) { return item >= address && item < address + data.size(); };
  last_write_ = {};
  // The firmware's write callback acts on the items' first addresses: linear x and angular z.
  if (touches(addr_cmd_velocity)) {
    cmd_linear_ = 0.01 * get_i32(table_, addr_cmd_velocity);
    last_write_.cmd_velocity = true;
  }
  if (touches(addr_cmd_velocity + 20)) {
    cmd_angular_ = 0.01 * get_i32(table_, addr_cmd_velocity + 20);
    last_write_.cmd_velocity = true;
  }
  if (touches(addr_torque_enable)) last_write_.torque = true;
  return dxl::error_none;
}

std::vector<std::uint8_t> Firmware::handle(const dxl::Packet& instruction, double now_s) {
  (void)now_s;
  last_write_ = {};
  if (instruction.id != kId) return {};  // another device's (a broadcast would be answered by each; not used)
  ++stats_.instructions;
  const std::span<const std::uint8_t> params = instruction.params;
  std::uint8_t error = dxl::error_none;
  std::vector<std::uint8_t> reply;
  switch (instruction.instruction) {
    case dxl::inst_ping:
      ++stats_.pings;
      dxl::put_u16(reply, kModelNumber);
      reply.push_back(kFirmwareVersion);
      break;
    case dxl::inst_read: {
      ++stats_.reads;
      if (params.size() != 4) {
        error = dxl::error_data_length;
        break;
      }
      const std::uint16_t address = dxl::get_u16(params, 0), length = dxl::get_u16(params, 2);
      if (length == 0) {
        error = dxl::error_data_length;
      } else if (static_cast<std::size_t>(address) + length > kTableSize) {
        error = dxl::error_access;
      } else {
        reply.assign(table_.begin() + address, table_.begin() + address + length);
      }
      break;
    }
    case dxl::inst_write:
      ++stats_.writes;
      error = params.size() < 3 ? static_cast<std::uint8_t>(dxl::error_data_length)
                                : write(dxl::get_u16(params, 0), params.subspan(2));
      break;
    default:
      error = dxl::error_instruction;
  }
  if (error != dxl::error_none) {
    ++stats_.error_statuses;
    reply.clear();
  }
  return dxl::encode_status(kId, error, reply);
}

MotorCommand Firmware::control(double now_s) {
  const std::uint8_t heartbeat = table_[addr_heartbeat];
  if (heartbeat != last_heartbeat_) {
    last_heartbeat_ = heartbeat;
    heartbeat_changed_s_ = now_s;
    connected_ = true;
  } else if (connected_ && now_s - heartbeat_changed_s_ >= kHeartbeatTimeoutS) {
    connected_ = false;
    ++stats_.heartbeat_timeouts;
  }
  if (!connected_) {
    cmd_linear_ = cmd_angular_ = 0.0;  // the firmware clears the goal: a reconnect needs a new cmd_vel
  }
  if (!connected_ || !torque_enabled()) return {0.0, 0.0, torque_enabled()};
  return {cmd_linear_, cmd_angular_, true};
}

}  // namespace cpo::deploy::opencr
