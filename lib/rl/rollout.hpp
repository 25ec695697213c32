#pragma once
/// The rollout buffer of one PPO iteration (num_steps x num_envs transitions) and GAE.
/// Rows of the per-sample matrices are indexed t·N + i (step t, env i); T x N matrices hold
/// one scalar per transition.
#include <Eigen/Core>
#include <vector>

namespace cpo::rl {

using Matrix = Eigen::MatrixXd;

struct RolloutBuffer {
  Eigen::Index num_steps = 0;  ///< T
  Eigen::Index num_envs = 0;   ///< N

  Matrix obs;            ///< T·N x obs: normalized observations the policy saw
  Matrix actions;        ///< T·N x action_size: as sampled (continuous: before clipping)
  Matrix log_probs;      ///< T x N: log π_old(a|s)
  Matrix values;         ///< T x N: V_old(s)
  Matrix rewards;        ///< T x N: rewards as trained on (scaled when reward scaling is on)
  Matrix raw_rewards;    ///< T x N: the env's rewards
  Matrix costs;          ///< T x N: the env's costs
  Matrix terminated;     ///< T x N: 1 where the step ended the MDP
  Matrix truncated;      ///< T x N: 1 where the step was cut by a time limit (and not terminated)
  Matrix final_values;   ///< T x N: V(final observation) where truncated, else 0
  Matrix episode_starts; ///< T x N: 1 where obs row t is the first of an episode (GRU resets)
  std::vector<Matrix> hidden;  ///< recurrent policies: per layer T·N x H, the state before step t
  Matrix scm_values;     ///< T·N x S: each env's scm_values() at the step (S = 0 without SCM)
  Matrix advantages;     ///< T x N: GAE, then any advantage correction (what the loss uses)
  Matrix returns;        ///< T x N: value targets A_GAE + V (never corrected)

  /// Shapes every matrix for T steps of N envs; zeroes them.
  void allocate(Eigen::Index num_steps, Eigen::Index num_envs, Eigen::Index obs_size, Eigen::Index action_size,
                Eigen::Index scm_size, const std::vector<Eigen::Index>& hidden_sizes);
  /// The row of transition (t, i) in the per-sample matrices.
  Eigen::Index row(Eigen::Index t, Eigen::Index i) const { return t * num_envs + i; }
};

/// GAE(γ, λ) (Schulman et al. 2016) over a T x N rollout, writing `advantages` and
/// `returns = advantages + values`. The value of the state after step t is
///   0 when terminated(t), final_values(t) when truncated(t) (the bootstrap from the final
///   observation), values(t+1) otherwise, and last_values for t = T-1;
/// the λ-recursion is cut at every episode end (terminated or truncated).
void compute_gae(const Matrix& rewards, const Matrix& values, const Matrix& terminated, const Matrix& truncated,
                 const Matrix& final_values, const Eigen::VectorXd& last_values, double gamma, double gae_lambda,
                 Matrix& advantages, Matrix& returns);

}  // namespace cpo::rl
