#include "deploy/robot_sim.hpp"

#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <sstream>

#include "core/error.hpp"
#include "deploy/serial_port.hpp"
#include "deploy/target.hpp"
#include "envs/navigation/lds01.hpp"

namespace cpo::deploy {

namespace nav = envs::navigation;
namespace lds01 = envs::navigation::lds01;

namespace {

nav::RobotModel checked_robot(const std::string& name) {
  if (name != "burger" && name != "waffle_pi") {
    throw InputError("<command line>", "--robot", "burger or waffle_pi, got '" + name + "'");
  }
  return nav::robot_model(name);
}

const nav::ConditionParams& checked_condition(const std::string& name) {
  try {
    return nav::condition_params(name);
  } catch (const InputError& e) {
    throw InputError("<command line>", "--condition", e.expected());
  }
}

void check_range(double value, double lo, double hi, const std::string& flag, const std::string& what) {
  if (!(value >= lo && value <= hi)) {
    std::ostringstream text;
    text << what << " in [" << lo << ", " << hi << "], got " << value;
    throw InputError("<command line>", flag, text.str());
  }
}

/// Opens a pseudo-terminal pair with the slave in raw mode (no echo, no CR/LF translation, so
/// bytes pass unchanged before the master's user opens it); returns the slave's path.
std::string open_pty(int& master, int& slave) {
  char name[256] = {};
  if (::openpty(&master, &slave, name, nullptr, nullptr) != 0) {
    throw std::runtime_error(std::string("openpty failed: ") + std::strerror(errno));
  }
  if (!make_raw(slave, 0) || !make_raw(master, 0)) throw std::runtime_error("cannot put a pty in raw mode");
  for (const int fd : {master, slave}) {
    ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
    ::fcntl(fd, F_SETFD, FD_CLOEXEC);
  }
  return name;
}

double parse_number(const std::string& token, const std::string& line) {
  try {
    std::size_t used = 0;
    const double value = std::stod(token, &used);
    if (used == token.size() && std::isfinite(value)) return value;
  } catch (const std::exception&) {
  }
  throw InputError("<stdin>", "command '" + line + "'", "a number, got '" + token + "'");
}

/// Rim speed (m/s) per unit of present velocity (0.229 rpm).
double mps_per_velocity_unit(const nav::RobotModel& robot) {
  const nav::FirmwareParams firmware;
  return firmware.velocity_unit_rpm * 2.0 * std::numbers::pi / 60.0 * robot.wheel_radius;
}

}  // namespace

FaultCommand parse_fault_command(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> words;
  for (std::string word; in >> word;) words.push_back(word);
  const auto bad = [&](const std::string& expected) {
    return InputError("<stdin>", "command '" + line + "'", expected);
  };
  if (words.empty()) throw bad("a command (unplug, replug, garbage, drop-byte, delay, drop-status, quit)");
  FaultCommand command;
  const std::string& verb = words[0];
  const auto device = [&](std::size_t at, bool optional) {
    if (words.size() <= at) {
      if (optional) return true;
      throw bad("a device after '" + verb + "': lidar or opencr");
    }
    if (words[at] == "lidar") return true;
    if (words[at] == "opencr") return false;
    throw bad("lidar or opencr, got '" + words[at] + "'");
  };
  std::size_t arity = 1;
  if (verb == "unplug" || verb == "replug") {
    command.kind = verb == "unplug" ? FaultCommand::Kind::unplug : FaultCommand::Kind::replug;
    command.lidar = device(1, false);
    arity = 2;
  } else if (verb == "garbage") {
    command.kind = FaultCommand::Kind::garbage;
    if (words.size() < 2) throw bad("a byte count after 'garbage'");
    command.value = parse_number(words[1], line);
    if (!(command.value >= 1 && command.value <= 1e6 && command.value == std::floor(command.value))) {
      throw bad("an integer byte count in [1, 1000000], got '" + words[1] + "'");
    }
    command.lidar = device(2, true);
    arity = words.size() > 2 ? 3 : 2;
  } else if (verb == "drop-byte") {
    command.kind = FaultCommand::Kind::drop_byte;
  } else if (verb == "delay") {
    command.kind = FaultCommand::Kind::delay;
    if (words.size() < 2) throw bad("milliseconds after 'delay'");
    command.value = parse_number(words[1], line);
    if (!(command.value >= 0 && command.value <= 10000)) throw bad("milliseconds in [0, 10000], got '" + words[1] + "'");
    arity = 2;
  } else if (verb == "drop-status") {
    command.kind = FaultCommand::Kind::drop_status;
    if (words.size() < 2) throw bad("a probability after 'drop-status'");
    command.value = parse_number(words[1], line);
    if (!(command.value >= 0 && command.value <= 1)) throw bad("a probability in [0, 1], got '" + words[1] + "'");
    arity = 2;
  } else if (verb == "quit") {
    command.kind = FaultCommand::Kind::quit;
  } else {
    throw bad("one of unplug, replug, garbage, drop-byte, delay, drop-status, quit; got '" + verb + "'");
  }
  if (words.size() > arity) throw bad("nothing after '" + words[arity - 1] + "'");
  return command;
}

std::vector<double> lidar_unplug_stop_latencies(const std::string& wire_log_text) {
  struct Event {
    double t = 0.0;
    std::string name;
    int index = -1;
    bool zero = false;
    bool unplug_lidar = false;
  };
  std::vector<Event> events;
  std::istringstream in(wire_log_text);
  int line_no = 0;
  for (std::string line; std::getline(in, line);) {
    ++line_no;
    if (line.empty()) continue;
    const std::string where = "line " + std::to_string(line_no);
    try {
      const json j = json::parse(line);
      Event e{j.at("t").get<double>(), j.at("event").get<std::string>()};
      if (e.name == "lidar_packet") e.index = j.at("index").get<int>();
      if (e.name == "cmd_vel") e.zero = j.at("linear").get<double>() == 0.0 && j.at("angular").get<double>() == 0.0;
      if (e.name == "fault") e.unplug_lidar = j.at("command").get<std::string>() == "unplug lidar";
      events.push_back(std::move(e));
    } catch (const json::exception& error) {
      throw InputError("<wire log>", where, std::string("a JSON object with t, event and its fields (") + error.what() + ")");
    }
  }
  std::vector<double> latencies;
  double last_good = -1.0;
  for (std::size_t i = 0; i < events.size(); ++i) {
    if (events[i].name == "lidar_packet" && events[i].index == lds01::kPackets - 1) last_good = events[i].t;
    if (!events[i].unplug_lidar || last_good < 0.0) continue;
    double latency = std::numeric_limits<double>::infinity();
    for (const Event& e : events) {
      if (e.name == "cmd_vel" && e.zero && e.t >= last_good) {
        latency = e.t - last_good;
        break;
      }
    }
    latencies.push_back(latency);
  }
  return latencies;
}

RobotSim::RobotSim(const RobotSimOptions& options)
    : options_(options), sim_(checked_robot(options.robot)), robot_(sim_.robot()), rng_(Rng::stream(options.seed, 18)) {
  const nav::ConditionParams& condition = checked_condition(options.condition);
  check_range(options.duration_s, 0.0, 1e7, "--duration", "seconds (0: until quit)");
  check_range(options.drop_status, 0.0, 1.0, "--drop-status", "a probability");
  check_range(options.delay_ms, 0.0, 10000.0, "--delay", "milliseconds");
  check_range(options.lidar_garbage_per_turn, 0, 100000, "--lidar-garbage", "bytes per turn");
  if (options.unplug_lidar_after_s >= 0.0) check_range(options.unplug_lidar_after_s, 0.0, 1e7, "--unplug-lidar-after", "seconds");
  sim_.reset(condition, options.seed);
  pose_ = sim_.pose();
  stats_.true_goal_distance_m = std::hypot(sim_.goal_x() - pose_.x, sim_.goal_y() - pose_.y);
  drop_status_ = options.drop_status;
  delay_s_ = options.delay_ms / 1000.0;
  if (!options.wire_log.empty()) {
    wire_log_ = std::fopen(options.wire_log.c_str(), "w");
    if (wire_log_ == nullptr) {
      throw InputError("<command line>", "--wire-log", "a writable file; " + options.wire_log + ": " + std::strerror(errno));
    }
  }
  opencr_path_ = open_pty(opencr_master_, opencr_slave_);
  lidar_path_ = open_pty(lidar_master_, lidar_slave_);
}

RobotSim::~RobotSim() {
  for (const int fd : {opencr_master_, opencr_slave_, lidar_master_, lidar_slave_}) {
    if (fd >= 0) ::close(fd);
  }
  if (wire_log_ != nullptr) std::fclose(wire_log_);
}

std::array<double, 2> RobotSim::goal_in_odometry_frame() const {
  const nav::Pose& start = sim_.start();
  const double dx = sim_.goal_x() - start.x, dy = sim_.goal_y() - start.y;
  const double c = std::cos(start.theta), s = std::sin(start.theta);
  return {c * dx + s * dy, -s * dx + c * dy};
}

json RobotSim::describe() const {
  const std::array<double, 2> goal = goal_in_odometry_frame();
  return {{"opencr", opencr_path_}, {"lidar", lidar_path_},      {"goal", {goal[0], goal[1]}},
          {"seed", options_.seed},  {"robot", options_.robot}, {"condition", options_.condition},
          {"control_dt", sim_.world().control_dt}};
}

void RobotSim::inject(const std::string& line) {
  (void)parse_fault_command(line);
  const std::lock_guard lock(mutex_);
  pending_.push_back(line);
}

RobotSimStats RobotSim::stats() const {
  const std::lock_guard lock(mutex_);
  return stats_;
}

nav::Pose RobotSim::pose() const {
  const std::lock_guard lock(mutex_);
  return pose_;
}

json RobotSim::stats_json() const {
  const RobotSimStats s = stats();
  return {{"instructions", s.instructions},
          {"bad_instructions", s.bad_instructions},
          {"statuses_sent", s.statuses_sent},
          {"statuses_dropped", s.statuses_dropped},
          {"statuses_delayed", s.statuses_delayed},
          {"cmd_vel_writes", s.cmd_vel_writes},
          {"torque_writes", s.torque_writes},
          {"heartbeat_timeouts", s.heartbeat_timeouts},
          {"lidar_packets", s.lidar_packets},
          {"lidar_turns", s.lidar_turns},
          {"lidar_overflow_bytes", s.lidar_overflow_bytes},
          {"garbage_bytes", s.garbage_bytes},
          {"dropped_bytes", s.dropped_bytes},
          {"faults", s.faults},
          {"bad_commands", s.bad_commands},
          {"steps", s.steps},
          {"collisions", s.collisions},
          {"reached_goal", s.reached_goal},
          {"true_goal_distance_m", s.true_goal_distance_m},
          {"path_m", s.path_m}};
}

void RobotSim::log_event(double now, const json& fields) {
  if (wire_log_ == nullptr) return;
  json line = fields;
  line["t"] = now;
  const std::string text = line.dump() + "\n";
  std::fputs(text.c_str(), wire_log_);
  std::fflush(wire_log_);
}

void RobotSim::write_lidar(const std::vector<std::uint8_t>& bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(lidar_master_, bytes.data() + done, bytes.size() - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
    } else if (n < 0 && errno == EINTR) {
      continue;
    } else {
      break;  // the pty's buffer is full: nobody reads the lidar
    }
  }
  stats_.lidar_overflow_bytes += bytes.size() - done;
}

