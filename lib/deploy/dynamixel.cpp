#include "deploy/dynamixel.hpp"

#include <algorithm>

#include "deploy/serial_port.hpp"
#include "deploy/target.hpp"

namespace cpo::deploy::dxl {

namespace {

/// CRC-16/BUYPASS's table (poly 0x8005, MSB first), built at compile time.
constexpr std::array<std::uint16_t, 256> make_crc_table() {
  std::array<std::uint16_t, 256> table{};
  for (unsigned byte = 0; byte < 256; ++byte) {
    auto crc = static_cast<std::uint16_t>(byte << 8);
    for (int bit = 0; bit < 8; ++bit) {
      crc = static_cast<std::uint16_t>((crc & 0x8000) != 0 ? (crc << 1) ^ 0x8005 : crc << 1);
    }
    table[byte] = crc;
  }
  return table;
}
constexpr std::array<std::uint16_t, 256> kCrcTable = make_crc_table();
static_assert(kCrcTable[1] == 0x8005 && kCrcTable[255] == 0x0202);

bool ends_with_stuff_pattern(const std::vector<std::uint8_t>& out, std::size_t from) {
  const std::size_t n = out.size();
  return n >= from + 3 && out[n - 3] == 0xFF && out[n - 2] == 0xFF && out[n - 1] == 0xFD;
}

/// Longest suffix of `bytes` that is a proper prefix of the header (0..3 bytes).
std::size_t header_prefix_suffix(const std::uint8_t* bytes, std::size_t size) {
  for (std::size_t keep = std::min<std::size_t>(3, size); keep > 0; --keep) {
    if (std::equal(bytes + size - keep, bytes + size, kHeader.begin())) return keep;
  }
  return 0;
}

}  // namespace

std::string describe_error(std::uint8_t error) {
  static constexpr const char* kNames[] = {"none", "result fail", "instruction error", "CRC error",
                                           "data range error", "data length error", "data limit error", "access error"};
  const std::uint8_t number = error_number(error);
  std::string text = number < 8 ? kNames[number] : "unknown error " + std::to_string(number);
  if ((error & kAlertBit) != 0) text += number == 0 ? " (alert: hardware error status set)" : ", alert";
  return text;
}

std::uint16_t crc16(std::span<const std::uint8_t> bytes, std::uint16_t crc) {
  for (const std::uint8_t byte : bytes) {
    crc = static_cast<std::uint16_t>((crc << 8) ^ kCrcTable[((crc >> 8) ^ byte) & 0xFF]);
  }
  return crc;
}

std::vector<std::uint8_t> stuff(std::span<const std::uint8_t> data) {
  std::vector<std::uint8_t> out;
  out.reserve(data.size() + data.size() / 3 + 1);
  for (const std::uint8_t byte : data) {
    out.push_back(byte);
    if (ends_with_stuff_pattern(out, 0)) out.push_back(0xFD);
  }
  return out;
}

std::vector<std::uint8_t> unstuff(std::span<const std::uint8_t> data) {
  std::vector<std::uint8_t> out;
  out.reserve(data.size());
  for (std::size_t i = 0; i < data.size(); ++i) {
    out.push_back(data[i]);
    // FF FF FD followed by the stuffing FD: keep one FD.
    if (ends_with_stuff_pattern(out, 0) && i + 1 < data.size() && data[i + 1] == 0xFD) ++i;
  }
  return out;
}

void put_u16(std::vector<std::uint8_t>& out, std::uint16_t value) {
  out.push_back(static_cast<std::uint8_t>(value & 0xFF));
  out.push_back(static_cast<std::uint8_t>(value >> 8));
}

std::uint16_t get_u16(std::span<const std::uint8_t> bytes, std::size_t at) {
  return static_cast<std::uint16_t>(bytes[at] | (bytes[at + 1] << 8));
}

std::uint32_t get_u32(std::span<const std::uint8_t> bytes, std::size_t at) {
  return static_cast<std::uint32_t>(bytes[at]) | (static_cast<std::uint32_t>(bytes[at + 1]) << 8) |
         (static_cast<std::uint32_t>(bytes[at + 2]) << 16) | (static_cast<std::uint32_t>(bytes[at + 3]) << 24);
}

std::vector<std::uint8_t> encode_packet(std::uint8_t id, std::uint8_t instruction, std::span<const std::uint8_t> params) {
  std::vector<std::uint8_t> data;
  data.reserve(params.size() + 1);
  data.push_back(instruction);
  data.insert(data.end(), params.begin(), params.end());
  const std::vector<std::uint8_t> stuffed = stuff(data);
  std::vector<std::uint8_t> packet(kHeader.begin(), kHeader.end());
  packet.push_back(id);
  put_u16(packet, static_cast<std::uint16_t>(stuffed.size() + 2));
  packet.insert(packet.end(), stuffed.begin(), stuffed.end());
  put_u16(packet, crc16(packet));
  return packet;
}

std::vector<std::uint8_t> encode_status(std::uint8_t id, std::uint8_t error, std::span<const std::uint8_t> params) {
  std::vector<std::uint8_t> body;
  body.reserve(params.size() + 1);
  body.push_back(error);
  body.insert(body.end(), params.begin(), params.end());
  return encode_packet(id, inst_status, body);
}

std::vector<std::uint8_t> ping_packet(std::uint8_t id) { return encode_packet(id, inst_ping, {}); }

std::vector<std::uint8_t> read_packet(std::uint8_t id, std::uint16_t address, std::uint16_t length) {
  std::vector<std::uint8_t> params;
  put_u16(params, address);
  put_u16(params, length);
  return encode_packet(id, inst_read, params);
}

std::vector<std::uint8_t> write_packet(std::uint8_t id, std::uint16_t address, std::span<const std::uint8_t> data) {
  std::vector<std::uint8_t> params;
  params.reserve(data.size() + 2);
  put_u16(params, address);
  params.insert(params.end(), data.begin(), data.end());
  return encode_packet(id, inst_write, params);
}

std::vector<std::uint8_t> sync_read_packet(std::uint16_t address, std::uint16_t length, std::span<const std::uint8_t> ids) {
  std::vector<std::uint8_t> params;
  put_u16(params, address);
  put_u16(params, length);
  params.insert(params.end(), ids.begin(), ids.end());
  return encode_packet(kBroadcastId, inst_sync_read, params);
}

// --- PacketParser ---------------------------------------------------------------------------

void PacketParser::feed(std::span<const std::uint8_t> bytes) { window_.feed(bytes, stats_); }

std::optional<Packet> PacketParser::next() {
  const bool status = direction_ == Direction::status;
  for (;;) {
    const std::uint8_t* p = window_.data();
    const std::size_t avail = pending();
    // The next header FF FF FD 00 (stuffing guarantees it cannot occur inside a packet).
    std::size_t at = 0;
    while (at + kHeader.size() <= avail && !std::equal(kHeader.begin(), kHeader.end(), p + at)) ++at;
    if (at + kHeader.size() > avail) {
      // None complete: keep only a suffix that may be the start of one.
      skip(avail - header_prefix_suffix(p, avail));
      return std::nullopt;
    }
    skip(at);
    p = window_.data();
    if (pending() < kHeaderBytes) return std::nullopt;
    const std::uint8_t id = p[4];
    const std::size_t length = static_cast<std::size_t>(p[5]) | (static_cast<std::size_t>(p[6]) << 8);
    const bool id_ok = id <= kMaxId || (!status && id == kBroadcastId);
    const std::size_t min_length = status ? 4 : 3;  // INST (+ ERROR) + CRC
    if (!id_ok || length < min_length || length > kMaxLength) {
      ++stats_.bad_packets;
      skip(1);
      continue;
    }
    if (pending() < kHeaderBytes + length) return std::nullopt;  // wait for the rest
    const std::span<const std::uint8_t> whole(p, kHeaderBytes + length);
    const std::uint16_t crc = get_u16(whole, whole.size() - 2);
    const std::uint8_t instruction = p[7];
    if (crc16(whole.first(whole.size() - 2)) != crc || (instruction == inst_status) != status) {
      ++stats_.bad_packets;
      skip(1);
      continue;
    }
    std::vector<std::uint8_t> data = unstuff(whole.subspan(kHeaderBytes, length - 2));
    Packet packet;
    packet.id = id;
    packet.instruction = data[0];
    std::size_t params_at = 1;
    if (status) {
      packet.error = data[1];
      params_at = 2;
    }
    packet.params.assign(data.begin() + static_cast<std::ptrdiff_t>(params_at), data.end());
    window_.consume(whole.size());
    ++stats_.packets;
    return packet;
  }
}

std::optional<Packet> PacketParser::abandon_partial() {
  if (pending() == 0) return std::nullopt;
  ++stats_.truncated;
  ++stats_.bad_packets;
  skip(1);
  return next();
}

void PacketParser::discard_partial() {
  if (pending() > 0) {
    if (window_.data()[0] == kHeader[0]) {
      ++stats_.truncated;
      ++stats_.bad_packets;
    }
    skip(pending());
  }
  window_.clear();
}

// --- Master ---------------------------------------------------------------------------------

Master::Master(SerialPort& port, MasterOptions options) : port_(port), options_(options) {}

std::optional<Status> Master::attempt(std::uint8_t id, std::span<const std::uint8_t> packet) {
  std::array<std::uint8_t, 512> chunk{};
  // Whatever is still in the port answers an earlier instruction: drop it before sending.
  while (std::size_t n = port_.read_some(chunk, 0.0)) parser_.feed(std::span(chunk).first(n));
  while (parser_.next()) {
  }
  parser_.discard_partial();

  port_.write_all(packet, options_.write_timeout_s);
  const double deadline = now_s() + options_.status_timeout_s;
  for (;;) {
    while (std::optional<Packet> reply = parser_.next()) {
      if (reply->id == id) return Status{reply->error, std::move(reply->params)};
    }
    const double left = deadline - now_s();
    if (left <= 0.0) break;
    const std::size_t n = port_.read_some(chunk, left);
    parser_.feed(std::span(chunk).first(n));
  }
  // Time is up while a truncated packet waits for bytes that will not come: the answer may start
  // inside it.
  while (parser_.pending() > 0) {
    if (std::optional<Packet> reply = parser_.abandon_partial(); reply && reply->id == id) {
      return Status{reply->error, std::move(reply->params)};
    }
  }
  ++stats_.timeouts;
  parser_.discard_partial();
  return std::nullopt;
}

Status Master::transact(std::uint8_t id, std::span<const std::uint8_t> packet, std::size_t expected_params) {
  ++stats_.transactions;
  std::string last_problem = "no status packet within " + std::to_string(options_.status_timeout_s * 1000.0) + " ms";
  for (int attempt_no = 0; attempt_no <= options_.retries; ++attempt_no) {
    if (attempt_no > 0) ++stats_.retries;
    std::optional<Status> status = attempt(id, packet);
    if (!status) continue;
    if (status->error != 0) ++stats_.device_errors;
    if (error_number(status->error) != error_none) {
      last_problem = "status error: " + describe_error(status->error);
      continue;
    }
    if (status->params.size() != expected_params) {
      last_problem = "status with " + std::to_string(status->params.size()) + " parameters, expected " +
                     std::to_string(expected_params);
      continue;
    }
    return std::move(*status);
  }
  ++stats_.failures;
  throw LinkError(port_.name() + ": ID " + std::to_string(id) + ": " + last_problem + " after " +
                  std::to_string(options_.retries + 1) + " tries");
}

Master::PingResult Master::ping(std::uint8_t id) {
  const Status status = transact(id, ping_packet(id), 3);
  return {get_u16(status.params, 0), status.params[2]};
}

std::vector<std::uint8_t> Master::read(std::uint8_t id, std::uint16_t address, std::uint16_t length) {
  return transact(id, read_packet(id, address, length), length).params;
}

void Master::write(std::uint8_t id, std::uint16_t address, std::span<const std::uint8_t> data) {
  (void)transact(id, write_packet(id, address, data), 0);
}

}  // namespace cpo::deploy::dxl
