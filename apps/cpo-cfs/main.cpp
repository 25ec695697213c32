/// cpo-cfs: the Causal Fidelity Score (docs/cfs.md) of a trained policy, of an env's own
/// controllers, or of two attribution matrices, with the per-variable contributions to the
/// distance so that a user sees which causes the policy gets wrong.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <iostream>

#include "core/app.hpp"
#include "core/error.hpp"
#include "core/json.hpp"
#include "core/run_dir.hpp"
#include "eval/cfs_measurement.hpp"
#include "explain/attribution.hpp"

namespace {

using cpo::InputError;
using cpo::json;
using namespace cpo::explain;

const std::string kCommandLine = "<command line>";

/// The contributions table, largest loss first.
void print_contributions(const CfsResult& result) {
  std::vector<VariableContribution> rows = result.contributions;
  std::stable_sort(rows.begin(), rows.end(), [](const auto& a, const auto& b) { return a.cfs_loss > b.cfs_loss; });
  std::printf("CFS = %.4f  (distance %.4f, |E_SCM| %.4f)\n", result.cfs, result.distance, result.truth_norm);
  std::printf("%-24s %10s %12s %12s %12s\n", "variable", "cfs_loss", "row_dist", "policy_mass", "truth_mass");
  for (const VariableContribution& c : rows) {
    std::printf("%-24s %10.4f %12.4f %12.4f %12.4f\n", c.variable.c_str(), c.cfs_loss, c.row_distance, c.policy_mass,
                c.truth_mass);
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Causal Fidelity Score: how closely a policy's causal attributions match the ground-truth SCM's"};
  cpo::CommonOptions common;
  cpo::add_common_options(app, common);
  cpo::describe_seed_default(app);
  std::string run_path, env_name, policy_name, condition, matrix_path, truth_path;
  CfsRunOptions options;
  app.add_option("--run", run_path, "run directory of a trained policy (CFS on its env)");
  app.add_option("--env", env_name, "registered env name (with --policy)");
  app.add_option("--policy", policy_name,
                 "the env's own controller (with --env): reference, reference_observed (the reference on its inputs "
                 "as estimated from the observation) or random")
      ->check(CLI::IsMember(cpo::eval::env_policy_names()));
  app.add_option("--condition", condition, "env condition to evaluate in (default: the run's or the env's)");
  std::string explainer = "causal";
  app.add_option("--explainer", explainer,
                 "with --run: whose attributions are scored: the causal explainer's, or KernelSHAP's / LIME's "
                 "(post hoc, background from the run's own episodes)")
      ->check(CLI::IsMember({"causal", "shap", "lime"}))
      ->capture_default_str();
  app.add_option("--matrix", matrix_path, "attribution matrix of a policy (JSON, docs/cfs.md; with --truth)");
  app.add_option("--truth", truth_path, "ground-truth attribution matrix (with --matrix)");
  app.add_option("--episodes", options.episodes, "episodes to play")->check(cpo::integer_at_least(1))->capture_default_str();
  app.add_option("--stride", options.state_stride, "explain every n-th state of an episode")
      ->check(cpo::integer_at_least(1))->capture_default_str();
  app.add_option("--samples", options.explainer.noise_samples, "K noise draws per intervention (threshold noise)")
      ->check(cpo::integer_at_least(1))->capture_default_str();
  app.add_option("--step", options.explainer.step_fraction, "intervention step as a fraction of each variable's scale")
      ->check(cpo::number_above(0))->capture_default_str();

  return cpo::run_app(argc, argv, app, [&] {
    const int modes = (!run_path.empty() ? 1 : 0) + (!env_name.empty() ? 1 : 0) + (!matrix_path.empty() ? 1 : 0);
    if (modes != 1) throw InputError(kCommandLine, "--run/--env/--matrix", "exactly one of --run DIR, --env NAME, --matrix FILE");
    if (!matrix_path.empty()) {
      if (truth_path.empty()) throw InputError(kCommandLine, "--truth", "a truth matrix file with --matrix");
      const AttributionMatrix policy = load_attribution_file(matrix_path);
      const AttributionMatrix truth = load_attribution_file(truth_path);
      const CfsResult result = causal_fidelity(policy, truth, matrix_path, truth_path);
      if (common.json) {
        cpo::print_json(cfs_to_json(result));
      } else {
        print_contributions(result);
      }
      return;
    }
    if (common.seed) options.seed = *common.seed;
    if (explainer != "causal" && run_path.empty())
      throw InputError(kCommandLine, "--explainer", "--run DIR (the post-hoc explainers explain a trained policy)");
    if (run_path.empty() && policy_name.empty())
      throw InputError(kCommandLine, "--policy", "reference, reference_observed or random with --env");
    const cpo::eval::CfsMeasurement measured =
        !run_path.empty()
            ? cpo::eval::measure_run_cfs(cpo::open_run_dir(run_path), condition, options,
                                         cpo::explain::parse_explainer_kind(explainer, kCommandLine, "--explainer"))
            : cpo::eval::measure_env_policy_cfs(env_name, condition, cpo::eval::parse_env_policy(policy_name), options);
    if (common.json) {
      cpo::print_json(measured.document);
    } else {
      std::printf("%s on %s (%s): %ld states of %d episodes, mean return %.3f\n", measured.label.c_str(),
                  measured.env.c_str(), measured.condition.c_str(), measured.report.states, options.episodes,
                  measured.report.mean_return);
      print_contributions(measured.report.cfs);
    }
  });
}