void RobotSim::write_opencr(const std::vector<std::uint8_t>& bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(opencr_master_, bytes.data() + done, bytes.size() - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
    } else if (n < 0 && errno == EINTR) {
      continue;
    } else {
      break;  // nobody reads the board's port: the status is lost, as on a real bus
    }
  }
}

void RobotSim::apply(const FaultCommand& command, const std::string& text, double now) {
  ++stats_.faults;
  log_event(now, {{"event", "fault"}, {"command", text}});
  switch (command.kind) {
    case FaultCommand::Kind::unplug:
    case FaultCommand::Kind::replug: {
      const bool unplug = command.kind == FaultCommand::Kind::unplug;
      if (command.lidar) {
        lidar_unplugged_ = unplug;
        lidar_queue_.clear();
      } else {
        opencr_unplugged_ = unplug;
      }
      break;
    }
    case FaultCommand::Kind::garbage: {
      std::vector<std::uint8_t> bytes(static_cast<std::size_t>(command.value));
      for (std::uint8_t& byte : bytes) byte = static_cast<std::uint8_t>(rng_.below(256));
      stats_.garbage_bytes += bytes.size();
      if (command.lidar) {
        write_lidar(bytes);
      } else {
        write_opencr(bytes);
      }
      break;
    }
    case FaultCommand::Kind::drop_byte: drop_next_byte_ = true; break;
    case FaultCommand::Kind::delay: delay_s_ = command.value / 1000.0; break;
    case FaultCommand::Kind::drop_status: drop_status_ = command.value; break;
    case FaultCommand::Kind::quit: stop_.store(true); break;
  }
}

