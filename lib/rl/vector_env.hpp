#pragma once
/// N copies of an env stepped together on a ThreadPool, with Gymnasium's auto-reset: when an
/// episode ends, the final observation is kept (to bootstrap on truncation) and the env is reset
/// with a seed derived from (base seed, env index, episode number of that env). The result for a
/// seed does not depend on the thread count: each env writes only its own rows.
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "core/thread_pool.hpp"
#include "rl/env.hpp"

namespace cpo::rl {

/// The reset seed of episode `episode` of env `env_index` under `base_seed`.
std::uint64_t episode_seed(std::uint64_t base_seed, std::size_t env_index, std::uint64_t episode);

/// What one step of all envs produced; row i belongs to env i.
struct VectorStep {
  Eigen::MatrixXd obs;         ///< N x obs: the next observation (the first of a new episode after a reset)
  Eigen::MatrixXd final_obs;   ///< N x obs: the last observation of an episode that just ended (else unchanged)
  Eigen::VectorXd rewards;     ///< N
  Eigen::VectorXd costs;       ///< N
  Eigen::MatrixXd reward_terms;  ///< N x K: each env's reward as its spec's K reward terms (K = 1: the reward)
  std::vector<bool> terminated, truncated, success;  ///< N each
  Eigen::MatrixXd scm_values;  ///< N x S: each env's scm_values() before the step (S = 0 without SCM)
};

/// A finished episode, as RecordEpisodeStatistics reports it.
struct EpisodeRecord {
  std::size_t env_index = 0;
  double episode_return = 0.0;  ///< undiscounted sum of env rewards
  double episode_cost = 0.0;
  int length = 0;
  bool success = false;
  bool terminated = false;
};

class VectorEnv {
 public:
  /// Takes ownership of `envs` (all of one spec). `pool` may be null (steps run inline) and must
  /// outlive this object; it is used once the first steps show that an env step is costly
  /// enough (> 50 µs for all envs) to gain from threads.
  VectorEnv(std::vector<std::unique_ptr<Env>> envs, std::uint64_t base_seed, ThreadPool* pool);

  const EnvSpec& spec() const { return envs_.front()->spec(); }
  std::size_t size() const { return envs_.size(); }
  Env& env(std::size_t index) { return *envs_[index]; }
  const Env& env(std::size_t index) const { return *envs_[index]; }

  /// Resets every env at its current episode number; returns the N x obs observations.
  const Eigen::MatrixXd& reset();
  /// Steps env i with row i of `actions` (N x action_size), auto-resetting ended episodes.
  /// Episodes that ended are appended to `finished`.
  void step(const Eigen::MatrixXd& actions, VectorStep& out, std::vector<EpisodeRecord>& finished);
  /// The current observations (N x obs).
  const Eigen::MatrixXd& observations() const { return obs_; }
  /// Number of SCM values each env reports (0 for envs without an SCM).
  Eigen::Index scm_size() const { return scm_size_; }

  /// Everything needed to rebuild the envs' exact states: per env the episode number, the
  /// actions taken since its last reset (replayed on restore), the running episode statistics
  /// and the state hash to verify the replay.
  struct State {
    std::vector<std::uint64_t> episodes;
    std::vector<Eigen::MatrixXd> actions_since_reset;  ///< per env: steps x action_size
    std::vector<double> episode_returns, episode_costs;
    std::vector<int> episode_lengths;
    std::vector<std::uint64_t> state_hashes;
  };
  State state() const;
  /// Rebuilds the states by reset + replay; throws std::runtime_error if a replay does not
  /// reproduce the recorded state hash (the env is not deterministic).
  void restore(const State& state);

 private:
  void reset_env(std::size_t index);
  /// Checks the actions' shape and sizes `out` for this step.
  void prepare_step(const Eigen::MatrixXd& actions, VectorStep& out) const;
  /// Steps env `index` with its row of `actions`, writing its row of `out`; true when its
  /// episode ended (the final observation is then in out.final_obs).
  bool step_env(std::size_t index, const Eigen::MatrixXd& actions, VectorStep& out);
  /// Runs step_range over every env, inline or on the pool (decided by timing the first steps).
  void run_steps(const std::function<void(std::size_t, std::size_t)>& step_range);

  std::vector<std::unique_ptr<Env>> envs_;
  std::uint64_t base_seed_;
  ThreadPool* pool_;
  Eigen::MatrixXd obs_;
  Eigen::Index scm_size_ = 0;
  std::vector<std::uint64_t> episodes_;
  std::vector<std::vector<double>> actions_since_reset_;  // flattened steps x action_size
  std::vector<double> episode_returns_, episode_costs_;
  std::vector<int> episode_lengths_;
  // Parallel stepping is switched on after kTimedSteps inline steps if one took longer than
  // kParallelStepSeconds on average.
  static constexpr int kTimedSteps = 32;
  static constexpr double kParallelStepSeconds = 50e-6;
  int timed_steps_ = 0;
  double timed_seconds_ = 0.0;
  bool use_pool_ = false;
  std::vector<char> ended_;  // per env: its episode ended in this step
};

}  // namespace cpo::rl
