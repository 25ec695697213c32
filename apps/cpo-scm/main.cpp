/// cpo-scm: audit and use a structural causal model from the command line (DESIGN.md §3).
#include <CLI/CLI.hpp>
#include <charconv>
#include <cmath>
#include <iostream>
#include <map>
#include <set>

#include "core/app.hpp"
#include "core/error.hpp"
#include "core/json.hpp"
#include "rl/env.hpp"
#include "scm/estimate.hpp"
#include "scm/fit.hpp"
#include "scm/graph.hpp"
#include "scm/perturb.hpp"
#include "scm/simulate.hpp"

namespace {

using cpo::InputError;
using cpo::json;
using namespace cpo::scm;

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

json names_json(const std::vector<std::string>& names) { return json(names); }

json edges_json(const std::vector<Edge>& edges) {
  json out = json::array();
  for (const auto& [from, to] : edges) out.push_back({from, to});
  return out;
}

/// Prints `result` as JSON with --json, otherwise the human-readable `text`.
void report(bool as_json, const json& result, const std::string& text) {
  if (as_json) cpo::print_json(result);
  else std::cout << text << std::flush;
}

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& name : names) out += (out.empty() ? "" : ", ") + name;
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Validate, simulate, intervene on, identify, fit and perturb structural causal models"};
  app.require_subcommand(1);
  app.fallthrough();
  cpo::CommonOptions common;
  cpo::add_common_options(app, common);

  std::string scm_path;
  auto add_scm = [&](CLI::App* sub, const std::string& names = "--scm") {
    sub->add_option(names, scm_path, "SCM spec (JSON, DESIGN.md §3; docs/scm-format.md)")->required();
  };

  CLI::App* validate = app.add_subcommand("validate", "Check a spec and summarize it");
  add_scm(validate);
  std::string required_roles;
  validate->add_option("--require", required_roles,
                       "comma-separated roles the spec must contain, e.g. action,reward");

  CLI::App* sample_cmd = app.add_subcommand("sample", "Draw samples by ancestral sampling into a CSV table");
  add_scm(sample_cmd);
  long long rows = 1000;
  std::string out_path;
  sample_cmd->add_option("--n", rows, "number of rows to draw")->check(cpo::integer_at_least(1));
  sample_cmd->add_option("--out", out_path, "CSV file to write (columns in variable order)")->required();

  CLI::App* do_cmd = app.add_subcommand("do", "E[outcome | do(X = x)]: by simulation, or from data by back-door adjustment");
  add_scm(do_cmd);
  std::vector<std::string> set_items, shift_items;
  std::string data_path, outcome;
  long long do_samples = 100000;
  do_cmd->add_option("--set", set_items, "hard interventions X=x[,Y=y] (repeatable)");
  do_cmd->add_option("--shift", shift_items, "shift interventions X=δ: X := f(pa) + δ (simulation only)");
  do_cmd->add_option("--data", data_path, "estimate from this CSV table by back-door adjustment instead of simulating");
  do_cmd->add_option("--outcome", outcome, "outcome variable")->required();
  do_cmd->add_option("--samples", do_samples, "simulated rows (simulation only)")->check(cpo::integer_at_least(1));

  CLI::App* cf_cmd = app.add_subcommand("counterfactual", "E[outcome had X been x | evidence] by abduction-action-prediction");
  add_scm(cf_cmd);
  std::vector<std::string> evidence_items;
  int cf_samples = 10000;
  cf_cmd->add_option("--evidence", evidence_items, "observed values X=x[,Y=y] (repeatable)");
  cf_cmd->add_option("--set", set_items, "counterfactual interventions T=t[,..]")->required();
  cf_cmd->add_option("--outcome", outcome, "outcome variable")->required();
  cf_cmd->add_option("--samples", cf_samples, "noise draws for the variables the evidence leaves free")
      ->check(cpo::integer_at_least(1));

  CLI::App* adjust_cmd = app.add_subcommand("adjust", "A minimal back-door adjustment set for treatment -> outcome");
  add_scm(adjust_cmd);
  std::string treatment;
  adjust_cmd->add_option("--treatment", treatment, "treatment variable")->required();
  adjust_cmd->add_option("--outcome", outcome, "outcome variable")->required();

  CLI::App* dsep_cmd = app.add_subcommand("dsep", "Whether X and Y are d-separated given Z");
  add_scm(dsep_cmd);
  std::string x_names, y_names, given_names;
  dsep_cmd->add_option("--x", x_names, "variables X (comma-separated)")->required();
  dsep_cmd->add_option("--y", y_names, "variables Y (comma-separated)")->required();
  dsep_cmd->add_option("--given", given_names, "conditioning set Z (comma-separated, default empty)");

  CLI::App* fit_cmd = app.add_subcommand("fit", "Fit the mechanisms of a graph from a CSV table");
  add_scm(fit_cmd, "--scm,--graph");
  FitOptions fit_options;
  fit_cmd->add_option("--data", data_path, "CSV table, columns named after variables")->required();
  fit_cmd->add_option("--out", out_path, "fitted spec to write")->required();
  fit_cmd->add_option("--epochs", fit_options.mlp_epochs, "passes over the data per mlp mechanism")->check(cpo::integer_at_least(1));
  fit_cmd->add_option("--lr", fit_options.mlp_learning_rate, "Adam learning rate for mlp mechanisms")->check(cpo::number_above(0));

  CLI::App* perturb_cmd = app.add_subcommand("perturb", "Misspecify an SCM on purpose (for sensitivity studies)");
  add_scm(perturb_cmd);
  std::string kind_name;
  double magnitude = 0.0;
  perturb_cmd->add_option("--kind", kind_name, "edges | omit_confounder | functional_form")->required();
  perturb_cmd->add_option("--magnitude", magnitude, "fraction in [0, 1] of edges / confounders / linear mechanisms")->required();
  perturb_cmd->add_option("--out", out_path, "perturbed spec to write")->required();

  CLI::App* export_cmd = app.add_subcommand("export", "Print an environment's ground-truth SCM");
  std::string env_name, condition;
  export_cmd->add_option("--env", env_name, "registered environment name")->required();
  export_cmd->add_option("--condition", condition, "named condition (default: the env's first)");
  export_cmd->add_option("--out", out_path, "write the spec to this file instead of stdout");

  return cpo::run_app(argc, argv, app, [&] {
    const std::uint64_t seed = common.seed.value_or(0);
    cpo::Rng rng(seed);

    if (export_cmd->parsed()) {
      auto env = cpo::rl::make_env(env_name, json::object(), kCommandLine, "--env");
      if (!condition.empty()) env->set_condition(condition);
      env->reset(seed);  // a condition takes effect at reset; the SCM is that of an episode of it
      const std::optional<json> spec = env->ground_truth_scm();
      if (!spec) throw InputError(kCommandLine, "--env", "an environment with a ground-truth SCM (\"" + env_name + "\" has none)");
      const Scm scm = load_scm(*spec, env_name + " ground truth");
      if (out_path.empty()) {
        cpo::print_json(scm_to_json(scm));
        return;
      }
      save_scm_file(scm, out_path);
      report(common.json, {{"env", env_name}, {"condition", env->condition()}, {"out", out_path}},
             "wrote the ground-truth SCM of " + env_name + " (" + env->condition() + ") to " + out_path + "\n");
      return;
    }

    const Scm scm = load_scm_file(scm_path);

    if (validate->parsed()) {
      for (const std::string& role : split_commas(required_roles)) {
        bool known = false;
        for (VariableRole candidate : {VariableRole::observed, VariableRole::latent, VariableRole::action,
                                       VariableRole::reward, VariableRole::cost})
          if (role == to_string(candidate)) {
            require_role(scm, candidate, scm_path);
            known = true;
          }
        if (!known) throw InputError(kCommandLine, "--require", "roles among observed, latent, action, reward, cost");
      }
      bool simulable = true;
      try {
        require_mechanisms(scm, scm_path);
      } catch (const InputError&) {
        simulable = false;
      }
      json result = {{"valid", true}, {"name", scm.name}, {"variables", scm.variables.size()},
                     {"edges", scm.edges.size()}, {"mechanisms", scm.mechanisms.size()}, {"simulable", simulable}};
      report(common.json, result,
             scm_path + ": valid SCM \"" + scm.name + "\" with " + std::to_string(scm.variables.size()) + " variables, " +
                 std::to_string(scm.edges.size()) + " edges, " + std::to_string(scm.mechanisms.size()) + " mechanisms" +
                 (simulable ? "" : " (graph only: not every variable has a mechanism)") + "\n");
    } else if (sample_cmd->parsed()) {
      require_mechanisms(scm, scm_path);
      const Table table = sample(scm, rows, rng);
      write_csv(table, out_path);
      json means = json::object();
      for (std::size_t c = 0; c < table.columns.size(); ++c)
        means[table.columns[c]] = table.values.col(static_cast<Eigen::Index>(c)).mean();
      report(common.json, {{"rows", rows}, {"out", out_path}, {"seed", seed}, {"means", means}},
             "wrote " + std::to_string(rows) + " rows to " + out_path + "\n");
    } else if (do_cmd->parsed()) {
      require_variable(scm, outcome, kCommandLine, "--outcome");
      const auto sets = parse_assignments(set_items, scm, "--set");
      const auto shifts = parse_assignments(shift_items, scm, "--shift");
      if (sets.empty() && shifts.empty()) throw InputError(kCommandLine, "--set", "at least one intervention X=x");
      json set_json = json::object();
      for (const auto& [name, value] : sets) set_json[name] = value;
      json result = {{"outcome", outcome}, {"set", set_json}};
      std::string text;
      if (!data_path.empty()) {
        if (sets.size() != 1 || !shifts.empty())
          throw InputError(kCommandLine, "--set", "exactly one hard intervention T=t when estimating from --data");
        const Table data = align_to_scm(read_csv(data_path), scm, data_path, {});
        const AdjustedEstimate estimate =
            backdoor_estimate(scm, data, sets[0].first, sets[0].second, outcome, scm_path, data_path);
        result["estimate"] = estimate.estimate;
        result["naive"] = estimate.naive;
        result["adjustment_set"] = names_json(estimate.adjustment_set);
        result["method"] = estimate.method;
        text = "E[" + outcome + " | do(" + sets[0].first + " = " + cpo::format_number(sets[0].second) +
               ")] = " + cpo::format_number(estimate.estimate) + " (" + estimate.method + " on {" +
               join(estimate.adjustment_set) + "})\nnaive E[" + outcome + " | " + sets[0].first + " = " +
               cpo::format_number(sets[0].second) + "] = " + cpo::format_number(estimate.naive) + "\n";
      } else {
        std::vector<Intervention> interventions;
        for (const auto& [name, value] : sets) interventions.push_back(set_value(name, value));
        for (const auto& [name, value] : shifts) interventions.push_back(shift_value(name, value));
        for (const Intervention& intervention : interventions)
          for (const auto& [name, value] : shifts)
            if (intervention.kind == InterventionKind::hard && intervention.variable == name)
              throw InputError(kCommandLine, "--shift", "a variable that --set does not also fix (\"" + name + "\")");
        const Table draws = simulate(scm, do_samples, interventions, rng);
        const Eigen::VectorXd y = draws.values.col(draws.column(outcome));
        const double mean = y.mean();
        const double stderr_mean =
            std::sqrt((y.array() - mean).square().sum() / static_cast<double>(std::max<Eigen::Index>(1, y.size() - 1)) /
                      static_cast<double>(y.size()));
        result["estimate"] = mean;
        result["standard_error"] = stderr_mean;
        result["samples"] = do_samples;
        result["method"] = "simulation";
        std::string query;
        for (const auto& [name, value] : sets) query += (query.empty() ? "" : ", ") + name + " = " + cpo::format_number(value);
        for (const auto& [name, value] : shifts)
          query += (query.empty() ? "" : ", ") + name + " += " + cpo::format_number(value);
        text = "E[" + outcome + " | do(" + query + ")] = " + cpo::format_number(mean) + " ± " + cpo::format_number(stderr_mean) +
               " (simulation, " + std::to_string(do_samples) + " samples)\n";
      }
      report(common.json, result, text);
    } else if (cf_cmd->parsed()) {
      std::map<std::string, double> evidence;
      for (const auto& [name, value] : parse_assignments(evidence_items, scm, "--evidence")) evidence[name] = value;
      std::vector<Intervention> interventions;
      for (const auto& [name, value] : parse_assignments(set_items, scm, "--set")) interventions.push_back(set_value(name, value));
      const CounterfactualResult result = counterfactual(scm, evidence, interventions, outcome, cf_samples, rng);
      report(common.json, {{"outcome", outcome}, {"estimate", result.estimate}, {"sd", result.sd}, {"method", result.method}},
             "E[" + outcome + " in the counterfactual world | evidence] = " + cpo::format_number(result.estimate) +
                 " (sd " + cpo::format_number(result.sd) + ", " + result.method + ")\n");
    } else if (adjust_cmd->parsed()) {
      require_variable(scm, treatment, kCommandLine, "--treatment");
      require_variable(scm, outcome, kCommandLine, "--outcome");
      if (treatment == outcome) throw InputError(kCommandLine, "--outcome", "a variable other than the treatment");
      const auto set = adjustment_set(scm, treatment, outcome);
      report(common.json,
             {{"treatment", treatment}, {"outcome", outcome}, {"identifiable", set.has_value()},
              {"adjustment_set", set ? names_json(*set) : json(nullptr)}},
             set ? "adjust for {" + join(*set) + "}\n"
                 : "not identifiable by back-door adjustment: no set of non-latent variables blocks every back-door path\n");
    } else if (dsep_cmd->parsed()) {
      const auto x = parse_names(x_names, scm, "--x");
      const auto y = parse_names(y_names, scm, "--y");
      const auto z = parse_names(given_names, scm, "--given");
      if (x.empty() || y.empty()) throw InputError(kCommandLine, x.empty() ? "--x" : "--y", "at least one variable");
      const bool separated = d_separated(scm, x, y, z);
      report(common.json, {{"d_separated", separated}}, separated ? "d-separated\n" : "d-connected\n");
    } else if (fit_cmd->parsed()) {
      fit_options.seed = seed;
      const Table data = align_to_scm(read_csv(data_path), scm, data_path, {});
      const FitResult fitted = fit(scm, data, fit_options, data_path);
      save_scm_file(fitted.scm, out_path);
      json variables = json::array();
      std::string text = "wrote " + out_path + "\n";
      for (const FitSummary& summary : fitted.summary) {
        variables.push_back({{"variable", summary.variable}, {"type", summary.type},
                             {"residual_sd", summary.residual_sd}, {"r_squared", summary.r_squared}});
        text += "  " + summary.variable + ": " + summary.type + ", residual sd " + cpo::format_number(summary.residual_sd) +
                ", R² " + cpo::format_number(summary.r_squared) + "\n";
      }
      report(common.json, {{"out", out_path}, {"rows", data.values.rows()}, {"fitted", variables}}, text);
    } else if (perturb_cmd->parsed()) {
      const PerturbKind kind = parse_perturb_kind(kind_name, kCommandLine, "--kind");
      const PerturbResult result = perturb(scm, kind, magnitude, seed, scm_path);
      save_scm_file(result.scm, out_path);
      report(common.json,
             {{"kind", to_string(kind)}, {"magnitude", magnitude}, {"seed", seed}, {"out", out_path},
              {"reversed", edges_json(result.reversed)}, {"removed", edges_json(result.removed)},
              {"added", edges_json(result.added)}, {"omitted", names_json(result.omitted)},
              {"thresholded", names_json(result.thresholded)}},
             "wrote " + out_path + ": " + std::to_string(result.reversed.size()) + " reversed, " +
                 std::to_string(result.removed.size()) + " removed, " + std::to_string(result.added.size()) +
                 " added edges; omitted {" + join(result.omitted) + "}; thresholded {" + join(result.thresholded) + "}\n");
    }
  });
}