void RobotSim::publish_sensors(double now) {
  opencr::BoardState s;
  s.millis = static_cast<std::uint32_t>((now - start_s_) * 1000.0);
  s.battery_v = 12.0;  // a charged 3S Li-Po; the model does not drain it
  s.battery_percent = (12.0 - 10.5) / (12.3 - 10.5) * 100.0;
  const nav::Twist twist = sim_.twist();
  const double dt = sim_.world().control_dt;
  s.angular_velocity = {0.0F, 0.0F, static_cast<float>(twist.angular)};
  s.linear_acceleration = {static_cast<float>((twist.linear - previous_linear_) / dt), 0.0F, 9.80665F};
  previous_linear_ = twist.linear;
  const double yaw = nav::wrap_angle(sim_.pose().theta - sim_.start().theta);  // the IMU starts at 0
  s.orientation = {static_cast<float>(std::cos(0.5 * yaw)), 0.0F, 0.0F, static_cast<float>(std::sin(0.5 * yaw))};
  const std::array<double, 2> speeds = sim_.wheel_speeds();
  const double unit = mps_per_velocity_unit(robot_);
  s.present_velocity = {static_cast<std::int32_t>(speeds[0] / unit), static_cast<std::int32_t>(speeds[1] / unit)};
  s.present_position = sim_.wheel_ticks();
  firmware_.publish(s);
}

