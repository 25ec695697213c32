#include "deploy/lds_stream.hpp"

namespace cpo::deploy {

namespace lds01 = envs::navigation::lds01;

namespace {

bool is_index(std::uint8_t byte) { return byte >= lds01::kIndexBase && byte < lds01::kIndexBase + lds01::kPackets; }

}  // namespace

void LdsStreamReader::on_packet(const lds01::Packet& packet, double now_s) {
  ++stats_.packets;
  packet_stamp_s_ = now_s;
  rpm_ = packet.speed / 10.0;
  if (packet.index == 0) {
    if (next_index_ > 0) ++stats_.incomplete_turns;  // the previous turn never reached packet 59
    building_ = lds01::Scan{};
    next_index_ = 0;
  }
  if (next_index_ < 0) return;  // joined mid-turn: wait for packet 0
  if (packet.index != next_index_) {
    ++stats_.incomplete_turns;
    next_index_ = -1;
    return;
  }
  lds01::place_packet(packet, building_);
  if (++next_index_ == lds01::kPackets) {
    scan_ = building_;
    scan_stamp_s_ = now_s;
    ++stats_.turns;
    ++completed_;
    next_index_ = -1;
  }
}

int LdsStreamReader::feed(std::span<const std::uint8_t> bytes, double now_s) {
  window_.feed(bytes, stats_);
  completed_ = 0;
  for (;;) {
    const std::uint8_t* p = window_.data();
    const std::size_t avail = window_.size();
    std::size_t at = 0;
    while (at + 1 < avail && !(p[at] == lds01::kSync && is_index(p[at + 1]))) ++at;
    // Keep a trailing 0xFA: its index byte may come with the next read.
    if (at + 1 >= avail) {
      skip(avail > 0 && p[avail - 1] == lds01::kSync ? avail - 1 : avail);
      break;
    }
    skip(at);
    if (window_.size() < lds01::kPacketBytes) break;
    const std::span<const std::uint8_t> candidate(window_.data(), lds01::kPacketBytes);
    if (const std::optional<lds01::Packet> packet = lds01::decode_packet(candidate)) {
      window_.consume(lds01::kPacketBytes);
      on_packet(*packet, now_s);
    } else {
      ++stats_.bad_packets;
      skip(1);
    }
  }
  return completed_;
}

}  // namespace cpo::deploy
