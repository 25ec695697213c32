#include "deploy/lds_stream.hpp"

namespace cpo::deploy {

namespace lds01 = envs::navigation::lds01;

namespace {

bool is_index(std::uint8_t byte) { return byte >= lds01::kIndexBase && byte < lds01::kIndexBase + lds01::kPackets; }

}  // namespace

void LdsStreamReader::skip(std::size_t count) {
  if (count == 0) return;
  if (!skipping_) {
    ++stats_.resyncs;
    skipping_ = true;
  }
  stats_.skipped += count;
  start_ += count;
}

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
  if (start_ > 0 && (start_ == buffer_.size() || start_ >= 4096)) {
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(start_));
    start_ = 0;
  }
  buffer_.insert(buffer_.end(), bytes.begin(), bytes.end());
  stats_.bytes += bytes.size();
  completed_ = 0;
  for (;;) {
    const std::uint8_t* p = buffer_.data() + start_;
    const std::size_t avail = buffer_.size() - start_;
    std::size_t at = 0;
    while (at + 1 < avail && !(p[at] == lds01::kSync && is_index(p[at + 1]))) ++at;
    // Keep a trailing 0xFA: its index byte may come with the next read.
    if (at + 1 >= avail) {
      skip(avail > 0 && p[avail - 1] == lds01::kSync ? avail - 1 : avail);
      break;
    }
    skip(at);
    if (buffer_.size() - start_ < lds01::kPacketBytes) break;
    const std::span<const std::uint8_t> candidate(buffer_.data() + start_, lds01::kPacketBytes);
    if (const std::optional<lds01::Packet> packet = lds01::decode_packet(candidate)) {
      start_ += lds01::kPacketBytes;
      skipping_ = false;
      on_packet(*packet, now_s);
    } else {
      ++stats_.bad_packets;
      skip(1);
    }
  }
  return completed_;
}

}  // namespace cpo::deploy
