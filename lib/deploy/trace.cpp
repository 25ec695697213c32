#include "deploy/trace.hpp"

#include <cmath>
#include <filesystem>

#include "core/error.hpp"
#include "core/fs.hpp"

namespace cpo::deploy {

namespace {

// The observation layout (envs/navigation/features.hpp), repeated as plain numbers so the trace
// reader needs nothing but core (it is fuzzed on its own).
constexpr int kObsSize = 34;
constexpr int kSectors = 24;
constexpr int kGoalDistance = 24, kGoalHeading = 25, kLinear = 26, kAngular = 27, kReadingStop = 28, kReadingGo = 29,
              kConfidence = 30, kDetected = 31, kPersonX = 32, kPersonY = 33;
constexpr std::size_t kMaxOverrides = 32;
constexpr std::size_t kMaxTextBytes = 4096;

json observation_summary(const Eigen::VectorXd& obs) {
  double front = obs(0);
  for (int s : {22, 23, 1, 2}) front = std::min(front, obs(s));
  double nearest = obs(0);
  for (int s = 1; s < kSectors; ++s) nearest = std::min(nearest, obs(s));
  const char* reading = obs(kReadingStop) > 0.5 ? "stop" : obs(kReadingGo) > 0.5 ? "go" : "none";
  return {{"goal_distance", obs(kGoalDistance)}, {"goal_heading", obs(kGoalHeading)},
          {"linear_velocity", obs(kLinear)},     {"angular_velocity", obs(kAngular)},
          {"front_clearance", front},            {"nearest_return", nearest},
          {"gesture", reading},                  {"gesture_confidence", obs(kConfidence)},
          {"person_detected", obs(kDetected) > 0.5}, {"person", {obs(kPersonX), obs(kPersonY)}}};
}

/// Field access that names the line and the pointer of what is wrong.
class LineReader {
 public:
  LineReader(const json& document, const std::string& file, std::size_t line)
      : document_(document), file_(file), line_(line) {}

  [[noreturn]] void fail(const std::string& pointer, const std::string& expected) const {
    throw InputError(file_, "line " + std::to_string(line_) + pointer, expected);
  }
  const json& at(const json& object, const std::string& key, const std::string& pointer) const {
    if (!object.is_object()) fail(pointer, "an object");
    const auto found = object.find(key);
    if (found == object.end()) fail(pointer + "/" + key, "a value (missing)");
    return *found;
  }
  double number(const json& object, const std::string& key, const std::string& pointer) const {
    const json& value = at(object, key, pointer);
    if (!value.is_number() || !std::isfinite(value.get<double>())) fail(pointer + "/" + key, "a finite number");
    return value.get<double>();
  }
  std::string text(const json& value, const std::string& pointer) const {
    if (!value.is_string() || value.get_ref<const std::string&>().size() > kMaxTextBytes)
      fail(pointer, "a string of at most " + std::to_string(kMaxTextBytes) + " bytes");
    return value.get<std::string>();
  }
  const json& document() const { return document_; }

