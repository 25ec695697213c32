#include "deploy/lcm_target.hpp"

#include <algorithm>
#include <chrono>
#include <cerrno>
#include <cmath>
#include <string_view>

#include "core/error.hpp"

#if CPO_WITH_LCM
#include <lcm/lcm-cpp.hpp>

#include "deploy/lcm_messages.hpp"
#endif

namespace cpo::deploy {

void set_lcm_channel(LcmChannels& channels, const std::string& assignment) {
  const std::size_t eq = assignment.find('=');
  const std::string role = assignment.substr(0, eq);
  const std::string name = eq == std::string::npos ? "" : assignment.substr(eq + 1);
  if (eq == std::string::npos || name.empty())
    throw InputError("<command line>", "--lcm-channel", "ROLE=CHANNEL with a non-empty channel, got '" + assignment + "'");
  std::string* slot = role == "scan"       ? &channels.scan
                      : role == "odometry" ? &channels.odometry
                      : role == "gesture"  ? &channels.gesture
                      : role == "estop"    ? &channels.estop
                      : role == "command"  ? &channels.command
                      : role == "decision" ? &channels.decision
                                           : nullptr;
  if (!slot)
    throw InputError("<command line>", "--lcm-channel",
                     "a role scan, odometry, gesture, estop, command or decision, got '" + role + "'");
  *slot = name;
}

#if CPO_WITH_LCM

namespace {

std::int64_t utime_now() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
}

/// What lcm_create accepts: PROVIDER://NETWORK?OPTIONS with a known provider. LCM itself prints
/// to stderr and returns NULL on a bad URL; this check names the flag first.
void check_url(const std::string& url) {
  if (url.empty()) return;
  const std::size_t sep = url.find("://");
  const std::string provider = sep == std::string::npos ? "" : url.substr(0, sep);
  static const char* const kProviders[] = {"udpm", "memq", "file", "tcpq", "mpudpm"};
  if (std::find(std::begin(kProviders), std::end(kProviders), provider) == std::end(kProviders))
    throw InputError("<command line>", "--lcm-url",
                     "an LCM URL PROVIDER://NETWORK?OPTIONS with provider udpm, mpudpm, memq, file or tcpq, got '" + url +
                         "'");
}

}  // namespace

LcmTarget::LcmTarget(const LcmTargetOptions& options) : options_(options) {
  check_url(options.url);
  lcm_ = std::make_unique<lcm::LCM>(options.url);
  if (!lcm_->good()) throw InputError("<command line>", "--lcm-url", "an LCM URL that LCM can open, got '" + options.url + "'");
}

LcmTarget::~LcmTarget() = default;

void LcmTarget::start() {
  if (started_) return;
  subscribe(options_.channels.scan, &LcmTarget::on_scan);
  subscribe(options_.channels.odometry, &LcmTarget::on_odometry);
  subscribe(options_.channels.gesture, &LcmTarget::on_gesture);
  subscribe(options_.channels.estop, &LcmTarget::on_estop);
  started_ = true;
  command(0.0, 0.0);
}

void LcmTarget::poll(double until_s, Readings& readings) {
  readings_ = &readings;
  fresh_ = false;
  // Handle what arrives until `until_s`; return once something new came.
  while (!fresh_) {
    const double left = until_s - now_s();
    if (left <= 0.0) break;
    const int timeout_ms = std::max(0, static_cast<int>(std::ceil(left * 1000.0)));
    const int status = lcm_->handleTimeout(timeout_ms);
    if (status < 0) {
      readings_ = nullptr;
      if (errno == EINTR) return;  // a signal: the loop checks its stop flag
      throw LinkError("lcm: receiving failed on " + (options_.url.empty() ? std::string("the default URL") : options_.url));
    }
    if (status == 0) break;
  }
  readings_ = nullptr;
}

void LcmTarget::command(double linear_mps, double angular_rps) {
  const cpo_deploy::twist_t message = lcm_messages::twist_message(linear_mps, angular_rps, utime_now());
  if (lcm_->publish(options_.channels.command, &message) != 0)
    throw LinkError("lcm: publishing on " + options_.channels.command + " failed");
  stats_.bytes_out += static_cast<std::uint64_t>(message.getEncodedSize());
}

void LcmTarget::stop() noexcept {
  try {
    // Zero velocity, twice: a datagram may be lost. An LCM robot's torque is its driver's business.
    const cpo_deploy::twist_t message = lcm_messages::twist_message(0.0, 0.0, utime_now());
    lcm_->publish(options_.channels.command, &message);
    lcm_->publish(options_.channels.command, &message);
  } catch (...) {
  }
}

