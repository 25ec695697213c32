#pragma once
/// Run directories (DESIGN.md §4): one folder per training run holding
///   config.json       the fully resolved config (with defaults)
///   checkpoint.bin    parameters + state, with checkpoint.json (format version, env, specs)
///   metrics.csv       one row per logged step, namespaced columns ("charts/episodic_return")
///   eval.json         the result of cpo-eval on the run
///   traces.jsonl      one JSON line per explained decision
///   figures/          plots
/// Whole-file writes go through write_file_atomic; metrics and traces are appended line by line
/// (a killed run loses at most a torn last line, which resume drops with truncate_metrics).
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "core/fs.hpp"
#include "core/json.hpp"

namespace cpo {

/// The paths of one run directory; plain data, cheap to copy.
struct RunDir {
  std::filesystem::path root;

  std::filesystem::path config_json() const { return root / "config.json"; }
  std::filesystem::path checkpoint_bin() const { return root / "checkpoint.bin"; }
  std::filesystem::path checkpoint_json() const { return root / "checkpoint.json"; }
  std::filesystem::path metrics_csv() const { return root / "metrics.csv"; }
  std::filesystem::path eval_json() const { return root / "eval.json"; }
  std::filesystem::path traces_jsonl() const { return root / "traces.jsonl"; }
  std::filesystem::path figures() const { return root / "figures"; }
};

/// Creates a new run directory (and figures/). Throws InputError(root, "", ...) when `root`
/// already holds a run (a config.json), so a new run never overwrites an old one.
RunDir create_run_dir(const std::filesystem::path& root);

/// Opens an existing run (to evaluate or resume it). Throws InputError naming `root` when it is
/// missing, not a directory, or has no config.json.
RunDir open_run_dir(const std::filesystem::path& root);

/// Writes the fully resolved config to run.config_json() atomically.
void write_run_config(const RunDir& run, const json& resolved_config);

/// Reads run.config_json() (InputError when missing or not JSON).
json read_run_config(const RunDir& run);

/// One metrics row: (column, value) pairs, e.g. {{"charts/episodic_return", 21.5}}.
using MetricsRow = std::vector<std::pair<std::string, double>>;

/// Appends rows to a metrics CSV. The first column is always "step"; the other columns are fixed
/// by the header of an existing file or else by the first row appended (in its order).
class MetricsWriter {
 public:
  /// Opens `path` for appending (creating it and its directory when missing).
  explicit MetricsWriter(const std::filesystem::path& path);

  /// Appends the row of `step` (environment steps). Columns the row omits are left empty (read
  /// back as NaN); a column unknown to the header throws std::invalid_argument (a program bug).
  void append(std::int64_t step, const MetricsRow& values);

  /// "step" followed by the metric columns; empty before the first row of a new file.
  const std::vector<std::string>& columns() const { return columns_; }

 private:
  AppendOnlyFile file_;
  std::vector<std::string> columns_;
};

/// A metrics CSV read back: columns[0] is "step"; empty cells are NaN.
struct MetricsTable {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;
};

/// Reads a metrics CSV. A torn last line (no newline: the run was killed mid-write) is ignored;
/// any other malformed line throws InputError(path, "line N", ...).
MetricsTable read_metrics(const std::filesystem::path& path);

/// For resume: keeps the header and the rows with step <= `last_step` (the checkpoint's), drops
/// the rest and any torn line, and rewrites the file atomically. A missing file stays missing.
/// Returns the number of rows kept.
std::size_t truncate_metrics(const std::filesystem::path& path, std::int64_t last_step);

/// Appends JSON documents one per line (traces.jsonl).
class JsonLinesWriter {
 public:
  /// Opens `path` for appending (creating it and its directory when missing).
  explicit JsonLinesWriter(const std::filesystem::path& path);
  /// Appends `record` as one compact line.
  void write(const json& record);

 private:
  AppendOnlyFile file_;
};

/// Reads a JSON-lines file: one document per non-empty line; a torn last line is ignored, any
/// other bad line throws InputError(path, "line N", ...).
std::vector<json> read_json_lines(const std::filesystem::path& path);

}  // namespace cpo