 private:
  const json& document_;
  const std::string& file_;
  std::size_t line_;
};

}  // namespace

json trace_record_to_json(const TraceRecord& record) {
  json obs = json::array();
  for (Eigen::Index k = 0; k < record.observation.size(); ++k) obs.push_back(record.observation(k));
  json overrides = json::array();
  for (const TraceOverride& o : record.overrides) overrides.push_back({{"reason", o.reason}, {"detail", o.detail}});
  json line = {{"decision", record.decision},
               {"time_s", record.time_s},
               {"observation", record.observation.size() == kObsSize ? observation_summary(record.observation) : json::object()},
               {"obs", obs},
               {"action", {{"velocity", record.action.size() > 0 ? record.action(0) : 0.0},
                           {"turn", record.action.size() > 1 ? record.action(1) : 0.0}}},
               {"proposed", {{"linear", record.proposed_linear}, {"angular", record.proposed_angular}}},
               {"command", {{"linear", record.linear}, {"angular", record.angular}}},
               {"overrides", overrides}};
  if (record.explanation) line["explanation"] = *record.explanation;
  return line;
}

TraceRecord parse_trace_line(std::string_view line, const std::string& file, std::size_t line_number) {
  if (line.size() > kMaxTraceLineBytes)
    throw InputError(file, "line " + std::to_string(line_number),
                     "a trace line of at most " + std::to_string(kMaxTraceLineBytes) + " bytes");
  json document;
  try {
    document = parse_json(line, file);
  } catch (const InputError& error) {
    throw InputError(file, "line " + std::to_string(line_number), "one JSON document per line: " + error.expected());
  }
  const LineReader read(document, file, line_number);
  if (!document.is_object()) read.fail("", "a JSON object (a cpo-deploy trace line)");

  TraceRecord record;
  const json& decision = read.at(document, "decision", "");
  if (!decision.is_number_integer() || decision.get<std::int64_t>() < 0) read.fail("/decision", "an integer >= 0");
  record.decision = decision.get<std::int64_t>();
  record.time_s = read.number(document, "time_s", "");

  const json& obs = read.at(document, "obs", "");
  if (!obs.is_array() || obs.size() != kObsSize) read.fail("/obs", "an array of " + std::to_string(kObsSize) + " numbers");
  record.observation.resize(kObsSize);
  for (int k = 0; k < kObsSize; ++k) {
    const json& value = obs[static_cast<std::size_t>(k)];
    if (!value.is_number() || !std::isfinite(value.get<double>())) read.fail("/obs/" + std::to_string(k), "a finite number");
    record.observation(k) = value.get<double>();
  }

  const json& action = read.at(document, "action", "");
  record.action.resize(2);
  record.action(0) = read.number(action, "velocity", "/action");
  record.action(1) = read.number(action, "turn", "/action");
  for (int j = 0; j < 2; ++j)
    if (std::abs(record.action(j)) > 1.0) read.fail(j == 0 ? "/action/velocity" : "/action/turn", "a number in [-1, 1]");

  const json& proposed = read.at(document, "proposed", "");
  record.proposed_linear = read.number(proposed, "linear", "/proposed");
  record.proposed_angular = read.number(proposed, "angular", "/proposed");
  const json& command = read.at(document, "command", "");
  record.linear = read.number(command, "linear", "/command");
  record.angular = read.number(command, "angular", "/command");

  const json& overrides = read.at(document, "overrides", "");
  if (!overrides.is_array() || overrides.size() > kMaxOverrides)
    read.fail("/overrides", "an array of at most " + std::to_string(kMaxOverrides) + " overrides");
  for (std::size_t k = 0; k < overrides.size(); ++k) {
    const std::string pointer = "/overrides/" + std::to_string(k);
    record.overrides.push_back({read.text(read.at(overrides[k], "reason", pointer), pointer + "/reason"),
                                read.text(read.at(overrides[k], "detail", pointer), pointer + "/detail")});
  }

  if (const auto found = document.find("explanation"); found != document.end()) {
    const json& explanation = *found;
    const json& seed = read.at(explanation, "seed", "/explanation");
    if (!seed.is_number_unsigned()) read.fail("/explanation/seed", "an integer >= 0 (the explainer's stream)");
    (void)read.text(read.at(explanation, "sentence", "/explanation"), "/explanation/sentence");
    const json& beta = read.at(explanation, "beta", "/explanation");
    if (!beta.is_object()) read.fail("/explanation/beta", "an object of β per observed variable");
    record.explanation = explanation;
  }
  return record;
}

std::vector<TraceRecord> read_trace(const std::filesystem::path& path) {
  const std::string text = read_file(path);
  std::vector<TraceRecord> records;
  std::size_t start = 0, line_number = 0;
  while (start < text.size()) {
    const std::size_t end = text.find('\n', start);
    ++line_number;
    if (end == std::string::npos) break;  // a torn last line (killed mid-write): not a record
    const std::string_view line(text.data() + start, end - start);
    if (line.find_first_not_of(" \t\r") != std::string_view::npos)
      records.push_back(parse_trace_line(line, path.string(), line_number));
    start = end + 1;
  }
  return records;
}

namespace {

std::filesystem::path fresh_file(const std::filesystem::path& path) {
  write_file_atomic(path, "");
  return path;
}

}  // namespace

TraceWriter::TraceWriter(const std::filesystem::path& path) : writer_(fresh_file(path)) {}

void TraceWriter::write(const TraceRecord& record) { writer_.write(trace_record_to_json(record)); }

}  // namespace cpo::deploy
