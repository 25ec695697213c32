#include "scm/queries.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <set>

#include "core/error.hpp"
#include "scm/estimate.hpp"
#include "scm/graph.hpp"
#include "scm/learn.hpp"
#include "scm/perturb.hpp"
#include "scm/scm.hpp"
#include "scm/simulate.hpp"
#include "scm/table.hpp"

namespace cpo::scm {
namespace {

const std::string kCommandLine = "<command line>";

double parse_number(const std::string& text, const std::string& option) {
  double value = 0.0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || error != std::errc() || end != text.data() + text.size() || !std::isfinite(value))
    throw InputError(kCommandLine, option, "a finite number, not \"" + text + "\"");
  return value;
}

/// "a,b,c" -> {a, b, c}; "" -> {}.
std::vector<std::string> split_commas(const std::string& text) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (!text.empty() && start <= text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    parts.push_back(text.substr(start, comma - start));
    start = comma + 1;
  }
  return parts;
}

/// "X=1,Y=2.5" (and repeated options) -> [(X, 1), (Y, 2.5)], names checked against the model.
std::vector<std::pair<std::string, double>> parse_assignments(const std::vector<std::string>& items, const Scm& scm,
                                                              const std::string& option) {
  std::vector<std::pair<std::string, double>> out;
  for (const std::string& item : items) {
    for (const std::string& pair : split_commas(item)) {
      const std::size_t equals = pair.find('=');
      if (equals == std::string::npos || equals == 0)
        throw InputError(kCommandLine, option, "NAME=VALUE pairs separated by commas, not \"" + pair + "\"");
      const std::string name = pair.substr(0, equals);
      require_variable(scm, name, kCommandLine, option);
      for (const auto& [seen, value] : out)
        if (seen == name) throw InputError(kCommandLine, option, "each variable once (\"" + name + "\" repeats)");
      out.emplace_back(name, parse_number(pair.substr(equals + 1), option));
    }
  }
  return out;
}

/// "A,B" -> {A, B}, each a variable of the model.
std::set<std::string> parse_names(const std::string& text, const Scm& scm, const std::string& option) {
  std::set<std::string> names;
  for (const std::string& name : split_commas(text)) {
    require_variable(scm, name, kCommandLine, option);
    names.insert(name);
  }
  return names;
}

json edges_json(const std::vector<Edge>& edges) {
  json out = json::array();
  for (const auto& [from, to] : edges) out.push_back({from, to});
  return out;
}

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& name : names) out += (out.empty() ? "" : ", ") + name;
  return out;
}

/// do from data: the back-door adjusted estimate of the one hard intervention.
QueryResult do_from_data(const DoQuery& query, const Scm& scm, const std::vector<std::pair<std::string, double>>& sets,
                         json result) {
  const auto& [treatment, value] = sets[0];
  const Table data = align_to_scm(read_csv(query.data), scm, query.data, {});
  const AdjustedEstimate estimate = backdoor_estimate(scm, data, treatment, value, query.outcome, query.scm, query.data);
  result["estimate"] = estimate.estimate;
  result["naive"] = estimate.naive;
  result["adjustment_set"] = json(estimate.adjustment_set);
  result["method"] = estimate.method;
  const std::string text = "E[" + query.outcome + " | do(" + treatment + " = " + format_number(value) +
                           ")] = " + format_number(estimate.estimate) + " (" + estimate.method + " on {" +
                           join(estimate.adjustment_set) + "})\nnaive E[" + query.outcome + " | " + treatment + " = " +
                           format_number(value) + "] = " + format_number(estimate.naive) + "\n";
  return {std::move(result), text};
}

