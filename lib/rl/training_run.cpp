#include "rl/training_run.hpp"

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

TrainingRunResult train_loop(const RunDir& run, PpoTrainer& trainer, const TrainingRunOptions& options) {
  const ExperimentConfig& config = trainer.config();
  TrainingRunResult result;
  result.run = run;
  result.env = config.env.name;
  const std::int64_t start_steps = trainer.global_step();
  const std::int64_t total_steps = config.num_iterations() * config.batch_size();
  MetricsWriter metrics(run.metrics_csv());
  Progress progress(ProgressDef{.total_steps = total_steps, .start_steps = start_steps, .metric_name = "return"});
  const auto started = std::chrono::steady_clock::now();
  std::int64_t last_checkpoint = start_steps;
  std::optional<double> last_return;
  while (!trainer.finished()) {
    result.last_metrics = trainer.iterate();
    metrics.append(trainer.global_step(), result.last_metrics);
    const double episodic_return = metric(result.last_metrics, "charts/episodic_return");
    if (!std::isnan(episodic_return)) last_return = episodic_return;
    progress.update(trainer.global_step(), last_return);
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
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  result.completed = trainer.finished();
  result.global_step = trainer.global_step();
  result.iterations = trainer.iteration();
  result.steps_per_second = seconds > 0 ? static_cast<double>(trainer.global_step() - start_steps) / seconds : 0.0;
  spdlog::info("{} {} at step {} ({} iterations, {:.0f} steps/s), last episodic return {:.2f}",
               result.completed ? "finished" : "stopped", run.root.string(), result.global_step, result.iterations,
               result.steps_per_second, last_return.value_or(std::nan("")));
  return result;
}

}  // namespace

TrainingRunResult start_training(const json& resolved_config, const std::string& config_file,
                                 const std::filesystem::path& out, const TrainingRunOptions& options) {
  const ExperimentConfig config = parse_experiment(resolved_config, config_file);
  ThreadPool pool(options.threads);
  // Built before the run directory, so an invalid env or option leaves nothing behind.
  PpoTrainer trainer(config, &pool, options.make_correction ? options.make_correction(config) : nullptr);
  const RunDir run = create_run_dir(out);
  write_run_config(run, resolved_config);
  return train_loop(run, trainer, options);
}

TrainingRunResult resume_training(const std::filesystem::path& run_dir, const TrainingRunOptions& options) {
  const RunDir run = open_run_dir(run_dir);
  const std::string config_file = run.config_json().string();
  const ExperimentConfig config =
      parse_experiment(options.schema->resolve(read_run_config(run), config_file), config_file);
  ThreadPool pool(options.threads);
  PpoTrainer trainer(config, &pool, options.make_correction ? options.make_correction(config) : nullptr);
  if (std::filesystem::exists(run.checkpoint_bin())) {
    trainer.restore(nn::load_archive(run.checkpoint_bin()), run.checkpoint_bin().string());
    spdlog::info("resuming {} from step {}", run.root.string(), trainer.global_step());
  } else {
    spdlog::info("resuming {}: no checkpoint yet, starting from step 0", run.root.string());
  }
  truncate_metrics(run.metrics_csv(), trainer.global_step());
  return train_loop(run, trainer, options);
}

json training_result_to_json(const TrainingRunResult& result) {
  json final_metrics = json::object();
  for (const auto& [key, value] : result.last_metrics) final_metrics[key] = value;
  return {{"run", result.run.root.string()},
          {"env", result.env},
          {"completed", result.completed},
          {"global_step", result.global_step},
          {"iterations", result.iterations},
          {"sps", result.steps_per_second},
          {"final", final_metrics}};
}

}  // namespace cpo::rl
