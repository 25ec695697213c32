#pragma once
/// TD3 (Fujimoto et al. 2018) in the order of CleanRL's td3_continuous_action.py, and DAC, our
/// reading of the paper's value-level causal baseline (docs/dac.md): TD3 whose critic is factored
/// by the env's named reward terms, one twin critic per term, each reading only the observation
/// features and action dimensions that are the term's ancestors in the SCM.
///
/// One vector step: act (uniform random for the first /td3/learning_starts env steps, then the
/// deterministic actor plus Gaussian exploration noise, clipped to the bounds) -> step the envs ->
/// store (obs, final obs, action, reward terms, terminated) in the replay ring -> once the buffer
/// holds more than learning_starts transitions, one gradient step: sample a batch uniformly,
/// target action = target actor + clipped smoothing noise, y_k = r_k + γ(1 − d)·min(Q'_k1, Q'_k2),
/// Adam on Σ_k Σ_i mean((Q_ki − y_k)²); every /td3/policy_frequency-th step also Adam on the actor
/// loss −mean(Σ_k Q_k1(s, μ(s))) (so action dimension j's gradient sums the critics of the terms
/// that read j) and the Polyak update of every target network. TD3 is DAC with one term that
/// reads everything.
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/rng.hpp"
#include "nn/layers.hpp"
#include "nn/optim.hpp"
#include "rl/normalize.hpp"
#include "rl/policy.hpp"
#include "rl/rollout.hpp"
#include "rl/trainer.hpp"

namespace cpo::scm {
struct Scm;
}

namespace cpo::rl {

/// What one reward term's critic reads: observation features and action dimensions (indices
/// into the observation and action vectors, ascending).
struct CriticInputs {
  std::string term;
  std::vector<Eigen::Index> observation;
  std::vector<Eigen::Index> action;
  /// Columns of the critic's input: the features, then the action dimensions (at least 1: a
  /// term that reads nothing gets one constant 0 column, so its critic learns a constant).
  Eigen::Index width() const {
    return std::max<Eigen::Index>(1, static_cast<Eigen::Index>(observation.size() + action.size()));
  }
};

/// A critic of `term` that reads the whole observation and action (TD3's one critic).
CriticInputs unmasked_critic_inputs(const std::string& term, const EnvSpec& spec);
/// Every reward term of `spec` reads the whole observation and action (DAC with /dac/masks = none).
std::vector<CriticInputs> full_critic_inputs(const EnvSpec& spec);

/// DAC's masks, from the graph of `scm`: for each reward term of `spec` (reward_term_list), its
/// nodes are the term's scm_variables (or, when it names none, the SCM's reward variables); the
/// term's critic reads every observation feature whose scm_variable is one of the nodes or their
/// ancestors (a feature that measures no SCM variable is kept: the graph says nothing about it)
/// and every action dimension whose variable (scm_variable, or its name) is. Ancestors are those
/// of the graph of do(A), without the edges into the action variables: the critic is given the
/// action, so the action's own causes (the reference controller's inputs) are not the term's
/// through it. InputError(file,
/// pointer, ...) when a node is not a variable of `scm` or the SCM has no reward variable.
std::vector<CriticInputs> scm_critic_inputs(const EnvSpec& spec, const scm::Scm& scm, const std::string& file,
                                            const std::string& pointer);

/// {"term", "observation": [feature names], "action": [dimension names]} per term.
json critic_inputs_to_json(const std::vector<CriticInputs>& inputs, const EnvSpec& spec);

/// TD3's replay memory: a ring of the last `capacity` transitions (SB3's ReplayBuffer without
/// timeout handling: the next observation of an episode's last step is its final observation).
struct ReplayBuffer {
  Eigen::Index capacity = 0;
  Eigen::Index size = 0;  ///< transitions held (≤ capacity)
  Eigen::Index next = 0;  ///< the row the next transition is written to
  Matrix obs;             ///< capacity x obs (as the actor saw them: scaled with /td3/scale_obs)
  Matrix next_obs;        ///< capacity x obs
  Matrix actions;         ///< capacity x action_size, as executed (clipped)
  Matrix rewards;         ///< capacity x terms
  Matrix terminated;      ///< capacity x 1: 1 where the step ended the MDP (no bootstrap)
  Matrix context;         ///< capacity x C: the SCM context of each state (C = 0 unless DAC's
                          ///< counterfactual transitions need it)

