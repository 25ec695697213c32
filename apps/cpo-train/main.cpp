/// cpo-train: trains a policy from a JSON experiment config into a run directory
/// (config.json, checkpoint.bin/.json, metrics.csv, figures/learning_curve.png).
#include <CLI/CLI.hpp>
#include <chrono>
#include <ctime>

#include "core/app.hpp"
#include "core/log.hpp"
#include "eval/plot.hpp"
#include "rl/causal_advantage.hpp"
#include "rl/training_run.hpp"

namespace {

/// runs/<config name>-<UTC timestamp>: a fresh directory for every run that names none.
std::filesystem::path default_run_dir(const std::string& config_path) {
  const std::string stem = config_path.empty() ? "run" : std::filesystem::path(config_path).stem().string();
  const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", std::gmtime(&now));
  return std::filesystem::path("runs") / (stem + "-" + stamp);
}

/// CPO's causal advantage for a config (/cpo/lambda = 0: a no-op, the run is PPO exactly).
std::shared_ptr<cpo::rl::AdvantageCorrection> make_causal_advantage(const cpo::rl::ExperimentConfig& config) {
  const cpo::rl::CausalAdvantageConfig cpo_config = cpo::rl::parse_cpo_section(config.resolved, config.file);
  if (cpo_config.lambda == 0.0) return nullptr;
  // The trainer does not hand its policy to the correction yet, so only the kernel estimator runs here.
  if (cpo_config.observational == cpo::rl::ObservationalEstimator::policy)
    throw cpo::InputError(config.file, "/cpo/observational", "kernel (cpo-train does not run the policy estimator yet)");
  return cpo::rl::CausalAdvantage::from_experiment(config);
}

void plot_learning_curve(const cpo::RunDir& run, const std::string& env) {
  std::string error;
  const std::filesystem::path png = run.figures() / "learning_curve.png";
  if (cpo::eval::plot_metrics(run.metrics_csv(), png, {"charts/episodic_return"}, env + ": episodic return", error)) {
    spdlog::info("learning curve: {}", png.string());
  } else {
    spdlog::warn("no learning curve plotted: {}", error);
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Train a PPO or CPO policy (CleanRL-faithful PPO; CPO when /cpo/lambda > 0) from a JSON experiment config.\n"
               "Writes a run directory: config.json (resolved), checkpoint.bin + checkpoint.json, metrics.csv,\n"
               "figures/learning_curve.png. Exit codes: 0 success, 1 runtime failure (e.g. NaN loss), 2 bad input."};
  cpo::CommonOptions common;
  cpo::add_common_options(app, common, &cpo::rl::ppo_experiment_schema());
  std::string out, resume;
  std::int64_t stop_after = 0;
  app.add_option("--out", out, "run directory to create (default: runs/<config name>-<UTC time>)")->type_name("DIR");
  app.add_option("--resume", resume,
                 "continue the run in DIR from its last checkpoint (bit-identical to an uninterrupted run)")
      ->type_name("DIR");
  app.add_option("--stop-after", stop_after,
                 "stop after this many env steps in total, with a checkpoint (continue later with --resume)")
      ->type_name("STEPS")
      ->check(CLI::NonNegativeNumber);
  app.get_option("--resume")->excludes("--config")->excludes("--set")->excludes("--out");

  return cpo::run_app(argc, argv, app, [&] {
    cpo::rl::TrainingRunOptions options;
    options.threads = static_cast<int>(common.threads);
    options.stop_after_steps = stop_after;
    options.make_correction = make_causal_advantage;
    cpo::rl::TrainingRunResult result;
    if (!resume.empty()) {
      if (common.seed) throw cpo::InputError("--seed", "", "no seed with --resume: the run keeps its config's seed");
      result = cpo::rl::resume_training(resume, options);
    } else {
      const cpo::json config = cpo::load_app_config(common, cpo::rl::ppo_experiment_schema(), "/train/seed");
      const std::string file = common.config_path.empty() ? "<defaults>" : common.config_path;
      result = cpo::rl::start_training(config, file, out.empty() ? default_run_dir(common.config_path) : std::filesystem::path(out), options);
    }
    if (result.completed) plot_learning_curve(result.run, result.env);
    if (common.json) cpo::print_json(cpo::rl::training_result_to_json(result));
  });
}
