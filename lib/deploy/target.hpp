#pragma once
/// The robot side of cpo-deploy's loop: what a target (sim, serial, lcm) reads from the robot's
/// sensors and how it sends a velocity command. The runtime (lib/deploy/runtime) owns the loop,
/// the safety layer and the trace; a target only moves bytes and keeps the link alive (the
/// OpenCR heartbeat, LCM subscriptions). Times are seconds on the monotonic clock
/// (deploy::now_s), so the watchdog can compare a reading's stamp with the loop's time.
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>

#include "envs/navigation/diff_drive.hpp"
#include "envs/navigation/features.hpp"
#include "envs/navigation/lds01.hpp"

namespace cpo::deploy {

/// Seconds on std::chrono::steady_clock (the sim target runs its own virtual clock instead).
double now_s();

/// The latest of each reading a target has received; a stamp < 0 means "never received".
/// A target fills these as data arrives and never clears them: staleness is the watchdog's call.
struct Readings {
  envs::navigation::lds01::Scan scan;  ///< the last complete LDS-01 turn (beam k at k degrees ccw)
  double scan_stamp_s = -1.0;          ///< when that turn completed
  /// When the scanner last showed it is alive: its last valid data (an LDS-01 packet, 60 per turn;
  /// a whole scan on links that carry whole scans). The watchdog's measure of a live sensor: a
  /// turn completes only every 200 ms, so its age alone cannot tell a dead sensor within 200 ms.
  double scan_data_stamp_s = -1.0;
  std::uint64_t scan_count = 0;        ///< complete turns received so far

  envs::navigation::Odometry odometry;  ///< pose in the odometry frame and twist (REP 103 units)
  double odometry_stamp_s = -1.0;
  std::uint64_t odometry_count = 0;

  envs::navigation::GestureObservation gesture;  ///< reading none/stop/go, confidence, detection
  double gesture_stamp_s = -1.0;                 ///< < 0: no camera pipeline (reading stays none)

  double battery_v = 0.0;  ///< 0 when the target does not report it
  bool estop = false;      ///< an e-stop input was received (LCM channel, board button)
};

/// Link health counters a target keeps (printed in cpo-deploy's summary).
struct LinkStats {
  std::uint64_t bytes_in = 0, bytes_out = 0;
  std::uint64_t bad_packets = 0;   ///< failed CRC/checksum, bad header, truncated
  std::uint64_t resyncs = 0;       ///< times a stream parser skipped bytes to find the next sync
  std::uint64_t timeouts = 0;      ///< reads/status packets that did not arrive in time
  std::uint64_t retries = 0;       ///< re-sent instructions
  std::uint64_t device_errors = 0; ///< status packets carrying a non-zero error byte
};

/// The link to the robot failed at run time (exit code 1 after the robot is stopped).
struct LinkError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// One robot link. Not thread-safe: the runtime calls it from its loop only.
class Target {
 public:
  virtual ~Target() = default;
  /// "sim", "serial" or "lcm".
  virtual std::string name() const = 0;
  /// Opens the link and makes the robot ready (torque on, zero velocity, subscriptions).
  /// Throws LinkError when it cannot.
  virtual void start() = 0;
  /// Reads whatever arrived until `until_s` (returning earlier is allowed once something new
  /// arrived), updating `readings`; keeps the link alive (heartbeat). Throws LinkError when the
  /// link is gone (device removed, write failed after the retries).
  virtual void poll(double until_s, Readings& readings) = 0;
  /// Sends a velocity command (m/s forward, rad/s counter-clockwise), already clamped by the
  /// safety layer. Throws LinkError when it cannot be sent.
  virtual void command(double linear_mps, double angular_rps) = 0;
  /// Zero velocity, then torque off, best effort: never throws, safe to call twice and from any
  /// exit path (the runtime calls it on normal exit, on signals and after a LinkError).
  virtual void stop() noexcept = 0;
  /// The loop's clock: now_s() for real links, the simulated time for sim.
  virtual double clock_s() const { return now_s(); }
  virtual LinkStats stats() const { return {}; }
};

}  // namespace cpo::deploy
