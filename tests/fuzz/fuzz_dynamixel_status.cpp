// Protocol 2.0 status packets from the OpenCR's port (cpo-deploy --target serial): the stream
// parser, fed in chunks whose sizes the input's first byte chooses, the unstuffing it uses and
// the control-table block decoder for every packet it delivers. Nothing here may throw: the
// bytes come from a device, not from a user.
#include "deploy/dynamixel.hpp"
#include "deploy/opencr.hpp"
#include "fuzz_target.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t chunk = 1 + data[0] % 64;
  const std::span<const std::uint8_t> bytes(data + 1, size - 1);
  cpo::deploy::dxl::PacketParser parser;
  std::uint64_t delivered = 0;
  for (std::size_t at = 0; at < bytes.size(); at += chunk) {
    parser.feed(bytes.subspan(at, std::min(chunk, bytes.size() - at)));
    while (std::optional<cpo::deploy::dxl::Packet> packet = parser.next()) {
      ++delivered;
      (void)cpo::deploy::dxl::describe_error(packet->error);
      (void)cpo::deploy::opencr::decode_read_block(packet->params);
    }
  }
  // The stream goes quiet: what a truncated packet hid is still delivered.
  while (parser.pending() > 0) {
    if (parser.abandon_partial()) ++delivered;
  }
  if (parser.stats().packets != delivered) __builtin_trap();
  parser.discard_partial();
  if (parser.pending() != 0) __builtin_trap();
  // The slave side's parser and the unstuffing on the raw bytes.
  cpo::deploy::dxl::PacketParser slave(cpo::deploy::dxl::PacketParser::Direction::instruction);
  slave.feed(bytes);
  while (slave.next()) {
  }
  const std::vector<std::uint8_t> unstuffed = cpo::deploy::dxl::unstuff(bytes);
  if (cpo::deploy::dxl::unstuff(cpo::deploy::dxl::stuff(unstuffed)) != unstuffed) __builtin_trap();
  return 0;
}