void RobotSim::step(double now) {
  const std::uint64_t timeouts_before = firmware_.stats().heartbeat_timeouts;
  const opencr::MotorCommand command = firmware_.control(now);
  if (firmware_.stats().heartbeat_timeouts != timeouts_before) {
    ++stats_.heartbeat_timeouts;
    log_event(now, {{"event", "heartbeat_timeout"}});
  }
  const nav::SimStep result = sim_.step_cmd_vel(command.linear_mps, command.angular_rps);
  ++stats_.steps;
  if (result.collided) {
    if (!colliding_) log_event(now, {{"event", "collision"}});
    ++stats_.collisions;
  }
  colliding_ = result.collided;
  if (result.reached_goal && !stats_.reached_goal) {
    stats_.reached_goal = true;
    log_event(now, {{"event", "goal"}});
  }
  const nav::Pose pose = sim_.pose();
  stats_.path_m += std::hypot(pose.x - pose_.x, pose.y - pose_.y);
  stats_.true_goal_distance_m = std::hypot(sim_.goal_x() - pose.x, sim_.goal_y() - pose.y);
  pose_ = pose;
  publish_sensors(now);
  if (sim_.new_scan() && lidar_running_ && !lidar_unplugged_) {
    const lds01::Scan& scan = sim_.latest_scan();
    const double turn_s = 60.0 / std::max(1.0, sim_.scan_record().rpm);
    for (int n = 0; n < lds01::kPackets; ++n) {
      const std::array<std::uint8_t, lds01::kPacketBytes> packet = lds01::encode_packet(scan, n);
      Timed timed{now + (n + 1) * turn_s / lds01::kPackets, {packet.begin(), packet.end()}, n};
      if (n == 0 && options_.lidar_garbage_per_turn > 0) {
        std::vector<std::uint8_t> garbage(static_cast<std::size_t>(options_.lidar_garbage_per_turn));
        for (std::uint8_t& byte : garbage) byte = static_cast<std::uint8_t>(rng_.below(256));
        stats_.garbage_bytes += garbage.size();
        timed.bytes.insert(timed.bytes.begin(), garbage.begin(), garbage.end());
      }
      lidar_queue_.push_back(std::move(timed));
    }
    ++turn_;
  }
}

