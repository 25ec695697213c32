// cpo-deploy's LCM decoders (bytes from the network): every message type on the same bytes; what
// one accepts is converted to the robot's readings as the LCM target does.
#include "deploy/lcm_messages.hpp"
#include "fuzz_target.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace msg = cpo::deploy::lcm_messages;
  return cpo::fuzz::run_one([&] {
    std::string why;
    if (const auto scan = msg::decode_scan(data, size, &why)) (void)msg::to_lds01_scan(*scan);
    if (const auto odometry = msg::decode_odometry(data, size, &why)) (void)msg::to_odometry(*odometry);
    if (const auto gesture = msg::decode_gesture(data, size, &why)) (void)msg::to_gesture(*gesture);
    (void)msg::decode_estop(data, size, &why);
    (void)msg::decode_twist(data, size, &why);
    (void)msg::decode_decision(data, size, &why);
  });
}
