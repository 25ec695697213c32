#pragma once
/// Config schemas: every config value is declared once (pointer, type, default, range,
/// description with units) and that one declaration drives validation (`resolve`), command-line
/// overrides (`load_config` with `--set /ptr=VALUE`) and the reference docs (`markdown`).
///
///   ConfigSchema schema;
///   schema.section("/ppo", "PPO hyper-parameters");
///   schema.number("/ppo/clip_coef", 0.2, "surrogate clip range epsilon (1)").above(0).at_most(1);
///   schema.integer("/ppo/num_envs", 8, "parallel environments (1)").at_least(1);
///   schema.choice("/env/condition", {"clear", "fog"}, "clear", "named env condition");
///   schema.string("/env/name", "", "environment name").required();
///   json config = load_config("run.json", schema, {"/ppo/clip_coef=0.1"});
#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/json.hpp"

namespace cpo {

enum class ConfigType {
  number,         ///< any JSON number, stored as a double
  integer,        ///< an integer (an integral float like 1e6 is accepted), stored as int64
  boolean,        ///< true / false
  string,         ///< any string
  choice,         ///< a string from a fixed list
  number_array,   ///< array of numbers (length and element range checked)
  integer_array,  ///< array of integers
  string_array,   ///< array of strings
  object,         ///< a free-form object (e.g. env-specific options), validated by its owner
};

/// "number", "integer", ..., as shown in docs and messages.
std::string_view config_type_name(ConfigType type);

/// One declared config value. Built by ConfigSchema's declaration functions and refined with
/// the chainable setters below (ranges apply to numbers, integers and numeric array elements).
struct ConfigKey {
  static constexpr std::size_t unlimited = std::numeric_limits<std::size_t>::max();

  std::string pointer;         ///< JSON pointer, e.g. "/ppo/clip_coef"
  ConfigType type = ConfigType::number;
  json default_value;          ///< null when the key is required
  std::string description;     ///< one line, with units in parentheses
  std::optional<double> min;   ///< lower bound, if any
  std::optional<double> max;   ///< upper bound, if any
  bool min_exclusive = false;
  bool max_exclusive = false;
  std::vector<std::string> choices;  ///< for ConfigType::choice
  std::size_t min_items = 0;         ///< for arrays
  std::size_t max_items = unlimited;
  /// A check beyond type and range (e.g. "a registered env name"), run wherever the value is
  /// validated, so a --set value is refused naming the flag. Throws InputError(file, location, ...).
  std::function<void(const json& value, const std::string& file, const std::string& location)> validator;

  bool is_required() const { return default_value.is_null(); }

  /// value >= bound
  ConfigKey& at_least(double bound);
  /// value > bound
  ConfigKey& above(double bound);
  /// value <= bound
  ConfigKey& at_most(double bound);
  /// value < bound
  ConfigKey& below(double bound);
  /// lo <= value <= hi
  ConfigKey& in(double lo, double hi);
  /// Array length in [min_length, max_length].
  ConfigKey& length(std::size_t min_length, std::size_t max_length = unlimited);
  /// No default: the user must give the value.
  ConfigKey& required();
  /// Adds a validator (see `validator`).
  ConfigKey& validated_by(
      std::function<void(const json& value, const std::string& file, const std::string& location)> check);

  /// What a valid value looks like, e.g. "a number in (0, 1]", "one of \"clear\", \"fog\"".
  std::string expected() const;
  /// The range or choices as shown in docs ("(0, 1]", ">= 1", "clear, fog"), empty when free.
  std::string constraint() const;
};

/// The declarations of one config format. Keys are kept in declaration order (docs follow it).
/// References returned by the declaration functions stay valid while the schema lives.
class ConfigSchema {
 public:
  /// A title for the docs table of the section `pointer` (a first-level key such as "/ppo").
  ConfigSchema& section(std::string pointer, std::string title);

