/// cpo-scm: audit and use a structural causal model from the command line (DESIGN.md §3).
/// Each subcommand is one query of scm/queries.hpp (export: rl/scm_export.hpp).
#include <CLI/CLI.hpp>
#include <iostream>

#include "core/app.hpp"
#include "core/json.hpp"
#include "rl/scm_export.hpp"
#include "scm/queries.hpp"

int main(int argc, char** argv) {
  using namespace cpo::scm;
  CLI::App app{"Validate, simulate, intervene on, identify, fit and perturb structural causal models"};
  app.require_subcommand(1);
  app.fallthrough();
  cpo::CommonOptions common;
  cpo::add_common_options(app, common);
  cpo::describe_seed_default(app);

  auto add_scm = [](CLI::App* sub, std::string& path, const std::string& names = "--scm") {
    sub->add_option(names, path, "SCM spec (JSON, DESIGN.md §3; docs/scm-format.md)")->required();
  };

  CLI::App* validate_cmd = app.add_subcommand("validate", "Check a spec and summarize it");
  ValidateQuery validate;
  add_scm(validate_cmd, validate.scm);
  validate_cmd->add_option("--require", validate.require,
                           "comma-separated roles the spec must contain, e.g. action,reward");

  CLI::App* sample_cmd = app.add_subcommand("sample", "Draw samples by ancestral sampling into a CSV table");
  SampleQuery sample;
  add_scm(sample_cmd, sample.scm);
  sample_cmd->add_option("--n", sample.rows, "number of rows to draw")->check(cpo::integer_at_least(1));
  sample_cmd->add_option("--out", sample.out, "CSV file to write (columns in variable order)")->required();

  CLI::App* do_cmd = app.add_subcommand("do", "E[outcome | do(X = x)]: by simulation, or from data by back-door adjustment");
  DoQuery intervene;
  add_scm(do_cmd, intervene.scm);
  do_cmd->add_option("--set", intervene.set, "hard interventions X=x[,Y=y] (repeatable)");
  do_cmd->add_option("--shift", intervene.shift, "shift interventions X=δ: X := f(pa) + δ (simulation only)");
  do_cmd->add_option("--data", intervene.data, "estimate from this CSV table by back-door adjustment instead of simulating");
  do_cmd->add_option("--outcome", intervene.outcome, "outcome variable")->required();
  do_cmd->add_option("--samples", intervene.samples, "simulated rows (simulation only)")->check(cpo::integer_at_least(1));

  CLI::App* cf_cmd = app.add_subcommand("counterfactual", "E[outcome had X been x | evidence] by abduction-action-prediction");
  CounterfactualQuery counterfactual;
  add_scm(cf_cmd, counterfactual.scm);
  cf_cmd->add_option("--evidence", counterfactual.evidence, "observed values X=x[,Y=y] (repeatable)");
  cf_cmd->add_option("--set", counterfactual.set, "counterfactual interventions T=t[,..]")->required();
  cf_cmd->add_option("--outcome", counterfactual.outcome, "outcome variable")->required();
  cf_cmd->add_option("--samples", counterfactual.samples, "noise draws for the variables the evidence leaves free")
      ->check(cpo::integer_at_least(1));

  CLI::App* adjust_cmd = app.add_subcommand("adjust", "A minimal back-door adjustment set for treatment -> outcome");
  AdjustQuery adjust;
  add_scm(adjust_cmd, adjust.scm);
  adjust_cmd->add_option("--treatment", adjust.treatment, "treatment variable")->required();
  adjust_cmd->add_option("--outcome", adjust.outcome, "outcome variable")->required();

  CLI::App* dsep_cmd = app.add_subcommand("dsep", "Whether X and Y are d-separated given Z");
  DsepQuery dsep;
  add_scm(dsep_cmd, dsep.scm);
  dsep_cmd->add_option("--x", dsep.x, "variables X (comma-separated)")->required();
  dsep_cmd->add_option("--y", dsep.y, "variables Y (comma-separated)")->required();
  dsep_cmd->add_option("--given", dsep.given, "conditioning set Z (comma-separated, default empty)");

  CLI::App* fit_cmd = app.add_subcommand("fit", "Fit the mechanisms of a graph from a CSV table");
  FitQuery fit;
  add_scm(fit_cmd, fit.scm, "--scm,--graph");
  fit_cmd->add_option("--data", fit.data, "CSV table, columns named after variables")->required();
  fit_cmd->add_option("--out", fit.out, "fitted spec to write")->required();
  fit_cmd->add_option("--epochs", fit.fit.mlp_epochs, "passes over the data per mlp mechanism")->check(cpo::integer_at_least(1));
  fit_cmd->add_option("--lr", fit.fit.mlp_learning_rate, "Adam learning rate for mlp mechanisms")->check(cpo::number_above(0));

  CLI::App* learn_cmd = app.add_subcommand("learn", "Learn a graph from a CSV table (NOTEARS, NOTEARS-MLP) and fit its mechanisms");
  LearnQuery learn;
  learn_cmd->add_option("--data", learn.data, "CSV table, one column per variable")->required();
  learn_cmd->add_option("--method", learn.method, "notears (linear SEM) | notears-mlp (one MLP per variable)");
  learn_cmd->add_option("--lambda1", learn.lambda1, "L1 weight on the edge weights (default 0.1; notears-mlp 0.01, on its first layer)");
  learn_cmd->add_option("--threshold", learn.threshold, "edges with |weight| (notears-mlp: first-layer L2 norm) below this are dropped");
  learn_cmd->add_option("--hidden", learn.hidden, "notears-mlp: hidden layer widths (default 10), e.g. 10 or 10,10")->delimiter(',');
  learn_cmd->add_option("--lambda2", learn.lambda2, "notears-mlp: L2 weight on the networks' weights (default 0.01)");
  learn_cmd->add_flag("--standardize", learn.standardize, "scale columns to unit variance (default: centre only)");
  learn_cmd->add_option("--forbid", learn.forbid, "FROM->TO an edge that must not be learned; * = every column (repeatable)");
  learn_cmd->add_option("--require", learn.require, "FROM->TO an edge that must be in the graph (repeatable)");
  learn_cmd->add_option("--roles", learn.roles, "template spec: variables of the same name lend kind, role, bounds, units");
  learn_cmd->add_option("--truth", learn.truth, "spec whose graph the result is scored against (SHD, TPR, FDR)");
  learn_cmd->add_option("--out", learn.out, "learned spec to write")->required();

  CLI::App* perturb_cmd = app.add_subcommand("perturb", "Misspecify an SCM on purpose (for sensitivity studies)");
  PerturbQuery perturb;
  add_scm(perturb_cmd, perturb.scm);
  perturb_cmd->add_option("--kind", perturb.kind, "edges | omit_confounder | functional_form")->required();
  perturb_cmd->add_option("--magnitude", perturb.magnitude, "fraction in [0, 1] of edges / confounders / linear mechanisms")->required();
  perturb_cmd->add_option("--out", perturb.out, "perturbed spec to write")->required();

  CLI::App* export_cmd = app.add_subcommand("export", "Print an environment's ground-truth SCM");
  cpo::rl::ExportQuery ground_truth;
  export_cmd->add_option("--env", ground_truth.env, "registered environment name")->required();
  export_cmd->add_option("--condition", ground_truth.condition, "named condition (default: the env's first)");
  export_cmd->add_option("--out", ground_truth.out, "write the spec to this file instead of stdout");

  return cpo::run_app(argc, argv, app, [&] {
    const std::uint64_t seed = common.seed.value_or(cpo::kDefaultSeed);
    QueryResult result;
    if (export_cmd->parsed()) {
      ground_truth.seed = seed;
      result = cpo::rl::export_ground_truth(ground_truth);
    } else if (validate_cmd->parsed()) {
      result = validate_query(validate);
    } else if (sample_cmd->parsed()) {
      sample.seed = seed;
      result = sample_query(sample);
    } else if (do_cmd->parsed()) {
      intervene.seed = seed;
      result = do_query(intervene);
    } else if (cf_cmd->parsed()) {
      counterfactual.seed = seed;
      result = counterfactual_query(counterfactual);
    } else if (adjust_cmd->parsed()) {
      result = adjust_query(adjust);
    } else if (dsep_cmd->parsed()) {
      result = dsep_query(dsep);
    } else if (fit_cmd->parsed()) {
      fit.fit.seed = seed;
      result = fit_query(fit);
    } else if (learn_cmd->parsed()) {
      learn.seed = seed;
      result = learn_query(learn);
    } else if (perturb_cmd->parsed()) {
      perturb.seed = seed;
      result = perturb_query(perturb);
    }
    if (common.json || !result.text) cpo::print_json(result.document);
    else std::cout << *result.text << std::flush;
  });
}
