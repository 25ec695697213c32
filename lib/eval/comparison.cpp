#include "eval/comparison.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <map>
#include <set>
#include <tuple>

namespace cpo::eval {
namespace {

const std::array<MetricColumn, 9> kColumns{{
    {"return", "return", "/return/mean", false, 2},
    {"success_rate", "success", "/success_rate", true, 1},
    {"collision_rate", "collision", "/collision_rate", true, 1},
    {"cfs", "CFS", "/cfs", false, 3},
    {"latency_mean_ms", "latency mean (ms)", "/latency_ms/mean", false, 3},
    {"latency_p50_ms", "latency p50 (ms)", "/latency_ms/p50", false, 3},
    {"latency_p99_ms", "latency p99 (ms)", "/latency_ms/p99", false, 3},
    {"return_kept", "return kept", "", true, 1},
    {"stability", "stability (σ of return)", "", false, 3},
}};

/// Metrics every document must have (the others are used where present).
bool required(const std::string& key) { return key != "cfs"; }

/// A finite number, or JSON null (a statistic the data do not define).
json number(double value) { return std::isfinite(value) ? json(value) : json(nullptr); }

std::string format_plain(double value, int decimals) {
  if (!std::isfinite(value)) return std::isnan(value) ? "n/a" : (value > 0 ? "inf" : "-inf");
  char text[32];
  std::snprintf(text, sizeof text, "%.*f", decimals, value);
  return text;
}

/// CSV field: numbers as the shortest round-trip text, NaN as empty.
std::string csv_number(double value) { return std::isfinite(value) ? format_number(value) : ""; }

/// The paper's {"mean", "sd"} of a cell, or nullptr.
const json* paper_cell(const json& paper, const std::string& method, const std::string& group,
                       const std::string& metric) {
  if (paper.is_null()) return nullptr;
  const json& methods = paper.at("methods");
  if (!methods.contains(method) || !methods[method].contains(group) || !methods[method][group].contains(metric))
    return nullptr;
  return &methods[method][group][metric];
}

/// Appends " text |" to a Markdown row (built piecewise: GCC 12 misreports -Wrestrict on
/// `" " + std::string(...) + " |"`).
void add_cell(std::string& row, const std::string& text) {
  row += ' ';
  row += text;
  row += " |";
}

std::string test_name(const std::string& method, const std::string& baseline) { return method + "_vs_" + baseline; }

}  // namespace

std::span<const MetricColumn> metric_columns() { return kColumns; }

const MetricColumn& metric_column(const std::string& key) {
  for (const MetricColumn& c : kColumns)
    if (c.key == key) return c;
  throw std::logic_error("comparison: unknown metric " + key);
}

std::string format_value(double value, const MetricColumn& c) {
  if (!std::isfinite(value)) return "n/a";
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", c.decimals, c.percent ? 100.0 * value : value);
  return text;
}

std::string format_summary(const Summary& s, const MetricColumn& c, bool with_ci) {
  std::string text = format_value(s.mean, c) + " ± " + format_value(s.sd, c);
  if (with_ci) text += " [" + format_value(s.ci95[0], c) + ", " + format_value(s.ci95[1], c) + "]";
  if (c.percent) text += " %";
  return text;
}

std::string format_p(double p) {
  if (!std::isfinite(p)) return "n/a";
  char text[32];
  if (p < 1e-4) {
    std::snprintf(text, sizeof text, "%.1e", p);
  } else {
    std::snprintf(text, sizeof text, "%.4f", p);
  }
  return text;
}

namespace {
/// The number at `pointer` (finite), checked against [min, max]; nullopt when absent and optional.
std::optional<double> checked_number(const json& document, const std::string& pointer, double min, double max,
                                     bool required, const std::string& file) {
  const json* value = json_detail::find(document, pointer);
  if (value == nullptr && !required) return std::nullopt;
  const double number = json_at<double>(document, pointer, file);
  if (!(number >= min && number <= max)) {
    const std::string range = std::isinf(min)   ? "<= " + format_number(max)
                              : std::isinf(max) ? ">= " + format_number(min)
                                                : "in [" + format_number(min) + ", " + format_number(max) + "]";
    json_detail::throw_mismatch(file, pointer, "a number " + range, *value);
  }
  return number;
}
}  // namespace

void validate_eval_document(const json& document, const std::string& file) {
  if (!document.is_object()) json_detail::throw_mismatch(file, "(document root)", "a cpo-eval --json document (an object)", document);
  const auto require_name = [&](const char* key) {
    if (json_at<std::string>(document, key, file).empty()) throw InputError(file, key, "a non-empty string");
  };
  require_name("/condition");
  require_name("/run");
  constexpr double inf = std::numeric_limits<double>::infinity();
  if (json_detail::find(document, "/episodes") != nullptr) {
    json_detail::read_integer(*json_detail::find(document, "/episodes"), 1, std::numeric_limits<std::int64_t>::max(),
                              file, "/episodes");
  }
  checked_number(document, "/return/mean", -inf, inf, true, file);
  checked_number(document, "/return/sd", 0.0, inf, false, file);
  checked_number(document, "/success_rate", 0.0, 1.0, true, file);
  checked_number(document, "/collision_rate", 0.0, 1.0, true, file);
  checked_number(document, "/cost_rate", 0.0, inf, false, file);
  for (const char* key : {"/latency_ms/mean", "/latency_ms/p50", "/latency_ms/p99"}) {
    checked_number(document, key, 0.0, inf, true, file);
  }
  if (const json* cfs = json_detail::find(document, "/cfs"); cfs != nullptr && !cfs->is_null()) {
    checked_number(document, "/cfs", -inf, 1.0, true, file);
  }
  require_name("/env");
  if (const json* options = json_detail::find(document, "/env_options"); options != nullptr && !options->is_object())
    json_detail::throw_mismatch(file, "/env_options", "an object {option: value} (cpo-eval --env-option)", *options);
}

std::string condition_label(const json& document) {
  std::string label = document.at("condition").get<std::string>();
  if (const auto options = document.find("env_options"); options != document.end()) {
    for (const auto& [key, value] : options->items()) {
      label += "@" + key + "=";
      label += value.is_string() ? value.get<std::string>() : value.dump();
    }
  }
  return label;
}

EvalDocument read_eval_document(const std::string& method, const std::string& file) {
  EvalDocument document{method, file, read_json_file(file)};
  validate_eval_document(document.document, file);
  return document;
}

const Cell* Comparison::find(const std::string& method, const std::string& group, const std::string& metric) const {
  for (const Cell& cell : cells)
    if (cell.method == method && cell.group == group && cell.metric == metric) return &cell;
  return nullptr;
}

namespace {

/// Every run's metric values: (method, run) -> condition -> metric -> value.
using RunValues = std::map<std::pair<std::string, std::string>, std::map<std::string, std::map<std::string, double>>>;

/// What the documents hold, before any statistics.
struct CollectedRuns {
  RunValues values;
  std::map<std::string, std::vector<std::string>> runs_of;  ///< per method, runs in first-seen order
  std::set<std::string> present_metrics;
  /// (method, group) -> each run's return over its episodes (documents that give "episodes").
  std::map<std::pair<std::string, std::string>, std::vector<Summary>> episode_parts;
};

/// Validates each document and files its metrics under (method, run, condition); fills the
/// methods and conditions of `result` in first-seen order.
CollectedRuns collect_runs(std::span<const EvalDocument> documents, Comparison& result) {
  CollectedRuns collected;
  for (const EvalDocument& doc : documents) {
    if (std::find(result.methods.begin(), result.methods.end(), doc.method) == result.methods.end())
      result.methods.push_back(doc.method);
    validate_eval_document(doc.document, doc.file);
    const std::string cond = condition_label(doc.document);
    if (cond == kAcrossGroup) throw InputError(doc.file, "/condition", std::string("a condition not named ") + kAcrossGroup);
    const std::string run = doc.document.at("run").get<std::string>();
    auto& by_condition = collected.values[{doc.method, run}];
    if (by_condition.count(cond) != 0)
      throw InputError(doc.file, "/condition",
                       "one document per run and condition (method " + doc.method + ", run " + run + ", condition " +
                           cond + " was given twice)");
    if (by_condition.empty()) collected.runs_of[doc.method].push_back(run);
    if (std::find(result.groups.begin(), result.groups.end(), cond) == result.groups.end()) result.groups.push_back(cond);
    auto& metrics = by_condition[cond];
    if (const json* episodes = json_detail::find(doc.document, "/episodes"); episodes != nullptr) {
      Summary part;
      part.n = episodes->get<std::size_t>();
      part.mean = doc.document.at("return").at("mean").get<double>();
      const json* sd = json_detail::find(doc.document, "/return/sd");
      part.sd = sd != nullptr && sd->is_number() ? sd->get<double>() : kUndefinedStatistic;
      // Without an sd a run of several episodes cannot be pooled: its episodes are left out.
      if (part.n == 1 || std::isfinite(part.sd)) collected.episode_parts[{doc.method, cond}].push_back(part);
    }
    for (const MetricColumn& c : kColumns) {
      if (c.pointer.empty()) continue;
      const json* v = json_detail::find(doc.document, c.pointer);
      if (v == nullptr || v->is_null()) {
        if (required(c.key)) throw InputError(doc.file, c.pointer, "a number (" + c.key + ", as cpo-eval --json writes it)");
        continue;
      }
      if (!v->is_number()) json_detail::throw_mismatch(doc.file, c.pointer, "a number", *v);
      metrics[c.key] = v->get<double>();
      collected.present_metrics.insert(c.key);
    }
  }
  return collected;
}

/// The per-run metrics derived across a run's conditions: return kept under each condition
/// (against the reference condition) and, in the "across" group, stability.
void add_derived_metrics(CollectedRuns& collected, const std::string& reference_condition, bool has_reference) {
  for (auto& [key, by_condition] : collected.values) {
    if (has_reference && by_condition.count(reference_condition) != 0) {
      const double reference = by_condition[reference_condition].at("return");
      for (auto& [cond, metrics] : by_condition) {
        if (cond == reference_condition) continue;
        // Returns may be negative; the ratio is what the paper reports ("kept 89.7%") and is
        // meaningful for positive reference returns only.
        metrics["return_kept"] = reference > 0.0 ? metrics.at("return") / reference : kUndefinedStatistic;
        collected.present_metrics.insert("return_kept");
      }
    }
    if (by_condition.size() >= 2) {
      std::vector<double> returns;
      for (const auto& [cond, metrics] : by_condition) returns.push_back(metrics.at("return"));
      by_condition[kAcrossGroup]["stability"] = summarize(returns).sd;
      collected.present_metrics.insert("stability");
    }
  }
}

/// One cell per (method, group, metric) that some run defines, summarized over the runs.
void summarize_cells(CollectedRuns& collected, Comparison& result) {
  for (const std::string& method : result.methods) {
    std::vector<std::string> runs = collected.runs_of[method];
    std::sort(runs.begin(), runs.end());
    result.runs.push_back(runs);
    for (const std::string& group : result.groups) {
      for (const std::string& metric : result.metrics) {
        Cell cell{method, group, metric, {}, {}};
        for (const std::string& run : runs) {
          const auto& by_condition = collected.values[{method, run}];
          const auto g = by_condition.find(group);
          if (g == by_condition.end()) continue;
          const auto m = g->second.find(metric);
          if (m != g->second.end() && std::isfinite(m->second)) cell.values.push_back(m->second);
        }
        if (cell.values.empty()) continue;
        cell.summary = summarize(cell.values);
        result.cells.push_back(std::move(cell));
      }
    }
  }
}

/// Welch's test and Cohen's d of every non-baseline method's cell against the baseline's.
void test_against_baseline(Comparison& result) {
  for (const std::string& method : result.methods) {
    if (method == result.baseline) continue;
    for (const std::string& group : result.groups) {
      for (const std::string& metric : result.metrics) {
        const Cell* a = result.find(method, group, metric);
        const Cell* b = result.find(result.baseline, group, metric);
        if (a == nullptr || b == nullptr) continue;
        MetricTest test{method, group, metric, {}, kUndefinedStatistic};
        if (a->values.size() >= 2 && b->values.size() >= 2) {
          test.welch = welch_t_test(a->values, b->values);
          test.cohens_d = cohens_d(a->values, b->values);
        }
        result.tests.push_back(test);
      }
    }
  }
}

/// One-way ANOVA and Tukey HSD of every (group, metric) across the methods with values there.
void anova_across_methods(Comparison& result) {
  for (const std::string& group : result.groups) {
    for (const std::string& metric : result.metrics) {
      MetricAnova test{group, metric, {}, {}, {}};
      std::vector<std::vector<double>> values;
      std::size_t total = 0;
      for (const std::string& method : result.methods) {
        const Cell* cell = result.find(method, group, metric);
        if (cell == nullptr) continue;
        test.methods.push_back(method);
        values.push_back(cell->values);
        total += cell->values.size();
      }
      if (test.methods.size() < kAnovaMinMethods || total <= test.methods.size()) continue;
      test.anova = one_way_anova(values);
      for (const TukeyPair& pair : tukey_hsd(values))
        test.pairs.push_back({test.methods[pair.group_a], test.methods[pair.group_b], pair});
      result.anovas.push_back(std::move(test));
    }
  }
}

}  // namespace

Comparison compare(std::span<const EvalDocument> documents, const ComparisonOptions& options) {
  Comparison result;
  result.reference_condition = options.reference_condition;
  CollectedRuns collected = collect_runs(documents, result);
  if (result.methods.empty()) throw InputError("<command line>", "", "at least one method with eval documents");
  result.baseline = options.baseline.empty() ? result.methods.front() : options.baseline;
  if (std::find(result.methods.begin(), result.methods.end(), result.baseline) == result.methods.end())
    throw InputError("--baseline", result.baseline, "one of the methods given");

  const bool has_reference =
      std::find(result.groups.begin(), result.groups.end(), options.reference_condition) != result.groups.end();
  add_derived_metrics(collected, options.reference_condition, has_reference);
  for (const MetricColumn& c : kColumns)
    if (collected.present_metrics.count(c.key) != 0) result.metrics.push_back(c.key);
  if (collected.present_metrics.count("stability") != 0) result.groups.push_back(kAcrossGroup);
  summarize_cells(collected, result);
  for (const std::string& method : result.methods) {
    for (const std::string& group : result.groups) {
      const auto parts = collected.episode_parts.find({method, group});
      if (parts == collected.episode_parts.end()) continue;
      result.episode_returns.push_back({method, group, parts->second.size(), pooled_summary(parts->second)});
    }
  }
  test_against_baseline(result);
  anova_across_methods(result);
  return result;
}

json comparison_to_json(const Comparison& comparison, const json& paper) {
  json methods = json::object();
  for (const Cell& cell : comparison.cells) {
    const Summary& s = cell.summary;
    methods[cell.method][cell.group][cell.metric] = {{"n", s.n},
                                                     {"mean", number(s.mean)},
                                                     {"sd", number(s.sd)},
                                                     {"ci95", {number(s.ci95[0]), number(s.ci95[1])}},
                                                     {"values", cell.values}};
  }
  json tests = json::object();
  for (const MetricTest& test : comparison.tests) {
    const WelchResult& w = test.welch;
    tests[test_name(test.method, comparison.baseline)][test.group][test.metric] = {
        {"difference", number(w.mean_difference)},
        {"ci95", {number(w.ci95[0]), number(w.ci95[1])}},
        {"t", number(w.t)},
        {"df", number(w.df)},
        {"p", number(w.p)},
        {"cohens_d", number(test.cohens_d)}};
  }
  json anova = json::object();
  for (const MetricAnova& test : comparison.anovas) {
    json pairs = json::array();
    for (const MethodPair& pair : test.pairs) {
      const TukeyPair& t = pair.tukey;
      pairs.push_back({{"a", pair.method_a},
                       {"b", pair.method_b},
                       {"difference", number(t.mean_difference)},
                       {"ci95", {number(t.ci95[0]), number(t.ci95[1])}},
                       {"q", number(t.q)},
                       {"p_adjusted", number(t.p_adjusted)},
                       {"reject", t.reject}});
    }
    anova[test.group][test.metric] = {{"methods", test.methods},
                                      {"f", number(test.anova.f)},
                                      {"df_between", number(test.anova.df_between)},
                                      {"df_within", number(test.anova.df_within)},
                                      {"p", number(test.anova.p)},
                                      {"tukey", pairs}};
  }
  json episodes = json::object();
  for (const EpisodeReturns& pool : comparison.episode_returns) {
    const Summary& s = pool.summary;
    episodes[pool.method][pool.group]["return"] = {{"n", s.n},
                                                   {"mean", number(s.mean)},
                                                   {"sd", number(s.sd)},
                                                   {"ci95", {number(s.ci95[0]), number(s.ci95[1])}},
                                                   {"runs", pool.runs}};
  }
  json runs = json::object();
  for (std::size_t m = 0; m < comparison.methods.size(); ++m) runs[comparison.methods[m]] = comparison.runs[m];
  json document = {{"methods", methods},
                   {"tests", tests},
                   {"baseline", comparison.baseline},
                   {"reference_condition", comparison.reference_condition},
                   {"conditions", comparison.groups},
                   {"runs", runs},
                   {"test", "Welch's unequal-variance t-test, two-sided; Cohen's d with the pooled sd"},
                   {"anova", anova},
                   {"episodes", episodes},
                   {"anova_test",
                    "one-way ANOVA across the methods (with >= " + std::to_string(kAnovaMinMethods) +
                        " methods); Tukey HSD (Tukey-Kramer) pairs a - b with 95% simultaneous CIs"}};
  if (!paper.is_null()) document["paper"] = paper;
  return document;
}

namespace {

/// The conditions (groups other than "across") and the metrics measured per condition.
struct MarkdownLayout {
  std::vector<std::string> conditions, condition_metrics;
  std::string paper_label;
};

/// Per condition, one row per method: mean ± sd [95% CI] of every metric.
std::string condition_table(const Comparison& comparison, const MarkdownLayout& layout) {
  std::string out = "Per condition: mean ± sd [95% CI of the mean] over the runs (n per method below).\n\n";
  out += "| method | condition | n |";
  for (const std::string& m : layout.condition_metrics) add_cell(out, metric_column(m).label);
  out += "\n|---|---|---|";
  for (std::size_t i = 0; i < layout.condition_metrics.size(); ++i) out += "---|";
  out += "\n";
  for (const std::string& method : comparison.methods) {
    for (const std::string& cond : layout.conditions) {
      const Cell* first = comparison.find(method, cond, "return");
      if (first == nullptr) continue;
      out += "| " + method + " | " + cond + " | " + std::to_string(first->summary.n) + " |";
      for (const std::string& m : layout.condition_metrics) {
        const Cell* cell = comparison.find(method, cond, m);
        if (cell == nullptr) {
          add_cell(out, "—");
          continue;
        }
        // A metric some runs do not define (return kept of a run whose reference return is not
        // positive) says over how many runs it was taken.
        std::string text = format_summary(cell->summary, metric_column(m), true);
        if (cell->summary.n != first->summary.n) text += " (n = " + std::to_string(cell->summary.n) + ")";
        add_cell(out, text);
      }
      out += "\n";
    }
  }
  return out;
}

/// The paper's rows of the per-condition table, labelled as the paper's.
std::string paper_condition_rows(const Comparison& comparison, const MarkdownLayout& layout, const json& paper) {
  std::string out;
  for (const std::string& method : comparison.methods) {
    for (const std::string& cond : layout.conditions) {
      bool any = false;
      std::string row = "| " + method + " (" + layout.paper_label + ") | " + cond + " | |";
      for (const std::string& m : layout.condition_metrics) {
        const json* p = paper_cell(paper, method, cond, m);
        any = any || p != nullptr;
        if (p == nullptr) {
          row += " — |";
        } else {
          Summary s;
          s.mean = p->at("mean").get<double>();
          s.sd = p->contains("sd") ? p->at("sd").get<double>() : kUndefinedStatistic;
          add_cell(row, format_summary(s, metric_column(m), false));
        }
      }
      if (any) out += row + "\n";
    }
  }
  return out;
}

/// The across-conditions table (stability), with the paper's rows when given.
std::string across_table(const Comparison& comparison, const MarkdownLayout& layout, const json& paper) {
  std::string across_conditions;
  for (const std::string& c : layout.conditions) across_conditions += (across_conditions.empty() ? "" : ", ") + c;
  std::string out =
      "\nAcross conditions (" + across_conditions + "): stability = sd of a run's returns over the conditions.\n\n";
  out += "| method | n | stability (σ of return) |\n|---|---|---|\n";
  for (const std::string& method : comparison.methods) {
    const Cell* cell = comparison.find(method, kAcrossGroup, "stability");
    if (cell != nullptr)
      out += "| " + method + " | " + std::to_string(cell->summary.n) + " | " +
             format_summary(cell->summary, metric_column("stability"), true) + " |\n";
  }
  if (!paper.is_null()) {
    for (const std::string& method : comparison.methods) {
      const json* p = paper_cell(paper, method, kAcrossGroup, "stability");
      if (p != nullptr)
        out += "| " + method + " (" + layout.paper_label + ") | | " +
               format_value(p->at("mean").get<double>(), metric_column("stability")) + " |\n";
    }
  }
  return out;
}

/// One table of Welch tests for `method` against the baseline.
std::string test_table(const Comparison& comparison, const std::string& method) {
  std::string out = "\n" + method + " vs " + comparison.baseline +
                    ": Welch's t-test (two-sided) of the difference of means; Cohen's d with the pooled sd.\n\n";
  out += "| condition | metric | difference [95% CI] | t | df | p | d |\n|---|---|---|---|---|---|---|\n";
  for (const MetricTest& test : comparison.tests) {
    if (test.method != method) continue;
    const MetricColumn& c = metric_column(test.metric);
    const WelchResult& w = test.welch;
    std::string difference =
        format_value(w.mean_difference, c) + " [" + format_value(w.ci95[0], c) + ", " + format_value(w.ci95[1], c) + "]";
    if (c.percent) difference += " pp";
    out += "| " + test.group + " | " + c.label + " | " + difference + " | " + format_plain(w.t, 2) + " | " +
           format_plain(w.df, 1) + " | " + format_p(w.p) + " | " + format_plain(test.cohens_d, 2) + " |\n";
  }
  return out;
}

/// The one-way ANOVA across the methods per condition and metric, then the Tukey HSD pairs.
std::string anova_tables(const Comparison& comparison) {
  if (comparison.anovas.empty()) return "";
  std::string out = "\nAcross the methods: one-way ANOVA of each metric per condition (F, df, p), then Tukey HSD "
                    "(Tukey-Kramer) of every pair: difference a − b with its 95% simultaneous CI and adjusted p.\n\n";
  out += "| condition | metric | methods | F | df | p |\n|---|---|---|---|---|---|\n";
  for (const MetricAnova& test : comparison.anovas) {
    std::string methods;
    for (const std::string& m : test.methods) methods += (methods.empty() ? "" : ", ") + m;
    out += "| " + test.group + " | " + metric_column(test.metric).label + " | " + methods + " | " +
           format_plain(test.anova.f, 2) + " | " + format_plain(test.anova.df_between, 0) + ", " +
           format_plain(test.anova.df_within, 0) + " | " + format_p(test.anova.p) + " |\n";
  }
  out += "\n| condition | metric | a − b | difference [95% simultaneous CI] | p (adjusted) |\n|---|---|---|---|---|\n";
  for (const MetricAnova& test : comparison.anovas) {
    const MetricColumn& c = metric_column(test.metric);
    for (const MethodPair& pair : test.pairs) {
      const TukeyPair& t = pair.tukey;
      std::string difference = format_value(t.mean_difference, c) + " [" + format_value(t.ci95[0], c) + ", " +
                               format_value(t.ci95[1], c) + "]";
      if (c.percent) difference += " pp";
      out += "| " + test.group + " | " + c.label + " | " + pair.method_a + " − " + pair.method_b + " | " + difference +
             " | " + format_p(t.p_adjusted) + (t.reject ? " *" : "") + " |\n";
    }
  }
  out += "\n(* adjusted p < 0.05)\n";
  return out;
}

/// What the paper's rows are: the label, source and notes.
std::string paper_footer(const MarkdownLayout& layout, const json& paper) {
  std::string out = "\nRows marked (" + layout.paper_label + ") are the paper's numbers, printed beside ours, not ours";
  if (paper.contains("source")) out += ": " + paper.at("source").get<std::string>();
  out += ".\n";
  if (paper.contains("notes"))
    for (const json& note : paper.at("notes")) out += "- " + note.get<std::string>() + "\n";
  return out;
}

}  // namespace

std::string comparison_markdown(const Comparison& comparison, const json& paper) {
  MarkdownLayout layout;
  layout.paper_label = paper.is_null() ? "" : paper.value("label", std::string("paper"));
  for (const std::string& g : comparison.groups)
    if (g != kAcrossGroup) layout.conditions.push_back(g);
  for (const std::string& m : comparison.metrics)
    if (m != "stability") layout.condition_metrics.push_back(m);

  std::string out = condition_table(comparison, layout);
  if (!paper.is_null()) out += paper_condition_rows(comparison, layout, paper);
  if (std::find(comparison.metrics.begin(), comparison.metrics.end(), "stability") != comparison.metrics.end()) {
    out += across_table(comparison, layout, paper);
  }
  for (const std::string& method : comparison.methods) {
    if (method != comparison.baseline) out += test_table(comparison, method);
  }
  out += anova_tables(comparison);
  if (!paper.is_null()) out += paper_footer(layout, paper);
  return out;
}

std::string comparison_csv(const Comparison& comparison, const json& paper) {
  std::string out =
      "source,method,group,metric,n,mean,sd,ci95_lo,ci95_hi,baseline,difference,difference_ci95_lo,"
      "difference_ci95_hi,welch_t,welch_df,welch_p,cohens_d\n";
  for (const Cell& cell : comparison.cells) {
    const Summary& s = cell.summary;
    out += "ours," + cell.method + "," + cell.group + "," + cell.metric + "," + std::to_string(s.n) + "," +
           csv_number(s.mean) + "," + csv_number(s.sd) + "," + csv_number(s.ci95[0]) + "," + csv_number(s.ci95[1]);
    const auto test = std::find_if(comparison.tests.begin(), comparison.tests.end(), [&](const MetricTest& t) {
      return t.method == cell.method && t.group == cell.group && t.metric == cell.metric;
    });
    if (test == comparison.tests.end()) {
      out += ",,,,,,,,\n";
    } else {
      const WelchResult& w = test->welch;
      out += "," + comparison.baseline + "," + csv_number(w.mean_difference) + "," + csv_number(w.ci95[0]) + "," +
             csv_number(w.ci95[1]) + "," + csv_number(w.t) + "," + csv_number(w.df) + "," + csv_number(w.p) + "," +
             csv_number(test->cohens_d) + "\n";
    }
  }
  if (!paper.is_null()) {
    for (const auto& [method, groups] : paper.at("methods").items())
      for (const auto& [group, metrics] : groups.items())
        for (const auto& [metric, v] : metrics.items())
          out += "paper," + method + "," + group + "," + metric + ",," + csv_number(v.at("mean").get<double>()) + "," +
                 (v.contains("sd") ? csv_number(v.at("sd").get<double>()) : std::string()) + ",,,,,,,,,,\n";
  }
  return out;
}

void validate_paper_numbers(const json& paper, const std::string& file) {
  std::vector<std::string> known;
  for (const MetricColumn& c : kColumns) known.push_back(c.key);
  validate_paper_numbers(paper, file, known);
}

void validate_paper_numbers(const json& paper, const std::string& file, const std::vector<std::string>& metrics) {
  if (!paper.is_object()) json_detail::throw_mismatch(file, "", "an object {\"label\", \"methods\", ...}", paper);
  reject_unknown_keys(paper, "", {"label", "source", "notes", "methods"}, file);
  const json* label = json_detail::find(paper, "/label");
  if (label == nullptr || !label->is_string()) throw InputError(file, "/label", "a string naming the source of the numbers");
  if (paper.contains("source") && !paper["source"].is_string())
    json_detail::throw_mismatch(file, "/source", "a string", paper["source"]);
  if (paper.contains("notes")) {
    if (!paper["notes"].is_array()) json_detail::throw_mismatch(file, "/notes", "an array of strings", paper["notes"]);
    for (std::size_t i = 0; i < paper["notes"].size(); ++i)
      if (!paper["notes"][i].is_string())
        json_detail::throw_mismatch(file, json_pointer_join("/notes", i), "a string", paper["notes"][i]);
  }
  const json* methods = json_detail::find(paper, "/methods");
  if (methods == nullptr || !methods->is_object())
    throw InputError(file, "/methods", "an object {method: {condition: {metric: {\"mean\", \"sd\"}}}}");
  for (const auto& [method, groups] : methods->items()) {
    const std::string mp = json_pointer_join("/methods", method);
    if (!groups.is_object()) json_detail::throw_mismatch(file, mp, "an object {condition: {metric: ...}}", groups);
    for (const auto& [group, values] : groups.items()) {
      const std::string gp = json_pointer_join(mp, group);
      if (!values.is_object()) json_detail::throw_mismatch(file, gp, "an object {metric: {\"mean\", \"sd\"}}", values);
      reject_unknown_keys(values, gp, metrics, file);
      for (const auto& [metric, v] : values.items()) {
        const std::string vp = json_pointer_join(gp, metric);
        if (!v.is_object()) json_detail::throw_mismatch(file, vp, "an object {\"mean\": x, \"sd\": y}", v);
        reject_unknown_keys(v, vp, {"mean", "sd"}, file);
        if (!v.contains("mean") || !v["mean"].is_number())
          throw InputError(file, vp + "/mean", "a number");
        if (v.contains("sd") && !v["sd"].is_number()) json_detail::throw_mismatch(file, vp + "/sd", "a number", v["sd"]);
      }
    }
  }
}

}  // namespace cpo::eval