void LcmTarget::publish(const TraceRecord& record) {
  cpo_deploy::decision_t message;
  message.utime = utime_now();
  message.decision = record.decision;
  message.linear = record.linear;
  message.angular = record.angular;
  message.action[0] = record.action.size() > 0 ? record.action(0) : 0.0;
  message.action[1] = record.action.size() > 1 ? record.action(1) : 0.0;
  for (const TraceOverride& o : record.overrides) message.overrides.push_back(o.reason);
  message.num_overrides = static_cast<std::int32_t>(message.overrides.size());
  if (record.explanation) {
    for (const auto& [variable, beta] : record.explanation->at("beta").items()) {
      message.variables.push_back(variable);
      message.beta_velocity.push_back(beta.value("velocity", 0.0));
      message.beta_turn.push_back(beta.value("turn", 0.0));
    }
    message.cause = record.explanation->value("cause", "");
    message.counterfactual = record.explanation->value("counterfactual", "");
  }
  message.num_variables = static_cast<std::int32_t>(message.variables.size());
  message.trace_json = trace_record_to_json(record).dump();
  if (lcm_->publish(options_.channels.decision, &message) != 0)
    throw LinkError("lcm: publishing on " + options_.channels.decision + " failed");
  stats_.bytes_out += static_cast<std::uint64_t>(message.getEncodedSize());
}

void LcmTarget::subscribe(const std::string& channel, Handler handler) {
  handlers_[channel] = handler;
  // Channel names are regular expressions to LCM: subscribe to exactly this one.
  std::string exact;
  for (char c : channel) {
    if (std::string_view("\\^$.|?*+()[]{}").find(c) != std::string_view::npos) exact += '\\';
    exact += c;
  }
  lcm_->subscribe(exact, &LcmTarget::dispatch, this);
}

void LcmTarget::dispatch(const lcm::ReceiveBuffer* buffer, const std::string& channel) {
  stats_.bytes_in += buffer->data_size;
  const auto found = handlers_.find(channel);
  if (found != handlers_.end() && readings_) (this->*found->second)(buffer);
}

void LcmTarget::on_scan(const lcm::ReceiveBuffer* buffer) {
  const auto message = lcm_messages::decode_scan(buffer->data, buffer->data_size);
  if (!message) {
    ++stats_.bad_packets;
    return;
  }
  readings_->scan = lcm_messages::to_lds01_scan(*message);
  readings_->scan_stamp_s = readings_->scan_data_stamp_s = now_s();  // a message is a whole turn
  ++readings_->scan_count;
  fresh_ = true;
}

void LcmTarget::on_odometry(const lcm::ReceiveBuffer* buffer) {
  const auto message = lcm_messages::decode_odometry(buffer->data, buffer->data_size);
  if (!message) {
    ++stats_.bad_packets;
    return;
  }
  readings_->odometry = lcm_messages::to_odometry(*message);
  readings_->odometry_stamp_s = now_s();
  ++readings_->odometry_count;
  fresh_ = true;
}

void LcmTarget::on_gesture(const lcm::ReceiveBuffer* buffer) {
  const auto message = lcm_messages::decode_gesture(buffer->data, buffer->data_size);
  if (!message) {
    ++stats_.bad_packets;
    return;
  }
  readings_->gesture = lcm_messages::to_gesture(*message);
  readings_->gesture_stamp_s = now_s();
  fresh_ = true;
}

void LcmTarget::on_estop(const lcm::ReceiveBuffer* buffer) {
  const auto message = lcm_messages::decode_estop(buffer->data, buffer->data_size);
  if (!message) {
    ++stats_.bad_packets;
    return;
  }
  if (message->engaged) readings_->estop = true;
  fresh_ = true;
}

bool lcm_available() { return true; }

std::unique_ptr<Target> make_lcm_target(const LcmTargetOptions& options) { return std::make_unique<LcmTarget>(options); }

void publish_decision(Target& target, const TraceRecord& record) {
  if (auto* lcm_target = dynamic_cast<LcmTarget*>(&target)) lcm_target->publish(record);
}

#else

bool lcm_available() { return false; }

std::unique_ptr<Target> make_lcm_target(const LcmTargetOptions&) {
  throw InputError("<command line>", "--target", "sim or serial: this build has no LCM (configure with -DCPO_WITH_LCM=ON)");
}

void publish_decision(Target&, const TraceRecord&) {}

#endif

}  // namespace cpo::deploy
