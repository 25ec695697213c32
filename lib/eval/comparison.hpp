#pragma once
/// Results tables over seeds (DESIGN.md §3 "Metrics"): cpo-eval documents of several methods,
/// one per (run, condition), become per-metric summaries (n, mean ± sd, 95% CI), the derived
/// per-run metrics (return kept under a shift, stability = σ of return across conditions), and
/// Welch t-tests with Cohen's d of every method against a baseline. cpo-compare prints it as
/// Markdown, CSV or JSON; scripts/driving_shift.sh builds its table with it.
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/json.hpp"
#include "eval/statistics.hpp"

namespace cpo::eval {

/// One cpo-eval --json document: one run (a seed) of one method under one condition.
struct EvalDocument {
  std::string method;
  std::string file;  ///< where it was read from (errors name it)
  json document;
};

/// Reads `file` as the EvalDocument of `method` and validates it (InputError naming the file and
/// the JSON pointer when it is missing, not JSON, or not a valid cpo-eval document).
EvalDocument read_eval_document(const std::string& method, const std::string& file);

/// Checks what the comparison relies on in a cpo-eval --json document: an object with the strings
/// "run" (the run's identity, which pairs its conditions), "condition" and "env"; "return": {"mean"
/// finite, "sd" >= 0 if present}; "success_rate" and "collision_rate" in [0, 1]; "latency_ms":
/// {"mean", "p50", "p99"} >= 0; and where present "episodes" an integer >= 1, "cost_rate" >= 0,
/// "cfs" null or a number <= 1. Throws InputError(file, pointer, ...).
void validate_eval_document(const json& document, const std::string& file);

/// The group that holds the per-run metrics computed across a run's conditions.
inline constexpr const char* kAcrossGroup = "across";

/// A metric of the tables: where cpo-eval puts it (per condition), or how it is derived.
struct MetricColumn {
  std::string key;        ///< its key in the JSON document and the CSV ("return", "cfs", ...)
  std::string label;      ///< its table header
  std::string pointer;    ///< where a cpo-eval document holds it ("" for a derived metric)
  bool percent = false;   ///< a fraction printed × 100 as a percentage
  int decimals = 2;       ///< printed digits after the point (of the percentage when percent)
};

/// Every metric, in table order: return, success_rate, collision_rate, cfs (present when the
/// documents have it), latency_mean_ms, latency_p50_ms, latency_p99_ms, then the derived return_kept
/// (return under a condition / return under the reference condition, per run; not defined for
/// the reference condition itself) and, in the "across" group, stability (the sample sd of a
/// run's returns over all its conditions).
std::span<const MetricColumn> metric_columns();
/// The column of `key` (std::logic_error for a key that is not one).
const MetricColumn& metric_column(const std::string& key);

/// "9.12 ± 0.20 [8.87, 9.37]" as the tables print a summary of `column` (without the interval
/// unless `with_ci`; percentages × 100 with a trailing %; "n/a" for what is undefined).
std::string format_summary(const Summary& summary, const MetricColumn& column, bool with_ci);
/// One value of `column` as the tables print it ("n/a" when undefined).
std::string format_value(double value, const MetricColumn& column);
/// A p-value as the tables print it: 4 decimals, or 1 significant digit below 1e-4.
std::string format_p(double p);

struct ComparisonOptions {
  std::string baseline;                        ///< the method tests compare against ("": the first)
  std::string reference_condition = "train";   ///< the denominator of return_kept
};

/// The values of one metric of one method in one group (a condition, or "across"), one per run.
struct Cell {
  std::string method;
  std::string group;
  std::string metric;
  std::vector<double> values;
  Summary summary;
};

/// Welch's test of one metric: method − baseline.
struct MetricTest {
  std::string method;
  std::string group;
  std::string metric;
  WelchResult welch;                     ///< NaN fields when a side has fewer than 2 values
  double cohens_d = kUndefinedStatistic;
};

/// One Tukey HSD pair of methods (method_a − method_b) of one metric.
struct MethodPair {
  std::string method_a;
  std::string method_b;
  TukeyPair tukey;  ///< difference, simultaneous 95% CI, adjusted p
};

/// The one-way ANOVA of one metric in one group across the methods that have values there, with
/// Tukey HSD over every pair of them. Computed when at least kAnovaMinMethods methods have values
/// (with two, Welch's test against the baseline is the comparison) and there are more values than
/// methods.
struct MetricAnova {
  std::string group;
  std::string metric;
  std::vector<std::string> methods;  ///< the methods in the test, in the comparison's order
  AnovaResult anova;
  std::vector<MethodPair> pairs;     ///< (0,1), (0,2), ..., in the order of `methods`
};

/// The return over every evaluation episode of a method's runs in one condition (the documents'
/// "return" mean and sd with their "episodes", pooled: pooled_summary()), so a figure can show a
/// 95% CI over the episodes rather than over the seeds.
struct EpisodeReturns {
  std::string method;
  std::string group;
  std::size_t runs = 0;  ///< documents pooled (those that give "episodes")
  Summary summary;       ///< n = episodes
};

/// The fewest methods for which the tables carry an ANOVA with Tukey HSD.
inline constexpr std::size_t kAnovaMinMethods = 3;

struct Comparison {
  std::vector<std::string> methods;     ///< in the order given
  std::vector<std::string> groups;      ///< conditions in first-seen order, then "across"
  std::vector<std::string> metrics;     ///< the metric_columns() keys present
  std::string baseline;
  std::string reference_condition;
  std::vector<std::vector<std::string>> runs;  ///< per method, its run identities (sorted)
  std::vector<Cell> cells;              ///< every (method, group, metric) with values
  std::vector<MetricTest> tests;        ///< every non-baseline method × cell of the baseline
  std::vector<MetricAnova> anovas;      ///< every (group, metric) with >= kAnovaMinMethods methods
  std::vector<EpisodeReturns> episode_returns;  ///< per method and condition, in that order

