#pragma once
/// The actor-critic of PPO: separate actor and critic MLPs on the observation (CleanRL), or a
/// shared GRU trunk with actor and critic heads (recurrent PPO). Orthogonal init with gain √2
/// on hidden layers, 0.01 on the policy head, 1 on the value head; continuous actions use a
/// diagonal Gaussian with a state-independent log-std parameter.
#include <Eigen/Core>
#include <optional>
#include <vector>

#include "core/rng.hpp"
#include "nn/distributions.hpp"
#include "nn/fused_mlp.hpp"
#include "nn/layers.hpp"
#include "rl/env.hpp"

namespace cpo::rl {

enum class PolicyKind { mlp, gru };

/// The arithmetic of an MLP policy's training passes (evaluate()). float32: actor and critic run
/// as nn::FusedMLP<float> outside the tape (one product per layer and direction; the issue 13
/// speed-up); float64: every operation on the double tape (the reference). Acting, the
/// optimizer and checkpoints are double either way; a GRU policy always trains on the tape.
enum class Precision { float32, float64 };

/// PPO's stochastic actor-critic (a Gaussian or categorical actor and a V critic), or TD3's
/// deterministic actor: a = centre + half_range ⊙ tanh(head) inside the action bounds, without a
/// critic (TD3's Q-networks belong to its trainer, lib/rl/td3.hpp). Sampling from a deterministic
/// actor adds TD3's exploration noise N(0, (exploration_noise · half_range)²).
enum class ActorKind { stochastic, deterministic };

struct PolicyDef {
  PolicyKind kind = PolicyKind::mlp;
  /// Hidden widths of each head MLP (mlp: on the observation; gru: on the GRU output, may be empty).
  std::vector<Eigen::Index> hidden = {64, 64};
  nn::Activation activation = nn::Activation::tanh;
  int gru_layers = 1;
  Eigen::Index gru_units = 64;
  double init_log_std = 0.0;  ///< initial log σ of the Gaussian (continuous actions)
  Precision precision = Precision::float32;
  ActorKind actor = ActorKind::stochastic;
  double exploration_noise = 0.1;  ///< deterministic actor: σ of a sample, in half-ranges of each dimension
};

/// One forward pass over a batch: what acting needs.
struct PolicyOutput {
  Eigen::MatrixXd actions;    ///< B x action_size (continuous: unclipped sample or mean)
  Eigen::MatrixXd log_probs;  ///< B x 1
  Eigen::MatrixXd values;     ///< B x 1
};

/// What the PPO loss needs from the current parameters for a minibatch (tape nodes, M x 1 each).
struct PolicyEvaluation {
  nn::Var log_probs;
  nn::Var entropy;
  nn::Var values;
};

class ActorCritic {
 public:
  /// Networks shaped for `spec`, initialized from `rng`. A deterministic actor needs an MLP and
  /// continuous actions with finite bounds (std::invalid_argument otherwise; configs check first).
  ActorCritic(const PolicyDef& def, const EnvSpec& spec, Rng& rng);

  bool recurrent() const { return def_.kind == PolicyKind::gru; }
  bool deterministic() const { return def_.actor == ActorKind::deterministic; }
  const PolicyDef& def() const { return def_; }
  /// Sizes of the recurrent state per layer (empty for an MLP).
  std::vector<Eigen::Index> hidden_sizes() const;
  /// Zero recurrent state for `batch` rows (one matrix per layer; empty for an MLP).
  std::vector<Eigen::MatrixXd> initial_hidden(Eigen::Index batch) const;

