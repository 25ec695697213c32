#pragma once
/// DYNAMIXEL Protocol 2.0 (ROBOTIS e-Manual, "Protocol 2.0"), as the OpenCR board speaks it:
///
///   FF FF FD 00 | ID | LEN_L LEN_H | INST | params ... | CRC_L CRC_H
///
/// LEN counts the bytes after it (instruction, parameters after stuffing, CRC). A status packet
/// is INST 0x55 followed by an error byte and its parameters. The CRC is CRC-16 with polynomial
/// 0x8005 (no reflection, initial value 0) over every byte from the header to the last parameter,
/// after stuffing. Byte stuffing: wherever FF FF FD appears in the instruction and parameters,
/// an FD is inserted after it (FF FF FD FD), so the header pattern FF FF FD 00 cannot appear
/// inside a packet. All multi-byte values are little-endian.
///
/// The codec is plain code over bytes; PacketParser is the bounds-checked stream parser that
/// every byte from the wire goes through (fuzzed: tests/fuzz/fuzz_dynamixel_status.cpp); Master
/// is the request/response side with timeouts and bounded retries over a SerialPort.
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "deploy/byte_window.hpp"

namespace cpo::deploy {
class SerialPort;
}

namespace cpo::deploy::dxl {

inline constexpr std::array<std::uint8_t, 4> kHeader{0xFF, 0xFF, 0xFD, 0x00};
inline constexpr std::uint8_t kBroadcastId = 0xFE;
inline constexpr std::uint8_t kMaxId = 0xFC;          ///< 252: highest ID a device can have
inline constexpr std::size_t kHeaderBytes = 7;         ///< header, ID and LEN
/// Largest LEN the parser accepts (the SDK's 1 kB receive buffer): a longer one is garbage.
inline constexpr std::size_t kMaxLength = 1024 - kHeaderBytes;

enum Instruction : std::uint8_t {
  inst_ping = 0x01,
  inst_read = 0x02,
  inst_write = 0x03,
  inst_reg_write = 0x04,
  inst_action = 0x05,
  inst_factory_reset = 0x06,
  inst_reboot = 0x08,
  inst_clear = 0x10,
  inst_status = 0x55,
  inst_sync_read = 0x82,
  inst_sync_write = 0x83,
  inst_bulk_read = 0x92,
  inst_bulk_write = 0x93,
};

/// The status packet's error byte: bit 7 is the alert flag (a hardware error; the device's
/// Hardware Error Status says which), bits 0-6 the error number of this instruction.
enum ErrorNumber : std::uint8_t {
  error_none = 0,
  error_result_fail = 1,   ///< failed to process the instruction
  error_instruction = 2,   ///< undefined or misplaced instruction
  error_crc = 3,           ///< the instruction's CRC did not match
  error_data_range = 4,    ///< value out of range
  error_data_length = 5,   ///< shorter than the item
  error_data_limit = 6,    ///< value beyond the limit
  error_access = 7,        ///< read-only / write-only / no such address
};
inline constexpr std::uint8_t kAlertBit = 0x80;

/// The error number (bits 0-6) of an error byte.
constexpr std::uint8_t error_number(std::uint8_t error) { return error & 0x7F; }
/// Words for an error byte ("none", "CRC error", "data range error, alert", ...).
std::string describe_error(std::uint8_t error);

/// CRC-16 (poly 0x8005, MSB first) of `bytes`, continuing from `crc` (0 for a new packet).
std::uint16_t crc16(std::span<const std::uint8_t> bytes, std::uint16_t crc = 0);

/// `data` (instruction + parameters) with FD inserted after every FF FF FD.
std::vector<std::uint8_t> stuff(std::span<const std::uint8_t> data);
/// The inverse: every FF FF FD FD becomes FF FF FD.
std::vector<std::uint8_t> unstuff(std::span<const std::uint8_t> data);

/// A whole packet on the wire: header, `id`, LEN, the stuffed instruction and parameters, CRC.
std::vector<std::uint8_t> encode_packet(std::uint8_t id, std::uint8_t instruction, std::span<const std::uint8_t> params);
/// A status packet (the slave's answer): INST 0x55, `error`, then `params`.
std::vector<std::uint8_t> encode_status(std::uint8_t id, std::uint8_t error, std::span<const std::uint8_t> params);

std::vector<std::uint8_t> ping_packet(std::uint8_t id);
/// READ `length` bytes from `address`.
std::vector<std::uint8_t> read_packet(std::uint8_t id, std::uint16_t address, std::uint16_t length);
/// WRITE `data` from `address` on.
std::vector<std::uint8_t> write_packet(std::uint8_t id, std::uint16_t address, std::span<const std::uint8_t> data);
/// SYNC READ `length` bytes from `address` of each of `ids` (broadcast; one status per ID).
std::vector<std::uint8_t> sync_read_packet(std::uint16_t address, std::uint16_t length, std::span<const std::uint8_t> ids);

/// A decoded packet (parameters unstuffed).
struct Packet {
  std::uint8_t id = 0;
  std::uint8_t instruction = 0;
  std::uint8_t error = 0;               ///< status packets only
  std::vector<std::uint8_t> params;     ///< after the error byte for status packets
};

/// What a stream parser has seen (never reset; LinkStats is filled from these).
/// bytes, resyncs (runs of bytes skipped to reach the next header) and skipped: StreamCounts.
struct ParserStats : StreamCounts {
  std::uint64_t packets = 0;       ///< delivered
  std::uint64_t bad_packets = 0;   ///< bad CRC, impossible header fields, wrong direction
  std::uint64_t truncated = 0;     ///< partial packets given up on (abandon_partial, discard_partial)
};

/// Incremental packet parser: bytes go in by feed() in chunks of any size (a packet may be split
/// over reads, several may come at once); next() returns the packets in order. It holds only the
/// bytes fed and not yet parsed (a header never makes it wait for more than kMaxLength + 7
/// bytes), never reads outside its buffer, and
/// resynchronizes after garbage or a truncated packet: when the bytes at a header do not form a
/// valid packet (reserved byte, ID, LEN out of bounds, wrong direction, bad CRC) it skips one
/// byte and looks for the next header, so a valid packet after any garbage is still found.
class PacketParser {
 public:
  enum class Direction { status, instruction };
  /// `status`: a master's parser (only INST 0x55 packets); `instruction`: a slave's (any other).
  explicit PacketParser(Direction direction = Direction::status) : direction_(direction) {}

