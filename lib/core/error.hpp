#pragma once
/// Errors that every app maps to an exit code: InputError -> 2, anything else -> 1.
#include <stdexcept>
#include <string>

namespace cpo {

/// Bad input from a user (a config, an SCM spec, a CSV table, a command-line value).
/// `file` names the source ("<command line>" for flags), `location` a JSON pointer
/// ("/ppo/clip_coef") or a table position ("line 3, column 2"), `expected` says what was wanted.
class InputError : public std::runtime_error {
 public:
  InputError(std::string file, std::string location, std::string expected);
  const std::string& file() const noexcept { return file_; }
  const std::string& location() const noexcept { return location_; }
  const std::string& expected() const noexcept { return expected_; }

 private:
  std::string file_, location_, expected_;
};

}  // namespace cpo
