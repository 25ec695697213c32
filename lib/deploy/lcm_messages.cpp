#include "deploy/lcm_messages.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace cpo::deploy::lcm_messages {

namespace nav = envs::navigation;

namespace {

/// A walk over an LCM wire layout (big-endian) that only checks sizes.
class Wire {
 public:
  Wire(const void* data, std::size_t size) : bytes_(static_cast<const std::uint8_t*>(data)), size_(size) {}

  bool fixed(std::size_t bytes) {
    if (bytes > size_ - pos_) return false;
    pos_ += bytes;
    return true;
  }
  bool int32(std::int32_t& value) {
    if (4 > size_ - pos_) return false;
    const std::uint32_t raw = static_cast<std::uint32_t>(bytes_[pos_]) << 24 | static_cast<std::uint32_t>(bytes_[pos_ + 1]) << 16 |
                              static_cast<std::uint32_t>(bytes_[pos_ + 2]) << 8 | static_cast<std::uint32_t>(bytes_[pos_ + 3]);
    value = static_cast<std::int32_t>(raw);
    pos_ += 4;
    return true;
  }
  /// A count in [0, max] followed by `count` elements of `element_bytes`.
  bool array(std::int32_t& count, int max, std::size_t element_bytes) {
    if (!int32(count) || count < 0 || count > max) return false;
    return fixed(static_cast<std::size_t>(count) * element_bytes);
  }
  /// An LCM string: int32 length including the NUL, the bytes, the NUL.
  bool string() {
    std::int32_t length = 0;
    if (!int32(length) || length < 1 || length > kMaxStringBytes) return false;
    if (static_cast<std::size_t>(length) > size_ - pos_) return false;
    if (bytes_[pos_ + static_cast<std::size_t>(length) - 1] != 0) return false;
    // An embedded NUL would make the decoded string differ from what was sent.
    if (std::find(bytes_ + pos_, bytes_ + pos_ + length - 1, std::uint8_t{0}) != bytes_ + pos_ + length - 1) return false;
    pos_ += static_cast<std::size_t>(length);
    return true;
  }
  bool strings(int count) {
    for (int k = 0; k < count; ++k)
      if (!string()) return false;
    return true;
  }
  bool done() const { return pos_ == size_; }

 private:
  const std::uint8_t* bytes_;
  std::size_t size_;
  std::size_t pos_ = 0;
};

bool fail(std::string* why, const char* reason) {
  if (why) *why = reason;
  return false;
}

bool finite(std::initializer_list<double> values) {
  return std::all_of(values.begin(), values.end(), [](double v) { return std::isfinite(v); });
}

/// Checks the layout with `walk`, then decodes with the generated code (which must consume
/// exactly the buffer).
template <class Message, class Walk>
std::optional<Message> checked_decode(const void* data, std::size_t size, std::string* why, Walk walk) {
  if (size > static_cast<std::size_t>(INT32_MAX)) return fail(why, "message too large"), std::nullopt;
  Wire wire(data, size);
  if (!wire.fixed(8)) return fail(why, "shorter than the type hash"), std::nullopt;
  if (!walk(wire) || !wire.done()) return fail(why, "bytes do not match the message layout"), std::nullopt;
  Message message;
  if (message.decode(data, 0, static_cast<int>(size)) != static_cast<int>(size))
    return fail(why, "not this message type (hash) or malformed"), std::nullopt;
  return message;
}

}  // namespace

std::optional<cpo_deploy::scan_t> decode_scan(const void* data, std::size_t size, std::string* why) {
  std::int32_t count = 0;
  auto message = checked_decode<cpo_deploy::scan_t>(data, size, why, [&](Wire& w) {
    return w.fixed(8) && w.int32(count) && count >= 0 && count <= kMaxRanges && w.fixed(5 * 4) &&
           w.fixed(static_cast<std::size_t>(count) * 4) && w.fixed(static_cast<std::size_t>(count) * 4);
  });
  if (!message) return std::nullopt;
  if (message->num_ranges < 1) return fail(why, "a scan without ranges"), std::nullopt;
  if (!finite({message->angle_min, message->angle_increment, message->scan_time, message->range_min, message->range_max}))
    return fail(why, "a scan's angles and limits must be finite"), std::nullopt;
  if (!(message->range_min >= 0.0f && message->range_max > message->range_min))
    return fail(why, "a scan needs 0 <= range_min < range_max"), std::nullopt;
  if (std::abs(message->angle_increment) > 2.0 * std::numbers::pi || std::abs(message->angle_min) > 4.0 * std::numbers::pi)
    return fail(why, "a scan's angles must be within a turn"), std::nullopt;
  return message;
}