void RobotSim::handle_opencr(double now) {
  std::array<std::uint8_t, 1024> chunk{};
  for (;;) {
    const ssize_t n = ::read(opencr_master_, chunk.data(), chunk.size());
    if (n <= 0) break;
    parser_.feed(std::span(chunk).first(static_cast<std::size_t>(n)));
  }
  while (std::optional<dxl::Packet> packet = parser_.next()) {
    ++stats_.instructions;
    std::vector<std::uint8_t> reply = firmware_.handle(*packet, now);
    const opencr::Firmware::WriteEvent written = firmware_.last_write();
    if (written.cmd_velocity) {
      ++stats_.cmd_vel_writes;
      const std::array<double, 2> cmd = firmware_.commanded();
      log_event(now, {{"event", "cmd_vel"}, {"linear", cmd[0]}, {"angular", cmd[1]}});
    }
    if (written.torque) {
      ++stats_.torque_writes;
      log_event(now, {{"event", "torque"}, {"enable", firmware_.torque_enabled()}});
    }
    if (reply.empty()) continue;
    if (opencr_unplugged_ || (drop_status_ > 0.0 && rng_.uniform() < drop_status_)) {
      ++stats_.statuses_dropped;
    } else if (delay_s_ > 0.0) {
      ++stats_.statuses_delayed;
      status_queue_.push_back({now + delay_s_, std::move(reply), -1});
    } else {
      write_opencr(reply);
      ++stats_.statuses_sent;
    }
  }
  stats_.bad_instructions = parser_.stats().bad_packets;
}

void RobotSim::handle_lidar_input(double now) {
  std::array<std::uint8_t, 64> chunk{};
  for (;;) {
    const ssize_t n = ::read(lidar_master_, chunk.data(), chunk.size());
    if (n <= 0) break;
    for (ssize_t i = 0; i < n; ++i) {
      if (chunk[static_cast<std::size_t>(i)] == 'b' && !lidar_running_) {
        lidar_running_ = true;
        log_event(now, {{"event", "lidar_start"}});
      } else if (chunk[static_cast<std::size_t>(i)] == 'e' && lidar_running_) {
        lidar_running_ = false;
        lidar_queue_.clear();
        log_event(now, {{"event", "lidar_stop"}});
      }
    }
  }
}

