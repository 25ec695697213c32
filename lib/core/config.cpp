#include "core/config.hpp"

#include <algorithm>
#include <stdexcept>

namespace cpo {

namespace {

constexpr std::string_view root_location = "(document root)";

// The components of a declared pointer, still escaped ("/a/b~1c" -> {"a", "b~1c"}).
std::vector<std::string> pointer_components(std::string_view pointer) {
  std::vector<std::string> components;
  std::size_t start = 1;
  while (start <= pointer.size()) {
    const std::size_t end = std::min(pointer.find('/', start), pointer.size());
    components.emplace_back(pointer.substr(start, end - start));
    start = end + 1;
  }
  return components;
}

std::string unescape_component(std::string_view component) {
  std::string text;
  for (std::size_t i = 0; i < component.size(); ++i) {
    if (component[i] == '~' && i + 1 < component.size()) {
      text += component[i + 1] == '1' ? '/' : '~';
      ++i;
    } else {
      text += component[i];
    }
  }
  return text;
}

bool is_strictly_inside(std::string_view pointer, std::string_view ancestor) {
  return pointer.size() > ancestor.size() && pointer.substr(0, ancestor.size()) == ancestor &&
         pointer[ancestor.size()] == '/';
}

std::string location_of(std::string_view base_pointer, std::string_view pointer) {
  const std::string full = std::string(base_pointer) + std::string(pointer);
  return full.empty() ? std::string(root_location) : full;
}

// The key names allowed directly inside the object at `level` ("" is the top level).
std::vector<std::string> allowed_children(const std::deque<ConfigKey>& keys, std::string_view level) {
  std::vector<std::string> names;
  for (const ConfigKey& key : keys) {
    if (!is_strictly_inside(key.pointer, level)) continue;
    const std::string_view rest = std::string_view(key.pointer).substr(level.size() + 1);
    std::string name = unescape_component(rest.substr(0, rest.find('/')));
    if (std::find(names.begin(), names.end(), name) == names.end()) names.push_back(std::move(name));
  }
  return names;
}

bool is_level(const std::deque<ConfigKey>& keys, std::string_view pointer) {
  return std::any_of(keys.begin(), keys.end(), [&](const ConfigKey& key) { return is_strictly_inside(key.pointer, pointer); });
}

std::string join_names(const std::vector<std::string>& names) {
  std::string text;
  for (const auto& name : names) text += (text.empty() ? "" : ", ") + name;
  return text;
}

bool is_array(ConfigType type) {
  return type == ConfigType::number_array || type == ConfigType::integer_array || type == ConfigType::string_array;
}

ConfigType element_type(ConfigType array_type) {
  switch (array_type) {
    case ConfigType::number_array: return ConfigType::number;
    case ConfigType::integer_array: return ConfigType::integer;
    default: return ConfigType::string;
  }
}

// "(0, 1]", ">= 1", "< 10", or "" without bounds.
std::string range_text(const ConfigKey& key) {
  if (key.min && key.max) {
    return std::string(key.min_exclusive ? "(" : "[") + format_number(*key.min) + ", " + format_number(*key.max) +
           (key.max_exclusive ? ")" : "]");
  }
  if (key.min) return std::string(key.min_exclusive ? "> " : ">= ") + format_number(*key.min);
  if (key.max) return std::string(key.max_exclusive ? "< " : "<= ") + format_number(*key.max);
  return "";
}

// " in (0, 1]", " >= 1", or "".
std::string range_phrase(const ConfigKey& key) {
  const std::string range = range_text(key);
  if (range.empty()) return "";
  return (key.min && key.max ? " in " : " ") + range;
}

std::string length_phrase(const ConfigKey& key) {
  const bool bounded_above = key.max_items != ConfigKey::unlimited;
  if (bounded_above && key.min_items == key.max_items) return "exactly " + std::to_string(key.min_items) + " ";
  if (bounded_above && key.min_items > 0) {
    return std::to_string(key.min_items) + " to " + std::to_string(key.max_items) + " ";
  }
  if (bounded_above) return "at most " + std::to_string(key.max_items) + " ";
  if (key.min_items > 0) return "at least " + std::to_string(key.min_items) + " ";
  return "";
}

bool in_range(const ConfigKey& key, double value) {
  if (key.min && (key.min_exclusive ? value <= *key.min : value < *key.min)) return false;
  if (key.max && (key.max_exclusive ? value >= *key.max : value > *key.max)) return false;
  return true;
}

[[noreturn]] void throw_expected(const std::string& file, const std::string& location, const std::string& expected,
                                 const json& found) {
  throw InputError(file, location, expected + ", got " + describe_json(found));
}

// Checks a number, integer, boolean, string or choice value; `expected` is the key's whole
// description (so an array element error still says what the array wants).
json check_scalar(const ConfigKey& key, ConfigType type, const json& value, const std::string& file,
                  const std::string& location, const std::string& expected) {
  switch (type) {
    case ConfigType::number: {
      if (!value.is_number() || !in_range(key, value.get<double>())) throw_expected(file, location, expected, value);
      return value.get<double>();
    }
    case ConfigType::integer: {
      const std::optional<std::int64_t> integer = json_detail::integral_value(value);
      if (!integer || !in_range(key, static_cast<double>(*integer))) throw_expected(file, location, expected, value);
      return *integer;
    }
    case ConfigType::boolean:
      if (!value.is_boolean()) throw_expected(file, location, expected, value);
      return value;
    case ConfigType::string:
      if (!value.is_string()) throw_expected(file, location, expected, value);
      return value;
    case ConfigType::choice:
      if (!value.is_string() ||
          std::find(key.choices.begin(), key.choices.end(), value.get<std::string>()) == key.choices.end()) {
        throw_expected(file, location, expected, value);
      }
      return value;
    default:
      throw std::logic_error("check_scalar: not a scalar type");
  }
}

std::string markdown_cell(std::string text) {
  std::string escaped;
  for (const char c : text) {
    if (c == '|') escaped += '\\';
    escaped += c == '\n' ? ' ' : c;
  }
  return escaped;
}

std::string section_of(const std::string& pointer) {
  const std::size_t second_slash = pointer.find('/', 1);
  return second_slash == std::string::npos ? "" : pointer.substr(0, second_slash);
}

}  // namespace

std::string_view config_type_name(ConfigType type) {
  switch (type) {
    case ConfigType::number: return "number";
    case ConfigType::integer: return "integer";
    case ConfigType::boolean: return "boolean";
    case ConfigType::string: return "string";
    case ConfigType::choice: return "string (choice)";
    case ConfigType::number_array: return "array of numbers";
    case ConfigType::integer_array: return "array of integers";
    case ConfigType::string_array: return "array of strings";
    case ConfigType::object: return "object";
  }
  return "?";
}

ConfigKey& ConfigKey::at_least(double bound) {
  min = bound;
  min_exclusive = false;
  return *this;
}

ConfigKey& ConfigKey::above(double bound) {
  min = bound;
  min_exclusive = true;
  return *this;
}

ConfigKey& ConfigKey::at_most(double bound) {
  max = bound;
  max_exclusive = false;
  return *this;
}

ConfigKey& ConfigKey::below(double bound) {
  max = bound;
  max_exclusive = true;
  return *this;
}

ConfigKey& ConfigKey::in(double lo, double hi) { return at_least(lo).at_most(hi); }

ConfigKey& ConfigKey::length(std::size_t min_length, std::size_t max_length) {
  min_items = min_length;
  max_items = max_length;
  return *this;
}

ConfigKey& ConfigKey::required() {
  default_value = nullptr;
  return *this;
}

ConfigKey& ConfigKey::validated_by(
    std::function<void(const json& value, const std::string& file, const std::string& location)> check) {
  validator = std::move(check);
  return *this;
}

std::string ConfigKey::expected() const {
  switch (type) {
    case ConfigType::number: return "a number" + range_phrase(*this);
    case ConfigType::integer: return "an integer" + range_phrase(*this);
    case ConfigType::boolean: return "a boolean (true or false)";
    case ConfigType::string: return "a string";
    case ConfigType::choice: {
      std::string text = "one of ";
      for (std::size_t i = 0; i < choices.size(); ++i) text += (i > 0 ? ", \"" : "\"") + choices[i] + "\"";
      return text;
    }
    case ConfigType::number_array:
    case ConfigType::integer_array:
    case ConfigType::string_array: {
      const std::string elements = element_type(type) == ConfigType::number    ? "numbers"
                                   : element_type(type) == ConfigType::integer ? "integers"
                                                                               : "strings";
      const std::string range = range_phrase(*this);
      return "an array of " + length_phrase(*this) + elements + (range.empty() ? "" : ", each" + range);
    }
    case ConfigType::object: return "an object";
  }
  return "?";
}

std::string ConfigKey::constraint() const {
  if (type == ConfigType::choice) return join_names(choices);
  std::string text;
  if (is_array(type)) {
    const std::string length = length_phrase(*this);
    if (!length.empty()) text = "length " + length.substr(0, length.size() - 1);
  }
  const std::string range = is_array(type) ? "each" + range_phrase(*this) : range_text(*this);
  if (range != "each" && !range.empty()) text += (text.empty() ? "" : "; ") + range;
  return text;
}

json check_config_value(const ConfigKey& key, const json& value, const std::string& file,
                        std::string_view base_pointer) {
  const std::string location = location_of(base_pointer, key.pointer);
  const std::string expected = key.expected();
  if (key.type == ConfigType::object) {
    if (!value.is_object()) throw_expected(file, location, expected, value);
    return value;
  }
  if (!is_array(key.type)) {
    json checked = check_scalar(key, key.type, value, file, location, expected);
    if (key.validator) key.validator(checked, file, location);
    return checked;
  }
  if (!value.is_array() || value.size() < key.min_items || value.size() > key.max_items) {
    throw_expected(file, location, expected, value);
  }
  json checked = json::array();
  for (std::size_t i = 0; i < value.size(); ++i) {
    checked.push_back(check_scalar(key, element_type(key.type), value[i], file, json_pointer_join(location, i), expected));
  }
  if (key.validator) key.validator(checked, file, location);
  return checked;
}

ConfigSchema& ConfigSchema::section(std::string pointer, std::string title) {
  section_titles_.emplace_back(std::move(pointer), std::move(title));
  return *this;
}

ConfigKey& ConfigSchema::declare(std::string pointer, ConfigType type, json default_value, std::string description) {
  if (pointer.size() < 2 || pointer.front() != '/' || pointer.back() == '/' || pointer.find("//") != std::string::npos) {
    throw std::logic_error("config schema: \"" + pointer + "\" is not a JSON pointer to a key");
  }
  for (const ConfigKey& key : keys_) {
    if (key.pointer == pointer) throw std::logic_error("config schema: " + pointer + " is declared twice");
    if (is_strictly_inside(pointer, key.pointer) || is_strictly_inside(key.pointer, pointer)) {
      throw std::logic_error("config schema: " + pointer + " and " + key.pointer + " cannot both be values");
    }
  }
  ConfigKey& key = keys_.emplace_back();
  key.pointer = std::move(pointer);
  key.type = type;
  key.default_value = std::move(default_value);
  key.description = std::move(description);
  return key;
}

ConfigKey& ConfigSchema::number(std::string pointer, double default_value, std::string description) {
  return declare(std::move(pointer), ConfigType::number, default_value, std::move(description));
}

ConfigKey& ConfigSchema::integer(std::string pointer, std::int64_t default_value, std::string description) {
  return declare(std::move(pointer), ConfigType::integer, default_value, std::move(description));
}

ConfigKey& ConfigSchema::boolean(std::string pointer, bool default_value, std::string description) {
  return declare(std::move(pointer), ConfigType::boolean, default_value, std::move(description));
}

ConfigKey& ConfigSchema::string(std::string pointer, std::string default_value, std::string description) {
  return declare(std::move(pointer), ConfigType::string, std::move(default_value), std::move(description));
}

ConfigKey& ConfigSchema::choice(std::string pointer, std::vector<std::string> choices, std::string default_value,
                                std::string description) {
  ConfigKey& key = declare(std::move(pointer), ConfigType::choice, std::move(default_value), std::move(description));
  key.choices = std::move(choices);
  return key;
}

ConfigKey& ConfigSchema::number_array(std::string pointer, std::vector<double> default_value, std::string description) {
  return declare(std::move(pointer), ConfigType::number_array, default_value, std::move(description));
}

ConfigKey& ConfigSchema::integer_array(std::string pointer, std::vector<std::int64_t> default_value,
                                       std::string description) {
  return declare(std::move(pointer), ConfigType::integer_array, default_value, std::move(description));
}

ConfigKey& ConfigSchema::string_array(std::string pointer, std::vector<std::string> default_value,
                                      std::string description) {
  return declare(std::move(pointer), ConfigType::string_array, default_value, std::move(description));
}

ConfigKey& ConfigSchema::object(std::string pointer, std::string description) {
  return declare(std::move(pointer), ConfigType::object, json::object(), std::move(description));
}

const ConfigKey* ConfigSchema::find(std::string_view pointer) const {
  for (const ConfigKey& key : keys_) {
    if (key.pointer == pointer) return &key;
  }
  return nullptr;
}

const ConfigKey* ConfigSchema::enclosing_object(std::string_view pointer) const {
  for (const ConfigKey& key : keys_) {
    if (key.type == ConfigType::object && is_strictly_inside(pointer, key.pointer)) return &key;
  }
  return nullptr;
}

void ConfigSchema::check_declarations() const {
  for (const ConfigKey& key : keys_) {
    if (key.type == ConfigType::choice && key.choices.empty()) {
      throw std::logic_error("config schema: " + key.pointer + " has no choices");
    }
    if (key.is_required()) continue;
    try {
      check_config_value(key, key.default_value, "config schema");
    } catch (const InputError& error) {
      throw std::logic_error("config schema: the default of " + key.pointer + " is invalid: " + error.what());
    }
  }
}

json ConfigSchema::resolve(const json& user, const std::string& file, std::string_view base_pointer) const {
  check_declarations();
  if (!user.is_object()) {
    throw_expected(file, location_of(base_pointer, ""),
                   "a JSON object with the keys " + join_names(allowed_children(keys_, "")), user);
  }
  json resolved = json::object();
  // Depth-first over the user's objects: every key must be a declared value or lead to one.
  const auto walk = [&](const auto& self, const json& object, const std::string& level) -> void {
    reject_unknown_keys(object, std::string(base_pointer) + level, allowed_children(keys_, level), file);
    for (const auto& [name, value] : object.items()) {
      const std::string pointer = json_pointer_join(level, name);
      if (const ConfigKey* key = find(pointer)) {
        resolved[json::json_pointer(pointer)] = check_config_value(*key, value, file, base_pointer);
      } else {
        if (!value.is_object()) {
          throw_expected(file, location_of(base_pointer, pointer),
                         "an object with the keys " + join_names(allowed_children(keys_, pointer)), value);
        }
        self(self, value, pointer);
      }
    }
  };
  walk(walk, user, "");
  for (const ConfigKey& key : keys_) {
    const json::json_pointer pointer(key.pointer);
    if (resolved.contains(pointer)) continue;
    if (key.is_required()) {
      throw InputError(file, location_of(base_pointer, key.pointer),
                       key.expected() + " (" + key.description + "), but this required key is missing");
    }
    resolved[pointer] = key.default_value;
  }
  return resolved;
}

std::string ConfigSchema::markdown() const {
  check_declarations();
  std::vector<std::string> sections;
  for (const ConfigKey& key : keys_) {
    const std::string section = section_of(key.pointer);
    if (std::find(sections.begin(), sections.end(), section) == sections.end()) sections.push_back(section);
  }
  std::string text;
  for (const std::string& section : sections) {
    std::string title = section.empty() ? "Top level" : "`" + section + "`";
    for (const auto& [pointer, section_title] : section_titles_) {
      if (pointer == section) title += section.empty() ? "" : ": " + section_title;
    }
    if (!text.empty()) text += '\n';
    text += "## ";
    text += title;
    text += "\n\n";
    text += "| key | type | default | range / choices | description |\n";
    text += "|---|---|---|---|---|\n";
    for (const ConfigKey& key : keys_) {
      if (section_of(key.pointer) != section) continue;
      // Appended piece by piece: GCC 12 warns falsely (-Wrestrict) on "literal" + std::string here.
      text += "| `";
      text += markdown_cell(key.pointer);
      text += "` | ";
      text += config_type_name(key.type);
      text += " | ";
      text += key.is_required() ? std::string("*required*") : markdown_cell('`' + key.default_value.dump() + '`');
      text += " | ";
      text += markdown_cell(key.constraint());
      text += " | ";
      text += markdown_cell(key.description);
      text += " |\n";
    }
  }
  return text;
}

std::pair<std::string, json> parse_override(std::string_view argument, const ConfigSchema& schema) {
  const std::string source = "--set " + std::string(argument);
  const std::size_t equals = argument.find('=');
  if (argument.empty() || argument.front() != '/' || equals == std::string_view::npos) {
    throw InputError(source, "", "/json/pointer=VALUE (for example --set /ppo/clip_coef=0.1)");
  }
  const std::string pointer(argument.substr(0, equals));
  const std::string text(argument.substr(equals + 1));
  check_json_pointer(pointer, source);
  // The document the override makes must obey the input layer's depth limit too; refusing the
  // pointer here also keeps a 4,000-component one from building that deep a document first.
  if (const auto depth = static_cast<std::size_t>(std::count(pointer.begin(), pointer.end(), '/')); depth > kMaxJsonDepth) {
    throw InputError(source, "", "a pointer at most " + std::to_string(kMaxJsonDepth) + " levels deep (it has " +
                                     std::to_string(depth) + ")");
  }
  const ConfigKey* key = schema.find(pointer);
  if (key == nullptr && schema.enclosing_object(pointer) == nullptr) {
    // Name the first component that leads nowhere, with the keys allowed at its level.
    std::string level;
    for (const std::string& component : pointer_components(pointer)) {
      const std::string next = level + "/" + component;
      if (next.size() < 2 || component.empty() || !is_level(schema.keys(), next)) {
        if (schema.find(next) != nullptr) {
          throw InputError(source, pointer, "a config value, but " + next + " is a value of type " +
                                                std::string(config_type_name(schema.find(next)->type)) +
                                                ", with no keys inside");
        }
        reject_unknown_keys(json{{unescape_component(component), nullptr}}, level,
                            allowed_children(schema.keys(), level), source);
        break;
      }
      level = next;
    }
    throw InputError(source, pointer, "a config value, but " + pointer + " is a section with the keys " +
                                          join_names(allowed_children(schema.keys(), pointer)));
  }
  const bool textual = key != nullptr && (key->type == ConfigType::string || key->type == ConfigType::choice);
  json value = parse_command_line_value(text, source, pointer, textual && (text.empty() || text.front() != '"'));
  if (key != nullptr) value = check_config_value(*key, value, source);
  return {pointer, value};
}

json parse_command_line_value(std::string_view text, const std::string& source, const std::string& pointer,
                              bool as_text) {
  json value;
  if (as_text) {
    value = std::string(text);
  } else {
    try {
      value = parse_json(text, source, pointer);
    } catch (const JsonSyntaxError&) {
      value = std::string(text);  // a bare word, e.g. --set /env/name=cartpole
    }
  }
  if (value.is_string()) {
    // A bare word skipped the parser's UTF-8 check; what it goes into must be writable JSON.
    try {
      (void)value.dump();
    } catch (const json::type_error&) {
      throw InputError(source, pointer, "text in UTF-8 (the value has an invalid byte sequence)");
    }
  }
  return value;
}

json load_config(const std::filesystem::path& path, const ConfigSchema& schema,
                 const std::vector<std::string>& overrides) {
  const std::string file = path.empty() ? "(defaults: no config file)" : path.string();
  json document = path.empty() ? json::object() : read_json_file(path);
  if (!document.is_object()) return schema.resolve(document, file);  // throws: names the root
  for (const std::string& argument : overrides) {
    auto [pointer, value] = parse_override(argument, schema);
    apply_override(document, pointer, std::move(value), file, argument);
  }
  return schema.resolve(document, file);
}

void apply_override(json& document, const std::string& pointer, json value, const std::string& file,
                    std::string_view argument) {
  // The file may hold a non-object where the override needs to descend (e.g. "ppo": 5); a level
  // it lacks is made an object here, since json_pointer's operator[] would make a numeric
  // component an array index and allocate that many elements.
  json* level = &document;
  std::string at;
  for (const std::string& component : pointer_components(pointer)) {
    if (level->is_null()) *level = json::object();
    if (!level->is_object()) {
      throw_expected(file, at, "an object (so that --set " + std::string(argument) + " can apply)", *level);
    }
    at += "/" + component;
    level = &(*level)[unescape_component(component)];
  }
  *level = std::move(value);
}

}  // namespace cpo
