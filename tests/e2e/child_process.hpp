#pragma once
// A built binary as a child process of an end-to-end test, with a pipe to its stdin and one from
// its stdout (its stderr is the test's): for programs that run beside the test (cpo-robot-sim,
// cpo-deploy on a live link) rather than to completion (run_binary.hpp).
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include "deploy/target.hpp"

namespace cpo::e2e {

class Child {
 public:
  /// Starts CPO_BIN_DIR/`binary` with `args`.
  Child(const std::string& binary, const std::vector<std::string>& args) {
    int in[2], out[2];
    EXPECT_EQ(::pipe(in), 0);
    EXPECT_EQ(::pipe(out), 0);
    pid_ = ::fork();
    if (pid_ == 0) {
      ::dup2(in[0], 0);
      ::dup2(out[1], 1);
      ::close(in[1]);
      ::close(out[0]);
      std::vector<std::string> words{std::string(CPO_BIN_DIR) + "/" + binary};
      words.insert(words.end(), args.begin(), args.end());
      std::vector<char*> argv;
      for (std::string& w : words) argv.push_back(w.data());
      argv.push_back(nullptr);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    ::close(in[0]);
    ::close(out[1]);
    stdin_ = in[1];
    stdout_ = out[0];
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  ~Child() {
    if (pid_ > 0 && !reaped_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    ::close(stdin_);
    ::close(stdout_);
  }
  pid_t pid() const { return pid_; }
  /// Writes one line to its stdin.
  void send(const std::string& line) {
    const std::string text = line + "\n";
    EXPECT_EQ(::write(stdin_, text.data(), text.size()), static_cast<ssize_t>(text.size()));
  }
  /// One line of its stdout (empty after `timeout_s` or at end of file).
  std::string read_line(double timeout_s) {
    const double end = deploy::now_s() + timeout_s;
    std::string line;
    for (;;) {
      pollfd p{stdout_, POLLIN, 0};
      const double left = end - deploy::now_s();
      if (left <= 0 || ::poll(&p, 1, static_cast<int>(left * 1000) + 1) <= 0) return {};
      char c = 0;
      if (::read(stdout_, &c, 1) != 1) return {};
      if (c == '\n') return line;
      line += c;
    }
  }
  /// Everything left on its stdout until it closes it or `timeout_s` passes.
  std::string read_rest(double timeout_s) {
    const double end = deploy::now_s() + timeout_s;
    std::string text;
    char buffer[4096];
    for (;;) {
      pollfd p{stdout_, POLLIN, 0};
      const double left = end - deploy::now_s();
      if (left <= 0 || ::poll(&p, 1, static_cast<int>(left * 1000) + 1) <= 0) return text;
      const ssize_t n = ::read(stdout_, buffer, sizeof buffer);
      if (n <= 0) return text;
      text.append(buffer, static_cast<std::size_t>(n));
    }
  }
  /// Waits up to `timeout_s` for it to exit: its exit code, -1 when killed by a signal or still
  /// running.
  int wait(double timeout_s) {
    const double end = deploy::now_s() + timeout_s;
    while (!reaped_) {
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        reaped_ = true;
        code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
        break;
      }
      if (deploy::now_s() >= end) return -1;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return code_;
  }
  /// Sends `signal` and returns the exit code (-1: killed by a signal or still running after 5 s).
  int stop(int signal) {
    if (!reaped_) ::kill(pid_, signal);
    return wait(5.0);
  }

 private:
  pid_t pid_ = -1;
  int stdin_ = -1, stdout_ = -1;
  bool reaped_ = false;
  int code_ = -1;
};

}  // namespace cpo::e2e