/// do by simulation: the mean outcome of `samples` draws of the intervened model.
QueryResult do_by_simulation(const DoQuery& query, const Scm& scm,
                             const std::vector<std::pair<std::string, double>>& sets,
                             const std::vector<std::pair<std::string, double>>& shifts, json result) {
  std::vector<Intervention> interventions;
  for (const auto& [name, value] : sets) interventions.push_back(set_value(name, value));
  for (const auto& [name, value] : shifts) interventions.push_back(shift_value(name, value));
  for (const Intervention& intervention : interventions)
    for (const auto& [name, value] : shifts)
      if (intervention.kind == InterventionKind::hard && intervention.variable == name)
        throw InputError(kCommandLine, "--shift", "a variable that --set does not also fix (\"" + name + "\")");
  Rng rng(query.seed);
  const Table draws = simulate(scm, query.samples, interventions, rng);
  const Eigen::VectorXd y = draws.values.col(draws.column(query.outcome));
  const double mean = y.mean();
  const double stderr_mean =
      std::sqrt((y.array() - mean).square().sum() / static_cast<double>(std::max<Eigen::Index>(1, y.size() - 1)) /
                static_cast<double>(y.size()));
  result["estimate"] = mean;
  result["standard_error"] = stderr_mean;
  result["samples"] = query.samples;
  result["method"] = "simulation";
  std::string intervened;
  for (const auto& [name, value] : sets) intervened += (intervened.empty() ? "" : ", ") + name + " = " + format_number(value);
  for (const auto& [name, value] : shifts)
    intervened += (intervened.empty() ? "" : ", ") + name + " += " + format_number(value);
  const std::string text = "E[" + query.outcome + " | do(" + intervened + ")] = " + format_number(mean) + " ± " +
                           format_number(stderr_mean) + " (simulation, " + std::to_string(query.samples) +
                           " samples)\n";
  return {std::move(result), text};
}

}  // namespace

QueryResult validate_query(const ValidateQuery& query) {
  const Scm scm = load_scm_file(query.scm);
  for (const std::string& role : split_commas(query.require)) {
    bool known = false;
    for (VariableRole candidate :
         {VariableRole::observed, VariableRole::latent, VariableRole::action, VariableRole::reward, VariableRole::cost})
      if (role == to_string(candidate)) {
        require_role(scm, candidate, query.scm);
        known = true;
      }
    if (!known) throw InputError(kCommandLine, "--require", "roles among observed, latent, action, reward, cost");
  }
  bool simulable = true;
  try {
    require_mechanisms(scm, query.scm);
  } catch (const InputError&) {
    simulable = false;
  }
  json result = {{"valid", true}, {"name", scm.name}, {"variables", scm.variables.size()},
                 {"edges", scm.edges.size()}, {"mechanisms", scm.mechanisms.size()}, {"simulable", simulable}};
  return {std::move(result),
          query.scm + ": valid SCM \"" + scm.name + "\" with " + std::to_string(scm.variables.size()) + " variables, " +
              std::to_string(scm.edges.size()) + " edges, " + std::to_string(scm.mechanisms.size()) + " mechanisms" +
              (simulable ? "" : " (graph only: not every variable has a mechanism)") + "\n"};
}

QueryResult sample_query(const SampleQuery& query) {
  const Scm scm = load_scm_file(query.scm);
  require_mechanisms(scm, query.scm);
  Rng rng(query.seed);
  const Table table = sample(scm, query.rows, rng);
  write_csv(table, query.out);
  json means = json::object();
  for (std::size_t c = 0; c < table.columns.size(); ++c)
    means[table.columns[c]] = table.values.col(static_cast<Eigen::Index>(c)).mean();
  return {{{"rows", query.rows}, {"out", query.out}, {"seed", query.seed}, {"means", means}},
          "wrote " + std::to_string(query.rows) + " rows to " + query.out + "\n"};
}

QueryResult do_query(const DoQuery& query) {
  const Scm scm = load_scm_file(query.scm);
  require_variable(scm, query.outcome, kCommandLine, "--outcome");
  const auto sets = parse_assignments(query.set, scm, "--set");
  const auto shifts = parse_assignments(query.shift, scm, "--shift");
  if (sets.empty() && shifts.empty()) throw InputError(kCommandLine, "--set", "at least one intervention X=x");
  json set_json = json::object();
  for (const auto& [name, value] : sets) set_json[name] = value;
  json result = {{"outcome", query.outcome}, {"set", set_json}};
  if (query.data.empty()) return do_by_simulation(query, scm, sets, shifts, std::move(result));
  if (sets.size() != 1 || !shifts.empty())
    throw InputError(kCommandLine, "--set", "exactly one hard intervention T=t when estimating from --data");
  return do_from_data(query, scm, sets, std::move(result));
}

