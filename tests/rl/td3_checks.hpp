#pragma once
// Checks of a Td3Trainer shared by the TD3 tests and the driving tier's DAC tests.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "rl/td3.hpp"

namespace cpo::rl::testing {

inline std::vector<nn::Matrix> values(const std::vector<nn::Parameter*>& parameters) {
  std::vector<nn::Matrix> out;
  for (const nn::Parameter* parameter : parameters) out.push_back(parameter->value);
  return out;
}

inline std::vector<nn::Matrix> values(const std::vector<nn::Parameter*>& a, const std::vector<nn::Parameter*>& b) {
  std::vector<nn::Matrix> out = values(a);
  for (const nn::Matrix& m : values(b)) out.push_back(m);
  return out;
}

/// −mean over the batch of Σ_k Q_k1 at the actor's own action, on the critics' inputs, in double
/// with the networks' no-grad path: the actor loss the learner differentiates.
inline double actor_objective(Td3Trainer& trainer, const Matrix& obs) {
  Td3Networks& nets = trainer.networks();
  nn::Workspace workspace;
  const Matrix action = trainer.policy().squash(trainer.policy().actor_network().infer(obs, workspace));
  double loss = 0.0;
  for (std::size_t k = 0; k < trainer.critic_inputs().size(); ++k) {
    const CriticInputs& inputs = trainer.critic_inputs()[k];
    if (inputs.action.empty()) continue;
    Matrix x(obs.rows(), inputs.width());
    Eigen::Index column = 0;
    for (const Eigen::Index i : inputs.observation) x.col(column++) = obs.col(i);
    for (const Eigen::Index j : inputs.action) x.col(column++) = action.col(j);
    loss -= nets.critics[k][0].infer(x, workspace).mean();
  }
  return loss;
}

/// The largest relative error between the actor gradient of one gradient step and central
/// differences of actor_objective at the critics that step used (float64 arithmetic).
inline double actor_gradient_error(Td3Trainer& trainer) {
  ReplayBatch batch;
  trainer.sample(batch);
  Td3Networks& nets = trainer.networks();
  const std::vector<nn::Matrix> before = values(nets.actor_parameters);
  trainer.gradient_step(batch, true);
  std::vector<nn::Matrix> analytic;
  for (nn::Parameter* parameter : nets.actor_parameters) analytic.push_back(parameter->grad);
  for (std::size_t p = 0; p < before.size(); ++p) nets.actor_parameters[p]->value = before[p];
  double worst = 0.0, largest = 0.0;
  for (std::size_t p = 0; p < before.size(); ++p) {
    largest = std::max(largest, analytic[p].cwiseAbs().maxCoeff());
    nn::Matrix& value = nets.actor_parameters[p]->value;
    for (Eigen::Index e = 0; e < std::min<Eigen::Index>(value.size(), 24); ++e) {
      const double original = value.data()[e], h = 1e-6;
      value.data()[e] = original + h;
      const double up = actor_objective(trainer, batch.obs);
      value.data()[e] = original - h;
      const double down = actor_objective(trainer, batch.obs);
      value.data()[e] = original;
      worst = std::max(worst, std::abs((up - down) / (2 * h) - analytic[p].data()[e]));
    }
  }
  EXPECT_GT(largest, 0.0);
  return worst / largest;
}

}  // namespace cpo::rl::testing
