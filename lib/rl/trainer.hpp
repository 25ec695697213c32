#pragma once
/// What the training loop (training_run.hpp) drives, one interface for every algorithm: PPO and
/// CPO (PpoTrainer, ppo.hpp), TD3 and DAC (Td3Trainer, td3.hpp). A trainer owns its envs,
/// networks, optimizers and RNG streams; it advances by iterations (one metrics.csv row each) and
/// checkpoints everything needed to continue bit-identically.
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/json.hpp"
#include "core/run_dir.hpp"
#include "core/thread_pool.hpp"
#include "nn/archive.hpp"
#include "rl/experiment_config.hpp"
#include "rl/vector_env.hpp"

namespace cpo::rl {

/// Thrown when a loss or gradient is NaN/Inf; the run stops without writing a checkpoint, so
/// the last good one (if the run wrote one) stays on disk. The message says what diverged and
/// where; the training loop adds which checkpoint, if any, is kept.
class TrainingDiverged : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Trainer {
 public:
  virtual ~Trainer() = default;

  /// One iteration; returns its metrics row (CleanRL's keys). Throws TrainingDiverged.
  virtual MetricsRow iterate() = 0;
  /// The run reached its /train/total_steps.
  virtual bool finished() const = 0;
  virtual std::int64_t global_step() const = 0;
  virtual std::int64_t iteration() const = 0;
  /// Env steps the whole run takes (the progress line's total).
  virtual std::int64_t total_steps() const = 0;
  virtual const ExperimentConfig& config() const = 0;
  virtual const EnvSpec& spec() const = 0;

  /// Everything needed to continue bit-identically (parameters, optimizers, RNG states, env
  /// states, buffers, counters) and, under meta "header", checkpoint_header().
  virtual nn::TensorArchive checkpoint() const = 0;
  /// Restores a checkpoint written by a trainer of the same config; `source` names it in
  /// errors (InputError on a mismatch).
  virtual void restore(const nn::TensorArchive& archive, const std::string& source) = 0;
  /// The header stored in the archive's meta under "header" (and copied to checkpoint.json):
  /// format version, algo, env, condition, specs, policy, step.
  virtual json checkpoint_header() const = 0;

  /// Writes checkpoint.bin atomically (parameters, state and the header in one file, one rename,
  /// so header and body never disagree), then checkpoint.json, the header for people and tools
  /// (loaders read the archive's copy).
  void save_checkpoint(const RunDir& run) const;
};

/// The config's envs: /train/num_envs envs of /env, each in the configured condition.
std::vector<std::unique_ptr<Env>> make_experiment_envs(const ExperimentConfig& config);

/// charts/episodic_return, charts/episodic_length, charts/episodic_cost, charts/success_rate
/// (means over `finished`, NaN when none ended) and charts/episodes.
MetricsRow episode_metrics(const std::vector<EpisodeRecord>& finished);

/// Adds the envs' states to a checkpoint: per env its actions since reset (tensor
/// envs/<i>/actions) and, in meta["trainer"], env_episodes, env_episode_returns, _costs,
/// _lengths and env_state_hashes.
void store_env_states(const VectorEnv& envs, nn::TensorArchive& archive);
/// Rebuilds the envs' states from what store_env_states wrote (InputError naming `source`).
void restore_env_states(const nn::TensorArchive& archive, VectorEnv& envs, const std::string& source);

/// The mean of `values`, NaN for none.
double mean_or_nan(const std::vector<double>& values);

}  // namespace cpo::rl
