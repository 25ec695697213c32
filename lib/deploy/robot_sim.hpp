#pragma once
/// The far side of the serial link, for hardware-in-the-loop tests without hardware
/// (cpo-robot-sim): two pseudo-terminals (openpty), one playing the OpenCR board (Protocol 2.0
/// slave at ID 200 answering from opencr::Firmware's control table, the firmware's heartbeat
/// timeout and torque enable), one the LDS-01 (silent until it receives 'b', stops on 'e';
/// streams each turn of the sim's latest_scan() as 60 packets spread over the turn's 200 ms, as
/// the turret produces them, each packet written whole, 42 bytes = 1.8 ms at 230400 baud). A
/// NavigationSim runs in real time at its control rate (10 Hz), driven by the cmd_vel the
/// firmware applies; its wheel ticks, wheel speeds, twist and heading fill the control table.
/// Faults are injected by command lines (from stdin in cpo-robot-sim, or inject()):
///   unplug lidar | replug lidar     stop / resume the lidar's bytes (the port stays open)
///   unplug opencr | replug opencr   stop / resume answering instructions
///   garbage N [lidar|opencr]        N random bytes into that stream now (default lidar)
///   drop-byte                       the next lidar packet loses one byte
///   delay MS                        every status packet leaves MS ms late (0: none)
///   drop-status P                   each status packet is dropped with probability P
///   quit                            end the run
/// A wire log (JSONL, one object per line, "t" in seconds on the monotonic clock shared with the
/// test process) records every cmd_vel and torque write received, every lidar packet sent, the
/// lidar's start/stop, the firmware's heartbeat timeouts, collisions and faults.
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "core/json.hpp"
#include "core/rng.hpp"
#include "deploy/dynamixel.hpp"
#include "deploy/opencr.hpp"
#include "envs/navigation/sim.hpp"

namespace cpo::deploy {

struct RobotSimOptions {
  std::string robot = "burger";     ///< burger | waffle_pi
  std::string condition = "train";  ///< a navigation condition (the episode's layout and sensor faults)
  std::uint64_t seed = 1;           ///< the episode's seed
  double duration_s = 0.0;          ///< stop after this long (0: until quit or request_stop)
  std::string wire_log;             ///< JSONL path (empty: none)
  // Faults from the start (the same as the commands):
  double drop_status = 0.0;         ///< probability a status packet is dropped
  double delay_ms = 0.0;            ///< every status packet this late
  int lidar_garbage_per_turn = 0;   ///< random bytes put before each turn's packets
  double unplug_lidar_after_s = -1.0;  ///< unplug the lidar this long after the start (< 0: never)
};

/// One parsed fault command.
struct FaultCommand {
  enum class Kind { unplug, replug, garbage, drop_byte, delay, drop_status, quit } kind = Kind::quit;
  bool lidar = true;   ///< unplug/replug/garbage: the lidar (else the OpenCR)
  double value = 0.0;  ///< garbage: bytes; delay: ms; drop-status: probability
};
/// Parses a command line (see the header comment); throws cpo::InputError naming the command.
FaultCommand parse_fault_command(const std::string& line);

struct RobotSimStats {
  std::uint64_t instructions = 0;      ///< valid instruction packets received
  std::uint64_t bad_instructions = 0;  ///< corrupt ones (CRC, header)
  std::uint64_t statuses_sent = 0, statuses_dropped = 0, statuses_delayed = 0;
  std::uint64_t cmd_vel_writes = 0, torque_writes = 0;
  std::uint64_t heartbeat_timeouts = 0;
  std::uint64_t lidar_packets = 0, lidar_turns = 0;
  std::uint64_t lidar_overflow_bytes = 0;  ///< not written: nobody was reading the lidar port
  std::uint64_t garbage_bytes = 0;
  std::uint64_t dropped_bytes = 0;     ///< drop-byte faults applied
  std::uint64_t faults = 0;            ///< fault commands applied
  std::uint64_t bad_commands = 0;
  std::uint64_t steps = 0;             ///< physics steps
  std::uint64_t collisions = 0;        ///< steps in collision
  bool reached_goal = false;
  double true_goal_distance_m = 0.0;   ///< the base's true distance from the goal after the last step
  double path_m = 0.0;                 ///< the true distance travelled
};

/// From a wire log's text: for each `unplug lidar` fault, the seconds from the last good sensor
/// data before it (the last packet, index 59, of the last complete turn sent) to the first
/// cmd_vel write with zero linear and angular velocity at or after that packet; +inf when no
/// such write follows. Lines that are not JSON objects with the expected fields throw
/// cpo::InputError naming the line.
std::vector<double> lidar_unplug_stop_latencies(const std::string& wire_log_text);

class RobotSim {
 public:
  /// Validates the options (cpo::InputError naming the flag), builds the episode and opens the
  /// two pseudo-terminals.
  explicit RobotSim(const RobotSimOptions& options);
  ~RobotSim();
  RobotSim(const RobotSim&) = delete;
  RobotSim& operator=(const RobotSim&) = delete;

