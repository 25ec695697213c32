#pragma once
/// A trained policy loaded from a run directory (config.json + checkpoint.bin), ready to act.
#include <cstdint>
#include <memory>

#include "core/run_dir.hpp"
#include "rl/env.hpp"
#include "rl/experiment_config.hpp"
#include "rl/normalize.hpp"
#include "rl/policy.hpp"

namespace cpo::rl {

/// A trained policy loaded from a run directory, ready to act (cpo-eval, explainers, deploy).
struct TrainedPolicy {
  ExperimentConfig config;
  EnvSpec spec;
  /// PPO's actor-critic, or a TD3/DAC run's deterministic actor (ActorKind::deterministic: acts
  /// with its action, or that plus exploration noise when sampled; no critic).
  std::unique_ptr<ActorCritic> policy;
  ObservationNormalizer normalizer;  ///< frozen statistics of the run
  std::int64_t global_step = 0;
};

/// Loads config.json, checkpoint.json and checkpoint.bin of `run`. InputError (naming the file)
/// when the checkpoint is missing, of another format version, or its observation/action specs
/// differ from the env's (e.g. an action-dimension mismatch).
TrainedPolicy load_trained_policy(const RunDir& run);

}  // namespace cpo::rl
