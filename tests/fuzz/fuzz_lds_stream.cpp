// The LDS-01 byte stream (cpo-deploy --target serial's lidar port): the stream reader, fed in
// chunks whose sizes the input's first byte chooses. Nothing here may throw or read outside the
// input; every delivered turn is a whole lds01::Scan.
#include "deploy/lds_stream.hpp"
#include "fuzz_target.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t chunk = 1 + data[0] % 128;
  const std::span<const std::uint8_t> bytes(data + 1, size - 1);
  cpo::deploy::LdsStreamReader reader;
  int turns = 0;
  for (std::size_t at = 0; at < bytes.size(); at += chunk) {
    turns += reader.feed(bytes.subspan(at, std::min(chunk, bytes.size() - at)), static_cast<double>(at));
  }
  const cpo::deploy::LdsStreamStats& stats = reader.stats();
  if (static_cast<std::uint64_t>(turns) != stats.turns || stats.turns * 60 > stats.packets) __builtin_trap();
  if (stats.turns > 0 && !reader.scan()) __builtin_trap();
  return 0;
}
