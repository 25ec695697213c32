/// cpo-sensitivity: how CPO degrades with a wrong SCM (the paper's Table 5 and Figure 2). Binds
/// the options to eval::run_sensitivity (lib/eval/sensitivity.hpp), which does the work.
#include <CLI/CLI.hpp>
#include <filesystem>

#include "core/app.hpp"
#include "eval/sensitivity.hpp"
#include "rl/experiment_config.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "Train CPO with deliberately wrong SCMs and measure what it costs (the paper's Table 5 and Figure 2).\n"
      "For every SCM error and seed the env's ground-truth SCM is perturbed (none; edges:F, a fraction F of the\n"
      "edges reversed, removed or added; omit_confounder, a latent common cause dropped; functional_form, linear\n"
      "mechanisms made binary), written into the run as scm.json, and CPO trains from the config with\n"
      "/cpo/scm = expert:<that file>; each run is evaluated in the config's condition and in every other condition\n"
      "(--conditions), CFS always against the env's true SCM. A perturbation CPO cannot use (no reward caused by\n"
      "the action) is redrawn with the next seed. Writes OUT/table5.md (the paper's numbers beside ours), table5.csv,\n"
      "table5.json (--json prints it), figure2.png + figure2.csv (CFS and return against the edge-error magnitude,\n"
      "95% CI bands) and one run directory per error and seed; the same command on the same --out continues a\n"
      "killed experiment. Example:\n"
      "  cpo-sensitivity --config configs/driving_cpo.json --magnitudes 0,0.1,0.2,0.3,0.4,0.5 --jobs 2 --out runs/sens"};
  cpo::CommonOptions common;
  cpo::add_common_options(app, common, &cpo::rl::ppo_experiment_schema());
  cpo::describe_seed_default(app, "the config's /train/seed, " + std::to_string(cpo::kDefaultSeed) +
                                      " unless it sets one: the first of --seeds");
  app.get_option("--config")->required();
  cpo::eval::SensitivityOptions options;
  std::vector<std::string> errors;
  std::string out, paper = "configs/paper/table5.json";
  app.add_option("--errors", errors,
                 "the SCM errors (rows), comma-separated: none, edges[:F] (F default 0.3), omit_confounder[:F] (default "
                 "one latent common cause), functional_form[:F] (default 1: every linear mechanism); none is always run "
                 "(default: none,edges:0.3,omit_confounder,functional_form)")
      ->type_name("LIST")
      ->delimiter(',');
  app.add_option("--magnitudes", options.magnitudes,
                 "edge-error fractions in [0, 1] for Figure 2, comma-separated (each adds the row edges:F; 0 is none)")
      ->type_name("LIST")
      ->delimiter(',');
  auto* seeds = app.add_option("--seeds", options.seeds, "seeds per error, from /train/seed (or --seed) on (default 5)")
                    ->type_name("N")
                    ->check(CLI::Range(1, 1000));
  app.add_option("--seed-list", options.seed_list, "the seeds, comma-separated")
      ->type_name("LIST")
      ->delimiter(',')
      ->excludes(seeds);
  app.add_option("--conditions", options.conditions,
                 "conditions to evaluate in, comma-separated (default: every condition the env declares; the config's "
                 "condition is always first)")
      ->type_name("LIST")
      ->delimiter(',');
  app.add_option("--steps", options.steps, "env steps per run (default: /train/total_steps)")
      ->type_name("N")
      ->check(cpo::integer_at_least(1));
  app.add_option("--episodes", options.episodes, "evaluation episodes per run and condition (default: /eval/episodes)")
      ->type_name("N")
      ->check(CLI::Range(1, 100000));
  app.add_flag("--quick", options.quick,
               "smoke run for the test suite: 2 seeds, one rollout per run, 4 episodes (unless given)");
  app.add_option("--out", out, "experiment directory (default: runs/sensitivity-<config name>[-quick])")->type_name("DIR");
  app.add_option("--jobs", options.jobs, "runs trained at once, each on --threads threads (results do not depend on it)")
      ->type_name("N")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  auto* paper_option = app.add_option("--paper", paper, "the paper's Table 5 numbers, printed beside ours (skipped when "
                                                        "the default file does not exist)")
                           ->type_name("FILE")
                           ->capture_default_str();

  return cpo::run_app(argc, argv, app, [&] {
    if (!errors.empty()) {
      options.errors.clear();
      for (const std::string& error : errors) options.errors.push_back(cpo::eval::parse_scm_error(error));
    }
    options.threads = static_cast<int>(common.threads);
    options.paper = paper;
    options.paper_required = paper_option->count() > 0;
    const cpo::json config = cpo::eval::load_sensitivity_config(common);
    const std::filesystem::path dir =
        out.empty() ? std::filesystem::path("runs") / ("sensitivity-" + std::filesystem::path(common.config_path).stem().string() +
                                                       (options.quick ? "-quick" : ""))
                    : std::filesystem::path(out);
    const cpo::eval::SensitivityResult result = cpo::eval::run_sensitivity(config, common.config_path, dir, options);
    if (common.json) cpo::print_json(cpo::eval::sensitivity_result_to_json(result));
  });
}
