#include "rl/ppo_loss.hpp"

#include <cmath>

namespace cpo::rl {

void normalize_advantages(std::span<Matrix* const> parts) {
  double sum = 0.0, count = 0.0;
  for (const Matrix* part : parts) {
    sum += part->sum();
    count += static_cast<double>(part->size());
  }
  if (count <= 1.0) return;
  const double mean = sum / count;
  double squares = 0.0;
  for (const Matrix* part : parts) squares += (part->array() - mean).square().sum();
  const double sd = std::sqrt(squares / (count - 1.0));  // torch's Tensor.std(): the unbiased (n − 1) estimate
  for (Matrix* part : parts) *part = (part->array() - mean) / (sd + 1e-8);
}

PpoLoss ppo_loss(nn::Tape& tape, const PolicyEvaluation& evaluation, const MinibatchTargets& targets,
                 const PpoConfig& config) {
  Matrix advantages = targets.advantages;
  if (config.norm_adv) {
    Matrix* parts[] = {&advantages};
    normalize_advantages(parts);
  }
  PpoLoss result;
  const nn::Var log_ratio = evaluation.log_probs - tape.constant(targets.old_log_probs);
  const nn::Var ratio = nn::exp(log_ratio);
  {
    const Eigen::ArrayXXd lr = log_ratio.value().array();
    const Eigen::ArrayXXd r = ratio.value().array();
    result.old_approx_kl = (-lr).mean();
    result.approx_kl = ((r - 1.0) - lr).mean();
    result.clipfrac = ((r - 1.0).abs() > config.clip_coef).cast<double>().mean();
  }
  const nn::Var negative_advantages = tape.constant(-advantages);
  const nn::Var pg_loss1 = nn::mul(negative_advantages, ratio);
  const nn::Var pg_loss2 =
      nn::mul(negative_advantages, nn::clamp(ratio, 1.0 - config.clip_coef, 1.0 + config.clip_coef));
  const nn::Var pg_loss = nn::mean(nn::maximum(pg_loss1, pg_loss2));

  const nn::Var returns = tape.constant(targets.returns);
  const nn::Var v_loss_unclipped = nn::square(evaluation.values - returns);
  nn::Var v_loss;
  if (config.clip_vloss) {
    const nn::Var old_values = tape.constant(targets.old_values);
    const nn::Var v_clipped =
        old_values + nn::clamp(evaluation.values - old_values, -config.clip_coef, config.clip_coef);
    v_loss = 0.5 * nn::mean(nn::maximum(v_loss_unclipped, nn::square(v_clipped - returns)));
  } else {
    v_loss = 0.5 * nn::mean(v_loss_unclipped);
  }
  const nn::Var entropy_loss = nn::mean(evaluation.entropy);
  result.loss = pg_loss - config.ent_coef * entropy_loss + config.vf_coef * v_loss;
  result.policy_loss = pg_loss.item();
  result.value_loss = v_loss.item();
  result.entropy = entropy_loss.item();
  return result;
}

double explained_variance(const Matrix& predictions, const Matrix& targets) {
  const double n = static_cast<double>(targets.size());
  const double target_mean = targets.mean();
  const double target_var = (targets.array() - target_mean).square().sum() / n;
  if (target_var == 0.0) return std::numeric_limits<double>::quiet_NaN();
  const Eigen::ArrayXXd residual = (targets - predictions).array();
  const double residual_var = (residual - residual.mean()).square().sum() / n;
  return 1.0 - residual_var / target_var;
}

}  // namespace cpo::rl
