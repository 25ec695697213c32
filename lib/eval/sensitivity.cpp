#include "eval/sensitivity.hpp"

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include "core/error.hpp"
#include "core/log.hpp"
#include "core/progress.hpp"
#include "core/run_dir.hpp"
#include "eval/plot.hpp"
#include "eval/run_evaluation.hpp"
#include "rl/causal_advantage.hpp"
#include "rl/experiment_config.hpp"
#include "rl/training_run.hpp"
#include "scm/graph.hpp"

namespace cpo::eval {

namespace {

constexpr double kDefaultEdgeFraction = 0.3;  // the paper's "30% edges incorrect"
constexpr std::size_t kKeptRejections = 8;
constexpr int kDefaultSeeds = 5, kQuickSeeds = 2, kQuickEpisodes = 4;
const char* const kNone = "none";
const char* const kErrorsExpected =
    "none, edges[:F], omit_confounder[:F] or functional_form[:F], F a fraction in [0, 1]";

/// The columns of the table that comparison.hpp does not have.
const MetricColumn kFailureRate{"failure_rate", "failure rate", "", true, 1};
const MetricColumn kFailureRateIncrease{"failure_rate_increase", "failure rate increase", "", true, 0};
const MetricColumn kShd{"shd", "SHD", "", false, 1};

/// A finite number, or JSON null (what the data do not define).
json number(double value) { return std::isfinite(value) ? json(value) : json(nullptr); }

json summary_json(const Summary& s) {
  return {{"n", s.n}, {"mean", number(s.mean)}, {"sd", number(s.sd)}, {"ci95", {number(s.ci95[0]), number(s.ci95[1])}}};
}

json welch_json(const WelchResult& w) {
  return {{"difference", number(w.mean_difference)},
          {"ci95", {number(w.ci95[0]), number(w.ci95[1])}},
          {"t", number(w.t)},
          {"df", number(w.df)},
          {"p", number(w.p)}};
}

std::string csv_number(double value) { return std::isfinite(value) ? format_number(value) : ""; }

std::string join(const std::vector<std::string>& items, const std::string& separator) {
  std::string out;
  for (const std::string& item : items) out += (out.empty() ? "" : separator) + item;
  return out;
}

/// The failure rate's summary from the success rate's: 1 − success, the same spread.
Summary complement(const Summary& success) {
  Summary failure = success;
  failure.mean = 1.0 - success.mean;
  failure.ci95 = {1.0 - success.ci95[1], 1.0 - success.ci95[0]};
  return failure;
}

/// The test of the failure rate from the success rate's: the same test, the sign flipped
/// (0 − x, so that no difference stays 0 rather than −0).
WelchResult negated(const WelchResult& w) {
  WelchResult out = w;
  out.t = 0.0 - w.t;
  out.mean_difference = 0.0 - w.mean_difference;
  out.ci95 = {0.0 - w.ci95[1], 0.0 - w.ci95[0]};
  return out;
}

/// A summary as the tables print it; "—" for one over no values (a return kept that no run
/// defines: its return in the training condition was not positive).
std::string summary_text(const Summary& s, const MetricColumn& column, bool with_ci) {
  return s.n == 0 ? "—" : format_summary(s, column, with_ci);
}

}  // namespace

// ---- SCM errors -------------------------------------------------------------------------------

std::string ScmError::label() const {
  if (!kind) return kNone;
  const std::string name = scm::to_string(*kind);
  return magnitude ? name + ":" + format_number(*magnitude) : name;
}

std::string ScmError::directory() const {
  std::string name = label();
  std::replace(name.begin(), name.end(), ':', '-');
  return name;
}

std::string ScmError::description() const {
  if (!kind) return "0 (the true SCM)";
  char text[32] = "";
  if (magnitude) std::snprintf(text, sizeof text, "%.4g%%", 100.0 * *magnitude);
  const std::string percent = text;
  switch (*kind) {
    case scm::PerturbKind::edges: return percent + " of the edges reversed, removed or added";
    case scm::PerturbKind::omit_confounder:
      return magnitude ? percent + " of the latent common causes omitted" : "1 latent common cause omitted";
    case scm::PerturbKind::functional_form:
      return (magnitude ? percent : std::string("100%")) + " of the linear mechanisms made binary";
  }
  return "";
}

std::vector<ScmError> default_scm_errors() {
  return {ScmError{},
          ScmError{scm::PerturbKind::edges, kDefaultEdgeFraction},
          ScmError{scm::PerturbKind::omit_confounder, std::nullopt},
          ScmError{scm::PerturbKind::functional_form, std::nullopt}};
}

ScmError parse_scm_error(const std::string& text, const std::string& option) {
  const std::size_t colon = text.find(':');
  const std::string name = text.substr(0, colon);
  if (name == kNone) {
    if (colon != std::string::npos) throw InputError(option, text, "none without a fraction (it is the true SCM)");
    return {};
  }
  ScmError error;
  for (const scm::PerturbKind kind :
       {scm::PerturbKind::edges, scm::PerturbKind::omit_confounder, scm::PerturbKind::functional_form})
    if (name == scm::to_string(kind)) error.kind = kind;
  if (!error.kind) throw InputError(option, text, kErrorsExpected);
  if (colon == std::string::npos) {
    if (*error.kind == scm::PerturbKind::edges) error.magnitude = kDefaultEdgeFraction;
    return error;
  }
  const std::string fraction = text.substr(colon + 1);
  double value = 0.0;
  const auto [end, failed] = std::from_chars(fraction.data(), fraction.data() + fraction.size(), value);
  const bool omit = *error.kind == scm::PerturbKind::omit_confounder;
  if (fraction.empty() || failed != std::errc() || end != fraction.data() + fraction.size() || !std::isfinite(value) ||
      value < 0.0 || value > 1.0 || (omit && value == 0.0))
    throw InputError(option, text,
                     std::string("a fraction in ") + (omit ? "(0, 1]" : "[0, 1]") + " after the colon (" +
                         kErrorsExpected + ")");
  if (value == 0.0) return {};  // nothing changed: the true SCM
  if (*error.kind == scm::PerturbKind::functional_form && value == 1.0) return error;  // the default
  error.magnitude = value;
  return error;
}

std::vector<ScmError> experiment_rows(const std::vector<ScmError>& errors, const std::vector<double>& magnitudes) {
  std::vector<ScmError> rows{ScmError{}};
  const auto add = [&rows](const ScmError& error) {
    if (std::find(rows.begin(), rows.end(), error) == rows.end()) rows.push_back(error);
  };
  for (const ScmError& error : errors) add(error);
  for (const double magnitude : magnitudes) {
    if (!std::isfinite(magnitude) || magnitude < 0.0 || magnitude > 1.0)
      throw InputError("--magnitudes", format_number(magnitude), "fractions of the edges in [0, 1]");
    add(magnitude == 0.0 ? ScmError{} : ScmError{scm::PerturbKind::edges, magnitude});
  }
  return rows;
}

// ---- perturbations ----------------------------------------------------------------------------

bool ScmPerturbation::identified() const {
  return std::all_of(identification.begin(), identification.end(),
                     [](const ActionIdentification& a) { return a.adjustment_set.has_value(); });
}

std::string ScmPerturbation::changes() const {
  std::vector<std::string> parts;
  const auto count = [&parts](std::size_t n, const char* what) {
    if (n > 0) parts.push_back(std::to_string(n) + " " + what);
  };
  count(result.reversed.size(), "reversed");
  count(result.removed.size(), "removed");
  count(result.added.size(), "added");
  if (!result.omitted.empty()) parts.push_back("omitted " + join(result.omitted, ", "));
  count(result.thresholded.size(), "made binary");
  return parts.empty() ? "—" : join(parts, ", ");
}

std::uint64_t perturbation_seed(std::uint64_t seed, int draw) {
  return seed + (static_cast<std::uint64_t>(draw) << 32);
}

namespace {

/// The back-door identification of every action's effect on the reward in `model`, and whether
/// each set found there also blocks the back-door paths of the true graph.
std::vector<ActionIdentification> identify(const scm::Scm& model, const scm::Scm& truth) {
  const std::string reward = scm::variables_with_role(model, scm::VariableRole::reward).front();
  std::vector<ActionIdentification> out;
  for (const std::string& action : scm::variables_with_role(model, scm::VariableRole::action)) {
    ActionIdentification identification{action, scm::adjustment_set(model, action, reward), false};
    if (identification.adjustment_set) {
      const std::set<std::string> z(identification.adjustment_set->begin(), identification.adjustment_set->end());
      identification.valid_in_truth = scm::is_backdoor_set(truth, action, reward, z);
    }
    out.push_back(std::move(identification));
  }
  return out;
}

/// The fraction scm::perturb gets: the error's own, or the kind's default (omit_confounder:
/// exactly one of the latent common causes).
double perturb_magnitude(const ScmError& error, const scm::Scm& truth) {
  if (error.magnitude) return *error.magnitude;
  if (*error.kind == scm::PerturbKind::functional_form) return 1.0;
  const std::size_t confounders = scm::latent_common_causes(truth).size();
  if (confounders == 0)
    throw InputError("--errors", error.label(),
                     "an env SCM with a latent common cause to omit, but the SCM '" + truth.name + "' has none");
  return 1.0 / static_cast<double>(confounders);  // round(1/n · n) = 1 of them
}

}  // namespace

ScmPerturbation draw_perturbation(const scm::Scm& truth, const rl::EnvSpec& spec, const ScmError& error,
                                  std::uint64_t seed) {
  const std::string where = "<" + error.label() + " SCM>";
  ScmPerturbation out;
  out.error = error;
  if (!error.kind) {
    rl::check_cpo_scm(truth, spec, false, "<ground-truth SCM of " + spec.name + ">", "/cpo");
    out.result.scm = truth;
    out.perturb_seed = seed;
    out.identification = identify(truth, truth);
    return out;
  }
  out.magnitude = perturb_magnitude(error, truth);
  for (int draw = 0; draw < kMaxPerturbationDraws; ++draw) {
    const std::uint64_t perturb_seed = perturbation_seed(seed, draw);
    try {
      scm::PerturbResult result = scm::perturb(truth, *error.kind, out.magnitude, perturb_seed, where);
      rl::check_cpo_scm(result.scm, spec, false, where, "/cpo");
      out.result = std::move(result);
      out.perturb_seed = perturb_seed;
      out.shd = scm::structural_hamming_distance(truth.edges, out.result.scm.edges);
      out.identification = identify(out.result.scm, truth);
      return out;
    } catch (const InputError& rejected) {
      ++out.redraws;
      if (out.rejected.size() < kKeptRejections)
        out.rejected.push_back("seed " + std::to_string(perturb_seed) + ": " + rejected.what());
    }
  }
  throw InputError("--errors", error.label(),
                   "a perturbation CPO can use within " + std::to_string(kMaxPerturbationDraws) +
                       " draws for seed " + std::to_string(seed) + " (the first rejected: " + out.rejected.front() + ")");
}

json perturbation_to_json(const ScmPerturbation& p) {
  const auto edges = [](const std::vector<scm::Edge>& list) {
    json out = json::array();
    for (const auto& [from, to] : list) out.push_back(json::array({from, to}));
    return out;
  };
  json identification = json::array();
  for (const ActionIdentification& a : p.identification) {
    identification.push_back({{"action", a.action},
                              {"adjustment_set", a.adjustment_set ? json(*a.adjustment_set) : json(nullptr)},
                              {"valid_in_truth", a.valid_in_truth}});
  }
  return {{"error", p.error.label()},
          {"kind", p.error.kind ? json(scm::to_string(*p.error.kind)) : json(nullptr)},
          {"magnitude", p.magnitude},
          {"description", p.error.description()},
          {"perturb_seed", p.perturb_seed},
          {"redraws", p.redraws},
          {"rejected", p.rejected},
          {"shd", p.shd},
          {"identified", p.identified()},
          {"identification", identification},
          {"changes", p.changes()},
          {"reversed", edges(p.result.reversed)},
          {"removed", edges(p.result.removed)},
          {"added", edges(p.result.added)},
          {"omitted", p.result.omitted},
          {"thresholded", p.result.thresholded}};
}

// ---- the table --------------------------------------------------------------------------------

const std::vector<std::string>& paper_table5_metrics() {
  static const std::vector<std::string> metrics{"return", "cfs", "failure_rate", "failure_rate_increase"};
  return metrics;
}

namespace {

/// The documents of `runs` for eval::compare, each filed under its error's label.
std::vector<EvalDocument> comparison_documents(const SensitivityDesign& design, const std::vector<SensitivityRun>& runs) {
  std::vector<EvalDocument> documents;
  for (const SensitivityRun& run : runs) {
    const std::string label = run.perturbation.error.label();
    if (std::find(design.errors.begin(), design.errors.end(), run.perturbation.error) == design.errors.end())
      throw InputError(run.dir, "perturbation.json", "an error among the experiment's rows (" + label + " is not)");
    for (const std::string& condition : design.conditions) {
      const auto found = std::find_if(run.evaluations.begin(), run.evaluations.end(), [&](const EvalDocument& d) {
        return d.document.value("condition", std::string()) == condition;
      });
      if (found == run.evaluations.end())
        throw InputError(run.dir, "eval-" + condition + ".json", "the run's evaluation in condition " + condition);
      documents.push_back({label, found->file, found->document});
    }
  }
  return documents;
}

const MetricTest* find_test(const Comparison& comparison, const std::string& method, const std::string& group,
                            const std::string& metric) {
  for (const MetricTest& test : comparison.tests)
    if (test.method == method && test.group == group && test.metric == metric) return &test;
  return nullptr;
}

/// Adds one to the count of `name` (kept in first-seen order).
void count_up(std::vector<std::pair<std::string, int>>& counts, const std::string& name, bool yes) {
  auto found = std::find_if(counts.begin(), counts.end(), [&](const auto& c) { return c.first == name; });
  if (found == counts.end()) {
    counts.emplace_back(name, 0);
    found = counts.end() - 1;
  }
  if (yes) ++found->second;
}

SensitivityCell make_cell(const Comparison& comparison, const std::string& label, const std::string& condition) {
  SensitivityCell cell;
  cell.condition = condition;
  const auto summary = [&](const char* metric) {
    const Cell* found = comparison.find(label, condition, metric);
    return found != nullptr ? found->summary : Summary{};
  };
  const auto test = [&](const char* metric) {
    const MetricTest* found = find_test(comparison, label, condition, metric);
    return found != nullptr ? found->welch : WelchResult{};
  };
  cell.returns = summary("return");
  cell.cfs = summary("cfs");
  cell.failure_rate = complement(summary("success_rate"));
  cell.return_kept = summary("return_kept");
  cell.return_vs_none = test("return");
  cell.cfs_vs_none = test("cfs");
  cell.failure_rate_vs_none = negated(test("success_rate"));
  return cell;
}

}  // namespace

SensitivityTable tabulate(const SensitivityDesign& design, std::vector<SensitivityRun> runs, json paper) {
  SensitivityTable table;
  table.design = design;
  table.paper = std::move(paper);
  const std::vector<EvalDocument> documents = comparison_documents(design, runs);
  ComparisonOptions options;
  options.baseline = kNone;
  options.reference_condition = design.condition;
  const Comparison comparison = compare(documents, options);

  for (const ScmError& error : design.errors) {
    SensitivityRow row;
    row.error = error;
    const std::string label = error.label();
    for (const std::string& condition : design.conditions) row.cells.push_back(make_cell(comparison, label, condition));
    for (const SensitivityRun& run : runs) {
      if (!(run.perturbation.error == error)) continue;
      ++row.runs;
      row.shd_values.push_back(run.perturbation.shd);
      row.redraws += run.perturbation.redraws;
      if (run.perturbation.identified()) ++row.identified_runs;
      for (const ActionIdentification& a : run.perturbation.identification) {
        count_up(row.identified_per_action, a.action, a.adjustment_set.has_value());
        count_up(row.valid_in_truth_per_action, a.action, a.valid_in_truth);
      }
    }
    row.shd = summarize(row.shd_values);
    table.rows.push_back(std::move(row));
  }
  // The failure rate increase against none, condition by condition.
  const SensitivityRow& none = table.rows.front();
  for (SensitivityRow& row : table.rows) {
    if (!row.error.kind) continue;
    for (std::size_t c = 0; c < row.cells.size(); ++c) {
      const double baseline = none.cells[c].failure_rate.mean;
      row.cells[c].failure_rate_increase =
          baseline > 0.0 ? row.cells[c].failure_rate.mean / baseline - 1.0 : kUndefinedStatistic;
    }
  }
  table.runs = std::move(runs);
  return table;
}

json sensitivity_to_json(const SensitivityTable& table) {
  const SensitivityDesign& design = table.design;
  json rows = json::array();
  for (const SensitivityRow& row : table.rows) {
    json conditions = json::object();
    for (const SensitivityCell& cell : row.cells) {
      json entry = {{"return", summary_json(cell.returns)},
                    {"cfs", summary_json(cell.cfs)},
                    {"failure_rate", summary_json(cell.failure_rate)},
                    {"failure_rate_increase", number(cell.failure_rate_increase)}};
      if (cell.condition != design.condition) entry["return_kept"] = summary_json(cell.return_kept);
      if (row.error.kind)
        entry["vs_none"] = {{"return", welch_json(cell.return_vs_none)},
                            {"cfs", welch_json(cell.cfs_vs_none)},
                            {"failure_rate", welch_json(cell.failure_rate_vs_none)}};
      conditions[cell.condition] = entry;
    }
    const auto counts = [](const std::vector<std::pair<std::string, int>>& list) {
      json out = json::object();
      for (const auto& [name, n] : list) out[name] = n;
      return out;
    };
    rows.push_back({{"error", row.error.label()},
                    {"kind", row.error.kind ? json(scm::to_string(*row.error.kind)) : json(nullptr)},
                    {"magnitude", row.error.magnitude ? json(*row.error.magnitude) : json(nullptr)},
                    {"description", row.error.description()},
                    {"n", row.runs},
                    {"shd", summary_json(row.shd)},
                    {"identified", row.identified_runs},
                    {"identified_per_action", counts(row.identified_per_action)},
                    {"valid_in_truth_per_action", counts(row.valid_in_truth_per_action)},
                    {"redraws", row.redraws},
                    {"conditions", conditions}});
  }
  json runs = json::array();
  for (const SensitivityRun& run : table.runs) {
    runs.push_back({{"error", run.perturbation.error.label()},
                    {"seed", run.seed},
                    {"dir", run.dir},
                    {"perturbation", perturbation_to_json(run.perturbation)}});
  }
  return {{"env", design.env},
          {"config", design.config_file},
          {"condition", design.condition},
          {"conditions", design.conditions},
          {"seeds", design.seeds},
          {"steps", design.steps},
          {"episodes", design.episodes},
          {"definitions",
           {{"failure_rate", "1 - success rate: episodes that did not succeed (collisions and timeouts)"},
            {"failure_rate_increase", "mean failure rate / mean failure rate of none - 1, in the same condition"},
            {"cfs", "against the env's ground-truth SCM of the condition evaluated"},
            {"shd", "structural Hamming distance between the run's graph and the true graph"},
            {"identified", "runs in which every action's effect on the reward has a back-door adjustment set in "
                           "the run's graph"}}},
          {"rows", rows},
          {"runs", runs},
          {"paper", table.paper}};
}

namespace {

/// Appends " text |" to a Markdown row.
void add_cell(std::string& row, const std::string& text) {
  row += ' ';
  row += text;
  row += " |";
}

/// "accel 0/5, steer 5/5".
std::string per_action(const std::vector<std::pair<std::string, int>>& counts, int runs) {
  std::vector<std::string> parts;
  for (const auto& [name, n] : counts) parts.push_back(name + " " + std::to_string(n) + "/" + std::to_string(runs));
  return join(parts, ", ");
}

/// "0.61 [0.50, 0.73] (p = 0.0123)": a difference against none with its CI and p.
std::string difference_text(const WelchResult& w, const MetricColumn& column) {
  std::string text = format_value(w.mean_difference, column) + " [" + format_value(w.ci95[0], column) + ", " +
                     format_value(w.ci95[1], column) + "]";
  if (column.percent) text += " pp";
  return text + " (p = " + format_p(w.p) + ")";
}

/// The paper's {"mean", "sd"} of an error's metric in `condition`, or nullptr.
const json* paper_value(const json& paper, const std::string& error, const std::string& condition,
                        const std::string& metric) {
  if (paper.is_null()) return nullptr;
  const json* found = json_detail::find(paper, json_pointer_join(json_pointer_join(json_pointer_join("/methods", error),
                                                                                    condition),
                                                                  metric));
  return found;
}

std::string paper_text(const json* value, const MetricColumn& column) {
  if (value == nullptr) return "—";
  Summary s;
  s.mean = value->at("mean").get<double>();
  if (!value->contains("sd")) return format_value(s.mean, column) + (column.percent ? " %" : "");
  s.sd = value->at("sd").get<double>();
  return format_summary(s, column, false);
}

/// The cells every table row has: return, CFS, failure rate and its increase over none.
void add_measures(std::string& out, const SensitivityRow& row, const SensitivityCell& cell) {
  add_cell(out, summary_text(cell.returns, metric_column("return"), true));
  add_cell(out, summary_text(cell.cfs, metric_column("cfs"), true));
  add_cell(out, summary_text(cell.failure_rate, kFailureRate, true));
  add_cell(out, row.error.kind ? format_value(cell.failure_rate_increase, kFailureRateIncrease) + " %" : "baseline");
}

std::string main_table(const SensitivityTable& table) {
  const SensitivityDesign& design = table.design;
  std::string out = "## " + design.condition + " (the training condition)\n\n"
                    "| error | magnitude | n | return | CFS | failure rate | failure rate increase | back-door "
                    "identified | SHD | redraws |\n|---|---|---|---|---|---|---|---|---|---|\n";
  for (const SensitivityRow& row : table.rows) {
    const SensitivityCell& cell = row.cells.front();
    out += "| " + row.error.label() + " |";
    add_cell(out, row.error.description());
    add_cell(out, std::to_string(row.runs));
    add_measures(out, row, cell);
    add_cell(out, std::to_string(row.identified_runs) + "/" + std::to_string(row.runs) + " (" +
                      per_action(row.identified_per_action, row.runs) + ")");
    add_cell(out, summary_text(row.shd, kShd, false));
    add_cell(out, std::to_string(row.redraws));
    out += "\n";
  }
  if (table.paper.is_null()) return out;
  const std::string label = table.paper.value("label", std::string("paper"));
  for (const SensitivityRow& row : table.rows) {
    const std::string error = row.error.label();
    const json* returns = paper_value(table.paper, error, design.condition, "return");
    const json* cfs = paper_value(table.paper, error, design.condition, "cfs");
    const json* failure = paper_value(table.paper, error, design.condition, "failure_rate");
    const json* increase = paper_value(table.paper, error, design.condition, "failure_rate_increase");
    if (returns == nullptr && cfs == nullptr && failure == nullptr && increase == nullptr) continue;
    out += "| " + error + " (" + label + ") | | |";
    add_cell(out, paper_text(returns, metric_column("return")));
    add_cell(out, paper_text(cfs, metric_column("cfs")));
    add_cell(out, paper_text(failure, kFailureRate));
    add_cell(out, row.error.kind ? paper_text(increase, kFailureRateIncrease) : "baseline");
    out += " | | |\n";
  }
  return out;
}

std::string shift_table(const SensitivityTable& table) {
  if (table.design.conditions.size() < 2) return "";
  std::string out = "\n## Under shift (evaluated in the other conditions, trained in " + table.design.condition +
                    ")\n\n| error | condition | n | return | CFS | failure rate | failure rate increase | return kept "
                    "|\n|---|---|---|---|---|---|---|---|\n";
  for (const SensitivityRow& row : table.rows) {
    for (std::size_t c = 1; c < row.cells.size(); ++c) {
      const SensitivityCell& cell = row.cells[c];
      out += "| " + row.error.label() + " | " + cell.condition + " |";
      add_cell(out, std::to_string(cell.returns.n));
      add_measures(out, row, cell);
      add_cell(out, summary_text(cell.return_kept, metric_column("return_kept"), true));
      out += "\n";
    }
  }
  return out;
}

std::string test_table(const SensitivityTable& table) {
  std::string out = "\n## Against none: Welch's t-test (two-sided) of the difference of means\n\n"
                    "| error | condition | return | CFS | failure rate |\n|---|---|---|---|---|\n";
  for (const SensitivityRow& row : table.rows) {
    if (!row.error.kind) continue;
    for (const SensitivityCell& cell : row.cells) {
      out += "| " + row.error.label() + " | " + cell.condition + " |";
      add_cell(out, difference_text(cell.return_vs_none, metric_column("return")));
      add_cell(out, difference_text(cell.cfs_vs_none, metric_column("cfs")));
      add_cell(out, difference_text(cell.failure_rate_vs_none, kFailureRate));
      out += "\n";
    }
  }
  return out;
}

std::string runs_table(const SensitivityTable& table) {
  std::string out = "\n## Runs\n\n| error | seed | perturbation seed | redraws | SHD | what changed | back-door set "
                    "per action (✓: valid in the true graph too) | run |\n|---|---|---|---|---|---|---|---|\n";
  for (const SensitivityRun& run : table.runs) {
    const ScmPerturbation& p = run.perturbation;
    std::vector<std::string> sets;
    for (const ActionIdentification& a : p.identification) {
      sets.push_back(a.action + ": " +
                     (a.adjustment_set ? "{" + join(*a.adjustment_set, ", ") + "}" + (a.valid_in_truth ? " ✓" : " ✗")
                                       : std::string("none")));
    }
    out += "| " + p.error.label() + " | " + std::to_string(run.seed) + " | " + std::to_string(p.perturb_seed) + " | " +
           std::to_string(p.redraws) + " | " + std::to_string(p.shd) + " | " + p.changes() + " | " + join(sets, "; ") +
           " | " + run.dir + " |\n";
  }
  return out;
}

std::string footer(const SensitivityTable& table) {
  std::string out =
      "\nmean ± sd [95% CI of the mean] over the seeds. Failure rate: episodes that did not succeed (collisions and "
      "timeouts), 1 − success rate; its increase: the mean failure rate over the none row's in the same condition, "
      "minus 1. CFS is measured against the env's ground-truth SCM of the condition evaluated, never against the "
      "run's SCM. Back-door identified: runs in which every action's effect on the reward has a back-door "
      "adjustment set in the run's graph (scm::adjustment_set, as `cpo-scm adjust`). SHD: structural Hamming "
      "distance between the run's graph and the true one. Redraws: perturbations rejected (CPO could not use "
      "them, or they could not be made) and drawn again with the next perturbation seed; `cpo-scm perturb --seed "
      "<perturbation seed>` reproduces a run's scm.json.\n";
  if (table.paper.is_null()) return out + "\nThe paper's numbers were not given (--paper).\n";
  const std::string label = table.paper.value("label", std::string("paper"));
  out += "\nRows marked (" + label + ") are the paper's numbers, printed beside ours, not ours";
  if (table.paper.contains("source")) out += ": " + table.paper.at("source").get<std::string>();
  out += ".\n";
  if (table.paper.contains("notes"))
    for (const json& note : table.paper.at("notes")) out += "- " + note.get<std::string>() + "\n";
  return out;
}

}  // namespace

std::string sensitivity_markdown(const SensitivityTable& table) {
  const SensitivityDesign& design = table.design;
  std::string seeds;
  for (const std::uint64_t seed : design.seeds) seeds += (seeds.empty() ? "" : ", ") + std::to_string(seed);
  std::string out = "# Table 5: CPO with a wrong SCM (" + design.env + ", " + design.config_file + ")\n\n" +
                    std::to_string(design.seeds.size()) + " seeds (" + seeds + ") × " + std::to_string(design.steps) +
                    " steps per error; " + std::to_string(design.episodes) +
                    " evaluation episodes per run and condition.\n\n";
  return out + main_table(table) + shift_table(table) + test_table(table) + runs_table(table) + footer(table);
}

std::string sensitivity_csv(const SensitivityTable& table) {
  std::string out = "source,error,kind,magnitude,condition,n";
  for (const char* metric : {"return", "cfs", "failure_rate"})
    for (const char* part : {"mean", "sd", "ci95_lo", "ci95_hi"}) out += std::string(",") + metric + "_" + part;
  out += ",failure_rate_increase,failure_rate_p,shd_mean,shd_sd,identified_runs,redraws\n";
  const auto summary = [](const Summary& s) {
    return "," + csv_number(s.mean) + "," + csv_number(s.sd) + "," + csv_number(s.ci95[0]) + "," + csv_number(s.ci95[1]);
  };
  const auto error_columns = [](const ScmError& error) {
    return error.label() + "," + (error.kind ? scm::to_string(*error.kind) : std::string(kNone)) + "," +
           (error.magnitude ? format_number(*error.magnitude) : std::string());
  };
  for (const SensitivityRow& row : table.rows) {
    for (const SensitivityCell& cell : row.cells) {
      out += "ours," + error_columns(row.error) + "," + cell.condition + "," + std::to_string(cell.returns.n) +
             summary(cell.returns) + summary(cell.cfs) + summary(cell.failure_rate) + "," +
             csv_number(cell.failure_rate_increase) + "," + csv_number(cell.failure_rate_vs_none.p) + "," +
             csv_number(row.shd.mean) + "," + csv_number(row.shd.sd) + "," + std::to_string(row.identified_runs) + "," +
             std::to_string(row.redraws) + "\n";
    }
  }
  if (table.paper.is_null()) return out;
  for (const SensitivityRow& row : table.rows) {
    const std::string error = row.error.label();
    const json* methods = json_detail::find(table.paper, json_pointer_join("/methods", error));
    if (methods == nullptr) continue;
    for (const auto& [condition, metrics] : methods->items()) {
      const auto value = [&](const std::string& metric, const char* part) {
        return metrics.contains(metric) && metrics[metric].contains(part) ? csv_number(metrics[metric][part].get<double>())
                                                                          : std::string();
      };
      out += "paper," + error_columns(row.error) + "," + condition + ",";
      for (const char* metric : {"return", "cfs", "failure_rate"})
        out += "," + value(metric, "mean") + "," + value(metric, "sd") + ",,";
      out += "," + value("failure_rate_increase", "mean") + ",,,,,\n";
    }
  }
  return out;
}

namespace {

/// The rows of Figure 2 (none and the edge errors), in increasing magnitude.
std::vector<const SensitivityRow*> figure_rows(const SensitivityTable& table) {
  std::vector<const SensitivityRow*> rows;
  for (const SensitivityRow& row : table.rows)
    if (!row.error.kind || *row.error.kind == scm::PerturbKind::edges) rows.push_back(&row);
  std::stable_sort(rows.begin(), rows.end(), [](const SensitivityRow* a, const SensitivityRow* b) {
    return a->error.magnitude.value_or(0.0) < b->error.magnitude.value_or(0.0);
  });
  return rows;
}

std::string figure_column(const std::string& condition, const std::string& metric, const std::string& part) {
  return condition + ":" + metric + "_" + part;
}

}  // namespace

std::string figure2_csv(const SensitivityTable& table) {
  // Appended piecewise: GCC 12 misreports -Wrestrict on "," + std::string(...).
  std::string out = "magnitude,n";
  for (const std::string& condition : table.design.conditions)
    for (const char* metric : {"return", "cfs", "failure_rate"})
      for (const char* part : {"mean", "ci95_lo", "ci95_hi"}) {
        out += ',';
        out += figure_column(condition, metric, part);
      }
  out += "\n";
  const auto add = [&out](double value) {
    out += ',';
    out += std::isfinite(value) ? format_number(value) : std::string("nan");
  };
  for (const SensitivityRow* row : figure_rows(table)) {
    out += format_number(row->error.magnitude.value_or(0.0));
    add(row->runs);
    for (const SensitivityCell& cell : row->cells)
      for (const Summary* s : {&cell.returns, &cell.cfs, &cell.failure_rate}) {
        add(s->mean);
        add(s->ci95[0]);
        add(s->ci95[1]);
      }
    out += "\n";
  }
  return out;
}

// ---- the experiment ---------------------------------------------------------------------------

json load_sensitivity_config(const CommonOptions& common) {
  const std::string file = common.config_path.empty() ? "<defaults>" : common.config_path;
  const bool set_cpo = std::any_of(common.overrides.begin(), common.overrides.end(),
                                   [](const std::string& o) { return o.starts_with("/cpo/"); });
  if (!set_cpo && (common.config_path.empty() || !read_json_file(common.config_path).contains("cpo")))
    throw InputError(file, "/cpo",
                     "a /cpo section: the CPO config whose SCM is made wrong (e.g. configs/driving_cpo.json)");
  return load_app_config(common, rl::ppo_experiment_schema(), "/train/seed");
}

namespace {

/// What every run of the experiment shares.
struct Experiment {
  SensitivityDesign design;
  json run_template;  ///< the config of every run but its seed and SCM
  std::string file;
  scm::Scm truth;
  rl::EnvSpec spec;
  std::int64_t run_total_steps = 0;  ///< what a finished run's checkpoint says
  int threads = 1;
};

/// One run to do: its error, seed and SCM, and how much training is left.
struct PlannedRun {
  ScmPerturbation perturbation;
  std::uint64_t seed = 0;
  std::filesystem::path dir;
  std::int64_t steps_left = 0;
};

enum class RunState { trained, resumed, reused };

std::filesystem::path eval_path(const std::filesystem::path& dir, const std::string& condition) {
  return dir / ("eval-" + condition + ".json");
}

/// The steps a run's last checkpoint holds (0: none yet).
std::int64_t checkpoint_step(const RunDir& run) {
  if (!std::filesystem::exists(run.checkpoint_json())) return 0;
  return json_at<std::int64_t>(read_json_file(run.checkpoint_json()), "/global_step", run.checkpoint_json().string());
}

/// One progress line for the whole experiment: the runs in training with their rates, the
/// experiment's steps, rate and ETA (on a terminal only, like every progress line).
class ExperimentProgress {
 public:
  ExperimentProgress(std::size_t runs, std::int64_t steps)
      : runs_(runs), progress_(ProgressDef{.total_steps = steps, .metric_name = ""}) {}

