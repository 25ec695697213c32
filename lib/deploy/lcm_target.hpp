#pragma once
/// The LCM target (docs/deploy.md "LCM"): subscribes to the scan, odometry, gesture and e-stop
/// channels, publishes velocity commands (twist_t) and decisions (decision_t) on configurable
/// channels, over any LCM provider URL (udpm://, memq://, file://). Received bytes are decoded
/// by lcm_messages (bounds-checked); a bad message is counted in LinkStats::bad_packets and
/// ignored. A reading's stamp is the loop clock (now_s) at receipt.
#include <map>
#include <memory>
#include <string>

#include "deploy/runtime.hpp"
#include "deploy/target.hpp"

#if CPO_WITH_LCM
namespace lcm {
class LCM;
struct ReceiveBuffer;
}  // namespace lcm
#endif

namespace cpo::deploy {

/// The channel names, by role.
struct LcmChannels {
  std::string scan = "SCAN", odometry = "ODOMETRY", gesture = "GESTURE", estop = "ESTOP";
  std::string command = "CMD_VEL", decision = "DECISION";
};

/// Sets the channel of `role` (scan, odometry, gesture, estop, command, decision) from a
/// "ROLE=CHANNEL" assignment. InputError(--lcm-channel, ...) for an unknown role or an empty name.
void set_lcm_channel(LcmChannels& channels, const std::string& assignment);

struct LcmTargetOptions {
  std::string url;  ///< LCM provider URL ("" = LCM's default, udpm://239.255.76.67:7667?ttl=0)
  LcmChannels channels;
};

/// Whether this build has the LCM target (CPO_WITH_LCM).
bool lcm_available();

/// The LCM target over `options.url`. InputError(--lcm-url, ...) when the URL does not parse or
/// names no provider; InputError when the build has no LCM.
std::unique_ptr<Target> make_lcm_target(const LcmTargetOptions& options);

/// Publishes `record` (with its explanation) on the decision channel of an LCM target made by
/// make_lcm_target. No-op for another target.
void publish_decision(Target& target, const TraceRecord& record);

#if CPO_WITH_LCM
class LcmTarget final : public Target {
 public:
  /// InputError(--lcm-url) when the URL does not parse or LCM cannot open it.
  explicit LcmTarget(const LcmTargetOptions& options);
  ~LcmTarget() override;
  std::string name() const override { return "lcm"; }
  void start() override;
  void poll(double until_s, Readings& readings) override;
  void command(double linear_mps, double angular_rps) override;
  void stop() noexcept override;
  LinkStats stats() const override { return stats_; }

  /// Publishes a decision_t of `record` on the decision channel.
  void publish(const TraceRecord& record);
  /// The LCM instance (a memq:// test publishes into it; memq is one instance's own queue).
  lcm::LCM& bus() { return *lcm_; }

 private:
  using Handler = void (LcmTarget::*)(const lcm::ReceiveBuffer*);
  void subscribe(const std::string& channel, Handler handler);
  void dispatch(const lcm::ReceiveBuffer* buffer, const std::string& channel);
  void on_scan(const lcm::ReceiveBuffer* buffer);
  void on_odometry(const lcm::ReceiveBuffer* buffer);
  void on_gesture(const lcm::ReceiveBuffer* buffer);
  void on_estop(const lcm::ReceiveBuffer* buffer);

  LcmTargetOptions options_;
  std::unique_ptr<lcm::LCM> lcm_;
  std::map<std::string, Handler> handlers_;
  Readings* readings_ = nullptr;
  bool fresh_ = false;
  bool started_ = false;
  LinkStats stats_;
};
#endif

}  // namespace cpo::deploy