QueryResult counterfactual_query(const CounterfactualQuery& query) {
  const Scm scm = load_scm_file(query.scm);
  std::map<std::string, double> evidence;
  for (const auto& [name, value] : parse_assignments(query.evidence, scm, "--evidence")) evidence[name] = value;
  std::vector<Intervention> interventions;
  for (const auto& [name, value] : parse_assignments(query.set, scm, "--set")) interventions.push_back(set_value(name, value));
  Rng rng(query.seed);
  const CounterfactualResult result = counterfactual(scm, evidence, interventions, query.outcome, query.samples, rng);
  return {{{"outcome", query.outcome}, {"estimate", result.estimate}, {"sd", result.sd}, {"method", result.method}},
          "E[" + query.outcome + " in the counterfactual world | evidence] = " + format_number(result.estimate) +
              " (sd " + format_number(result.sd) + ", " + result.method + ")\n"};
}

QueryResult adjust_query(const AdjustQuery& query) {
  const Scm scm = load_scm_file(query.scm);
  require_variable(scm, query.treatment, kCommandLine, "--treatment");
  require_variable(scm, query.outcome, kCommandLine, "--outcome");
  if (query.treatment == query.outcome) throw InputError(kCommandLine, "--outcome", "a variable other than the treatment");
  const auto set = adjustment_set(scm, query.treatment, query.outcome);
  return {{{"treatment", query.treatment}, {"outcome", query.outcome}, {"identifiable", set.has_value()},
           {"adjustment_set", set ? json(*set) : json(nullptr)}},
          set ? "adjust for {" + join(*set) + "}\n"
              : "not identifiable by back-door adjustment: no set of non-latent variables blocks every back-door path\n"};
}

QueryResult dsep_query(const DsepQuery& query) {
  const Scm scm = load_scm_file(query.scm);
  const auto x = parse_names(query.x, scm, "--x");
  const auto y = parse_names(query.y, scm, "--y");
  const auto z = parse_names(query.given, scm, "--given");
  if (x.empty() || y.empty()) throw InputError(kCommandLine, x.empty() ? "--x" : "--y", "at least one variable");
  const bool separated = d_separated(scm, x, y, z);
  return {{{"d_separated", separated}}, separated ? "d-separated\n" : "d-connected\n"};
}

QueryResult fit_query(const FitQuery& query) {
  const Scm scm = load_scm_file(query.scm);
  const Table data = align_to_scm(read_csv(query.data), scm, query.data, {});
  const FitResult fitted = fit(scm, data, query.fit, query.data);
  save_scm_file(fitted.scm, query.out);
  json variables = json::array();
  std::string text = "wrote " + query.out + "\n";
  for (const FitSummary& summary : fitted.summary) {
    variables.push_back({{"variable", summary.variable}, {"type", summary.type},
                         {"residual_sd", summary.residual_sd}, {"r_squared", summary.r_squared}});
    text += "  " + summary.variable + ": " + summary.type + ", residual sd " + format_number(summary.residual_sd) +
            ", R² " + format_number(summary.r_squared) + "\n";
  }
  return {{{"out", query.out}, {"rows", data.values.rows()}, {"fitted", variables}}, text};
}

