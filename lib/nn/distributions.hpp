#pragma once
/// Action distributions for policies: on the tape for the PPO losses (log_prob, entropy), and
/// on plain matrices for acting (sample, mode, log_prob) without a tape.
/// Discrete actions are stored as doubles holding the category index (N x 1), so one rollout
/// buffer type serves both kinds of action space.
#include "core/rng.hpp"
#include "nn/tape.hpp"

namespace cpo::nn {

/// Categorical over K classes per row, parameterized by unnormalized logits (N x K).
struct Categorical {
  Var log_probs;  ///< log_softmax(logits), N x K

  explicit Categorical(Var logits);
  /// log π(a_i) per row -> N x 1; `actions` is N x 1 holding integer class indices.
  Var log_prob(const Matrix& actions) const;
  /// -Σ_k p_k log p_k per row -> N x 1.
  Var entropy() const;
};

/// Diagonal Gaussian with a state-dependent mean (N x d) and a state-independent log standard
/// deviation (1 x d, broadcast to every row).
struct DiagGaussian {
  Var mean;
  Var log_std;

  DiagGaussian(Var mean, Var log_std);
  /// log density of `actions` (N x d) per row -> N x 1.
  Var log_prob(const Matrix& actions) const;
  /// Differential entropy per row -> N x 1 (the same value on every row).
  Var entropy() const;
};

/// Row-wise softmax probabilities of logits (N x K).
Matrix softmax(const Matrix& logits);
/// One class index per row drawn from softmax(logits) -> N x 1.
Matrix categorical_sample(const Matrix& logits, Rng& rng);
/// The most likely class per row (first on ties) -> N x 1.
Matrix categorical_mode(const Matrix& logits);
/// log π(a_i) per row -> N x 1; `actions` as in Categorical::log_prob.
Matrix categorical_log_prob(const Matrix& logits, const Matrix& actions);

/// mean + exp(log_std) ⊙ ε with ε ~ N(0, I) -> N x d. (The Gaussian's mode is its mean.)
Matrix gaussian_sample(const Matrix& mean, const Matrix& log_std, Rng& rng);
/// log density of `actions` per row -> N x 1.
Matrix gaussian_log_prob(const Matrix& mean, const Matrix& log_std, const Matrix& actions);

}  // namespace cpo::nn
