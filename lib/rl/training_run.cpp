#include "rl/training_run.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "core/log.hpp"
#include "core/progress.hpp"

namespace cpo::rl {

namespace {

double metric(const MetricsRow& row, const std::string& name) {
  for (const auto& [key, value] : row) {
    if (key == name) return value;
  }
  return std::nan("");
}

/// Records a failed health check: a warning the first time, a count after.
void record_warning(std::vector<TrainingWarning>& warnings, const std::string& kind, std::int64_t iteration,
                    const std::string& message) {
  for (TrainingWarning& warning : warnings) {
    if (warning.kind == kind) {
      ++warning.iterations;
      return;
    }
  }
  spdlog::warn("{}", message);
  warnings.push_back({kind, message, iteration, 1});
}

}  // namespace

void check_training_health(const EnvSpec& spec, std::int64_t iteration, const MetricsRow& row,
                           std::vector<TrainingWarning>& warnings) {
  const double entropy = metric(row, "losses/entropy");
  const bool discrete = spec.action_kind == ActionKind::discrete;
  const double dimensions = discrete ? 1.0 : static_cast<double>(std::max<std::size_t>(spec.action.size(), 1));
  const double threshold = discrete ? kCollapsedEntropyDiscrete : kCollapsedEntropyPerDimension;
  if (std::isfinite(entropy) && entropy / dimensions < threshold) {
    record_warning(warnings, "entropy_collapse", iteration,
                   "policy collapsed: entropy " + format_number(entropy) + (discrete ? "" : " nats over " +
                   format_number(dimensions) + " action dimensions") + " at iteration " +
                   std::to_string(iteration) + " is below " + format_number(threshold) +
                   (discrete ? " nats" : " nats per dimension") +
                   " (actions are deterministic, so PPO's ratio is unreliable; lower /ppo/learning_rate or raise "
                   "/ppo/ent_coef)");
  }
  const double approx_kl = metric(row, "losses/approx_kl");
  if (std::isfinite(approx_kl) && approx_kl > kExplodingApproxKl) {
    record_warning(warnings, "approx_kl_explosion", iteration,
                   "policy update exploded: approx_kl " + format_number(approx_kl) + " at iteration " +
                       std::to_string(iteration) + " is above " + format_number(kExplodingApproxKl) +
                       " nats (PPO keeps it near 0.01-0.05; lower /ppo/learning_rate, check /ppo/clip_coef, or set "
                       "/ppo/target_kl)");
  }
}

namespace {

TrainingRunResult train_loop(const RunDir& run, Trainer& trainer, const TrainingRunOptions& options) {
  const ExperimentConfig& config = trainer.config();
  TrainingRunResult result;
  result.run = run;
  result.env = config.env.name;
  const std::int64_t start_steps = trainer.global_step();
  const std::int64_t total_steps = trainer.total_steps();
  MetricsWriter metrics(run.metrics_csv());
  Progress progress(ProgressDef{.total_steps = total_steps,
                                .start_steps = start_steps,
                                .metric_name = "return",
                                .enabled = options.on_iteration ? std::optional<bool>(false) : std::nullopt});
  const auto started = std::chrono::steady_clock::now();
  std::int64_t last_checkpoint = start_steps;
  std::optional<double> last_return;
  while (!trainer.finished()) {
    try {
      result.last_metrics = trainer.iterate();
    } catch (const TrainingDiverged& error) {
      const bool kept = std::filesystem::exists(run.checkpoint_bin());
      throw TrainingDiverged(std::string(error.what()) + "; stopping. " +
                             (kept ? "The last good checkpoint, " + run.checkpoint_bin().string() + " at step " +
                                         std::to_string(last_checkpoint) + ", is kept"
                                   : std::string("No good checkpoint exists: the run diverged before its first one")));
    }
    check_training_health(trainer.spec(), trainer.iteration(), result.last_metrics, result.warnings);
    metrics.append(trainer.global_step(), result.last_metrics);
    const double episodic_return = metric(result.last_metrics, "charts/episodic_return");
    if (!std::isnan(episodic_return)) last_return = episodic_return;
    progress.update(trainer.global_step(), last_return);
    if (options.on_iteration) {
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
      const std::int64_t done = trainer.global_step() - start_steps;
      options.on_iteration({start_steps, trainer.global_step(), total_steps,
                            elapsed > 0 ? static_cast<double>(done) / elapsed : 0.0});
    }
    const std::int64_t every = config.train.checkpoint_every;
    const bool stopping = options.stop_after_steps > 0 && trainer.global_step() >= options.stop_after_steps;
    if (trainer.finished() || stopping || (every > 0 && trainer.global_step() / every > last_checkpoint / every)) {
      trainer.save_checkpoint(run);
      last_checkpoint = trainer.global_step();
      spdlog::debug("checkpoint at step {} ({})", trainer.global_step(), run.checkpoint_bin().string());
    }
    if (stopping) break;
  }
  progress.finish();
  remove_orphaned_temp_files(run.root);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  result.completed = trainer.finished();
  result.global_step = trainer.global_step();
  result.iterations = trainer.iteration();
  result.steps_per_second = seconds > 0 ? static_cast<double>(trainer.global_step() - start_steps) / seconds : 0.0;
  for (const TrainingWarning& warning : result.warnings) {
    spdlog::warn("{} failed in {} iteration(s) from iteration {}", warning.kind, warning.iterations,
                 warning.first_iteration);
  }
  spdlog::info("{} {} at step {} ({} iterations, {:.0f} steps/s), last episodic return {:.2f}",
               result.completed ? "finished" : "stopped", run.root.string(), result.global_step, result.iterations,
               result.steps_per_second, last_return.value_or(std::nan("")));
  return result;
}

}  // namespace

std::unique_ptr<Trainer> make_trainer(const ExperimentConfig& config, ThreadPool* pool,
                                      const TrainingRunOptions& options) {
  if (config.algo != Algo::ppo) return std::make_unique<Td3Trainer>(config, pool);
  return std::make_unique<PpoTrainer>(config, pool, options.make_correction ? options.make_correction(config) : nullptr);
}

TrainingRunResult start_training(const json& resolved_config, const std::string& config_file,
                                 const std::filesystem::path& out, const TrainingRunOptions& options) {
  const ExperimentConfig config = parse_experiment(resolved_config, config_file);
  ThreadPool pool(options.threads);
  // Built before the run directory, so an invalid env or option leaves nothing behind.
  const std::unique_ptr<Trainer> trainer = make_trainer(config, &pool, options);
  const RunDir run = create_run_dir(out);
  write_run_config(run, resolved_config);
  return train_loop(run, *trainer, options);
}

TrainingRunResult resume_training(const std::filesystem::path& run_dir, const TrainingRunOptions& options) {
  const RunDir run = open_run_dir(run_dir);
  // A process killed inside write_file_atomic leaves its temp file; nothing else writes here now.
  if (const std::size_t removed = remove_orphaned_temp_files(run.root); removed > 0) {
    spdlog::info("removed {} temp file(s) of interrupted writes in {}", removed, run.root.string());
  }
  const std::string config_file = run.config_json().string();
  const ExperimentConfig config =
      parse_experiment(options.schema->resolve(read_run_config(run), config_file), config_file);
  ThreadPool pool(options.threads);
  const std::unique_ptr<Trainer> trainer = make_trainer(config, &pool, options);
  if (std::filesystem::exists(run.checkpoint_bin())) {
    const nn::TensorArchive archive = nn::load_archive(run.checkpoint_bin());
    trainer->restore(archive, run.checkpoint_bin().string());
    // checkpoint.json is a copy of the archive's header; a kill between the two renames leaves it stale.
    write_json_atomic(run.checkpoint_json(), trainer->checkpoint_header());
    spdlog::info("resuming {} from step {}", run.root.string(), trainer->global_step());
  } else {
    spdlog::info("resuming {}: no checkpoint yet, starting from step 0", run.root.string());
  }
  truncate_metrics(run.metrics_csv(), trainer->global_step());
  return train_loop(run, *trainer, options);
}

json training_result_to_json(const TrainingRunResult& result) {
  json final_metrics = json::object();
  for (const auto& [key, value] : result.last_metrics) final_metrics[key] = value;
  json warnings = json::array();
  for (const TrainingWarning& warning : result.warnings) {
    warnings.push_back({{"kind", warning.kind},
                        {"message", warning.message},
                        {"first_iteration", warning.first_iteration},
                        {"iterations", warning.iterations}});
  }
  return {{"run", result.run.root.string()},
          {"env", result.env},
          {"completed", result.completed},
          {"global_step", result.global_step},
          {"iterations", result.iterations},
          {"sps", result.steps_per_second},
          {"final", final_metrics},
          {"healthy", result.warnings.empty()},
          {"warnings", warnings}};
}

}  // namespace cpo::rl
