#pragma once
/// PPO's loss on one minibatch (CleanRL's ppo.py "optimize the policy and value network" body):
/// advantage normalization, the clipped surrogate, the (clipped) value loss and the entropy
/// bonus, with the diagnostics CleanRL logs.
#include <span>

#include "nn/tape.hpp"
#include "rl/experiment_config.hpp"
#include "rl/policy.hpp"
#include "rl/rollout.hpp"

namespace cpo::rl {

/// The fixed targets of one minibatch (M x 1 each), gathered from the rollout.
struct MinibatchTargets {
  Matrix old_log_probs;
  Matrix advantages;  ///< as stored (normalized inside ppo_loss when norm_adv)
  Matrix returns;
  Matrix old_values;
};

/// The PPO loss of one minibatch and its logged parts (CleanRL's names).
struct PpoLoss {
  nn::Var loss;  ///< pg_loss - ent_coef·entropy + vf_coef·v_loss, 1 x 1 on the tape
  double policy_loss = 0.0;
  double value_loss = 0.0;
  double entropy = 0.0;
  double old_approx_kl = 0.0;  ///< mean(-log ratio)
  double approx_kl = 0.0;      ///< mean((ratio - 1) - log ratio), Schulman's low-variance estimator
  double clipfrac = 0.0;       ///< fraction of samples with |ratio - 1| > clip_coef
};

/// Records the PPO loss of `evaluation` (the current policy on the minibatch) against `targets`.
PpoLoss ppo_loss(nn::Tape& tape, const PolicyEvaluation& evaluation, const MinibatchTargets& targets,
                 const PpoConfig& config);

/// Normalizes the advantages of one minibatch, given as `parts` (the shards it is cut into), to
/// zero mean and unit spread over all parts together: (A − mean) / (sd + 1e-8), sd the sample
/// (n − 1) estimate like torch's Tensor.std(). Fewer than two advantages are left unchanged.
void normalize_advantages(std::span<Matrix* const> parts);

/// Fraction of the variance of `targets` that `predictions` explain (CleanRL's
/// explained_variance); NaN when the targets are constant.
double explained_variance(const Matrix& predictions, const Matrix& targets);

}  // namespace cpo::rl
