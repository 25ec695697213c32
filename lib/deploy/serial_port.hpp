#pragma once
/// A serial device (a USB CDC port such as the OpenCR's /dev/ttyACM0, a USB-UART such as the
/// LDS-01's /dev/ttyUSB0, or a pseudo-terminal) in POSIX termios raw mode: 8N1, no flow control,
/// no echo or line discipline (cfmakeraw), VMIN = VTIME = 0 and O_NONBLOCK, so every wait is a
/// poll() with a timeout and nothing ever blocks the control loop. Not thread-safe.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

namespace cpo::deploy {

/// The termios speed constant of `baud` (9600 .. 4000000, the standard Linux rates, including
/// 230400 for the LDS-01 and 1000000 for the OpenCR); throws cpo::InputError at `flag` otherwise.
unsigned termios_speed(int baud, const std::string& flag = "--baud");

class SerialPort {
 public:
  SerialPort() = default;
  /// Opens `path` read/write in raw mode at `baud`. Bad input is cpo::InputError naming `flag`:
  /// the path does not exist, permission is denied (the dialout group), or it is not a terminal
  /// (isatty/tcgetattr fail: a regular file, a directory). Other failures are deploy::LinkError.
  static SerialPort open(const std::string& path, int baud, const std::string& flag = "--device");
  /// Takes ownership of an open terminal descriptor (a pty's master or slave) and puts it in raw,
  /// non-blocking mode; `name` is used in messages. Throws LinkError when it is not a terminal.
  static SerialPort adopt(int fd, const std::string& name);

  SerialPort(SerialPort&& other) noexcept;
  SerialPort& operator=(SerialPort&& other) noexcept;
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;
  ~SerialPort();

  bool is_open() const { return fd_ >= 0; }
  int fd() const { return fd_; }
  const std::string& name() const { return name_; }

  /// Waits up to `timeout_s` seconds (0: do not wait) for bytes and reads what is there, at most
  /// out.size(). Returns the count, 0 on timeout. Retries on EINTR. Throws LinkError when the
  /// device is gone (EIO, hang-up, end of file) or on another read error.
  std::size_t read_some(std::span<std::uint8_t> out, double timeout_s);
  /// Writes every byte, waiting in poll() while the output buffer is full (EAGAIN), at most
  /// `timeout_s` seconds in all. Throws LinkError on an error, a hang-up or the timeout.
  void write_all(std::span<const std::uint8_t> bytes, double timeout_s);
  /// Discards bytes received and not yet read (tcflush TCIFLUSH).
  void discard_input();
  /// Closes the descriptor (idempotent).
  void close() noexcept;

  std::uint64_t bytes_in() const { return bytes_in_; }
  std::uint64_t bytes_out() const { return bytes_out_; }

 private:
  SerialPort(int fd, std::string name) : fd_(fd), name_(std::move(name)) {}

  int fd_ = -1;
  std::string name_;
  std::uint64_t bytes_in_ = 0, bytes_out_ = 0;
};

/// Puts a terminal descriptor in raw mode at `baud` (0: keep the speed, as for a pty) with VMIN =
/// VTIME = 0; returns false when tcgetattr/tcsetattr fail (not a terminal).
bool make_raw(int fd, int baud);

}  // namespace cpo::deploy