  /// A number with `default_value`; description names units, e.g. "learning rate (1)".
  ConfigKey& number(std::string pointer, double default_value, std::string description);
  /// An integer (counts, steps, seeds).
  ConfigKey& integer(std::string pointer, std::int64_t default_value, std::string description);
  /// A boolean switch.
  ConfigKey& boolean(std::string pointer, bool default_value, std::string description);
  /// A free string (names, paths).
  ConfigKey& string(std::string pointer, std::string default_value, std::string description);
  /// A string restricted to `choices`; `default_value` must be one of them.
  ConfigKey& choice(std::string pointer, std::vector<std::string> choices, std::string default_value,
                    std::string description);
  /// An array of numbers.
  ConfigKey& number_array(std::string pointer, std::vector<double> default_value, std::string description);
  /// An array of integers (e.g. hidden layer widths).
  ConfigKey& integer_array(std::string pointer, std::vector<std::int64_t> default_value, std::string description);
  /// An array of strings.
  ConfigKey& string_array(std::string pointer, std::vector<std::string> default_value, std::string description);
  /// A free-form object (default {}), whose contents its owner validates (e.g. env options,
  /// possibly with a ConfigSchema of its own and `resolve(value, file, pointer)`).
  ConfigKey& object(std::string pointer, std::string description);

  /// The declared key at `pointer`, or nullptr.
  const ConfigKey* find(std::string_view pointer) const;
  /// The declared key whose free-form object contains `pointer` (e.g. "/env/options/x"), or nullptr.
  const ConfigKey* enclosing_object(std::string_view pointer) const;
  const std::deque<ConfigKey>& keys() const { return keys_; }

  /// The fully resolved config: `user` with defaults merged in. Throws InputError naming `file`
  /// and the JSON pointer for an unknown key (listing the allowed keys at that level), a wrong
  /// type, a value out of range, or a missing required key. `base_pointer` prefixes every
  /// pointer in messages, for a sub-document validated by its own schema (e.g. "/env/options").
  /// Throws std::logic_error when the schema itself is inconsistent (a default out of range).
  json resolve(const json& user, const std::string& file, std::string_view base_pointer = "") const;

  /// The reference docs: one Markdown table per section (key, type, default, range/choices,
  /// description), in declaration order.
  std::string markdown() const;

 private:
  ConfigKey& declare(std::string pointer, ConfigType type, json default_value, std::string description);
  void check_declarations() const;

  std::deque<ConfigKey> keys_;
  std::vector<std::pair<std::string, std::string>> section_titles_;
};

/// Checks one value against its declaration (InputError(file, base_pointer + key.pointer, ...)).
/// Returns the value as stored in a resolved config (numbers as double, integers as int64).
json check_config_value(const ConfigKey& key, const json& value, const std::string& file,
                        std::string_view base_pointer = "");

/// Parses one `--set` argument "/json/pointer=VALUE" into (pointer, value). VALUE is JSON
/// (number, true/false, null, array, object, "quoted string"); anything else is a bare string.
/// For string and choice keys VALUE is always taken as text unless it is a quoted JSON string.
/// Throws InputError("--set <arg>", ...) when the pointer is not declared in `schema`, is not a
/// valid RFC 6901 pointer (a "~" not followed by 0 or 1), or VALUE is refused (out of range, a
/// number beyond double range, nesting too deep, a duplicate key).
std::pair<std::string, json> parse_override(std::string_view argument, const ConfigSchema& schema);

/// Writes `value` at `pointer` (from parse_override) into `document`, creating the objects on the
/// way: every component is an object key, never an array index (`/env/options/5` makes the key
/// "5", not an array of six elements; `/env/options/9007199254740` no 72 PB one). InputError(file,
/// level, ...) naming `--set argument` when the document holds a non-object on the path.
void apply_override(json& document, const std::string& pointer, json value, const std::string& file,
                    std::string_view argument);

/// The VALUE of a command-line KEY=VALUE (--set, cpo-eval --env-option): JSON read through the
/// input layer's limits (depth, number range, duplicate keys), else the text itself as a bare
/// word (always the text when `as_text`); InputError(source, pointer, ...) for JSON it refuses or
/// text that is not UTF-8.
json parse_command_line_value(std::string_view text, const std::string& source, const std::string& pointer,
                              bool as_text = false);

/// Reads the config file at `path` (an empty path means "no file": defaults only), applies
/// `overrides` ("/ptr=VALUE" strings from --set, later ones win) and resolves it with `schema`.
/// Each override is checked on its own first (errors name "--set /ptr=VALUE" as the file), then
/// the whole document is validated exactly like the file.
json load_config(const std::filesystem::path& path, const ConfigSchema& schema,
                 const std::vector<std::string>& overrides = {});

}  // namespace cpo