  /// The slave ends a master opens (SerialTargetOptions::device and ::lidar).
  const std::string& opencr_path() const { return opencr_path_; }
  const std::string& lidar_path() const { return lidar_path_; }
  /// The goal (m) in the odometry frame a master starts at the robot's start pose.
  std::array<double, 2> goal_in_odometry_frame() const;
  /// The startup line cpo-robot-sim prints: the two paths, the goal, the seed, robot, condition.
  json describe() const;

  /// Runs in real time until quit, request_stop() or the duration; with `command_fd` >= 0 also
  /// reads fault command lines from that descriptor (a bad line is counted and reported on
  /// stderr, not fatal; end of file is not quit).
  void run(int command_fd = -1);
  /// Ends run() soon (thread- and signal-safe).
  void request_stop() { stop_.store(true); }
  /// Queues a fault command for the running loop (thread-safe); throws InputError when bad.
  void inject(const std::string& line);

  /// A consistent copy of the counters (thread-safe).
  RobotSimStats stats() const;
  json stats_json() const;
  /// The robot's true pose in the world (thread-safe; tests).
  envs::navigation::Pose pose() const;

 private:
  struct Timed {
    double at_s = 0.0;
    std::vector<std::uint8_t> bytes;
    int index = -1;  ///< lidar packet index (-1: not a lidar packet)
  };

  void apply(const FaultCommand& command, const std::string& text, double now);
  void step(double now);
  void publish_sensors(double now);
  void handle_opencr(double now);
  void handle_lidar_input(double now);
  void send_due(double now);
  void write_lidar(const std::vector<std::uint8_t>& bytes);
  void write_opencr(const std::vector<std::uint8_t>& bytes);
  void log_event(double now, const json& fields);

  RobotSimOptions options_;
  envs::navigation::NavigationSim sim_;
  envs::navigation::RobotModel robot_;
  opencr::Firmware firmware_;
  dxl::PacketParser parser_{dxl::PacketParser::Direction::instruction};
  Rng rng_;
  int opencr_master_ = -1, opencr_slave_ = -1, lidar_master_ = -1, lidar_slave_ = -1;
  std::string opencr_path_, lidar_path_;
  std::FILE* wire_log_ = nullptr;

  // Loop state (run()'s thread only).
  double start_s_ = 0.0, next_step_s_ = 0.0, previous_linear_ = 0.0;
  bool lidar_running_ = false, lidar_unplugged_ = false, opencr_unplugged_ = false, drop_next_byte_ = false;
  bool colliding_ = false;
  double drop_status_ = 0.0, delay_s_ = 0.0;
  int turn_ = 0;
  std::deque<Timed> lidar_queue_, status_queue_;

  std::atomic<bool> stop_{false};
  mutable std::mutex mutex_;  ///< guards pending_, stats_, pose_
  std::vector<std::string> pending_;
  RobotSimStats stats_;
  envs::navigation::Pose pose_;
};

}  // namespace cpo::deploy