  void feed(std::span<const std::uint8_t> bytes);
  /// The next complete packet, or nullopt when more bytes are needed.
  std::optional<Packet> next();
  /// Gives up on a packet that still waits for bytes (the stream went quiet: it was truncated):
  /// counts it as truncated, skips its first byte and returns the next complete packet in what is
  /// buffered, if any (a valid packet that starts inside the truncated one).
  std::optional<Packet> abandon_partial();
  /// Drops any buffered bytes (counted as truncated when they held the start of a packet).
  void discard_partial();
  /// Bytes buffered and not yet parsed.
  std::size_t pending() const { return window_.size(); }
  const ParserStats& stats() const { return stats_; }

 private:
  void skip(std::size_t count) { window_.skip(count, stats_); }

  Direction direction_;
  ByteWindow window_;
  ParserStats stats_;
};

/// Timeouts and retries of a master (the SDK's defaults are looser; these suit a 10 Hz loop).
struct MasterOptions {
  double status_timeout_s = 0.02;  ///< wait for a status packet after an instruction
  int retries = 2;                 ///< re-sends after a timeout, a bad packet or an error status
  double write_timeout_s = 0.05;   ///< for the port to accept the instruction's bytes
};

struct MasterStats {
  std::uint64_t transactions = 0;
  std::uint64_t timeouts = 0;       ///< status packets that did not arrive in time
  std::uint64_t retries = 0;        ///< instructions sent again
  std::uint64_t device_errors = 0;  ///< status packets with a non-zero error byte
  std::uint64_t failures = 0;       ///< transactions that failed after every retry
};

/// The status of one instruction.
struct Status {
  std::uint8_t error = 0;
  std::vector<std::uint8_t> params;
};

/// A Protocol 2.0 master on one port: sends an instruction, waits for the addressed device's
/// status packet (other IDs' packets are ignored), retries a bounded number of times on a
/// timeout, a corrupt packet or an error status, then throws deploy::LinkError.
class Master {
 public:
  Master(SerialPort& port, MasterOptions options = {});

  /// PING: the device's model number and firmware version.
  struct PingResult {
    std::uint16_t model_number = 0;
    std::uint8_t firmware_version = 0;
  };
  PingResult ping(std::uint8_t id);
  /// READ `length` bytes at `address`: exactly `length` bytes.
  std::vector<std::uint8_t> read(std::uint8_t id, std::uint16_t address, std::uint16_t length);
  /// WRITE `data` at `address` (waits for the status packet).
  void write(std::uint8_t id, std::uint16_t address, std::span<const std::uint8_t> data);
  /// Sends `packet` (an instruction to `id`) and returns its status, with the retries; the alert
  /// bit alone is not a failure (it is counted in device_errors).
  Status transact(std::uint8_t id, std::span<const std::uint8_t> packet, std::size_t expected_params);

  const MasterStats& stats() const { return stats_; }
  const ParserStats& parser_stats() const { return parser_.stats(); }
  const MasterOptions& options() const { return options_; }

 private:
  /// One attempt: nullopt on a timeout or corrupt reply; otherwise the status.
  std::optional<Status> attempt(std::uint8_t id, std::span<const std::uint8_t> packet);

  SerialPort& port_;
  MasterOptions options_;
  PacketParser parser_{PacketParser::Direction::status};
  MasterStats stats_;
};

/// Little-endian helpers for control-table items.
void put_u16(std::vector<std::uint8_t>& out, std::uint16_t value);
std::uint16_t get_u16(std::span<const std::uint8_t> bytes, std::size_t at);
std::uint32_t get_u32(std::span<const std::uint8_t> bytes, std::size_t at);

}  // namespace cpo::deploy::dxl
