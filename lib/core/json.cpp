#include "core/json.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>

#include "core/fs.hpp"

namespace cpo {

namespace {

// The position comes from the error's byte offset (1-based, the character that failed), so it
// names the line of the offending text even when the lexer had already read past a newline.
InputError parse_error_to_input_error(const json::parse_error& error, std::string_view text, const std::string& file) {
  const std::size_t index = std::min<std::size_t>(error.byte > 0 ? error.byte - 1 : 0, text.size());
  const std::string_view before = text.substr(0, index);
  const std::size_t line = 1 + static_cast<std::size_t>(std::count(before.begin(), before.end(), '\n'));
  const std::size_t line_start = before.rfind('\n') == std::string_view::npos ? 0 : before.rfind('\n') + 1;
  const std::size_t column = index - line_start + 1;
  // nlohmann's text is "[json.exception.parse_error.101] parse error at line 3, column 7: <reason>".
  const std::string what = error.what();
  const std::size_t reason = what.find(": ", what.find("parse error"));
  return InputError(file, "line " + std::to_string(line) + ", column " + std::to_string(column),
                    "valid JSON (" + (reason == std::string::npos ? what : what.substr(reason + 2)) + ")");
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t substitution = diagonal + (a[i - 1] == b[j - 1] ? 0 : 1);
      diagonal = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, substitution});
    }
  }
  return row[b.size()];
}

}  // namespace

json parse_json(std::string_view text, const std::string& file) {
  try {
    return json::parse(text.begin(), text.end());
  } catch (const json::parse_error& error) {
    throw parse_error_to_input_error(error, text, file);
  }
}

json read_json_file(const std::filesystem::path& path) { return parse_json(read_file(path), path.string()); }

void write_json_atomic(const std::filesystem::path& path, const json& value) {
  write_file_atomic(path, value.dump(2) + "\n");
}

std::string json_pointer_join(std::string_view base, std::string_view key) {
  std::string pointer(base);
  pointer += '/';
  for (const char c : key) {
    if (c == '~') {
      pointer += "~0";
    } else if (c == '/') {
      pointer += "~1";
    } else {
      pointer += c;
    }
  }
  return pointer;
}

std::string json_pointer_join(std::string_view base, std::size_t index) {
  return std::string(base) + "/" + std::to_string(index);
}

std::string format_number(double value) {
  // Integral values print as integers ("1000000", not the shorter "1e+06"): they are step counts.
  if (std::floor(value) == value && std::fabs(value) < 1e15) return std::to_string(static_cast<std::int64_t>(value));
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  return std::string(buffer, result.ptr);
}

std::string describe_json(const json& value) {
  constexpr std::size_t max_length = 60;
  std::string text = value.dump();
  if (text.size() > max_length) text = text.substr(0, max_length - 3) + "...";
  if (value.is_object()) return "an object " + text;
  if (value.is_array()) return "an array " + text;
  return text;
}

void reject_unknown_keys(const json& object, std::string_view pointer, const std::vector<std::string>& allowed,
                         const std::string& file) {
  if (!object.is_object()) return;
  for (const auto& [key, value] : object.items()) {
    if (std::find(allowed.begin(), allowed.end(), key) != allowed.end()) continue;
    std::string list;
    const std::string* closest = nullptr;
    std::size_t closest_distance = 3;  // more than two edits away is not a typo
    for (const auto& name : allowed) {
      list += (list.empty() ? "" : ", ") + name;
      const std::size_t distance = edit_distance(key, name);
      if (distance < closest_distance) {
        closest_distance = distance;
        closest = &name;
      }
    }
    const std::string level = pointer.empty() ? "the top level" : std::string(pointer);
    std::string expected = "a key allowed at " + level + " (" + (list.empty() ? "none" : list) + "), got unknown key \"" +
                           key + "\"";
    if (closest != nullptr) expected += " (did you mean \"" + *closest + "\"?)";
    throw InputError(file, json_pointer_join(pointer, key), expected);
  }
}

namespace json_detail {

const json* find(const json& root, std::string_view pointer) {
  const json::json_pointer parsed{std::string(pointer)};
  if (!root.contains(parsed)) return nullptr;
  return &root.at(parsed);
}

void throw_missing(const std::string& file, std::string_view pointer, std::string_view expected) {
  throw InputError(file, std::string(pointer), std::string(expected) + " (the key is missing)");
}

void throw_mismatch(const std::string& file, std::string_view pointer, std::string_view expected, const json& found) {
  throw InputError(file, std::string(pointer), std::string(expected) + ", got " + describe_json(found));
}

namespace {
// Integral floats up to 2^53 are exact, so 1e6 or 3.0 are fine as integers.
constexpr double max_exact_integer = 9007199254740992.0;
}  // namespace

std::optional<std::int64_t> integral_value(const json& value) {
  if (value.is_number_unsigned()) {
    const auto unsigned_value = value.get<std::uint64_t>();
    if (unsigned_value > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) return std::nullopt;
    return static_cast<std::int64_t>(unsigned_value);
  }
  if (value.is_number_integer()) return value.get<std::int64_t>();
  if (value.is_number_float()) {
    const double number = value.get<double>();
    if (std::floor(number) != number || std::fabs(number) > max_exact_integer) return std::nullopt;
    return static_cast<std::int64_t>(number);
  }
  return std::nullopt;
}

std::int64_t read_integer(const json& value, std::int64_t min, std::int64_t max, const std::string& file,
                          std::string_view pointer) {
  const std::optional<std::int64_t> integer = integral_value(value);
  if (!integer || *integer < min || *integer > max) {
    throw_mismatch(file, pointer, "an integer in [" + std::to_string(min) + ", " + std::to_string(max) + "]", value);
  }
  return *integer;
}

std::uint64_t read_unsigned(const json& value, std::uint64_t max, const std::string& file, std::string_view pointer) {
  std::optional<std::uint64_t> integer;
  if (value.is_number_unsigned()) {
    integer = value.get<std::uint64_t>();
  } else if (const std::optional<std::int64_t> signed_value = integral_value(value); signed_value && *signed_value >= 0) {
    integer = static_cast<std::uint64_t>(*signed_value);
  }
  if (!integer || *integer > max) throw_mismatch(file, pointer, "an integer in [0, " + std::to_string(max) + "]", value);
  return *integer;
}

}  // namespace json_detail
}  // namespace cpo
