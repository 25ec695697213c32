#pragma once
/// PPO (Schulman et al. 2017) in the order of CleanRL's ppo.py / ppo_continuous_action.py:
/// rollout -> GAE -> advantage correction (the CPO hook) -> epochs of shuffled minibatches ->
/// clipped surrogate + (clipped) value loss - entropy bonus -> global grad-norm clip -> Adam.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/rng.hpp"
#include "core/run_dir.hpp"
#include "core/thread_pool.hpp"
#include "nn/archive.hpp"
#include "nn/optim.hpp"
#include "rl/checkpoint_format.hpp"
#include "rl/experiment_config.hpp"
#include "rl/normalize.hpp"
#include "rl/policy.hpp"
#include "rl/ppo_loss.hpp"
#include "rl/rollout.hpp"
#include "rl/trainer.hpp"
#include "rl/vector_env.hpp"

namespace cpo::rl {

/// The extension point of CPO (DESIGN.md §3: A_causal = A_GAE + λ·Φ). Invoked once per
/// iteration after GAE and before the update, with the whole rollout (observations, actions,
/// each step's scm_values, GAE advantages, returns); it may change only `rollout.advantages`
/// (the value targets `rollout.returns` stay A_GAE + V). Its state joins the checkpoint.
class AdvantageCorrection {
 public:
  virtual ~AdvantageCorrection() = default;
  /// Adjusts rollout.advantages in place; appends the metrics it wants logged to `metrics`.
  virtual void correct_advantages(RolloutBuffer& rollout, VectorEnv& envs, MetricsRow& metrics) = 0;
  /// Receives the policy PpoTrainer trains (the one that acted in every rollout it will be
  /// given), once, from the trainer's constructor. The trainer owns it; restore() changes its
  /// parameters in place, so the reference stays valid for the trainer's lifetime.
  virtual void bind_policy(ActorCritic& /*policy*/) {}
  /// Adds the correction's state to a checkpoint (tensors/header under its own prefix).
  virtual void save_state(nn::TensorArchive& /*archive*/) const {}
  /// Restores what save_state wrote.
  virtual void load_state(const nn::TensorArchive& /*archive*/, const std::string& /*source*/) {}
};

class PpoTrainer final : public Trainer {
 public:
  /// Builds num_envs envs, the policy, Adam and normalizers for `config`. `pool` (may be null)
  /// steps the envs; `correction` (may be null) is the advantage hook.
  PpoTrainer(const ExperimentConfig& config, ThreadPool* pool,
             std::shared_ptr<AdvantageCorrection> correction = nullptr);

  /// One iteration (rollout, advantages, update); returns its metrics row (CleanRL's keys:
  /// charts/episodic_return, charts/sps, losses/approx_kl, ...). Throws TrainingDiverged.
  MetricsRow iterate() override;

  bool finished() const override { return iteration_ >= config_.num_iterations(); }
  std::int64_t global_step() const override { return global_step_; }
  std::int64_t iteration() const override { return iteration_; }
  std::int64_t total_steps() const override { return config_.num_iterations() * config_.batch_size(); }
  const ExperimentConfig& config() const override { return config_; }
  const EnvSpec& spec() const override { return envs_.spec(); }
  ActorCritic& policy() { return *policy_; }
  const ObservationNormalizer& obs_normalizer() const { return obs_normalizer_; }
  const RolloutBuffer& rollout() const { return buffer_; }

  /// Everything needed to continue bit-identically: parameters, Adam, normalizers, RNG states,
  /// env states (episode numbers + actions since reset), recurrent state, counters.
  nn::TensorArchive checkpoint() const override;
  /// Restores a checkpoint written by a trainer of the same config; `source` names it in
  /// errors (InputError on a mismatch).
  void restore(const nn::TensorArchive& archive, const std::string& source) override;
  /// The header stored in the archive's meta under "header" (and copied to checkpoint.json).
  json checkpoint_header() const override;

 private:
  /// The inputs of one minibatch (or shard): MLP rows, or GRU sequences.
  struct Minibatch {
    Matrix obs;                            // MLP: M x obs
    std::vector<Matrix> sequence_obs;      // GRU: seq_len entries, B x obs
    std::vector<Matrix> resets;            // GRU: seq_len entries, B x 1
    std::vector<Matrix> initial_hidden;    // GRU: per layer B x H
    Matrix actions;
    MinibatchTargets targets;
  };
  /// A part of a minibatch whose gradient one thread computes: shard 0 uses the policy itself,
  /// the others a replica that copies its parameters before each minibatch.
  struct GradientShard {
    std::unique_ptr<ActorCritic> replica;
    std::vector<nn::Parameter*> parameters;
    nn::Tape tape;
    Minibatch data;
    PpoLoss loss;
  };
  /// Minibatches are always cut into this many shards (results independent of --threads).
  static constexpr std::size_t kGradientShards = 2;

  void collect_rollout(std::vector<EpisodeRecord>& finished);
  void compute_advantages();
  /// The epochs of minibatch steps over the rollout; the row of losses CleanRL logs.
  MetricsRow update(double learning_rate, double clip_coef);
  /// One Adam step on the minibatch `indices` (samples, or BPTT chunks of a recurrent policy):
  /// gather → normalize → forward/backward per shard → reduce → clip → step. Returns the
  /// minibatch's loss parts and sets `grad_norm` (before clipping). Throws TrainingDiverged.
  PpoLoss minibatch_step(std::span<const std::int64_t> indices, const PpoConfig& shard_config, int epoch,
                         double& grad_norm);
  /// Cuts the minibatch into shards_[0..shard_count) and gathers each; returns each shard's
  /// share of the minibatch's samples (its weight in the mean loss).
  std::vector<double> gather_shards(std::span<const std::int64_t> indices, std::size_t shard_count);
  void gather_minibatch(std::span<const std::int64_t> indices, Minibatch& out) const;
  /// Records the shard's loss (scaled by its share `weight` of the minibatch) and back-propagates.
  void backward_shard(GradientShard& shard, double weight, const PpoConfig& shard_config);
  /// The weighted sum of the shards' loss parts (`loss`: of the losses themselves); the shards'
  /// gradients are added into the policy's (shard 0).
  PpoLoss reduce_shards(std::span<const double> weights, double& loss);

  ExperimentConfig config_;
  ThreadPool* pool_;
  std::shared_ptr<AdvantageCorrection> correction_;
  VectorEnv envs_;
  std::unique_ptr<ActorCritic> policy_;
  std::vector<nn::Parameter*> parameters_;
  nn::Adam optimizer_;
  ObservationNormalizer obs_normalizer_;
  RewardScaler reward_scaler_;
  Rng action_rng_, shuffle_rng_;
  RolloutBuffer buffer_;
  std::vector<GradientShard> shards_;

  Matrix next_obs_;                   // N x obs, normalized
  Matrix next_episode_starts_;        // N x 1
  std::vector<Matrix> hidden_;        // recurrent state per layer, N x H
  std::int64_t global_step_ = 0;
  std::int64_t iteration_ = 0;
  std::int64_t steps_at_start_ = 0;   // for charts/sps after a resume
  double seconds_ = 0.0;              // wall time spent in iterate() by this process

  // Reused per step / minibatch to avoid allocations in the hot loop.
  VectorStep step_;
  PolicyOutput acting_;
  Matrix env_actions_, raw_rewards_;
  std::vector<std::int64_t> indices_;
};

}  // namespace cpo::rl
