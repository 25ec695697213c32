#include "rl/normalize.hpp"

#include <cmath>

namespace cpo::rl {

namespace {
constexpr double kVarianceEpsilon = 1e-8;
}

RunningMeanStd::RunningMeanStd(Eigen::Index size)
    : mean(Eigen::VectorXd::Zero(size)), var(Eigen::VectorXd::Ones(size)) {}

void RunningMeanStd::update(const Eigen::MatrixXd& batch) {
  const auto batch_count = static_cast<double>(batch.rows());
  if (batch_count == 0) return;
  const Eigen::VectorXd batch_mean = batch.colwise().mean().transpose();
  // Population variance of the batch (numpy's np.var, ddof 0).
  const Eigen::VectorXd batch_var =
      (batch.rowwise() - batch_mean.transpose()).array().square().colwise().sum().transpose() / batch_count;
  const Eigen::VectorXd delta = batch_mean - mean;
  const double total = count + batch_count;
  mean += delta * (batch_count / total);
  const Eigen::VectorXd m2 = var * count + batch_var * batch_count +
                             delta.array().square().matrix() * (count * batch_count / total);
  var = m2 / total;
  count = total;
}

ObservationNormalizer::ObservationNormalizer(Eigen::Index size, bool enabled_, double clip_)
    : stats(size), clip(clip_), enabled(enabled_) {}

void ObservationNormalizer::update_and_normalize(const Eigen::MatrixXd& raw, Eigen::MatrixXd& normalized) {
  if (!enabled) {
    normalized = raw;
    return;
  }
  stats.update(raw);
  normalized = normalize(raw);
}

Eigen::MatrixXd ObservationNormalizer::normalize(const Eigen::MatrixXd& raw) const {
  if (!enabled) return raw;
  const Eigen::RowVectorXd scale = (stats.var.array() + kVarianceEpsilon).rsqrt().matrix().transpose();
  return ((raw.rowwise() - stats.mean.transpose()).array().rowwise() * scale.array()).cwiseMax(-clip).cwiseMin(clip);
}

RewardScaler::RewardScaler(Eigen::Index envs, double gamma_, bool enabled_, double clip_)
    : discounted_returns(Eigen::VectorXd::Zero(envs)), gamma(gamma_), clip(clip_), enabled(enabled_) {}

void RewardScaler::update_and_scale(Eigen::VectorXd& rewards, const std::vector<bool>& terminated) {
  if (!enabled) return;
  for (Eigen::Index i = 0; i < rewards.size(); ++i) {
    const double keep = terminated[static_cast<std::size_t>(i)] ? 0.0 : 1.0;
    discounted_returns(i) = discounted_returns(i) * gamma * keep + rewards(i);
  }
  stats.update(discounted_returns);
  const double scale = 1.0 / std::sqrt(stats.var(0) + kVarianceEpsilon);
  rewards = (rewards * scale).cwiseMax(-clip).cwiseMin(clip);
}

}  // namespace cpo::rl
