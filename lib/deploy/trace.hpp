#pragma once
/// cpo-deploy's audit trace (docs/deploy.md "Audit trace"): one JSON line per decision, appended
/// with one write(2) each, so a killed run keeps every complete line. A line holds the time, a
/// summary of the observation and the full observation (so the decision can be re-explained),
/// the policy's action, the command the safety layer let through, its overrides with their
/// reasons, and the causal explanation. The parser is for untrusted files (--replay of a trace
/// someone hands in for an audit): bounded line length, every field type- and range-checked.
#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/json.hpp"
#include "core/run_dir.hpp"

namespace cpo::deploy {

/// The longest trace line the parser accepts (bytes).
inline constexpr std::size_t kMaxTraceLineBytes = 1 << 16;

/// One override as the trace records it.
struct TraceOverride {
  std::string reason;  ///< override_reason_name
  std::string detail;
};

struct TraceRecord {
  std::int64_t decision = 0;         ///< 0, 1, ... in the run
  double time_s = 0.0;               ///< loop clock since the run started
  Eigen::VectorXd observation;       ///< kObsSize features
  Eigen::VectorXd action;            ///< the policy's action (2, in [-1, 1])
  double proposed_linear = 0.0, proposed_angular = 0.0;  ///< m/s, rad/s before the safety layer
  double linear = 0.0, angular = 0.0;                    ///< m/s, rad/s sent
  std::vector<TraceOverride> overrides;
  std::optional<json> explanation;   ///< decision_explanation_to_json (absent with --no-explain)
};

/// The line's JSON: {"decision", "time_s", "observation": {summary}, "obs": [...], "action":
/// {"velocity", "turn"}, "proposed": {"linear", "angular"}, "command": {...}, "overrides":
/// [{"reason", "detail"}], "explanation": {...}}.
json trace_record_to_json(const TraceRecord& record);

/// Parses one trace line. InputError(file, "line N[/pointer]", what was expected) for a line that
/// is too long, not JSON, or has a missing, mistyped or out-of-range field (the observation must
/// be kObsSize finite numbers, the action 2 in [-1, 1]).
TraceRecord parse_trace_line(std::string_view line, const std::string& file = "<trace>", std::size_t line_number = 1);

/// Every complete line of a trace file (a torn last line, from a killed run, is skipped).
std::vector<TraceRecord> read_trace(const std::filesystem::path& path);

/// Writes a new trace file (truncating one that exists), a line per append.
class TraceWriter {
 public:
  explicit TraceWriter(const std::filesystem::path& path);
  void write(const TraceRecord& record);

 private:
  JsonLinesWriter writer_;
};

}  // namespace cpo::deploy
