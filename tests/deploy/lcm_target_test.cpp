#include "deploy/lcm_target.hpp"

#include <gtest/gtest.h>

#include "core/error.hpp"

#if CPO_WITH_LCM
#include <lcm/lcm-cpp.hpp>

#include "deploy/lcm_messages.hpp"
#endif

namespace cpo::deploy {
namespace {

TEST(LcmChannels, Assignments) {
  LcmChannels channels;
  set_lcm_channel(channels, "scan=ROBOT1_SCAN");
  set_lcm_channel(channels, "decision=AUDIT");
  EXPECT_EQ(channels.scan, "ROBOT1_SCAN");
  EXPECT_EQ(channels.decision, "AUDIT");
  EXPECT_THROW(set_lcm_channel(channels, "wheels=W"), InputError);
  EXPECT_THROW(set_lcm_channel(channels, "scan="), InputError);
  EXPECT_THROW(set_lcm_channel(channels, "scan"), InputError);
}

#if CPO_WITH_LCM

namespace nav = envs::navigation;
namespace msg = lcm_messages;

template <class Message>
std::vector<std::uint8_t> encode(const Message& message) {
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(message.getEncodedSize()));
  EXPECT_EQ(message.encode(bytes.data(), 0, static_cast<int>(bytes.size())), static_cast<int>(bytes.size()));
  return bytes;
}

nav::lds01::Scan sample_scan() {
  nav::lds01::Scan scan;
  for (int k = 0; k < nav::lds01::kBeams; ++k)
    scan.range_mm[static_cast<std::size_t>(k)] = k % 7 == 0 ? 0 : static_cast<std::uint16_t>(300 + 5 * k);
  return scan;
}

TEST(LcmMessages, ScanRoundTripsThroughTheLaserScanShape) {
  const nav::lds01::Scan scan = sample_scan();
  const auto bytes = encode(msg::scan_message(scan, 123));
  const auto decoded = msg::decode_scan(bytes.data(), bytes.size());
  ASSERT_TRUE(decoded);
  EXPECT_EQ(decoded->utime, 123);
  EXPECT_EQ(msg::to_lds01_scan(*decoded).range_mm, scan.range_mm);
}

TEST(LcmMessages, RejectsTruncatedHostileAndInvalidMessages) {
  const auto bytes = encode(msg::scan_message(sample_scan(), 1));
  std::string why;
  // Every truncation.
  for (std::size_t n = 0; n < bytes.size(); n += 37) EXPECT_FALSE(msg::decode_scan(bytes.data(), n, &why)) << n;
  EXPECT_FALSE(msg::decode_scan(bytes.data(), bytes.size() - 1, &why));
  // Trailing bytes.
  auto longer = bytes;
  longer.push_back(0);
  EXPECT_FALSE(msg::decode_scan(longer.data(), longer.size(), &why));
  // A count far beyond the buffer (the generated decoder would resize to it first).
  auto hostile = bytes;
  hostile[16] = 0x7F;
  hostile[17] = 0xFF;
  EXPECT_FALSE(msg::decode_scan(hostile.data(), hostile.size(), &why));
  hostile[16] = 0xFF;  // negative
  EXPECT_FALSE(msg::decode_scan(hostile.data(), hostile.size(), &why));
  // Another type's bytes (hash mismatch).
  const auto odometry = encode(msg::odometry_message(nav::Odometry{}, 1));
  EXPECT_FALSE(msg::decode_scan(odometry.data(), odometry.size(), &why));
  // Non-finite values.
  nav::Odometry bad;
  bad.x = NAN;
  const auto nan_odometry = encode(msg::odometry_message(bad, 1));
  EXPECT_FALSE(msg::decode_odometry(nan_odometry.data(), nan_odometry.size(), &why));
  EXPECT_NE(why.find("finite"), std::string::npos);
  cpo_deploy::gesture_t gesture = msg::gesture_message(nav::GestureObservation{}, 1);
  gesture.reading = 5;
  const auto bad_gesture = encode(gesture);
  EXPECT_FALSE(msg::decode_gesture(bad_gesture.data(), bad_gesture.size(), &why));
  // A string whose length field is 0 (the generated decoder would assign length - 1 bytes).
  cpo_deploy::estop_t estop;
  estop.utime = 1;
  estop.engaged = true;
  estop.reason = "button";
  auto estop_bytes = encode(estop);
  ASSERT_TRUE(msg::decode_estop(estop_bytes.data(), estop_bytes.size()));
  estop_bytes[17] = estop_bytes[18] = estop_bytes[19] = estop_bytes[20] = 0;
  EXPECT_FALSE(msg::decode_estop(estop_bytes.data(), estop_bytes.size(), &why));
}

class LcmTargetTest : public ::testing::Test {
 protected:
  LcmTargetTest() {
    options_.url = "memq://";
    target_ = std::make_unique<LcmTarget>(options_);
    target_->start();
  }
  template <class Message>
  void publish(const std::string& channel, const Message& message) {
    ASSERT_EQ(target_->bus().publish(channel, &message), 0);
  }
  LcmTargetOptions options_;
  std::unique_ptr<LcmTarget> target_;
  Readings readings_;
};

TEST_F(LcmTargetTest, ReceivesReadingsOverMemq) {
  nav::Odometry odometry;
  odometry.x = 0.5;
  odometry.theta = 0.3;
  odometry.linear = 0.1;
  publish("ODOMETRY", msg::odometry_message(odometry, 1));
  publish("SCAN", msg::scan_message(sample_scan(), 2));
  nav::GestureObservation gesture;
  gesture.reading = nav::gesture_stop;
  gesture.confidence = 0.9;
  gesture.person_detected = true;
  gesture.person_x = 1.0;
  publish("GESTURE", msg::gesture_message(gesture, 3));
  const double until = now_s() + 0.05;
  while (now_s() < until) target_->poll(until, readings_);
  EXPECT_EQ(readings_.odometry_count, 1u);
  EXPECT_DOUBLE_EQ(readings_.odometry.x, 0.5);
  EXPECT_DOUBLE_EQ(readings_.odometry.linear, 0.1);
  EXPECT_EQ(readings_.scan_count, 1u);
  EXPECT_EQ(readings_.scan.range_mm, sample_scan().range_mm);
  EXPECT_EQ(readings_.gesture.reading, nav::gesture_stop);
  EXPECT_TRUE(readings_.gesture.person_detected);
  EXPECT_GT(readings_.scan_stamp_s, 0.0);
  EXPECT_FALSE(readings_.estop);
  EXPECT_EQ(target_->stats().bad_packets, 0u);
}

TEST_F(LcmTargetTest, BadBytesAreCountedAndIgnored) {
  const std::uint8_t garbage[] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
  ASSERT_EQ(target_->bus().publish("SCAN", garbage, sizeof garbage), 0);
  ASSERT_EQ(target_->bus().publish("ODOMETRY", garbage, 3), 0);
  const double until = now_s() + 0.05;
  while (now_s() < until) target_->poll(until, readings_);
  EXPECT_EQ(target_->stats().bad_packets, 2u);
  EXPECT_EQ(readings_.scan_count, 0u);
  EXPECT_LT(readings_.scan_stamp_s, 0.0);
}

TEST_F(LcmTargetTest, EstopChannelRaisesTheInput) {
  cpo_deploy::estop_t estop;
  estop.utime = 1;
  estop.engaged = true;
  estop.reason = "operator";
  publish("ESTOP", estop);
  const double until = now_s() + 0.05;
  while (now_s() < until && !readings_.estop) target_->poll(until, readings_);
  EXPECT_TRUE(readings_.estop);
}

struct TwistLog {
  std::vector<cpo_deploy::twist_t> twists;
  std::vector<cpo_deploy::decision_t> decisions;
  void on_twist(const lcm::ReceiveBuffer*, const std::string&, const cpo_deploy::twist_t* t) { twists.push_back(*t); }
  void on_decision(const lcm::ReceiveBuffer*, const std::string&, const cpo_deploy::decision_t* d) {
    decisions.push_back(*d);
  }
};

TEST_F(LcmTargetTest, PublishesCommandsDecisionsAndZeroOnStop) {
  TwistLog log;
  target_->bus().subscribe("CMD_VEL", &TwistLog::on_twist, &log);
  target_->bus().subscribe("DECISION", &TwistLog::on_decision, &log);
  target_->command(0.12, -0.4);
  TraceRecord record;
  record.decision = 3;
  record.observation = Eigen::VectorXd::Zero(nav::kObsSize);
  record.action = Eigen::Vector2d(0.5, -0.1);
  record.linear = 0.12;
  record.angular = -0.4;
  record.overrides = {{"linear_acceleration", "x"}};
  record.explanation = json{{"seed", 1}, {"sentence", "s"}, {"cause", "c"}, {"counterfactual", "k"},
                            {"beta", {{"goal_heading", {{"velocity", 0.2}, {"turn", 0.7}}}}}};
  target_->publish(record);
  target_->stop();
  while (target_->bus().handleTimeout(0) > 0) {
  }
  // start()'s zero command may still be queued: the last three are the command and stop's two zeros.
  ASSERT_GE(log.twists.size(), 3u);
  const std::size_t n = log.twists.size();
  EXPECT_DOUBLE_EQ(log.twists[n - 3].linear[0], 0.12);
  EXPECT_DOUBLE_EQ(log.twists[n - 3].angular[2], -0.4);
  for (std::size_t k = n - 2; k < n; ++k) {
    EXPECT_DOUBLE_EQ(log.twists[k].linear[0], 0.0);
    EXPECT_DOUBLE_EQ(log.twists[k].angular[2], 0.0);
  }
  ASSERT_EQ(log.decisions.size(), 1u);
  EXPECT_EQ(log.decisions[0].decision, 3);
  ASSERT_EQ(log.decisions[0].variables.size(), 1u);
  EXPECT_DOUBLE_EQ(log.decisions[0].beta_turn[0], 0.7);
  EXPECT_EQ(parse_trace_line(log.decisions[0].trace_json).decision, 3);
  const auto bytes = encode(log.decisions[0]);
  EXPECT_TRUE(msg::decode_decision(bytes.data(), bytes.size()));
}

TEST(LcmTarget, UrlThatDoesNotParseIsInputError) {
  LcmTargetOptions options;
  for (const char* url : {"carrier-pigeon://coop", "udpm", "not a url"}) {
    options.url = url;
    EXPECT_THROW(LcmTarget{options}, InputError) << url;
  }
}

#else

TEST(LcmTarget, NotInThisBuild) {
  EXPECT_FALSE(lcm_available());
  EXPECT_THROW(make_lcm_target({}), InputError);
}

#endif

}  // namespace
}  // namespace cpo::deploy
