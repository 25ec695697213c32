// The LDS-01 stream reader on encode_scan output: whole turns, split reads, garbage, a dropped
// byte, joining mid-turn.
#include "deploy/lds_stream.hpp"

#include <gtest/gtest.h>

#include <random>

namespace cpo::deploy {
namespace {

namespace lds01 = envs::navigation::lds01;
using Bytes = std::vector<std::uint8_t>;

lds01::Scan test_scan(int seed) {
  lds01::Scan scan;
  std::mt19937 gen(static_cast<unsigned>(seed));
  for (int k = 0; k < lds01::kBeams; ++k) {
    scan.range_mm[k] = static_cast<std::uint16_t>(k % 17 == 0 ? 0 : 120 + gen() % 3380);
    scan.intensity[k] = static_cast<std::uint16_t>(gen() % 4000);
  }
  scan.speed = static_cast<std::uint16_t>(2980 + seed);
  return scan;
}

Bytes turn_bytes(const lds01::Scan& scan) {
  const auto bytes = lds01::encode_scan(scan);
  return {bytes.begin(), bytes.end()};
}

TEST(LdsStream, AssemblesATurnFromItsSixtyPackets) {
  const lds01::Scan scan = test_scan(1);
  LdsStreamReader reader;
  EXPECT_EQ(reader.feed(turn_bytes(scan), 2.5), 1);
  ASSERT_TRUE(reader.scan());
  EXPECT_EQ(*reader.scan(), scan);
  EXPECT_EQ(reader.scan_stamp_s(), 2.5);
  EXPECT_DOUBLE_EQ(reader.rpm(), 298.1);
  EXPECT_EQ(reader.stats().packets, 60U);
  EXPECT_EQ(reader.stats().turns, 1U);
  EXPECT_EQ(reader.stats().resyncs, 0U);
  EXPECT_EQ(reader.stats().bad_packets, 0U);
}

TEST(LdsStream, SplitReadsOfAnySizeGiveTheSameTurns) {
  Bytes stream;
  for (int t = 0; t < 3; ++t) {
    const Bytes turn = turn_bytes(test_scan(t));
    stream.insert(stream.end(), turn.begin(), turn.end());
  }
  std::mt19937 gen(3);
  LdsStreamReader reader;
  int turns = 0;
  for (std::size_t at = 0; at < stream.size();) {
    const std::size_t n = std::min<std::size_t>(1 + gen() % 50, stream.size() - at);
    turns += reader.feed(std::span(stream).subspan(at, n), 0.0);
    at += n;
  }
  EXPECT_EQ(turns, 3);
  EXPECT_EQ(*reader.scan(), test_scan(2));
  EXPECT_EQ(reader.stats().resyncs, 0U);
}

TEST(LdsStream, ResynchronizesAfterGarbageBetweenPackets) {
  // Garbage rich in sync bytes before the turn and inside it (between packets 20 and 21).
  std::mt19937 gen(5);
  Bytes garbage(300);
  for (std::uint8_t& byte : garbage) byte = gen() % 3 == 0 ? lds01::kSync : static_cast<std::uint8_t>(0xA0 + gen() % 70);
  const lds01::Scan first = test_scan(7), second = test_scan(8);
  Bytes stream = garbage;
  const Bytes a = turn_bytes(first), b = turn_bytes(second);
  stream.insert(stream.end(), a.begin(), a.end());
  stream.insert(stream.end(), b.begin(), b.begin() + 21 * 42);
  stream.insert(stream.end(), garbage.begin(), garbage.begin() + 100);
  stream.insert(stream.end(), b.begin() + 21 * 42, b.end());
  LdsStreamReader reader;
  EXPECT_EQ(reader.feed(stream, 1.0), 2);
  EXPECT_EQ(*reader.scan(), second);
  EXPECT_GE(reader.stats().resyncs, 2U);
  EXPECT_EQ(reader.stats().packets, 120U);
}

TEST(LdsStream, ADroppedByteCostsThatTurnOnlyAndIsCounted) {
  const lds01::Scan first = test_scan(11), second = test_scan(12);
  Bytes stream = turn_bytes(first);
  stream.erase(stream.begin() + 10 * 42 + 17);  // one byte of packet 10 lost
  const Bytes b = turn_bytes(second);
  stream.insert(stream.end(), b.begin(), b.end());
  LdsStreamReader reader;
  EXPECT_EQ(reader.feed(stream, 0.0), 1);
  EXPECT_EQ(*reader.scan(), second);
  EXPECT_EQ(reader.stats().incomplete_turns, 1U);
  EXPECT_GE(reader.stats().bad_packets + reader.stats().resyncs, 1U);
  EXPECT_EQ(reader.stats().packets, 119U);
}

TEST(LdsStream, ATruncatedTurnIsDroppedWhenTheNextTurnStarts) {
  const Bytes a = turn_bytes(test_scan(1)), b = turn_bytes(test_scan(2));
  Bytes stream(a.begin(), a.begin() + 59 * 42 + 20);  // cut inside the last packet
  stream.insert(stream.end(), b.begin(), b.end());
  LdsStreamReader reader;
  EXPECT_EQ(reader.feed(stream, 0.0), 1);
  EXPECT_EQ(*reader.scan(), test_scan(2));
  EXPECT_EQ(reader.stats().incomplete_turns, 1U);
}

TEST(LdsStream, JoiningMidTurnWaitsForPacketZero) {
  const Bytes a = turn_bytes(test_scan(1)), b = turn_bytes(test_scan(2));
  Bytes stream(a.begin() + 30 * 42 + 5, a.end());
  stream.insert(stream.end(), b.begin(), b.end());
  LdsStreamReader reader;
  EXPECT_EQ(reader.feed(stream, 0.0), 1);
  EXPECT_EQ(*reader.scan(), test_scan(2));
  EXPECT_EQ(reader.stats().resyncs, 1U);
  EXPECT_EQ(reader.stats().incomplete_turns, 0U);
}

TEST(LdsStream, ACorruptChecksumIsABadPacket) {
  Bytes stream = turn_bytes(test_scan(4));
  stream[5 * 42 + 12] ^= 0x40;
  LdsStreamReader reader;
  EXPECT_EQ(reader.feed(stream, 0.0), 0);
  EXPECT_FALSE(reader.scan());
  EXPECT_EQ(reader.stats().bad_packets, 1U);
  EXPECT_EQ(reader.stats().packets, 59U);
}

}  // namespace
}  // namespace cpo::deploy
