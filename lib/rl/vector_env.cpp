#include "rl/vector_env.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <string>

#include "core/rng.hpp"

namespace cpo::rl {

std::uint64_t episode_seed(std::uint64_t base_seed, std::size_t env_index, std::uint64_t episode) {
  Rng rng = Rng::stream(base_seed, (static_cast<std::uint64_t>(env_index) << 40) ^ episode);
  return rng();
}

VectorEnv::VectorEnv(std::vector<std::unique_ptr<Env>> envs, std::uint64_t base_seed, ThreadPool* pool)
    : envs_(std::move(envs)), base_seed_(base_seed), pool_(pool) {
  if (envs_.empty()) throw std::invalid_argument("VectorEnv needs at least one env");
  const std::size_t n = envs_.size();
  episodes_.assign(n, 0);
  actions_since_reset_.assign(n, {});
  episode_returns_.assign(n, 0.0);
  episode_costs_.assign(n, 0.0);
  episode_lengths_.assign(n, 0);
  obs_.setZero(static_cast<Eigen::Index>(n), spec().observation_size());
}

void VectorEnv::reset_env(std::size_t index) {
  obs_.row(static_cast<Eigen::Index>(index)) =
      envs_[index]->reset(episode_seed(base_seed_, index, episodes_[index])).transpose();
  actions_since_reset_[index].clear();
  episode_returns_[index] = 0.0;
  episode_costs_[index] = 0.0;
  episode_lengths_[index] = 0;
}

const Eigen::MatrixXd& VectorEnv::reset() {
  for (std::size_t i = 0; i < envs_.size(); ++i) reset_env(i);
  scm_size_ = envs_.front()->scm_values().size();
  return obs_;
}

void VectorEnv::prepare_step(const Eigen::MatrixXd& actions, VectorStep& out) const {
  const auto n = static_cast<Eigen::Index>(envs_.size());
  const int action_size = spec().action_size();
  if (actions.rows() != n || actions.cols() != action_size) {
    throw std::invalid_argument("VectorEnv::step: actions must be " + std::to_string(n) + " x " +
                                std::to_string(action_size));
  }
  if (out.obs.rows() != n || out.obs.cols() != obs_.cols()) {
    out.obs.resize(n, obs_.cols());
    out.final_obs.setZero(n, obs_.cols());
    out.rewards.resize(n);
    out.costs.resize(n);
    out.reward_terms.resize(n, static_cast<Eigen::Index>(std::max<std::size_t>(spec().reward_terms.size(), 1)));
  }
  out.scm_values.resize(n, scm_size_);
  out.terminated.assign(static_cast<std::size_t>(n), false);
  out.truncated.assign(static_cast<std::size_t>(n), false);
  out.success.assign(static_cast<std::size_t>(n), false);
}

bool VectorEnv::step_env(std::size_t index, const Eigen::MatrixXd& actions, VectorStep& out) {
  const auto row = static_cast<Eigen::Index>(index);
  Env& env = *envs_[index];
  if (scm_size_ > 0) out.scm_values.row(row) = env.scm_values().transpose();
  const Eigen::VectorXd action = actions.row(row).transpose();
  const Step result = env.step(action);
  actions_since_reset_[index].insert(actions_since_reset_[index].end(), action.data(), action.data() + action.size());
  episode_returns_[index] += result.reward;
  episode_costs_[index] += result.cost;
  ++episode_lengths_[index];
  out.rewards(row) = result.reward;
  if (result.reward_terms.size() == 0 && out.reward_terms.cols() == 1) {
    out.reward_terms(row, 0) = result.reward;
  } else if (result.reward_terms.size() == out.reward_terms.cols()) {
    out.reward_terms.row(row) = result.reward_terms.transpose();
  } else {
    throw std::logic_error("env '" + spec().name + "' reported " + std::to_string(result.reward_terms.size()) +
                           " reward terms, its spec declares " + std::to_string(out.reward_terms.cols()));
  }
  out.costs(row) = result.cost;
  out.terminated[index] = result.terminated;
  out.truncated[index] = result.truncated;
  out.success[index] = result.success;
  if (result.terminated || result.truncated) {
    out.final_obs.row(row) = result.obs.transpose();
    return true;
  }
  obs_.row(row) = result.obs.transpose();
  return false;
}

void VectorEnv::run_steps(const std::function<void(std::size_t, std::size_t)>& step_range) {
  // Waking the workers costs microseconds: worth it for a physics engine, not for CartPole's
  // few flops. The first steps run inline and are timed to decide (results are the same either
  // way: each env writes only its own rows).
  if (pool_ != nullptr && use_pool_) {
    pool_->parallel_for(envs_.size(), step_range);
    return;
  }
  const auto started = std::chrono::steady_clock::now();
  step_range(0, envs_.size());
  if (pool_ != nullptr && timed_steps_ < kTimedSteps) {
    timed_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    if (++timed_steps_ == kTimedSteps) use_pool_ = timed_seconds_ / kTimedSteps > kParallelStepSeconds;
  }
}

void VectorEnv::step(const Eigen::MatrixXd& actions, VectorStep& out, std::vector<EpisodeRecord>& finished) {
  prepare_step(actions, out);
  ended_.assign(envs_.size(), 0);
  run_steps([&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) ended_[i] = step_env(i, actions, out) ? 1 : 0;
  });
  // Bookkeeping in env order on the calling thread, so `finished` has a deterministic order;
  // resets run here too (cheap next to the step, and keeps episode counters single-threaded).
  for (std::size_t i = 0; i < envs_.size(); ++i) {
    if (!ended_[i]) continue;
    finished.push_back({i, episode_returns_[i], episode_costs_[i], episode_lengths_[i], out.success[i],
                        static_cast<bool>(out.terminated[i])});
    ++episodes_[i];
    reset_env(i);
  }
  out.obs = obs_;
}

