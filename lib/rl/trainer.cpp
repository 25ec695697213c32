#include "rl/trainer.hpp"

#include <limits>
#include <numeric>

#include "core/error.hpp"

namespace cpo::rl {

void Trainer::save_checkpoint(const RunDir& run) const {
  const nn::TensorArchive archive = checkpoint();
  nn::save_archive(run.checkpoint_bin(), archive);
  write_json_atomic(run.checkpoint_json(), archive.meta.at("header"));
}

std::vector<std::unique_ptr<Env>> make_experiment_envs(const ExperimentConfig& config) {
  std::vector<std::unique_ptr<Env>> envs;
  for (int i = 0; i < config.train.num_envs; ++i) envs.push_back(make_experiment_env(config));
  return envs;
}

double mean_or_nan(const std::vector<double>& values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  return std::accumulate(values.begin(), values.end(), 0.0) / static_cast<double>(values.size());
}

void store_env_states(const VectorEnv& envs, nn::TensorArchive& archive) {
  const VectorEnv::State state = envs.state();
  for (std::size_t i = 0; i < state.actions_since_reset.size(); ++i) {
    archive.tensors["envs/" + std::to_string(i) + "/actions"] = state.actions_since_reset[i];
  }
  json& trainer = archive.meta["trainer"];
  trainer["env_episodes"] = state.episodes;
  trainer["env_episode_returns"] = state.episode_returns;
  trainer["env_episode_costs"] = state.episode_costs;
  trainer["env_episode_lengths"] = state.episode_lengths;
  trainer["env_state_hashes"] = state.state_hashes;
}

void restore_env_states(const nn::TensorArchive& archive, VectorEnv& envs, const std::string& source) {
  const json& meta = archive.meta;
  VectorEnv::State state;
  state.episodes = json_at<std::vector<std::uint64_t>>(meta, "/trainer/env_episodes", source);
  state.episode_returns = json_at<std::vector<double>>(meta, "/trainer/env_episode_returns", source);
  state.episode_costs = json_at<std::vector<double>>(meta, "/trainer/env_episode_costs", source);
  state.episode_lengths = json_at<std::vector<int>>(meta, "/trainer/env_episode_lengths", source);
  state.state_hashes = json_at<std::vector<std::uint64_t>>(meta, "/trainer/env_state_hashes", source);
  for (const std::size_t size : {state.episode_returns.size(), state.episode_costs.size(),
                                 state.episode_lengths.size(), state.state_hashes.size()}) {
    if (size != envs.size() || state.episodes.size() != envs.size()) {
      throw InputError(source, "/trainer/env_episodes", "the state of " + std::to_string(envs.size()) + " envs");
    }
  }
  for (std::size_t i = 0; i < state.episodes.size(); ++i) {
    const std::string name = "envs/" + std::to_string(i) + "/actions";
    const auto found = archive.tensors.find(name);
    if (found == archive.tensors.end()) throw InputError(source, "tensor " + name, "the actions since reset of env " + std::to_string(i));
    state.actions_since_reset.push_back(found->second);
  }
  envs.restore(state);
}

MetricsRow episode_metrics(const std::vector<EpisodeRecord>& finished) {
  std::vector<double> returns, lengths, costs, successes;
  for (const EpisodeRecord& episode : finished) {
    returns.push_back(episode.episode_return);
    lengths.push_back(episode.length);
    costs.push_back(episode.episode_cost);
    successes.push_back(episode.success ? 1.0 : 0.0);
  }
  return {{"charts/episodic_return", mean_or_nan(returns)},
          {"charts/episodic_length", mean_or_nan(lengths)},
          {"charts/episodic_cost", mean_or_nan(costs)},
          {"charts/success_rate", mean_or_nan(successes)},
          {"charts/episodes", static_cast<double>(finished.size())}};
}

}  // namespace cpo::rl