  /// The cell, or nullptr when it has no values.
  const Cell* find(const std::string& method, const std::string& group, const std::string& metric) const;
};

/// The group a document belongs to: its "condition", followed by "@key=value" for each of its
/// "env_options" (cpo-eval --env-option; sorted by key), e.g. "train@rain_intensity=0.5".
std::string condition_label(const json& document);

/// Builds the comparison. A run is identified by the document's "run" (cpo-eval --run) or,
/// without one, by its file. InputError (naming the file and pointer) for a document without
/// "condition" or a required metric, a (method, run, condition) given twice, an unknown
/// baseline, or a method with no document.
Comparison compare(std::span<const EvalDocument> documents, const ComparisonOptions& options);

/// {"methods": {m: {group: {metric: {"n", "mean", "sd", "ci95": [lo, hi], "values": [...]}}}},
///  "tests": {"<m>_vs_<baseline>": {group: {metric: {"difference", "ci95", "t", "df", "p",
///  "cohens_d"}}}}, "anova": {group: {metric: {"methods": [...], "f", "df_between", "df_within", "p",
///  "tukey": [{"a", "b", "difference", "ci95", "q", "p_adjusted", "reject"}]}}} (only the groups and
///  metrics with an ANOVA), "episodes": {m: {group: {"return": {"n", "mean", "sd", "ci95", "runs"}}}}
///  (the return over the evaluation episodes, pooled over the runs), "baseline", "reference_condition", "runs": {m: [...]}} plus "paper" when
/// `paper` is not null (the numbers a paper reports, shown beside ours, never as ours).
json comparison_to_json(const Comparison& comparison, const json& paper = nullptr);

/// The Markdown report: a per-condition table (mean ± sd [95% CI] over n runs; a cell taken over
/// fewer runs than its row, such as a return kept that some runs do not define, says its n), the
/// across-conditions table, one test table per non-baseline method, and (with >= 3 methods) the
/// one-way ANOVA table across the methods and the Tukey HSD pairs; the paper's rows
/// (when given) are labelled as the paper's.
std::string comparison_markdown(const Comparison& comparison, const json& paper = nullptr);

/// One rectangular CSV, one row per (source, method, group, metric): source,method,group,metric,
/// n,mean,sd,ci95_lo,ci95_hi,baseline,difference,difference_ci95_lo,difference_ci95_hi,welch_t,
/// welch_df,welch_p,cohens_d (test columns empty for the baseline and the paper's rows).
std::string comparison_csv(const Comparison& comparison, const json& paper = nullptr);

/// Checks the paper-numbers document (configs/paper/*.json): {"label": "...", "methods":
/// {m: {group: {metric: {"mean": x, "sd": y}}}}} with optional "source" and "notes", every metric
/// one of `metrics` (the keys of metric_columns() in the first form); InputError (naming `file`)
/// otherwise.
void validate_paper_numbers(const json& paper, const std::string& file);
void validate_paper_numbers(const json& paper, const std::string& file, const std::vector<std::string>& metrics);

}  // namespace cpo::eval
