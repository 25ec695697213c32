#pragma once
/// cpo-deploy --replay (docs/deploy.md "Replay"): re-explains recorded decisions offline, for
/// liability audits. The input is a trace file (JSON lines, trace.hpp) or an LCM log whose
/// decision channel carries decision_t messages with the trace line in trace_json. Each decision
/// is explained again from its recorded observation with its recorded explainer seed, by the same
/// code the robot ran, and compared with the recorded explanation.
#include <filesystem>
#include <string>

#include "core/json.hpp"
#include "deploy/decision.hpp"
#include "deploy/trace.hpp"

namespace cpo::deploy {

/// Whether `path` starts like an LCM log (the event sync word 0xEDA1DA01).
bool is_lcm_log(const std::filesystem::path& path);

/// The trace records of an LCM log's `channel` (InputError naming the file when it is not a log, an
/// event does not decode, or its trace line does not parse; InputError when the build has no LCM).
std::vector<TraceRecord> read_lcm_log_decisions(const std::filesystem::path& path, const std::string& channel);

/// Re-explains every record. {"file", "decisions", "recorded" (with an explanation),
/// "reproduced" (same sentence and β within 1e-9), "explanations": [{"decision", "time_s",
/// "sentence", "cause", "counterfactual", "beta", "matches_recorded" (null when none was)}]}.
json replay_records(DecisionMaker& maker, const std::vector<TraceRecord>& records);

/// replay_records of a trace file or (is_lcm_log) an LCM log's decision channel.
json replay_file(DecisionMaker& maker, const std::filesystem::path& path, const std::string& decision_channel);

}  // namespace cpo::deploy