  void allocate(Eigen::Index capacity, Eigen::Index obs_size, Eigen::Index action_size, Eigen::Index terms,
                Eigen::Index context_size = 0);
  /// Writes one transition at `next` (overwriting the oldest once full); `context` has C entries.
  void add(const Eigen::Ref<const Eigen::RowVectorXd>& obs, const Eigen::Ref<const Eigen::RowVectorXd>& next_obs,
           const Eigen::Ref<const Eigen::RowVectorXd>& action, const Eigen::Ref<const Eigen::RowVectorXd>& rewards,
           bool terminated, const Eigen::Ref<const Eigen::RowVectorXd>& context = Eigen::RowVectorXd());
};

/// A sampled batch (B rows) and its target-smoothing noise (B x action, already clipped, in
/// half-ranges).
struct ReplayBatch {
  Matrix obs, next_obs, actions, rewards, terminated, smoothing_noise, context;
};

/// DAC's SCM counterfactual transitions (/dac/counterfactual_rows = R > 0; docs/dac.md). For the
/// first R rows of a sampled batch, a transition with an alternative action a' (uniform in the
/// bounds) is appended: the same state, next state and end flag, and per reward term k
///   r'_k = r_k + Σ_m β_km (E[n_km | do(A = a'), C = c] − E[n_km | do(A = a), C = c])
/// where n_km are the term's SCM nodes (RewardTerm::scm_variables, or the reward variables), C
/// the SCM's non-descendants of the action at the stored state, and β_k the least-squares map
/// (with an intercept) from the nodes' predictions at the executed actions to the observed term,
/// fit once on up to 4,096 stored transitions when learning starts: abduction of the term's
/// residual, then prediction under do(a'). A term whose nodes no action causes keeps r_k. The SCM
/// models no next state, so the bootstrap stays at the stored s'.
class CounterfactualTransitions {
 public:
  /// InputError(file, "/dac/counterfactual_rows", ...) when the env reports no scm_values for the
  /// SCM's context variables, or no action reaches a term.
  CounterfactualTransitions(const EnvSpec& spec, const Env& env, scm::Scm scm, std::uint64_t seed, const std::string& file);
  ~CounterfactualTransitions();

  /// C: the context columns kept per stored state.
  Eigen::Index context_size() const { return static_cast<Eigen::Index>(context_columns_.size()); }
  /// The context of one state from its env's scm_values() row.
  Eigen::RowVectorXd context(const Eigen::Ref<const Eigen::RowVectorXd>& scm_values) const;
  /// E[n | do(A = actions), C = context] for every term node: rows x nodes (terms' nodes in order).
  Matrix predict(const Matrix& context, const Matrix& actions);
  /// Fits β on up to 4,096 transitions of `replay`, drawn with `rng`.
  void fit(const ReplayBuffer& replay, Rng& rng);
  bool fitted() const { return fitted_; }
  /// R² of each term's fit (NaN for a term no action causes).
  const Eigen::VectorXd& fit_r2() const { return r2_; }
  /// Appends min(rows, batch rows) counterfactual transitions to `batch` (needs its context), the
  /// alternative actions drawn with `rng`.
  void augment(ReplayBatch& batch, Eigen::Index rows, Rng& rng);

  /// β (terms x (1 + nodes)), R² and the SCM noise stream, for checkpoints.
  json state() const;
  void restore(const json& state, const std::string& source);

