#include "deploy/serial_target.hpp"

#include <algorithm>
#include <array>
#include <numbers>

#include "core/error.hpp"

namespace cpo::deploy {

namespace nav = envs::navigation;

SerialTargetOptions default_serial_target_options() { return {}; }

SerialTarget::SerialTarget(SerialTargetOptions options)
    : options_(std::move(options)), robot_(nav::robot_model(options_.robot)) {
  if (!(options_.heartbeat_period_s > 0.0 && options_.heartbeat_period_s <= 0.1)) {
    throw InputError("<serial target>", "heartbeat_period_s",
                     "a period in (0, 0.1] s (the board needs a change at least every 100 ms), got " +
                         std::to_string(options_.heartbeat_period_s));
  }
  if (options_.master.retries < 0 || !(options_.master.status_timeout_s > 0.0)) {
    throw InputError("<serial target>", "master", "retries >= 0 and a status timeout > 0");
  }
}

SerialTarget::~SerialTarget() = default;

const dxl::MasterStats& SerialTarget::master_stats() const {
  static const dxl::MasterStats kNone;
  return master_ ? master_->stats() : kNone;
}

void SerialTarget::start() {
  device_ = SerialPort::open(options_.device, options_.device_baud, "--device");
  lidar_ = SerialPort::open(options_.lidar, options_.lidar_baud, "--lidar");
  master_ = std::make_unique<dxl::Master>(device_, options_.master);
  const std::array<std::uint8_t, 1> start_byte{'b'};
  lidar_.write_all(start_byte, options_.master.write_timeout_s);
  try {
    (void)master_->ping(opencr::kId);
  } catch (const LinkError& e) {
    throw LinkError("no OpenCR board answered at ID 200 on " + options_.device +
                    " (is the TurtleBot3 ROS 2 firmware flashed and the board powered?): " + e.what());
  }
  beat();
  const std::array<std::uint8_t, 1> torque_on{1};
  master_->write(opencr::kId, opencr::addr_torque_enable, torque_on);
  started_ = true;
  command(0.0, 0.0);
  read_board();
}

void SerialTarget::beat() {
  ++heartbeat_;
  const std::array<std::uint8_t, 1> value{heartbeat_};
  master_->write(opencr::kId, opencr::addr_heartbeat, value);
  last_beat_s_ = now_s();
}

void SerialTarget::read_board() {
  const std::vector<std::uint8_t> block = master_->read(opencr::kId, opencr::kReadStart, opencr::kReadLength);
  const double now = now_s();
  board_ = opencr::decode_read_block(block);  // the master checked the length: never nullopt
  const auto& ticks = board_->present_position;
  if (odometry_time_s_ < 0.0) {
    odometry_ = nav::start_odometry(0.0, 0.0, 0.0, ticks[0], ticks[1]);
  } else {
    nav::update_odometry(robot_, firmware_, odometry_, ticks[0], ticks[1], std::max(now - odometry_time_s_, 1e-6));
  }
  // The twist from the motors' own present velocity (0.229 rpm units): the position difference
  // over a short poll interval is dominated by the tick quantization.
  const double mps_per_unit = firmware_.velocity_unit_rpm * 2.0 * std::numbers::pi / 60.0 * robot_.wheel_radius;
  const nav::Twist twist = nav::body_twist(robot_, board_->present_velocity[0] * mps_per_unit,
                                           board_->present_velocity[1] * mps_per_unit);
  odometry_.linear = twist.linear;
  odometry_.angular = twist.angular;
  odometry_time_s_ = now;
}

void SerialTarget::poll(double until_s, Readings& readings) {
  if (!started_) throw LinkError("serial target: poll before start (or after stop)");
  std::array<std::uint8_t, 4096> chunk{};
  for (;;) {
    const double now = now_s();
    if (now - last_beat_s_ >= options_.heartbeat_period_s) beat();
    const double wake = std::min(until_s, last_beat_s_ + options_.heartbeat_period_s);
    const std::size_t n = lidar_.read_some(chunk, std::max(0.0, wake - now_s()));
    if (n > 0) {
      lidar_reader_.feed(std::span(chunk).first(n), now_s());
      readings.scan_data_stamp_s = lidar_reader_.packet_stamp_s();
    }
    if (lidar_reader_.stats().turns > scans_seen_) {
      readings.scan_count += lidar_reader_.stats().turns - scans_seen_;
      scans_seen_ = lidar_reader_.stats().turns;
      readings.scan = *lidar_reader_.scan();
      readings.scan_stamp_s = lidar_reader_.scan_stamp_s();
      break;
    }
    if (now_s() >= until_s) break;
  }
  read_board();
  readings.odometry = odometry_;
  readings.odometry_stamp_s = odometry_time_s_;
  ++readings.odometry_count;
  readings.battery_v = board_->battery_v;
}

void SerialTarget::command(double linear_mps, double angular_rps) {
  if (!started_) throw LinkError("serial target: command before start (or after stop)");
  master_->write(opencr::kId, opencr::addr_cmd_velocity, opencr::encode_cmd_velocity(linear_mps, angular_rps));
}

void SerialTarget::stop() noexcept {
  started_ = false;
  if (master_ && device_.is_open()) {
    try {
      master_->write(opencr::kId, opencr::addr_cmd_velocity, opencr::encode_cmd_velocity(0.0, 0.0));
    } catch (...) {
      // Best effort: torque off below still stops the wheels.
    }
    try {
      const std::array<std::uint8_t, 1> torque_off{0};
      master_->write(opencr::kId, opencr::addr_torque_enable, torque_off);
    } catch (...) {
      // Nothing more to do: the firmware's heartbeat timeout zeroes the velocity within 0.5 s.
    }
  }
  if (lidar_.is_open()) {
    try {
      const std::array<std::uint8_t, 1> stop_byte{'e'};
      lidar_.write_all(stop_byte, options_.master.write_timeout_s);
    } catch (...) {
      // The lidar keeps spinning; harmless.
    }
  }
}

LinkStats SerialTarget::stats() const {
  LinkStats s;
  s.bytes_in = device_.bytes_in() + lidar_.bytes_in();
  s.bytes_out = device_.bytes_out() + lidar_.bytes_out();
  const LdsStreamStats& lidar = lidar_reader_.stats();
  s.bad_packets = lidar.bad_packets;
  s.resyncs = lidar.resyncs;
  if (master_) {
    const dxl::ParserStats& parser = master_->parser_stats();
    const dxl::MasterStats& master = master_->stats();
    s.bad_packets += parser.bad_packets;
    s.resyncs += parser.resyncs;
    s.timeouts = master.timeouts;
    s.retries = master.retries;
    s.device_errors = master.device_errors;
  }
  return s;
}

std::unique_ptr<Target> make_serial_target(const SerialTargetOptions& options) {
  return std::make_unique<SerialTarget>(options);
}

}  // namespace cpo::deploy