std::optional<cpo_deploy::odometry_t> decode_odometry(const void* data, std::size_t size, std::string* why) {
  auto message = checked_decode<cpo_deploy::odometry_t>(data, size, why, [](Wire& w) { return w.fixed(8 + 5 * 8); });
  if (!message) return std::nullopt;
  if (!finite({message->x, message->y, message->theta, message->linear, message->angular}))
    return fail(why, "odometry values must be finite"), std::nullopt;
  return message;
}

std::optional<cpo_deploy::gesture_t> decode_gesture(const void* data, std::size_t size, std::string* why) {
  auto message =
      checked_decode<cpo_deploy::gesture_t>(data, size, why, [](Wire& w) { return w.fixed(8 + 1 + 4 + 1 + 4 + 4); });
  if (!message) return std::nullopt;
  if (message->reading < 0 || message->reading > 2) return fail(why, "a gesture reading is 0, 1 or 2"), std::nullopt;
  if (!finite({message->confidence, message->person_x, message->person_y}) || message->confidence < 0.0f ||
      message->confidence > 1.0f)
    return fail(why, "a gesture's confidence is in [0, 1] and its position finite"), std::nullopt;
  return message;
}

std::optional<cpo_deploy::estop_t> decode_estop(const void* data, std::size_t size, std::string* why) {
  return checked_decode<cpo_deploy::estop_t>(data, size, why, [](Wire& w) { return w.fixed(8 + 1) && w.string(); });
}

std::optional<cpo_deploy::twist_t> decode_twist(const void* data, std::size_t size, std::string* why) {
  auto message = checked_decode<cpo_deploy::twist_t>(data, size, why, [](Wire& w) { return w.fixed(8 + 6 * 8); });
  if (!message) return std::nullopt;
  for (int k = 0; k < 3; ++k)
    if (!finite({message->linear[k], message->angular[k]})) return fail(why, "a twist must be finite"), std::nullopt;
  return message;
}

std::optional<cpo_deploy::decision_t> decode_decision(const void* data, std::size_t size, std::string* why) {
  auto message = checked_decode<cpo_deploy::decision_t>(data, size, why, [](Wire& w) {
    std::int32_t overrides = 0, variables = 0;
    return w.fixed(8 + 8 + 8 + 8 + 16) && w.int32(overrides) && overrides >= 0 && overrides <= kMaxListEntries &&
           w.strings(overrides) && w.int32(variables) && variables >= 0 && variables <= kMaxListEntries &&
           w.strings(variables) && w.fixed(static_cast<std::size_t>(variables) * 16) && w.strings(3);
  });
  if (!message) return std::nullopt;
  if (!finite({message->linear, message->angular, message->action[0], message->action[1]}))
    return fail(why, "a decision's command and action must be finite"), std::nullopt;
  return message;
}