  /// Acts on `obs` (B x obs, normalized). Recurrent: `hidden` is advanced in place, after zeroing
  /// rows whose `episode_starts` entry is 1. With `rng` actions are sampled, without it the
  /// mode (argmax / mean) is taken. No tape. A deterministic actor's `values` and `log_probs` are 0
  /// (it has no critic, and TD3 needs no likelihood).
  void act(const Eigen::MatrixXd& obs, std::vector<Eigen::MatrixXd>& hidden, const Eigen::MatrixXd& episode_starts,
           Rng* rng, PolicyOutput& out);
  /// The actor's head at `obs` (B x d: the Gaussian's mean, the logits, or a deterministic
  /// actor's action before exploration noise), advancing `hidden`
  /// like act() but without running the critic or sampling. The Gaussian's σ is exp(log_std()).
  Eigen::MatrixXd action_head(const Eigen::MatrixXd& obs, std::vector<Eigen::MatrixXd>& hidden,
                              const Eigen::MatrixXd& episode_starts);
  /// The state-independent log σ of the Gaussian, 1 x d (continuous actions).
  const nn::Matrix& log_std() const { return log_std_.value; }
  /// V(obs) without changing `hidden` (recurrent: one step on a copy, no reset) -> B x 1.
  /// std::logic_error for a deterministic actor (no critic); so are evaluate*().
  Eigen::MatrixXd value(const Eigen::MatrixXd& obs, const std::vector<Eigen::MatrixXd>& hidden);

  /// MLP: records log π(actions|obs), entropy and V(obs) for M samples on `tape`. With
  /// Precision::float32 the networks run outside the tape (their outputs are leaves of it):
  /// after `tape.backward(loss)`, call finish_backward() to carry the gradient into parameters().
  PolicyEvaluation evaluate(nn::Tape& tape, const Eigen::MatrixXd& obs, const Eigen::MatrixXd& actions);
  /// Completes the backward pass of the last evaluate() whose networks ran outside the tape
  /// (adds their parameter gradients); does nothing otherwise.
  void finish_backward();
  /// GRU: B sequences of T steps (BPTT). obs[t] is B x obs, initial_hidden one B x H matrix per
  /// layer, resets[t] the B x 1 episode-start mask; actions is T·B x action_size with row
  /// t·B + b. The results are T·B x 1 in the same row order.
  PolicyEvaluation evaluate_sequences(nn::Tape& tape, const std::vector<Eigen::MatrixXd>& obs,
                                      const std::vector<Eigen::MatrixXd>& initial_hidden,
                                      const std::vector<Eigen::MatrixXd>& resets, const Eigen::MatrixXd& actions);

  /// Every trainable parameter in a fixed order (optimizer and checkpoint order).
  std::vector<nn::Parameter*> parameters();

  /// The actor network (TD3 trains a deterministic actor's MLP outside the tape).
  nn::MLP& actor_network() { return actor_; }
  /// Deterministic actor: the bounds' centre and half range per action dimension (1 x d).
  const Eigen::RowVectorXd& action_centre() const { return action_centre_; }
  const Eigen::RowVectorXd& action_half_range() const { return action_half_range_; }
  /// Deterministic actor: centre + half_range ⊙ tanh(head) for the actor's raw outputs (B x d).
  Eigen::MatrixXd squash(const Eigen::MatrixXd& head) const;

 private:
  /// Log-probs, entropy and values from the features the heads read (M x features).
  PolicyEvaluation heads(nn::Tape& tape, nn::Var actor_features, nn::Var critic_features,
                         const Eigen::MatrixXd& actions);
  void distribution_outputs(const Eigen::MatrixXd& head, Rng* rng, PolicyOutput& out) const;
  /// The action distribution's log-probs and entropy of `head` (the actor's output) on the tape.
  void distribution_terms(nn::Tape& tape, nn::Var head, const Eigen::MatrixXd& actions, PolicyEvaluation& result);

  PolicyDef def_;
  ActionKind action_kind_;
  std::optional<nn::GRU> trunk_;
  nn::MLP actor_, critic_;
  nn::Parameter log_std_;  ///< 1 x d (continuous, stochastic only)
  Eigen::RowVectorXd action_centre_, action_half_range_;  ///< deterministic actor only
  nn::Workspace actor_workspace_, critic_workspace_, trunk_workspace_;
  // Precision::float32 training: the networks in float, their outputs as tape leaves.
  nn::FusedMLP<float> fused_actor_, fused_critic_;
  Eigen::MatrixXf obs_float_, d_output_float_;
  nn::Parameter actor_output_, critic_output_;  ///< value: the network's output; grad: d loss / d output
  bool fused_pending_ = false;                  ///< evaluate() ran fused; finish_backward() is due
};

}  // namespace cpo::rl
