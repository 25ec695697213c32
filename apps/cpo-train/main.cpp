/// cpo-train: trains a policy from a JSON experiment config into a run directory
/// (config.json, checkpoint.bin/.json, metrics.csv, figures/learning_curve.png).
#include <CLI/CLI.hpp>
#include <chrono>
#include <ctime>
#include <optional>

#include "core/app.hpp"
#include "core/log.hpp"
#include "eval/lambda_tuning.hpp"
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
  if (cpo::rl::parse_cpo_section(config.resolved, config.file).lambda == 0.0) return nullptr;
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

/// What --tune-lambda did: the tuning, and the final run unless --tune-only.
struct TunedTraining {
  cpo::eval::LambdaTuningResult tuning;
  std::optional<cpo::rl::TrainingRunResult> run;
};

/// --tune-lambda: tunes /cpo/lambda into OUT/tuning, then trains the final run in OUT with λ*.
/// Re-running the same command after a kill continues where it stopped: finished trials are
/// reused, an unfinished trial re-runs, and a final run already started in OUT resumes from its
/// last checkpoint (as `--resume OUT` would).
TunedTraining tune_and_train(const cpo::json& config, const std::string& file, const std::filesystem::path& out,
                             const cpo::rl::TrainingRunOptions& options, bool tune_only) {
  const cpo::RunDir final_run{out};
  const bool final_started = std::filesystem::exists(final_run.config_json());
  // The final run only starts once the tuning has a result: without one, OUT is someone else's run.
  if (final_started && !std::filesystem::exists(out / "tuning" / "result.json")) {
    throw cpo::InputError(out.string(), "", "a new directory for --tune-lambda (or one a tuning was interrupted in), "
                                            "but it already holds a run (config.json)");
  }
  TunedTraining tuned{cpo::eval::tune_lambda(config, file, out, options), std::nullopt};
  if (tune_only) return tuned;
  const cpo::json final_config = cpo::eval::with_lambda(config, tuned.tuning.lambda());
  spdlog::info("final run in {} with λ* = {}", out.string(), cpo::format_number(tuned.tuning.lambda()));
  if (!final_started) {
    tuned.run = cpo::rl::start_training(final_config, file, out, options);
    return tuned;
  }
  const cpo::json differences = cpo::json::diff(cpo::read_run_config(final_run), final_config);
  if (!differences.empty()) {
    throw cpo::InputError(final_run.config_json().string(), differences.front().at("path").get<std::string>(),
                          "the config of this tuning's final run (same config, λ* = " +
                              cpo::format_number(tuned.tuning.lambda()) + ")");
  }
  tuned.run = cpo::rl::resume_training(out, options);
  return tuned;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Train a policy from a JSON experiment config: /algo = ppo (CleanRL-faithful PPO; CPO when /cpo/lambda > 0,\n"
               "the default), td3 (CleanRL-faithful TD3) or dac (TD3 with one twin critic per reward term, masked by the\n"
               "SCM; docs/dac.md).\n"
               "Writes a run directory: config.json (resolved), checkpoint.bin + checkpoint.json, metrics.csv,\n"
               "figures/learning_curve.png. Exit codes: 0 success, 1 runtime failure (e.g. NaN loss), 2 bad input."};
  cpo::CommonOptions common;
  cpo::add_common_options(app, common, &cpo::rl::ppo_experiment_schema());
  cpo::describe_seed_default(app, "the config's /train/seed, " + std::to_string(cpo::kDefaultSeed) + " unless it sets one");
  std::string out, resume;
  std::int64_t stop_after = 0;
  app.add_option("--out", out, "run directory to create (default: runs/<config name>-<UTC time>)")->type_name("DIR");
  app.add_option("--resume", resume,
                 "continue the run in DIR from its last checkpoint (bit-identical to an uninterrupted run)")
      ->type_name("DIR");
  app.add_option("--stop-after", stop_after,
                 "stop after this many env steps in total, with a checkpoint (continue later with --resume)")
      ->type_name("STEPS")
      ->check(cpo::integer_at_least(0));
  bool tune = false, tune_only = false;
  int tune_budget = 0;
  auto* tune_flag = app.add_flag(
      "--tune-lambda", tune,
      "first tune /cpo/lambda by Bayesian optimization over short runs (the /tune section) into OUT/tuning "
      "(trials.csv, result.json), then train OUT with the best λ; after a kill, the same command with the same "
      "--out continues");
  app.add_option("--tune-budget", tune_budget, "trials of the tuning (overrides /tune/trials)")
      ->type_name("N")
      ->check(CLI::Range(2, 256))
      ->needs(tune_flag);
  app.add_flag("--tune-only", tune_only, "stop after the tuning, without the final run")->needs(tune_flag);
  app.get_option("--resume")->excludes("--config")->excludes("--set")->excludes("--out")->excludes(tune_flag);

  return cpo::run_app(argc, argv, app, [&] {
    cpo::rl::TrainingRunOptions options;
    options.threads = static_cast<int>(common.threads);
    options.stop_after_steps = stop_after;
    options.make_correction = make_causal_advantage;
    cpo::rl::TrainingRunResult result;
    std::optional<cpo::json> tuning;
    if (!resume.empty()) {
      if (common.seed) throw cpo::InputError("--seed", "", "no seed with --resume: the run keeps its config's seed");
      result = cpo::rl::resume_training(resume, options);
    } else {
      if (tune_budget > 0) common.overrides.push_back("/tune/trials=" + std::to_string(tune_budget));
      const cpo::json config = cpo::load_app_config(common, cpo::rl::ppo_experiment_schema(), "/train/seed");
      const std::string file = common.config_path.empty() ? "<defaults>" : common.config_path;
      const std::filesystem::path run_dir = out.empty() ? default_run_dir(common.config_path) : std::filesystem::path(out);
      if (!tune) {
        result = cpo::rl::start_training(config, file, run_dir, options);
      } else if (config.at("algo") != "ppo") {
        throw cpo::InputError(file, "/algo",
                              "ppo with --tune-lambda (λ weighs CPO's causal advantage, a correction of PPO's), got " +
                                  config.at("algo").dump());
      } else {
        TunedTraining tuned = tune_and_train(config, file, run_dir, options, tune_only);
        tuning = cpo::eval::tuning_to_json(tuned.tuning);
        if (!tuned.run) {
          if (common.json) cpo::print_json({{"tuning", *tuning}});
          return;
        }
        result = std::move(*tuned.run);
      }
    }
    if (result.completed) plot_learning_curve(result.run, result.env);
    if (common.json) {
      cpo::json document = cpo::rl::training_result_to_json(result);
      if (tuning) document["tuning"] = *tuning;
      cpo::print_json(document);
    }
  });
}