nav::lds01::Scan to_lds01_scan(const cpo_deploy::scan_t& message) {
  nav::lds01::Scan scan;
  scan.speed = message.scan_time > 0.0f ? static_cast<std::uint16_t>(std::clamp(600.0 / message.scan_time, 0.0, 65535.0)) : 0;
  const int count = std::min<int>(message.num_ranges, static_cast<int>(message.ranges.size()));
  for (int k = 0; k < count; ++k) {
    const double range = message.ranges[static_cast<std::size_t>(k)];
    if (!std::isfinite(range) || range < message.range_min || range > message.range_max) continue;
    const double angle = message.angle_min + static_cast<double>(k) * message.angle_increment;
    const long degree = std::lround(angle * 180.0 / std::numbers::pi);
    const auto beam = static_cast<std::size_t>(((degree % nav::lds01::kBeams) + nav::lds01::kBeams) % nav::lds01::kBeams);
    const auto mm = static_cast<std::uint16_t>(std::clamp(std::lround(range * 1000.0), 1L, 65534L));
    std::uint16_t& slot = scan.range_mm[beam];
    if (slot == 0 || mm < slot) {
      slot = mm;
      const double intensity =
          k < static_cast<int>(message.intensities.size()) ? message.intensities[static_cast<std::size_t>(k)] : 0.0;
      scan.intensity[beam] = std::isfinite(intensity) ? static_cast<std::uint16_t>(std::clamp(intensity, 0.0, 65535.0)) : 0;
    }
  }
  return scan;
}

nav::Odometry to_odometry(const cpo_deploy::odometry_t& message) {
  nav::Odometry odometry;
  odometry.x = message.x;
  odometry.y = message.y;
  odometry.theta = message.theta;
  odometry.linear = message.linear;
  odometry.angular = message.angular;
  return odometry;
}

nav::GestureObservation to_gesture(const cpo_deploy::gesture_t& message) {
  nav::GestureObservation gesture;
  gesture.reading = message.reading;
  gesture.confidence = message.confidence;
  gesture.person_detected = message.person_detected;
  gesture.person_x = message.person_detected ? message.person_x : 0.0;
  gesture.person_y = message.person_detected ? message.person_y : 0.0;
  return gesture;
}

cpo_deploy::scan_t scan_message(const nav::lds01::Scan& scan, std::int64_t utime) {
  const nav::LidarParams lidar;
  cpo_deploy::scan_t message;
  message.utime = utime;
  message.num_ranges = nav::lds01::kBeams;
  message.angle_min = 0.0f;
  message.angle_increment = static_cast<float>(std::numbers::pi / 180.0);
  message.scan_time = scan.speed > 0 ? static_cast<float>(600.0 / scan.speed) : 0.2f;
  message.range_min = static_cast<float>(lidar.range_min);
  message.range_max = static_cast<float>(lidar.range_max);
  message.ranges.resize(nav::lds01::kBeams);
  message.intensities.resize(nav::lds01::kBeams);
  for (std::size_t k = 0; k < static_cast<std::size_t>(nav::lds01::kBeams); ++k) {
    // No return is +inf, as sensor_msgs/LaserScan (REP 117) has it.
    message.ranges[k] = scan.range_mm[k] == 0 ? INFINITY : static_cast<float>(scan.range_mm[k] / 1000.0);
    message.intensities[k] = scan.intensity[k];
  }
  return message;
}

cpo_deploy::odometry_t odometry_message(const nav::Odometry& odometry, std::int64_t utime) {
  cpo_deploy::odometry_t message;
  message.utime = utime;
  message.x = odometry.x;
  message.y = odometry.y;
  message.theta = odometry.theta;
  message.linear = odometry.linear;
  message.angular = odometry.angular;
  return message;
}

cpo_deploy::gesture_t gesture_message(const nav::GestureObservation& gesture, std::int64_t utime) {
  cpo_deploy::gesture_t message;
  message.utime = utime;
  message.reading = static_cast<std::int8_t>(gesture.reading);
  message.confidence = static_cast<float>(gesture.confidence);
  message.person_detected = gesture.person_detected;
  message.person_x = static_cast<float>(gesture.person_x);
  message.person_y = static_cast<float>(gesture.person_y);
  return message;
}

cpo_deploy::twist_t twist_message(double linear_mps, double angular_rps, std::int64_t utime) {
  cpo_deploy::twist_t message;
  message.utime = utime;
  message.linear[0] = linear_mps;
  message.linear[1] = message.linear[2] = 0.0;
  message.angular[0] = message.angular[1] = 0.0;
  message.angular[2] = angular_rps;
  return message;
}

}  // namespace cpo::deploy::lcm_messages