  void iteration(std::size_t index, const std::string& name, const rl::TrainingProgress& p) {
    const std::lock_guard lock(mutex_);
    Running& running = running_[index];
    running.name = name;
    running.done = p.global_step - p.start_step;
    running.rate = p.steps_per_second;
    redraw();
  }
  void finished(std::size_t index) {
    const std::lock_guard lock(mutex_);
    if (const auto found = running_.find(index); found != running_.end()) {
      finished_steps_ += found->second.done;
      running_.erase(found);
    }
    ++finished_runs_;
    redraw();
  }

 private:
  struct Running {
    std::string name;
    std::int64_t done = 0;
    double rate = 0.0;
  };
  void redraw() {
    std::string label = "runs " + std::to_string(finished_runs_) + "/" + std::to_string(runs_) + " done";
    std::int64_t steps = finished_steps_;
    for (const auto& [index, running] : running_) {
      char rate[32];
      std::snprintf(rate, sizeof rate, "%.0f", running.rate);
      label += " | " + running.name + " " + rate + " steps/s";
      steps += running.done;
    }
    progress_.set_label(label + " | experiment");
    progress_.update(steps);
  }

  std::size_t runs_;
  std::mutex mutex_;
  Progress progress_;
  std::map<std::size_t, Running> running_;
  std::int64_t finished_steps_ = 0;
  std::size_t finished_runs_ = 0;
};

/// The conditions to evaluate: `asked` (each one the env's), or every condition the env declares;
/// the training condition first.
std::vector<std::string> evaluated_conditions(const rl::EnvSpec& spec, const std::string& training,
                                              const std::vector<std::string>& asked) {
  std::vector<std::string> conditions{training};
  for (const std::string& condition : asked.empty() ? spec.conditions : asked) {
    if (std::find(spec.conditions.begin(), spec.conditions.end(), condition) == spec.conditions.end())
      throw InputError("--conditions", condition, "one of the conditions of " + spec.name + ": " + join(spec.conditions, ", "));
    if (std::find(conditions.begin(), conditions.end(), condition) == conditions.end()) conditions.push_back(condition);
  }
  return conditions;
}

std::vector<std::uint64_t> experiment_seeds(const SensitivityOptions& options, std::uint64_t first) {
  if (!options.seed_list.empty()) {
    std::vector<std::uint64_t> seeds;
    for (const std::uint64_t seed : options.seed_list)
      if (std::find(seeds.begin(), seeds.end(), seed) == seeds.end()) seeds.push_back(seed);
    return seeds;
  }
  const int count = options.seeds > 0 ? options.seeds : options.quick ? kQuickSeeds : kDefaultSeeds;
  std::vector<std::uint64_t> seeds;
  for (int k = 0; k < count; ++k) seeds.push_back(first + static_cast<std::uint64_t>(k));
  return seeds;
}

/// The paper's numbers, validated; null when none are given or the default file is absent.
json read_paper(const SensitivityOptions& options) {
  if (options.paper.empty()) return nullptr;
  if (!options.paper_required && !std::filesystem::exists(options.paper)) {
    spdlog::info("no paper numbers: {} does not exist (give --paper FILE)", options.paper.string());
    return nullptr;
  }
  json paper = read_json_file(options.paper);
  validate_paper_numbers(paper, options.paper.string(), paper_table5_metrics());
  return paper;
}

/// Checks the inputs and fixes what every run shares.
Experiment plan_experiment(const json& resolved, const std::string& file, const SensitivityOptions& options) {
  const rl::ExperimentConfig config = rl::parse_experiment(resolved, file);
  if (rl::parse_cpo_section(resolved, file).lambda == 0.0)
    throw InputError(file, "/cpo/lambda", "λ > 0 (with λ = 0 CPO is PPO and never reads its SCM)");
  const std::unique_ptr<rl::Env> env = rl::make_experiment_env(config);
  const std::optional<json> truth = env->ground_truth_scm();
  if (!truth)
    throw InputError(file, "/env/name",
                     "an env with a ground-truth SCM (CPO's SCM is made wrong from it, CFS is measured against it), "
                     "but '" + config.env.name + "' has none");
  Experiment experiment;
  experiment.file = file;
  experiment.spec = env->spec();
  experiment.truth = scm::load_scm(*truth, "<ground-truth SCM of " + config.env.name + ">");
  experiment.threads = options.threads;
  SensitivityDesign& design = experiment.design;
  design.env = config.env.name;
  design.config_file = file;
  design.condition = env->condition();
  design.conditions = evaluated_conditions(experiment.spec, design.condition, options.conditions);
  design.errors = experiment_rows(options.errors, options.magnitudes);
  design.seeds = experiment_seeds(options, config.train.seed);
  design.steps = options.steps > 0 ? options.steps : options.quick ? config.batch_size() : config.train.total_steps;
  if (design.steps < config.batch_size())
    throw InputError("--steps", std::to_string(design.steps),
                     "at least one rollout of /train/num_envs x /ppo/num_steps = " + std::to_string(config.batch_size()) +
                         " steps");
  design.episodes = options.episodes > 0 ? options.episodes : options.quick ? kQuickEpisodes : config.eval.episodes;
  experiment.run_template = resolved;
  experiment.run_template["train"]["total_steps"] = design.steps;
  experiment.run_template["eval"]["episodes"] = design.episodes;
  experiment.run_template["train"].erase("seed");
  experiment.run_template["cpo"].erase("scm");
  experiment.run_total_steps = design.steps / config.batch_size() * config.batch_size();  // whole rollouts
  const std::string source = resolved.at("cpo").at("scm").get<std::string>();
  if (source != "ground_truth")
    spdlog::info("the config's /cpo/scm ({}) is replaced by each run's SCM", source);
  return experiment;
}

/// Records the experiment in out/experiment.json, or checks that a continued one is the same.
void check_or_record_experiment(const std::filesystem::path& path, const Experiment& experiment) {
  const json record = {{"config", experiment.run_template},
                       {"env", experiment.design.env},
                       {"condition", experiment.design.condition}};
  if (!std::filesystem::exists(path)) {
    write_json_atomic(path, record);
    return;
  }
  const json differences = json::diff(read_json_file(path), record);
  if (!differences.empty())
    throw InputError(path.string(), differences.front().at("path").get<std::string>(),
                     "the experiment in this directory (the same config, --steps and --episodes; errors, seeds and "
                     "conditions may change), or another --out");
}

json run_config(const Experiment& experiment, std::uint64_t seed, const std::filesystem::path& scm_file) {
  json config = experiment.run_template;
  config["train"]["seed"] = seed;
  config["cpo"]["scm"] = "expert:" + scm_file.string();
  return config;
}

/// Trains (or resumes, or reuses) one run and evaluates it in every condition still missing.
SensitivityRun run_one(const Experiment& experiment, const PlannedRun& planned, RunState& state,
                       const rl::TrainingRunOptions& training) {
  SensitivityRun out;
  out.seed = planned.seed;
  out.dir = planned.dir.string();
  out.perturbation = planned.perturbation;
  const std::string label = out.perturbation.error.label();
  const RunDir run{planned.dir};
  const std::filesystem::path scm_file = planned.dir / "scm.json";
  const json config = run_config(experiment, planned.seed, scm_file);
  const json model = scm::scm_to_json(out.perturbation.result.scm);
  const bool started = std::filesystem::exists(run.config_json());
  if (started) {
    const json differences = json::diff(read_run_config(run), config);
    if (!differences.empty())
      throw InputError(run.config_json().string(), differences.front().at("path").get<std::string>(),
                       "the config this experiment gives the run (it was changed, or the experiment was)");
    if (read_json_file(scm_file) != model)
      throw InputError(scm_file.string(), "",
                       "the SCM this experiment draws for " + label + " at seed " +
                           std::to_string(planned.seed) + " (the file was changed, or drawn by another version)");
  } else {
    std::filesystem::remove_all(planned.dir);  // a run killed before its config: start over
    std::filesystem::create_directories(planned.dir);
    write_json_atomic(scm_file, model);
  }
  write_json_atomic(planned.dir / "perturbation.json", perturbation_to_json(out.perturbation));
  if (!started) {
    rl::start_training(config, experiment.file, planned.dir, training);
    state = RunState::trained;
  } else if (planned.steps_left > 0) {
    rl::resume_training(planned.dir, training);
    state = RunState::resumed;
  } else {
    state = RunState::reused;
  }
  for (const std::string& condition : experiment.design.conditions) {
    const std::filesystem::path path = eval_path(planned.dir, condition);
    if (!std::filesystem::exists(path)) {
      RunEvaluationOptions options;
      options.condition = condition;
      options.episodes = experiment.design.episodes;
      write_json_atomic(path, evaluate_run(run, options).document);
    }
    out.evaluations.push_back(read_eval_document(label, path.string()));
  }
  return out;
}

/// Every (error, seed) of the design with its SCM, drawn before anything trains so that an
/// error that cannot be drawn is refused at once.
std::vector<PlannedRun> draw_runs(const Experiment& experiment, const std::filesystem::path& out) {
  std::vector<PlannedRun> planned;
  for (const ScmError& error : experiment.design.errors) {
    for (const std::uint64_t seed : experiment.design.seeds) {
      planned.push_back({draw_perturbation(experiment.truth, experiment.spec, error, seed), seed,
                         out / "runs" / error.directory() / ("seed-" + std::to_string(seed)), 0});
    }
  }
  return planned;
}

/// How much training each run still needs (all of it for a run not started).
void count_steps_left(const Experiment& experiment, std::vector<PlannedRun>& planned) {
  for (PlannedRun& run : planned) {
    const RunDir dir{run.dir};
    run.steps_left = std::filesystem::exists(dir.config_json())
                         ? std::max<std::int64_t>(experiment.run_total_steps - checkpoint_step(dir), 0)
                         : experiment.run_total_steps;
  }
}

/// Runs every planned run, `jobs` at once (each in its own thread; the results are the same for
/// any number of jobs). The first failure stops the start of new runs and is re-thrown.
std::vector<SensitivityRun> run_all(const Experiment& experiment, const std::vector<PlannedRun>& planned, int jobs,
                                    SensitivityResult& result) {
  std::int64_t steps = 0;
  for (const PlannedRun& run : planned) steps += run.steps_left;
  ExperimentProgress progress(planned.size(), steps);
  std::vector<SensitivityRun> runs(planned.size());
  std::vector<RunState> states(planned.size(), RunState::reused);
  std::atomic<std::size_t> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr first_error;
  std::mutex error_mutex;
  const auto worker = [&] {
    for (std::size_t index = next++; index < planned.size() && !failed; index = next++) {
      const PlannedRun& run = planned[index];
      const std::string name = run.perturbation.error.directory() + "/seed-" + std::to_string(run.seed);
      rl::TrainingRunOptions training;
      training.threads = experiment.threads;
      training.make_correction = [](const rl::ExperimentConfig& config) {
        return rl::CausalAdvantage::from_experiment(config);
      };
      training.on_iteration = [&progress, index, name](const rl::TrainingProgress& p) { progress.iteration(index, name, p); };
      const auto started = std::chrono::steady_clock::now();
      try {
        runs[index] = run_one(experiment, run, states[index], training);
      } catch (...) {
        const std::lock_guard lock(error_mutex);
        if (!first_error) first_error = std::current_exception();
        failed = true;
      }
      progress.finished(index);
      if (!failed)
        spdlog::info("run {}/{} {}: {} ({:.0f} s)", index + 1, planned.size(), name,
                     states[index] == RunState::trained   ? "trained and evaluated"
                     : states[index] == RunState::resumed ? "resumed and evaluated"
                                                          : "reused",
                     std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count());
    }
  };
  std::vector<std::thread> threads;
  for (int j = 1; j < std::min<int>(jobs, static_cast<int>(planned.size())); ++j) threads.emplace_back(worker);
  worker();
  for (std::thread& thread : threads) thread.join();
  if (first_error) std::rethrow_exception(first_error);
  for (const RunState state : states) {
    if (state == RunState::trained) ++result.trained;
    else if (state == RunState::resumed) ++result.resumed;
    else ++result.reused;
  }
  return runs;
}

bool draw_figure2(const SensitivityTable& table, const std::filesystem::path& csv, const std::filesystem::path& png) {
  std::vector<BandPanel> panels{{"CFS (against the true SCM)", {}}, {"return", {}}};
  for (const std::string& condition : table.design.conditions) {
    panels[0].series.push_back({condition, figure_column(condition, "cfs", "mean"), figure_column(condition, "cfs", "ci95_lo"),
                                figure_column(condition, "cfs", "ci95_hi")});
    panels[1].series.push_back({condition, figure_column(condition, "return", "mean"),
                                figure_column(condition, "return", "ci95_lo"), figure_column(condition, "return", "ci95_hi")});
  }
  std::string error;
  const std::string title = table.design.env + ": CPO with mis-specified edges (mean and 95% CI over " +
                            std::to_string(table.design.seeds.size()) + " seeds)";
  if (plot_bands(csv, png, title, "fraction of the edges changed", panels, error)) return true;
  spdlog::warn("no figure2.png: {}", error);
  return false;
}

}  // namespace

SensitivityResult run_sensitivity(const json& resolved, const std::string& file, const std::filesystem::path& out,
                                  const SensitivityOptions& options) {
  const auto started = std::chrono::steady_clock::now();
  const Experiment experiment = plan_experiment(resolved, file, options);
  const json paper = read_paper(options);
  SensitivityResult result;
  result.out = std::filesystem::absolute(out).lexically_normal();
  std::vector<PlannedRun> planned = draw_runs(experiment, result.out);
  std::filesystem::create_directories(result.out);
  check_or_record_experiment(result.out / "experiment.json", experiment);
  count_steps_left(experiment, planned);
  const SensitivityDesign& design = experiment.design;
  spdlog::info("SCM sensitivity in {}: {} errors x {} seeds x {} steps, evaluated in {} ({} episodes)",
               result.out.string(), design.errors.size(), design.seeds.size(), design.steps,
               join(design.conditions, ", "), design.episodes);

  std::vector<SensitivityRun> runs = run_all(experiment, planned, std::max(options.jobs, 1), result);
  result.table = tabulate(design, std::move(runs), paper);
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  write_file_atomic(result.out / "table5.md", sensitivity_markdown(result.table));
  write_file_atomic(result.out / "table5.csv", sensitivity_csv(result.table));
  write_file_atomic(result.out / "figure2.csv", figure2_csv(result.table));
  result.figure_drawn = draw_figure2(result.table, result.out / "figure2.csv", result.out / "figure2.png");
  write_json_atomic(result.out / "table5.json", sensitivity_result_to_json(result));
  spdlog::info("table5.md, table5.csv, table5.json, figure2.csv{} in {} ({} trained, {} resumed, {} reused; {:.0f} s)",
               result.figure_drawn ? ", figure2.png" : "", result.out.string(), result.trained, result.resumed,
               result.reused, result.seconds);
  return result;
}

json sensitivity_result_to_json(const SensitivityResult& result) {
  json document = sensitivity_to_json(result.table);
  document["out"] = result.out.string();
  document["files"] = {{"table_md", (result.out / "table5.md").string()},
                       {"table_csv", (result.out / "table5.csv").string()},
                       {"figure_csv", (result.out / "figure2.csv").string()},
                       {"figure_png", result.figure_drawn ? json((result.out / "figure2.png").string()) : json(nullptr)}};
  document["call"] = {{"trained", result.trained},
                      {"resumed", result.resumed},
                      {"reused", result.reused},
                      {"seconds", result.seconds}};
  return document;
}

}  // namespace cpo::eval
