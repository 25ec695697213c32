// The termios port: open errors as bad input naming the flag, raw byte transfer over a pty
// pair, poll timeouts, and a hang-up as a LinkError.
#include "deploy/serial_port.hpp"

#include <gtest/gtest.h>
#include <pty.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <thread>

#include "core/error.hpp"
#include "deploy/target.hpp"

namespace cpo::deploy {
namespace {

std::string input_error(const std::string& path, int baud = 1000000) {
  try {
    (void)SerialPort::open(path, baud, "--lidar");
  } catch (const InputError& e) {
    EXPECT_EQ(e.location(), "--lidar");
    return e.what();
  }
  ADD_FAILURE() << path << " opened";
  return {};
}

struct PtyPair {
  PtyPair() {
    char name[256] = {};
    EXPECT_EQ(::openpty(&master_fd, &slave_fd, name, nullptr, nullptr), 0);
    slave_path = name;
  }
  int master_fd = -1, slave_fd = -1;
  std::string slave_path;
};

TEST(SerialPort, MissingDeviceNonTtyAndBadBaudAreBadInputNamingTheFlag) {
  EXPECT_NE(input_error("/dev/does-not-exist-18").find("/dev/does-not-exist-18"), std::string::npos);
  EXPECT_NE(input_error("/dev/null").find("not a tty"), std::string::npos);
  const std::filesystem::path file = std::filesystem::temp_directory_path() / ("cpo_serial_port_test_" + std::to_string(::getpid()));
  std::ofstream(file) << "x";
  EXPECT_NE(input_error(file.string()).find("regular file"), std::string::npos);
  std::filesystem::remove(file);
  EXPECT_NE(input_error(std::filesystem::temp_directory_path().string()).find("directory"), std::string::npos);
  PtyPair pty;
  EXPECT_NE(input_error(pty.slave_path, 123456).find("baud"), std::string::npos);
  ::close(pty.master_fd);
  ::close(pty.slave_fd);
}

TEST(SerialPort, MovesRawBytesBothWaysOverAPty) {
  PtyPair pty;
  ::close(pty.slave_fd);
  SerialPort master = SerialPort::adopt(pty.master_fd, "pty master");
  SerialPort slave = SerialPort::open(pty.slave_path, 230400);
  // Every byte value, including the ones a cooked terminal would translate (CR, LF, ^C, ^S).
  std::vector<std::uint8_t> all(256);
  for (int i = 0; i < 256; ++i) all[i] = static_cast<std::uint8_t>(i);
  slave.write_all(all, 1.0);
  std::vector<std::uint8_t> got;
  std::array<std::uint8_t, 64> chunk{};
  while (got.size() < all.size()) {
    const std::size_t n = master.read_some(chunk, 1.0);
    ASSERT_GT(n, 0U);
    got.insert(got.end(), chunk.begin(), chunk.begin() + static_cast<std::ptrdiff_t>(n));
  }
  EXPECT_EQ(got, all);
  master.write_all(all, 1.0);
  got.clear();
  while (got.size() < all.size()) {
    const std::size_t n = slave.read_some(chunk, 1.0);
    ASSERT_GT(n, 0U);
    got.insert(got.end(), chunk.begin(), chunk.begin() + static_cast<std::ptrdiff_t>(n));
  }
  EXPECT_EQ(got, all);
  EXPECT_EQ(slave.bytes_out(), 256U);
  EXPECT_EQ(slave.bytes_in(), 256U);
}

TEST(SerialPort, ReadTimesOutAndLargeWritesWaitForTheReader) {
  PtyPair pty;
  ::close(pty.slave_fd);
  SerialPort master = SerialPort::adopt(pty.master_fd, "pty master");
  SerialPort slave = SerialPort::open(pty.slave_path, 1000000);
  std::array<std::uint8_t, 16> chunk{};
  const double before = now_s();
  EXPECT_EQ(slave.read_some(chunk, 0.05), 0U);
  EXPECT_GE(now_s() - before, 0.045);
  EXPECT_EQ(slave.read_some(chunk, 0.0), 0U);

  // 256 kB exceed the pty's buffer: write_all waits in poll() while a reader drains it.
  const std::vector<std::uint8_t> big(256 * 1024, 0x5A);
  std::size_t received = 0;
  std::thread reader([&] {
    std::array<std::uint8_t, 4096> buffer{};
    while (received < big.size()) {
      const std::size_t n = master.read_some(buffer, 2.0);
      if (n == 0) break;
      received += n;
    }
  });
  slave.write_all(big, 5.0);
  reader.join();
  EXPECT_EQ(received, big.size());
  slave.discard_input();
}

TEST(SerialPort, AHungUpDeviceIsALinkError) {
  PtyPair pty;
  ::close(pty.slave_fd);
  SerialPort slave = SerialPort::open(pty.slave_path, 1000000);
  ::close(pty.master_fd);  // the far end goes away (a USB device unplugged)
  std::array<std::uint8_t, 16> chunk{};
  EXPECT_THROW(slave.read_some(chunk, 0.1), LinkError);
  slave.close();
  EXPECT_FALSE(slave.is_open());
  EXPECT_THROW(slave.read_some(chunk, 0.0), LinkError);
}

}  // namespace
}  // namespace cpo::deploy
