#include "core/error.hpp"

namespace cpo {

namespace {
std::string format_input_error(const std::string& file, const std::string& location,
                               const std::string& expected) {
  std::string message = file;
  if (!location.empty()) message += ": " + location;
  return message + ": expected " + expected;
}
}  // namespace

InputError::InputError(std::string file, std::string location, std::string expected)
    : std::runtime_error(format_input_error(file, location, expected)),
      file_(std::move(file)),
      location_(std::move(location)),
      expected_(std::move(expected)) {}

}  // namespace cpo
