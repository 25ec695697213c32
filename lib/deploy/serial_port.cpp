#include "deploy/serial_port.hpp"

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <sys/stat.h>
#include <utility>

#include "core/error.hpp"
#include "deploy/target.hpp"

namespace cpo::deploy {

namespace {

std::string errno_text(int error) { return std::strerror(error); }

/// Milliseconds for poll() from seconds (rounded up, so a short wait is not a busy loop).
int poll_ms(double seconds) {
  if (seconds <= 0.0) return 0;
  return static_cast<int>(std::min(std::ceil(seconds * 1000.0), 1.0e6));
}

}  // namespace

unsigned termios_speed(int baud, const std::string& flag) {
  switch (baud) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 460800: return B460800;
    case 500000: return B500000;
    case 576000: return B576000;
    case 921600: return B921600;
    case 1000000: return B1000000;
    case 1152000: return B1152000;
    case 1500000: return B1500000;
    case 2000000: return B2000000;
    case 3000000: return B3000000;
    case 4000000: return B4000000;
    default:
      throw InputError("<command line>", flag,
                       "a standard baud rate (9600, 57600, 115200, 230400, 1000000, ...), got " + std::to_string(baud));
  }
}

bool make_raw(int fd, int baud) {
  termios tio{};
  if (::tcgetattr(fd, &tio) != 0) return false;
  ::cfmakeraw(&tio);
  tio.c_cflag |= CLOCAL | CREAD;   // ignore modem lines, enable the receiver
  tio.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | CRTSCTS);  // 1 stop bit, no hardware flow control
  tio.c_iflag &= ~static_cast<tcflag_t>(IXON | IXOFF | IXANY);
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  if (baud > 0) {
    const auto speed = static_cast<speed_t>(termios_speed(baud));
    if (::cfsetispeed(&tio, speed) != 0 || ::cfsetospeed(&tio, speed) != 0) return false;
  }
  return ::tcsetattr(fd, TCSANOW, &tio) == 0;
}

SerialPort SerialPort::open(const std::string& path, int baud, const std::string& flag) {
  (void)termios_speed(baud, flag);  // a bad rate is the user's error, before touching the device
  struct stat info{};
  if (::stat(path.c_str(), &info) != 0) {
    throw InputError("<command line>", flag, "an existing serial device; " + path + ": " + errno_text(errno));
  }
  if (S_ISDIR(info.st_mode) || S_ISREG(info.st_mode)) {
    throw InputError("<command line>", flag, "a serial device (a terminal); " + path + " is a " +
                                                 (S_ISDIR(info.st_mode) ? "directory" : "regular file"));
  }
  int fd = -1;
  do {
    fd = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  } while (fd < 0 && errno == EINTR);
  if (fd < 0) {
    const int error = errno;
    if (error == ENOENT || error == EACCES || error == EPERM || error == ENXIO || error == ENODEV) {
      std::string hint = error == EACCES || error == EPERM ? " (add the user to the dialout group, docs/deploy.md)" : "";
      throw InputError("<command line>", flag, "a serial device that can be opened; " + path + ": " + errno_text(error) + hint);
    }
    throw LinkError("cannot open " + path + ": " + errno_text(error));
  }
  if (::isatty(fd) != 1 || !make_raw(fd, baud)) {
    const int error = errno;
    ::close(fd);
    throw InputError("<command line>", flag, "a serial device (a terminal); " + path + " is not a tty (" + errno_text(error) + ")");
  }
  ::tcflush(fd, TCIOFLUSH);
  return SerialPort(fd, path);
}

SerialPort SerialPort::adopt(int fd, const std::string& name) {
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags < 0 || ::fcntl(fd, F_SETFL, flags | O_NONBLOCK) != 0 || !make_raw(fd, 0)) {
    throw LinkError(name + " is not a terminal: " + errno_text(errno));
  }
  ::fcntl(fd, F_SETFD, FD_CLOEXEC);
  return SerialPort(fd, name);
}

SerialPort::SerialPort(SerialPort&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)), name_(std::move(other.name_)), bytes_in_(other.bytes_in_), bytes_out_(other.bytes_out_) {}

SerialPort& SerialPort::operator=(SerialPort&& other) noexcept {
  if (this != &other) {
    close();
    fd_ = std::exchange(other.fd_, -1);
    name_ = std::move(other.name_);
    bytes_in_ = other.bytes_in_;
    bytes_out_ = other.bytes_out_;
  }
  return *this;
}

SerialPort::~SerialPort() { close(); }

void SerialPort::close() noexcept {
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
}

std::size_t SerialPort::read_some(std::span<std::uint8_t> out, double timeout_s) {
  if (fd_ < 0) throw LinkError(name_ + ": port is closed");
  if (out.empty()) return 0;
  const double deadline = now_s() + std::max(0.0, timeout_s);
  bool hung_up = false;
  for (;;) {
    const ssize_t n = ::read(fd_, out.data(), out.size());
    if (n > 0) {
      bytes_in_ += static_cast<std::uint64_t>(n);
      return static_cast<std::size_t>(n);
    }
    if (n == 0) {
      // A terminal in raw mode with VMIN = 0 reads 0 when nothing is there; after a hang-up
      // reported by poll, 0 is the end of the device.
      if (hung_up) throw LinkError(name_ + ": device hung up (unplugged?)");
    } else if (errno == EINTR) {
      continue;
    } else if (errno != EAGAIN && errno != EWOULDBLOCK) {
      throw LinkError(name_ + ": read failed: " + errno_text(errno) + (errno == EIO ? " (device removed?)" : ""));
    }
    const double left = deadline - now_s();
    if (left <= 0.0) return 0;
    pollfd p{fd_, POLLIN, 0};
    const int ready = ::poll(&p, 1, poll_ms(left));
    if (ready < 0) {
      if (errno == EINTR) continue;
      throw LinkError(name_ + ": poll failed: " + errno_text(errno));
    }
    if (ready == 0) return 0;
    hung_up = (p.revents & (POLLHUP | POLLERR | POLLNVAL)) != 0;
  }
}

void SerialPort::write_all(std::span<const std::uint8_t> bytes, double timeout_s) {
  if (fd_ < 0) throw LinkError(name_ + ": port is closed");
  const double deadline = now_s() + std::max(0.0, timeout_s);
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      bytes_out_ += static_cast<std::uint64_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) {
      throw LinkError(name_ + ": write failed: " + errno_text(errno) + (errno == EIO ? " (device removed?)" : ""));
    }
    const double left = deadline - now_s();
    if (left <= 0.0) {
      throw LinkError(name_ + ": write timed out with " + std::to_string(bytes.size() - done) + " bytes unsent");
    }
    pollfd p{fd_, POLLOUT, 0};
    const int ready = ::poll(&p, 1, poll_ms(left));
    if (ready < 0 && errno != EINTR) throw LinkError(name_ + ": poll failed: " + errno_text(errno));
    if (ready > 0 && (p.revents & (POLLHUP | POLLERR | POLLNVAL)) != 0) {
      throw LinkError(name_ + ": device hung up (unplugged?)");
    }
  }
}

void SerialPort::discard_input() {
  if (fd_ >= 0) ::tcflush(fd_, TCIFLUSH);
}

}  // namespace cpo::deploy