 private:
  EnvSpec spec_;
  std::unique_ptr<scm::Scm> scm_;
  std::vector<int> context_columns_;          ///< into the env's scm_values()
  std::vector<std::string> context_names_, action_names_, nodes_;
  std::vector<std::vector<Eigen::Index>> term_nodes_;  ///< per term, its columns of nodes_ (empty: not caused)
  int noise_samples_ = 1;
  Rng rng_;                                   ///< the SCM's noise (never the trainer's streams)
  Matrix beta_;                               ///< terms x (1 + max nodes): intercept, then per node
  Eigen::VectorXd r2_;
  bool fitted_ = false;
};

/// The networks TD3 trains, their targets and optimizers.
struct Td3Networks {
  std::unique_ptr<ActorCritic> policy;       ///< the deterministic actor (what a run evaluates)
  nn::MLP target_actor;
  std::vector<std::array<nn::MLP, 2>> critics, target_critics;  ///< per reward term, the twins
  std::vector<nn::Parameter*> actor_parameters, critic_parameters, target_parameters;
  nn::Adam actor_optimizer, critic_optimizer;
  /// target ← τ·online + (1 − τ)·target for the actor and every critic.
  void soft_update(double tau);
};

/// The means over an iteration's gradient steps (NaN before the first).
struct Td3Losses {
  double qf1_value = 0.0, qf2_value = 0.0;  ///< Σ_k mean Q_k1 (Q_k2) over the batch
  double qf1_loss = 0.0, qf2_loss = 0.0;    ///< Σ_k mean squared TD error
  double actor_loss = 0.0;                  ///< −mean Σ_k Q_k1(s, μ(s)) over the terms an action causes (actor steps)
  std::vector<double> term_q1;              ///< mean Q_k1 per term
  bool actor_step = false;
};

/// The gradient step in a given arithmetic (float32 or float64, /policy/precision), outside the
/// tape (nn::FusedMLP); weights, gradients and Adam stay double.
class Td3Learner {
 public:
  virtual ~Td3Learner() = default;
  /// One critic step and, with `actor_step`, one actor step and the soft update.
  virtual Td3Losses step(Td3Networks& nets, const ReplayBatch& batch, bool actor_step) = 0;
};

class Td3Trainer final : public Trainer {
 public:
  /// Builds the envs, actor, critics (masked by the SCM for /algo = dac with /dac/masks = scm),
  /// targets, optimizers and the replay buffer. InputError(config file, "/algo", ...) when the
  /// env's actions are discrete or unbounded, or (masks = scm) it has no SCM to derive them from.
  Td3Trainer(const ExperimentConfig& config, ThreadPool* pool);

  MetricsRow iterate() override;
  bool finished() const override { return global_step_ >= config_.train.total_steps; }
  std::int64_t global_step() const override { return global_step_; }
  std::int64_t iteration() const override { return iteration_; }
  std::int64_t total_steps() const override { return config_.train.total_steps; }
  const ExperimentConfig& config() const override { return config_; }
  const EnvSpec& spec() const override { return envs_.spec(); }
  nn::TensorArchive checkpoint() const override;
  void restore(const nn::TensorArchive& archive, const std::string& source) override;
  json checkpoint_header() const override;

  ActorCritic& policy() { return *nets_.policy; }
  const Td3Networks& networks() const { return nets_; }
  Td3Networks& networks() { return nets_; }
  const std::vector<CriticInputs>& critic_inputs() const { return inputs_; }
  const ReplayBuffer& replay() const { return replay_; }
  const CounterfactualTransitions* counterfactual() const { return counterfactual_.get(); }
  const ObservationNormalizer& obs_scaler() const { return obs_scaler_; }
  std::int64_t gradient_steps() const { return updates_; }

  /// Samples /td3/batch_size transitions uniformly (with replacement) from the replay buffer and
  /// their smoothing noise clip(N(0, policy_noise²), ±noise_clip), from the sampling stream.
  void sample(ReplayBatch& batch);
  /// One gradient step on `batch` (iterate() takes one per vector step once learning starts):
  /// the critics, and with `actor_step` the actor and the soft update of the targets.
  Td3Losses gradient_step(const ReplayBatch& batch, bool actor_step) { return learner_->step(nets_, batch, actor_step); }

 private:
  /// One step of every env: act, step, store the transitions.
  void collect(std::vector<EpisodeRecord>& finished);

  ExperimentConfig config_;
  VectorEnv envs_;
  std::vector<CriticInputs> inputs_;
  Td3Networks nets_;
  std::unique_ptr<Td3Learner> learner_;
  ObservationNormalizer obs_scaler_;  ///< fixed bounds scaling (/td3/scale_obs), else disabled
  ReplayBuffer replay_;
  std::unique_ptr<CounterfactualTransitions> counterfactual_;  ///< /dac/counterfactual_rows > 0
  Rng action_rng_, sample_rng_;
  Matrix obs_;  ///< N x obs, scaled: what the actor acts on next
  std::int64_t global_step_ = 0;
  std::int64_t iteration_ = 0;
  std::int64_t updates_ = 0;  ///< gradient steps so far (the policy delay counts them)
  std::int64_t steps_at_start_ = 0;
  double seconds_ = 0.0;

  VectorStep step_;
  PolicyOutput acting_;
  Matrix actions_, next_obs_;
  ReplayBatch batch_;
};

}  // namespace cpo::rl
