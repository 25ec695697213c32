#pragma once
/// Running normalization as in Gymnasium's NormalizeObservation / NormalizeReward wrappers
/// (used by CleanRL's continuous PPO): Welford-style merged batch moments, normalized values
/// clipped to ±clip.
#include <Eigen/Core>
#include <vector>

namespace cpo::rl {

/// Running mean and variance of vectors (one column per feature), merged batch by batch
/// (Chan et al.'s parallel algorithm). `count` starts at 1e-4 as in Gymnasium.
struct RunningMeanStd {
  Eigen::VectorXd mean;
  Eigen::VectorXd var;
  double count = 1e-4;

  RunningMeanStd() = default;
  /// Zero mean, unit variance for `size` features.
  explicit RunningMeanStd(Eigen::Index size);
  /// Merges the moments of the rows of `batch` (B x size).
  void update(const Eigen::MatrixXd& batch);
};

/// Observation normalization: (obs - mean) / sqrt(var + 1e-8), clipped to ±clip.
struct ObservationNormalizer {
  RunningMeanStd stats;
  double clip = 10.0;
  bool enabled = true;

  ObservationNormalizer() = default;
  ObservationNormalizer(Eigen::Index size, bool enabled, double clip = 10.0);
  /// Updates the statistics with `raw` (B x obs) when enabled (training only) and writes the
  /// normalized rows into `normalized`; disabled, it copies.
  void update_and_normalize(const Eigen::MatrixXd& raw, Eigen::MatrixXd& normalized);
  /// Normalizes with the frozen statistics (evaluation, bootstrap values).
  Eigen::MatrixXd normalize(const Eigen::MatrixXd& raw) const;
};

/// Reward scaling by the running std of the discounted return (NormalizeReward): per env
/// G ← γ·G·(1 − terminated) + r, the variance of G is tracked, r / sqrt(var + 1e-8) is clipped.
struct RewardScaler {
  RunningMeanStd stats{1};
  Eigen::VectorXd discounted_returns;  ///< one per env
  double gamma = 0.99;
  double clip = 10.0;
  bool enabled = false;

  RewardScaler() = default;
  RewardScaler(Eigen::Index envs, double gamma, bool enabled, double clip = 10.0);
  /// Scales one step's rewards of all envs (in place), updating the statistics.
  void update_and_scale(Eigen::VectorXd& rewards, const std::vector<bool>& terminated);
};

}  // namespace cpo::rl