QueryResult learn_query(const LearnQuery& query) {
  const std::optional<LearnMethod> method = learn_method_from_name(query.method);
  if (!method) throw InputError(kCommandLine, "--method", "notears or notears-mlp, not \"" + query.method + "\"");
  const bool mlp = *method == LearnMethod::notears_mlp;
  LearnOptions options;
  options.method = *method;
  NotearsOptions& notears = mlp ? options.mlp.notears : options.notears;
  if (query.lambda1) notears.lambda1 = *query.lambda1;
  if (!(notears.lambda1 >= 0.0)) throw InputError(kCommandLine, "--lambda1", "a number >= 0");
  if (!(query.threshold >= 0.0)) throw InputError(kCommandLine, "--threshold", "a number >= 0");
  notears.threshold = query.threshold;
  notears.standardize = query.standardize;
  if (!mlp && !query.hidden.empty()) throw InputError(kCommandLine, "--hidden", "--method notears-mlp (the linear method has no hidden layers)");
  if (!mlp && query.lambda2) throw InputError(kCommandLine, "--lambda2", "--method notears-mlp (the linear method has no L2 term)");
  if (!query.hidden.empty()) {
    for (const int width : query.hidden)
      if (width < 1) throw InputError(kCommandLine, "--hidden", "hidden widths >= 1, e.g. --hidden 10 or --hidden 10,10");
    options.mlp.hidden = query.hidden;
  }
  if (query.lambda2) options.mlp.lambda2 = *query.lambda2;
  if (!(options.mlp.lambda2 >= 0.0)) throw InputError(kCommandLine, "--lambda2", "a number >= 0");
  options.mlp.seed = query.seed;
  const Table data = read_csv(query.data);
  std::optional<Scm> roles;
  if (!query.roles.empty()) roles = load_scm_file(query.roles);
  std::optional<Scm> truth;
  if (!query.truth.empty()) truth = load_scm_file(query.truth);
  options.forbid = query.forbid;
  options.require = query.require;
  options.fit.seed = query.seed;
  const LearnResult learned = learn_scm(data, roles, options, query.data);
  save_scm_file(learned.scm, query.out);
  json broken = json::array();
  for (const auto& [from, to] : learned.notears.broken)
    broken.push_back({data.columns[static_cast<std::size_t>(from)], data.columns[static_cast<std::size_t>(to)]});
  json result = {{"out", query.out},
                 {"method", query.method},
                 {"rows", data.values.rows()},
                 {"variables", data.columns.size()},
                 {"edges", edges_json(learned.scm.edges)},
                 {"lambda1", notears.lambda1},
                 {"threshold", query.threshold},
                 {"standardize", query.standardize},
                 {"h", learned.notears.h},
                 {"rho", learned.notears.rho},
                 {"outer_iterations", learned.notears.outer_iterations},
                 {"inner_iterations", learned.notears.inner_iterations},
                 {"broken_cycles", broken},
                 {"not_in_template", json(learned.not_in_template)},
                 {"template_only", json(learned.template_only)}};
  if (mlp) {
    result["hidden"] = options.mlp.hidden;
    result["lambda2"] = options.mlp.lambda2;
  }
  std::string text = "wrote " + query.out + ": " + std::to_string(learned.scm.edges.size()) + " edges over " +
                     std::to_string(data.columns.size()) + " variables (" + (mlp ? "NOTEARS-MLP" : "NOTEARS") +
                     ", lambda1 " + format_number(notears.lambda1) +
                     ", threshold " + format_number(query.threshold) + ", h " + format_number(learned.notears.h) + ")\n";
  if (truth) {
    const GraphAccuracy accuracy = graph_accuracy(truth->edges, learned.scm.edges);
    result["accuracy"] = {{"shd", accuracy.shd}, {"tpr", accuracy.tpr}, {"fdr", accuracy.fdr},
                          {"true_edges", accuracy.true_edges}, {"predicted_edges", accuracy.predicted_edges},
                          {"reversed", accuracy.reversed}, {"extra", accuracy.extra}, {"missing", accuracy.missing}};
    text += "against " + query.truth + ": SHD " + std::to_string(accuracy.shd) + " (" + std::to_string(accuracy.extra) +
            " extra, " + std::to_string(accuracy.missing) + " missing, " + std::to_string(accuracy.reversed) +
            " reversed), TPR " + format_number(accuracy.tpr) + ", FDR " + format_number(accuracy.fdr) + "\n";
  }
  if (!learned.not_in_template.empty())
    text += "  not in the role template (observed): " + join(learned.not_in_template) + "\n";
  if (!learned.template_only.empty()) text += "  template variables without a column (left out): " + join(learned.template_only) + "\n";
  for (const auto& [from, to] : learned.notears.broken)
    text += "  dropped " + data.columns[static_cast<std::size_t>(from)] + "->" + data.columns[static_cast<std::size_t>(to)] +
            " (weakest edge of a cycle left after thresholding)\n";
  return {std::move(result), text};
}

QueryResult perturb_query(const PerturbQuery& query) {
  const Scm scm = load_scm_file(query.scm);
  const PerturbKind kind = parse_perturb_kind(query.kind, kCommandLine, "--kind");
  const PerturbResult result = perturb(scm, kind, query.magnitude, query.seed, query.scm);
  save_scm_file(result.scm, query.out);
  return {{{"kind", to_string(kind)}, {"magnitude", query.magnitude}, {"seed", query.seed}, {"out", query.out},
           {"reversed", edges_json(result.reversed)}, {"removed", edges_json(result.removed)},
           {"added", edges_json(result.added)}, {"omitted", json(result.omitted)},
           {"thresholded", json(result.thresholded)}},
          "wrote " + query.out + ": " + std::to_string(result.reversed.size()) + " reversed, " +
              std::to_string(result.removed.size()) + " removed, " + std::to_string(result.added.size()) +
              " added edges; omitted {" + join(result.omitted) + "}; thresholded {" + join(result.thresholded) + "}\n"};
}

}  // namespace cpo::scm
