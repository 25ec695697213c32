#include "rl/rollout.hpp"

namespace cpo::rl {

void RolloutBuffer::allocate(Eigen::Index steps, Eigen::Index envs, Eigen::Index obs_size, Eigen::Index action_size,
                             Eigen::Index scm_size, const std::vector<Eigen::Index>& hidden_sizes) {
  num_steps = steps;
  num_envs = envs;
  const Eigen::Index samples = steps * envs;
  obs.setZero(samples, obs_size);
  actions.setZero(samples, action_size);
  for (Matrix* scalar : {&log_probs, &values, &rewards, &raw_rewards, &costs, &terminated, &truncated, &final_values,
                         &episode_starts, &advantages, &returns}) {
    scalar->setZero(steps, envs);
  }
  hidden.resize(hidden_sizes.size());
  for (std::size_t layer = 0; layer < hidden_sizes.size(); ++layer) hidden[layer].setZero(samples, hidden_sizes[layer]);
  scm_values.setZero(samples, scm_size);
}

void compute_gae(const Matrix& rewards, const Matrix& values, const Matrix& terminated, const Matrix& truncated,
                 const Matrix& final_values, const Eigen::VectorXd& last_values, double gamma, double gae_lambda,
                 Matrix& advantages, Matrix& returns) {
  const Eigen::Index steps = rewards.rows();
  const Eigen::Index envs = rewards.cols();
  advantages.resize(steps, envs);
  for (Eigen::Index i = 0; i < envs; ++i) {
    double next_advantage = 0.0;
    for (Eigen::Index t = steps - 1; t >= 0; --t) {
      const bool ended = terminated(t, i) != 0.0 || truncated(t, i) != 0.0;
      double next_value = t + 1 < steps ? values(t + 1, i) : last_values(i);
      if (truncated(t, i) != 0.0) next_value = final_values(t, i);
      if (terminated(t, i) != 0.0) next_value = 0.0;
      const double delta = rewards(t, i) + gamma * next_value - values(t, i);
      next_advantage = delta + (ended ? 0.0 : gamma * gae_lambda * next_advantage);
      advantages(t, i) = next_advantage;
    }
  }
  returns = advantages + values;
}

}  // namespace cpo::rl
