#pragma once
/// The LCM messages of cpo-deploy (lcm/cpo_deploy/*.lcm, C++ generated at build time by
/// `lcm-gen -x`) and their bounds-checked decoding. The generated decode() checks lengths of
/// fixed fields, but sizes a variable-length array from the message's own count before checking
/// it against the buffer and takes a string's length (which may be 0 or negative) on trust: a
/// hostile datagram makes it allocate gigabytes or read out of bounds. So every message is first
/// walked over its wire layout (hash, fields, counts in range, each array and string inside the
/// buffer, strings NUL-terminated, no trailing bytes), then decoded, then its values validated
/// (finite, in range). Only with CPO_WITH_LCM.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include "cpo_deploy/decision_t.hpp"
#include "cpo_deploy/estop_t.hpp"
#include "cpo_deploy/gesture_t.hpp"
#include "cpo_deploy/odometry_t.hpp"
#include "cpo_deploy/scan_t.hpp"
#include "cpo_deploy/twist_t.hpp"
#include "envs/navigation/diff_drive.hpp"
#include "envs/navigation/features.hpp"
#include "envs/navigation/lds01.hpp"

namespace cpo::deploy::lcm_messages {

inline constexpr int kMaxRanges = 4096;      ///< ranges a scan may carry
inline constexpr int kMaxListEntries = 256;  ///< overrides / variables of a decision
inline constexpr int kMaxStringBytes = 1 << 16;

/// Each returns nullopt for bytes that are not a valid message of its type, with the reason in
/// `why` when given. Never reads outside [data, data + size), never allocates more than the
/// buffer's size implies.
std::optional<cpo_deploy::scan_t> decode_scan(const void* data, std::size_t size, std::string* why = nullptr);
std::optional<cpo_deploy::odometry_t> decode_odometry(const void* data, std::size_t size, std::string* why = nullptr);
std::optional<cpo_deploy::gesture_t> decode_gesture(const void* data, std::size_t size, std::string* why = nullptr);
std::optional<cpo_deploy::estop_t> decode_estop(const void* data, std::size_t size, std::string* why = nullptr);
std::optional<cpo_deploy::twist_t> decode_twist(const void* data, std::size_t size, std::string* why = nullptr);
std::optional<cpo_deploy::decision_t> decode_decision(const void* data, std::size_t size, std::string* why = nullptr);

/// A scan as the LDS-01 driver's 360 one-degree beams: each range binned to its nearest degree
/// (the nearest return of a bin wins), millimetres; no return where out of [range_min,
/// range_max], not finite, or no range fell in the bin.
envs::navigation::lds01::Scan to_lds01_scan(const cpo_deploy::scan_t& message);
/// The odometry reading (pose and twist; the tick fields stay 0).
envs::navigation::Odometry to_odometry(const cpo_deploy::odometry_t& message);
envs::navigation::GestureObservation to_gesture(const cpo_deploy::gesture_t& message);

/// The messages a sender publishes (tests, the sim bridge) from the same readings.
cpo_deploy::scan_t scan_message(const envs::navigation::lds01::Scan& scan, std::int64_t utime);
cpo_deploy::odometry_t odometry_message(const envs::navigation::Odometry& odometry, std::int64_t utime);
cpo_deploy::gesture_t gesture_message(const envs::navigation::GestureObservation& gesture, std::int64_t utime);
cpo_deploy::twist_t twist_message(double linear_mps, double angular_rps, std::int64_t utime);

}  // namespace cpo::deploy::lcm_messages
