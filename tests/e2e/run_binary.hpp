#pragma once
// Runs a built cpo binary or script as a user would (a shell command line, no stdin) and captures
// what it prints; shared by every end-to-end test.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "core/fs.hpp"

namespace cpo::e2e {

struct BinaryRun {
  int exit_code = -1;
  std::string out, err;
};

/// Runs a shell command line (no stdin) and captures its exit code, stdout and stderr.
inline BinaryRun run_command(const std::string& command_line) {
  std::string dir_template = (std::filesystem::temp_directory_path() / "cpo_e2e_XXXXXX").string();
  const char* dir = ::mkdtemp(dir_template.data());
  if (dir == nullptr) return {};
  const std::filesystem::path out = std::filesystem::path(dir) / "stdout", err = std::filesystem::path(dir) / "stderr";
  const std::string command = command_line + " >" + out.string() + " 2>" + err.string() + " </dev/null";
  const int status = std::system(command.c_str());
  BinaryRun result{WIFEXITED(status) ? WEXITSTATUS(status) : -1, read_file(out), read_file(err)};
  std::filesystem::remove_all(dir);
  return result;
}

/// Runs `CPO_BIN_DIR/<command_line>` (its first word names the app; the rest are shell words).
inline BinaryRun run_binary(const std::string& command_line) {
  return run_command(std::string(CPO_BIN_DIR) + "/" + command_line);
}

/// A fresh path for one test's files, <tmp>/cpo_e2e_<suite>_<pid>/<name>: removed if it exists,
/// its parent created (per process, so tests running in parallel never share one).
inline std::filesystem::path scratch_path(const std::string& suite, const std::string& name) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("cpo_e2e_" + suite + "_" + std::to_string(::getpid())) / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir.parent_path());
  return dir;
}

}  // namespace cpo::e2e
