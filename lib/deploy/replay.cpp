#include "deploy/replay.hpp"

#include <array>
#include <cmath>
#include <fstream>

#include "core/error.hpp"

#if CPO_WITH_LCM
#include <lcm/lcm-cpp.hpp>

#include "deploy/lcm_messages.hpp"
#endif

namespace cpo::deploy {

bool is_lcm_log(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::array<unsigned char, 4> magic{};
  if (!in.read(reinterpret_cast<char*>(magic.data()), magic.size())) return false;
  return magic == std::array<unsigned char, 4>{0xED, 0xA1, 0xDA, 0x01};
}

std::vector<TraceRecord> read_lcm_log_decisions(const std::filesystem::path& path, const std::string& channel) {
#if CPO_WITH_LCM
  lcm::LogFile log(path.string(), "r");
  if (!log.good()) throw InputError(path.string(), "", "an LCM log (lcm-logger) that can be opened");
  std::vector<TraceRecord> records;
  std::size_t event_number = 0;
  for (const lcm::LogEvent* event = log.readNextEvent(); event != nullptr; event = log.readNextEvent()) {
    ++event_number;
    if (event->channel != channel) continue;
    std::string why;
    const auto message = lcm_messages::decode_decision(event->data, static_cast<std::size_t>(std::max(0, event->datalen)), &why);
    if (!message)
      throw InputError(path.string(), "event " + std::to_string(event_number) + " (" + channel + ")", "a decision_t: " + why);
    records.push_back(parse_trace_line(message->trace_json, path.string() + " event " + std::to_string(event_number), 1));
  }
  return records;
#else
  (void)channel;
  throw InputError(path.string(), "", "a trace file: this build has no LCM to read LCM logs");
#endif
}

namespace {

bool same_explanation(const json& recorded, const json& replayed) {
  if (recorded.value("sentence", "") != replayed.value("sentence", "")) return false;
  const json& a = recorded.at("beta");
  const json& b = replayed.at("beta");
  if (a.size() != b.size()) return false;
  for (const auto& [variable, row] : b.items()) {
    if (!a.contains(variable) || !a[variable].is_object()) return false;
    for (const auto& [output, value] : row.items()) {
      const json& other = a[variable].contains(output) ? a[variable][output] : json();
      if (!other.is_number() || std::abs(other.get<double>() - value.get<double>()) > 1e-9) return false;
    }
  }
  return true;
}

}  // namespace

json replay_records(DecisionMaker& maker, const std::vector<TraceRecord>& records) {
  json explanations = json::array();
  std::int64_t recorded = 0, reproduced = 0;
  for (const TraceRecord& record : records) {
    std::uint64_t seed = static_cast<std::uint64_t>(record.decision);
    if (record.explanation) seed = record.explanation->at("seed").get<std::uint64_t>();
    const json replayed = decision_explanation_to_json(maker.explain(record.observation, seed));
    json line = {{"decision", record.decision},
                 {"time_s", record.time_s},
                 {"sentence", replayed.at("sentence")},
                 {"cause", replayed.at("cause")},
                 {"counterfactual", replayed.at("counterfactual")},
                 {"beta", replayed.at("beta")},
                 {"command", {record.linear, record.angular}},
                 {"matches_recorded", nullptr}};
    if (record.explanation) {
      ++recorded;
      const bool same = same_explanation(*record.explanation, replayed);
      if (same) ++reproduced;
      line["matches_recorded"] = same;
    }
    explanations.push_back(std::move(line));
  }
  return {{"decisions", records.size()}, {"recorded", recorded}, {"reproduced", reproduced}, {"explanations", explanations}};
}

json replay_file(DecisionMaker& maker, const std::filesystem::path& path, const std::string& decision_channel) {
  const bool log = is_lcm_log(path);
  const std::vector<TraceRecord> records = log ? read_lcm_log_decisions(path, decision_channel) : read_trace(path);
  json result = replay_records(maker, records);
  result["file"] = path.string();
  result["format"] = log ? "lcm-log" : "trace";
  return result;
}

}  // namespace cpo::deploy