VectorEnv::State VectorEnv::state() const {
  State state;
  state.episodes = episodes_;
  state.episode_returns = episode_returns_;
  state.episode_costs = episode_costs_;
  state.episode_lengths = episode_lengths_;
  const int action_size = spec().action_size();
  for (std::size_t i = 0; i < envs_.size(); ++i) {
    const auto steps = static_cast<Eigen::Index>(actions_since_reset_[i].size()) / action_size;
    Eigen::MatrixXd actions(steps, action_size);
    for (Eigen::Index t = 0; t < steps; ++t) {
      for (int j = 0; j < action_size; ++j) actions(t, j) = actions_since_reset_[i][static_cast<std::size_t>(t * action_size + j)];
    }
    state.actions_since_reset.push_back(std::move(actions));
    state.state_hashes.push_back(envs_[i]->state_hash());
  }
  return state;
}

void VectorEnv::restore(const State& state) {
  if (state.episodes.size() != envs_.size() || state.actions_since_reset.size() != envs_.size()) {
    throw std::runtime_error("VectorEnv::restore: saved state is for " + std::to_string(state.episodes.size()) +
                             " envs, not " + std::to_string(envs_.size()));
  }
  episodes_ = state.episodes;
  for (std::size_t i = 0; i < envs_.size(); ++i) {
    reset_env(i);
    const Eigen::MatrixXd& actions = state.actions_since_reset[i];
    for (Eigen::Index t = 0; t < actions.rows(); ++t) {
      const Eigen::VectorXd action = actions.row(t).transpose();
      const Step result = envs_[i]->step(action);
      obs_.row(static_cast<Eigen::Index>(i)) = result.obs.transpose();
      actions_since_reset_[i].insert(actions_since_reset_[i].end(), action.data(), action.data() + action.size());
    }
    if (envs_[i]->state_hash() != state.state_hashes[i]) {
      throw std::runtime_error("VectorEnv::restore: replaying env " + std::to_string(i) +
                               " did not reproduce its saved state (env '" + spec().name + "' is not deterministic)");
    }
  }
  episode_returns_ = state.episode_returns;
  episode_costs_ = state.episode_costs;
  episode_lengths_ = state.episode_lengths;
  scm_size_ = envs_.front()->scm_values().size();
}

}  // namespace cpo::rl
