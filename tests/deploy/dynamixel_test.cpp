// DYNAMIXEL Protocol 2.0: CRC and packets against the e-Manual's examples, byte stuffing, the
// stream parser's resynchronization, and the master against the OpenCR model over a real pty.
#include "deploy/dynamixel.hpp"

#include <gtest/gtest.h>

#include <random>

#include "deploy/opencr.hpp"
#include "deploy/serial_port.hpp"
#include "deploy/target.hpp"
#include "robot_sim_thread.hpp"

namespace cpo::deploy::dxl {
namespace {

using Bytes = std::vector<std::uint8_t>;

// The examples of the ROBOTIS e-Manual's Protocol 2.0 page (ID 1, an XM430).
const Bytes kPing{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x19, 0x4E};
const Bytes kPingStatus{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x55, 0x00, 0x06, 0x04, 0x26, 0x65, 0x5D};
const Bytes kRead{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x02, 0x84, 0x00, 0x04, 0x00, 0x1D, 0x15};
const Bytes kReadStatus{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x08, 0x00, 0x55, 0x00, 0xA6, 0x00, 0x00, 0x00, 0x8C, 0xC0};
const Bytes kWrite{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x09, 0x00, 0x03, 0x74, 0x00, 0x00, 0x02, 0x00, 0x00, 0xCA, 0x89};
const Bytes kWriteStatus{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x04, 0x00, 0x55, 0x00, 0xA1, 0x0C};

std::uint16_t trailing_crc(const Bytes& packet) {
  return static_cast<std::uint16_t>(packet[packet.size() - 2] | (packet[packet.size() - 1] << 8));
}

TEST(DynamixelCrc, MatchesTheEmanualPackets) {
  for (const Bytes& packet : {kPing, kPingStatus, kRead, kReadStatus, kWrite, kWriteStatus}) {
    EXPECT_EQ(crc16(std::span(packet).first(packet.size() - 2)), trailing_crc(packet));
  }
  // Incremental use gives the same CRC.
  const std::span<const std::uint8_t> body = std::span(kRead).first(kRead.size() - 2);
  EXPECT_EQ(crc16(body.subspan(5), crc16(body.first(5))), trailing_crc(kRead));
}

TEST(DynamixelPackets, EncodeTheEmanualInstructionsAndStatuses) {
  EXPECT_EQ(ping_packet(1), kPing);
  EXPECT_EQ(read_packet(1, 132, 4), kRead);
  const Bytes goal{0x00, 0x02, 0x00, 0x00};  // goal position 512
  EXPECT_EQ(write_packet(1, 116, goal), kWrite);
  EXPECT_EQ(encode_status(1, 0, Bytes{0x06, 0x04, 0x26}), kPingStatus);
  EXPECT_EQ(encode_status(1, 0, Bytes{0xA6, 0x00, 0x00, 0x00}), kReadStatus);
  EXPECT_EQ(encode_status(1, 0, Bytes{}), kWriteStatus);
}

TEST(DynamixelStuffing, InsertsFdAfterTheHeaderPatternAndRoundTrips) {
  EXPECT_EQ(stuff(Bytes{0xFF, 0xFF, 0xFD, 0x00}), (Bytes{0xFF, 0xFF, 0xFD, 0xFD, 0x00}));
  EXPECT_EQ(stuff(Bytes{0xFF, 0xFF, 0xFF, 0xFD}), (Bytes{0xFF, 0xFF, 0xFF, 0xFD, 0xFD}));
  EXPECT_EQ(stuff(Bytes{0xFF, 0xFD, 0xFF}), (Bytes{0xFF, 0xFD, 0xFF}));
  EXPECT_EQ(unstuff(Bytes{0xFF, 0xFF, 0xFD, 0xFD, 0x00}), (Bytes{0xFF, 0xFF, 0xFD, 0x00}));
  // A write whose data holds the header: LEN counts the stuffed bytes, the CRC covers them.
  const Bytes data{0xFF, 0xFF, 0xFD, 0x00, 0x12};
  const Bytes packet = write_packet(7, 150, data);
  EXPECT_EQ(get_u16(packet, 5), 1 + 2 + 6 + 2);  // INST, address, stuffed data, CRC
  EXPECT_EQ(crc16(std::span(packet).first(packet.size() - 2)), trailing_crc(packet));

  std::mt19937 gen(18);
  std::uniform_int_distribution<int> pick(0, 3);
  const std::uint8_t alphabet[] = {0xFF, 0xFD, 0x00, 0x55};
  for (int trial = 0; trial < 2000; ++trial) {
    Bytes raw(static_cast<std::size_t>(trial % 40));
    for (std::uint8_t& byte : raw) byte = alphabet[pick(gen)];
    const Bytes stuffed = stuff(raw);
    ASSERT_EQ(unstuff(stuffed), raw);
    // The header FF FF FD 00 never appears inside a stuffed body.
    for (std::size_t i = 0; i + 3 < stuffed.size(); ++i) {
      ASSERT_FALSE(stuffed[i] == 0xFF && stuffed[i + 1] == 0xFF && stuffed[i + 2] == 0xFD && stuffed[i + 3] == 0x00);
    }
  }
}

TEST(DynamixelErrors, DecodesTheErrorByte) {
  EXPECT_EQ(describe_error(0), "none");
  EXPECT_EQ(describe_error(error_crc), "CRC error");
  EXPECT_EQ(describe_error(kAlertBit | error_data_range), "data range error, alert");
  EXPECT_NE(describe_error(kAlertBit).find("alert"), std::string::npos);
  EXPECT_EQ(error_number(kAlertBit | error_access), error_access);
}

TEST(DynamixelParser, ParsesStatusPacketsWithStuffedParameters) {
  const Bytes params{0x10, 0xFF, 0xFF, 0xFD, 0x00, 0xFF, 0xFF, 0xFD};
  const Bytes packet = encode_status(200, error_none, params);
  PacketParser parser;
  parser.feed(packet);
  const std::optional<Packet> got = parser.next();
  ASSERT_TRUE(got);
  EXPECT_EQ(got->id, 200);
  EXPECT_EQ(got->instruction, inst_status);
  EXPECT_EQ(got->error, 0);
  EXPECT_EQ(got->params, params);
  EXPECT_FALSE(parser.next());
  EXPECT_EQ(parser.stats().bad_packets, 0U);
  EXPECT_EQ(parser.stats().resyncs, 0U);
}

TEST(DynamixelParser, AssemblesPacketsSplitAcrossReads) {
  Bytes stream = kPingStatus;
  stream.insert(stream.end(), kReadStatus.begin(), kReadStatus.end());
  PacketParser parser;
  std::vector<Packet> packets;
  for (const std::uint8_t byte : stream) {
    parser.feed(std::span(&byte, 1));
    while (std::optional<Packet> p = parser.next()) packets.push_back(*p);
  }
  ASSERT_EQ(packets.size(), 2U);
  EXPECT_EQ(packets[0].params, (Bytes{0x06, 0x04, 0x26}));
  EXPECT_EQ(packets[1].params, (Bytes{0xA6, 0x00, 0x00, 0x00}));
  EXPECT_EQ(parser.stats().resyncs, 0U);
}

TEST(DynamixelParser, ResynchronizesAfterGarbage) {
  std::mt19937 gen(7);
  for (int trial = 0; trial < 200; ++trial) {
    Bytes stream(static_cast<std::size_t>(1 + trial % 97));
    for (std::uint8_t& byte : stream) byte = static_cast<std::uint8_t>(gen());
    stream.insert(stream.end(), kReadStatus.begin(), kReadStatus.end());
    PacketParser parser;
    parser.feed(stream);
    std::optional<Packet> got;
    while (std::optional<Packet> p = parser.next()) got = p;  // garbage may hold a valid packet by chance
    ASSERT_TRUE(got) << "trial " << trial;
    EXPECT_EQ(got->params, (Bytes{0xA6, 0x00, 0x00, 0x00}));
    EXPECT_GE(parser.stats().resyncs, 1U);
    EXPECT_EQ(parser.pending(), 0U);
  }
}

TEST(DynamixelParser, SkipsTruncatedAndCorruptPacketsAndCountsThem) {
  // A packet cut short (its LEN swallows the next packet's start), then a corrupt CRC, then good.
  Bytes stream(kReadStatus.begin(), kReadStatus.end() - 3);
  Bytes corrupt = kPingStatus;
  corrupt[10] ^= 0x01;
  stream.insert(stream.end(), corrupt.begin(), corrupt.end());
  stream.insert(stream.end(), kWriteStatus.begin(), kWriteStatus.end());
  stream.insert(stream.end(), kPingStatus.begin(), kPingStatus.end());
  PacketParser parser;
  parser.feed(stream);
  std::vector<Packet> packets;
  while (std::optional<Packet> p = parser.next()) packets.push_back(*p);
  ASSERT_EQ(packets.size(), 2U);
  EXPECT_TRUE(packets[0].params.empty());                    // the write status
  EXPECT_EQ(packets[1].params, (Bytes{0x06, 0x04, 0x26}));  // the ping status
  EXPECT_GE(parser.stats().bad_packets, 2U);
  EXPECT_EQ(parser.stats().resyncs, 1U);  // one run of skipped bytes, up to the write status
}

TEST(DynamixelParser, RefusesImpossibleHeadersAndTheOtherDirection) {
  Bytes huge{0xFF, 0xFF, 0xFD, 0x00, 0x01, 0xFF, 0xFF};  // LEN 65535: beyond any buffer
  huge.insert(huge.end(), kWriteStatus.begin(), kWriteStatus.end());
  PacketParser parser;
  parser.feed(huge);
  const std::optional<Packet> got = parser.next();
  ASSERT_TRUE(got);
  EXPECT_EQ(got->instruction, inst_status);
  EXPECT_EQ(parser.stats().bad_packets, 1U);

  PacketParser slave(PacketParser::Direction::instruction);
  slave.feed(kWriteStatus);  // a status is not an instruction
  slave.feed(kRead);
  const std::optional<Packet> instruction = slave.next();
  ASSERT_TRUE(instruction);
  EXPECT_EQ(instruction->instruction, inst_read);
  EXPECT_EQ(instruction->params, (Bytes{0x84, 0x00, 0x04, 0x00}));
  EXPECT_EQ(slave.stats().bad_packets, 1U);
}

TEST(DynamixelParser, AbandoningAStalledPacketFindsTheOneInsideIt) {
  // A status whose LEN promises 172 parameters, cut after 20 bytes, then a whole ping status:
  // the parser waits for the long one's bytes until told the stream went quiet.
  Bytes stream = encode_status(200, 0, Bytes(172, 0x11));
  stream.resize(20);
  stream.insert(stream.end(), kPingStatus.begin(), kPingStatus.end());
  PacketParser parser;
  parser.feed(stream);
  EXPECT_FALSE(parser.next());
  std::optional<Packet> found;
  while (parser.pending() > 0 && !found) found = parser.abandon_partial();
  ASSERT_TRUE(found);
  EXPECT_EQ(found->params, (Bytes{0x06, 0x04, 0x26}));
  EXPECT_EQ(parser.stats().truncated, 1U);
  EXPECT_EQ(parser.pending(), 0U);
}

TEST(DynamixelParser, DiscardPartialCountsATruncatedPacket) {
  PacketParser parser;
  parser.feed(std::span(kReadStatus).first(9));
  EXPECT_FALSE(parser.next());
  EXPECT_EQ(parser.pending(), 9U);
  parser.discard_partial();
  EXPECT_EQ(parser.pending(), 0U);
  EXPECT_EQ(parser.stats().truncated, 1U);
}

// The master against the OpenCR model (cpo-robot-sim's code) over a real pseudo-terminal pair.
TEST(DynamixelMaster, TalksToTheOpenCrModelOverAPty) {
  testing::RobotSimThread board;
  SerialPort port = SerialPort::open(board->opencr_path(), 1000000);
  MasterOptions patient;
  patient.status_timeout_s = 1.0;  // counts below must not depend on the machine's load
  Master master(port, patient);
  const Master::PingResult ping = master.ping(opencr::kId);
  EXPECT_EQ(ping.model_number, opencr::kModelNumber);
  const Bytes heartbeat{42};
  master.write(opencr::kId, opencr::addr_heartbeat, heartbeat);
  EXPECT_EQ(master.read(opencr::kId, opencr::addr_heartbeat, 1), heartbeat);
  const Bytes block = master.read(opencr::kId, opencr::kReadStart, opencr::kReadLength);
  EXPECT_EQ(block.size(), opencr::kReadLength);
  // A read-only item answers an access error: retried, then a LinkError naming it.
  const Bytes model{1, 2};
  try {
    master.write(opencr::kId, opencr::addr_model_number, model);
    FAIL() << "writing the model number must fail";
  } catch (const LinkError& e) {
    EXPECT_NE(std::string(e.what()).find("access error"), std::string::npos) << e.what();
  }
  EXPECT_EQ(master.stats().device_errors, 3U);
  EXPECT_EQ(master.stats().failures, 1U);
  EXPECT_EQ(master.stats().timeouts, 0U);
}

TEST(DynamixelMaster, RetriesDroppedStatusPacketsAndCountsTheTimeouts) {
  RobotSimOptions options;
  options.drop_status = 0.4;
  testing::RobotSimThread board(options);
  SerialPort port = SerialPort::open(board->opencr_path(), 1000000);
  MasterOptions master_options;
  master_options.status_timeout_s = 0.01;
  master_options.retries = 6;  // P(7 drops in a row) = 0.4^7 = 0.16 %: 40 reads all succeed in practice
  Master master(port, master_options);
  for (int i = 0; i < 40; ++i) {
    EXPECT_EQ(master.read(opencr::kId, opencr::kReadStart, opencr::kReadLength).size(), opencr::kReadLength);
  }
  EXPECT_GT(master.stats().timeouts, 5U);
  EXPECT_EQ(master.stats().retries, master.stats().timeouts);
  EXPECT_EQ(master.stats().failures, 0U);
  EXPECT_LE(board->stats().statuses_dropped, master.stats().timeouts);  // a late status also times out
  EXPECT_GT(board->stats().statuses_dropped, 0U);

  // The board stops answering: bounded retries, then LinkError, every timeout counted.
  board->inject("unplug opencr");
  while (board->stats().faults < 1) std::this_thread::yield();
  const std::uint64_t before = master.stats().timeouts;
  EXPECT_THROW(master.ping(opencr::kId), LinkError);
  EXPECT_EQ(master.stats().timeouts - before, 7U);
  EXPECT_EQ(master.stats().failures, 1U);
}

}  // namespace
}  // namespace cpo::deploy::dxl
