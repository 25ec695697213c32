#pragma once
/// The LDS-01's byte stream (230400 baud, envs/navigation/lds01.hpp's packet format) turned into
/// complete turns: sync on 0xFA followed by an index byte 0xA0..0xDB, 42-byte packets checked by
/// lds01::decode_packet, packets 0..59 assembled into one lds01::Scan. A bad packet (checksum,
/// or a dropped byte that shifts the next sync into it) costs one byte: the reader skips it and
/// looks for the next sync, so it is back in step at the next packet. A turn is delivered only
/// when all 60 packets arrived in order; a turn with a missing packet is dropped and counted
/// (its missing beams would read as free space to the observation's sectors). Bounds-checked and
/// fuzzed (tests/fuzz/fuzz_lds_stream.cpp).
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "deploy/byte_window.hpp"
#include "envs/navigation/lds01.hpp"

namespace cpo::deploy {

/// bytes, resyncs (runs of bytes skipped to reach a sync) and skipped: StreamCounts.
struct LdsStreamStats : StreamCounts {
  std::uint64_t packets = 0;            ///< valid packets
  std::uint64_t bad_packets = 0;        ///< sync and index found, checksum wrong
  std::uint64_t turns = 0;              ///< complete turns delivered
  std::uint64_t incomplete_turns = 0;   ///< turns dropped for a missing packet
};

class LdsStreamReader {
 public:
  /// Adds bytes received at `now_s` (seconds, the loop's clock) and parses every packet they
  /// complete. Returns the number of turns completed by these bytes.
  int feed(std::span<const std::uint8_t> bytes, double now_s);
  /// The last complete turn, once one arrived.
  const std::optional<envs::navigation::lds01::Scan>& scan() const { return scan_; }
  /// When the last complete turn's last packet arrived (< 0: never).
  double scan_stamp_s() const { return scan_stamp_s_; }
  /// When the last valid packet arrived (< 0: never): the sensor is alive.
  double packet_stamp_s() const { return packet_stamp_s_; }
  /// Turret speed (rpm) of the last valid packet, 0 before one.
  double rpm() const { return rpm_; }
  const LdsStreamStats& stats() const { return stats_; }

 private:
  void skip(std::size_t count) { window_.skip(count, stats_); }
  void on_packet(const envs::navigation::lds01::Packet& packet, double now_s);

  ByteWindow window_;
  envs::navigation::lds01::Scan building_;
  int next_index_ = -1;  ///< the packet index the turn in progress expects (-1: wait for 0)
  std::optional<envs::navigation::lds01::Scan> scan_;
  double scan_stamp_s_ = -1.0;
  double packet_stamp_s_ = -1.0;
  double rpm_ = 0.0;
  int completed_ = 0;
  LdsStreamStats stats_;
};

}  // namespace cpo::deploy