void RobotSim::send_due(double now) {
  while (!status_queue_.empty() && status_queue_.front().at_s <= now) {
    write_opencr(status_queue_.front().bytes);
    ++stats_.statuses_sent;
    status_queue_.pop_front();
  }
  while (!lidar_queue_.empty() && lidar_queue_.front().at_s <= now) {
    Timed& packet = lidar_queue_.front();
    if (drop_next_byte_) {
      drop_next_byte_ = false;
      const std::size_t at = packet.bytes.size() - lds01::kPacketBytes + 2 + rng_.below(lds01::kPacketBytes - 2);
      packet.bytes.erase(packet.bytes.begin() + static_cast<std::ptrdiff_t>(at));
      ++stats_.dropped_bytes;
    }
    write_lidar(packet.bytes);
    ++stats_.lidar_packets;
    if (packet.index == lds01::kPackets - 1) ++stats_.lidar_turns;
    log_event(now, {{"event", "lidar_packet"}, {"index", packet.index}, {"turn", turn_ - 1}});
    lidar_queue_.pop_front();
  }
}

void RobotSim::run(int command_fd) {
  const double dt = sim_.world().control_dt;
  start_s_ = now_s();
  next_step_s_ = start_s_ + dt;
  bool unplug_scheduled = options_.unplug_lidar_after_s >= 0.0;
  std::string command_text;
  {
    const std::lock_guard lock(mutex_);
    publish_sensors(start_s_);
  }
  while (!stop_.load()) {
    double now = now_s();
    double wake = now + 0.05;
    {
      const std::lock_guard lock(mutex_);
      for (const std::string& line : pending_) apply(parse_fault_command(line), line, now);
      pending_.clear();
      if (unplug_scheduled && now - start_s_ >= options_.unplug_lidar_after_s) {
        unplug_scheduled = false;
        apply({FaultCommand::Kind::unplug, true, 0.0}, "unplug lidar", now);
      }
      if (options_.duration_s > 0.0 && now - start_s_ >= options_.duration_s) break;
      handle_opencr(now);
      handle_lidar_input(now);
      while (now >= next_step_s_) {
        step(now);
        next_step_s_ += dt;
      }
      send_due(now_s());
      wake = std::min(wake, next_step_s_);
      if (!lidar_queue_.empty()) wake = std::min(wake, lidar_queue_.front().at_s);
      if (!status_queue_.empty()) wake = std::min(wake, status_queue_.front().at_s);
    }
    if (stop_.load()) break;
    std::array<pollfd, 3> fds{pollfd{opencr_master_, POLLIN, 0}, pollfd{lidar_master_, POLLIN, 0},
                              pollfd{command_fd, POLLIN, 0}};
    const nfds_t count = command_fd >= 0 ? 3 : 2;
    now = now_s();
    const double wait = std::max(0.0, wake - now);
    timespec timeout{static_cast<time_t>(wait), static_cast<long>((wait - std::floor(wait)) * 1e9)};
    const int ready = ::ppoll(fds.data(), count, &timeout, nullptr);
    if (ready <= 0 || command_fd < 0 || (fds[2].revents & (POLLIN | POLLHUP)) == 0) continue;
    std::array<char, 1024> chunk{};
    const ssize_t n = ::read(command_fd, chunk.data(), chunk.size());
    if (n <= 0) {
      if (n == 0 || (errno != EINTR && errno != EAGAIN)) command_fd = -1;  // end of commands: keep running
      continue;
    }
    command_text.append(chunk.data(), static_cast<std::size_t>(n));
    for (std::size_t eol; (eol = command_text.find('\n')) != std::string::npos;) {
      std::string line = command_text.substr(0, eol);
      command_text.erase(0, eol + 1);
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.find_first_not_of(" \t") == std::string::npos) continue;
      const std::lock_guard lock(mutex_);
      try {
        apply(parse_fault_command(line), line, now_s());
      } catch (const InputError& e) {
        ++stats_.bad_commands;
        std::fprintf(stderr, "cpo-robot-sim: %s\n", e.what());
      }
    }
  }
  // What the master sent last (a final zero cmd_vel, torque off, the lidar's stop byte) is logged
  // even when the signal to end came right after it.
  const std::lock_guard lock(mutex_);
  handle_opencr(now_s());
  handle_lidar_input(now_s());
  log_event(now_s(), {{"event", "end"}});
}

}  // namespace cpo::deploy
