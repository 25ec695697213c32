#include <cmath>

#include "core/error.hpp"
#include "core/json.hpp"
#include "rl/ppo.hpp"

// PpoTrainer's checkpoint I/O (declared in ppo.hpp) and the spec written into its header.
namespace cpo::rl {

namespace {
Matrix column(const Eigen::VectorXd& vector) { return vector; }
}  // namespace

json spec_to_json(const EnvSpec& spec) {
  auto features = [](const std::vector<Feature>& list) {
    json out = json::array();
    for (const Feature& f : list) {
      // JSON has no infinity: unbounded sides are written as null.
      out.push_back({{"name", f.name},
                     {"low", std::isfinite(f.low) ? json(f.low) : json(nullptr)},
                     {"high", std::isfinite(f.high) ? json(f.high) : json(nullptr)},
                     {"scm_variable", f.scm_variable}});
    }
    return out;
  };
  return {{"name", spec.name},
          {"observation", features(spec.observation)},
          {"action_kind", spec.action_kind == ActionKind::discrete ? "discrete" : "continuous"},
          {"action", features(spec.action)},
          {"action_count", spec.action_count},
          {"max_episode_steps", spec.max_episode_steps},
          {"conditions", spec.conditions}};
}

nn::TensorArchive PpoTrainer::checkpoint() const {
  nn::TensorArchive archive;
  store_parameters(archive, parameters_);
  store_adam(archive, optimizer_, parameters_, "adam");
  archive.tensors["obs_norm/mean"] = column(obs_normalizer_.stats.mean);
  archive.tensors["obs_norm/var"] = column(obs_normalizer_.stats.var);
  archive.tensors["reward_norm/mean"] = column(reward_scaler_.stats.mean);
  archive.tensors["reward_norm/var"] = column(reward_scaler_.stats.var);
  archive.tensors["reward_norm/returns"] = column(reward_scaler_.discounted_returns);
  archive.tensors["rollout/next_obs"] = next_obs_;
  archive.tensors["rollout/next_episode_starts"] = next_episode_starts_;
  for (std::size_t layer = 0; layer < hidden_.size(); ++layer) {
    archive.tensors["rollout/hidden/" + std::to_string(layer)] = hidden_[layer];
  }
  archive.meta["trainer"] = {{"format_version", kCheckpointFormatVersion},
                               {"env", config_.env.name},
                               {"global_step", global_step_},
                               {"iteration", iteration_},
                               {"rng_action", rng_to_json(action_rng_)},
                               {"rng_shuffle", rng_to_json(shuffle_rng_)},
                               {"obs_norm_count", obs_normalizer_.stats.count},
                               {"reward_norm_count", reward_scaler_.stats.count}};
  store_env_states(envs_, archive);
  archive.meta["header"] = checkpoint_header();
  if (correction_) correction_->save_state(archive);
  return archive;
}

json PpoTrainer::checkpoint_header() const {
  return {{"format_version", kCheckpointFormatVersion},
          {"env", config_.env.name},
          {"condition", envs_.env(0).condition()},
          {"spec", spec_to_json(envs_.spec())},
          {"policy", config_.resolved.at("policy")},
          {"global_step", global_step_},
          {"iteration", iteration_}};
}

void PpoTrainer::restore(const nn::TensorArchive& archive, const std::string& source) {
  const json& meta = archive.meta;
  if (json_at_or<json>(meta, "/trainer/format_version", json(), source) != json(kCheckpointFormatVersion)) {
    throw InputError(source, "/trainer/format_version",
                     "a PPO checkpoint of format version " + std::to_string(kCheckpointFormatVersion));
  }
  if (const auto env = json_at<std::string>(meta, "/trainer/env", source); env != config_.env.name) {
    throw InputError(source, "/trainer/env", "a checkpoint of env '" + config_.env.name + "', not '" + env + "'");
  }
  nn::restore_parameters(archive, parameters_, source);
  nn::restore_adam(archive, optimizer_, parameters_, "adam", source);
  auto read_vector = [&](const std::string& name, Eigen::VectorXd& destination) {
    destination = nn::require_tensor(archive, name, destination.size(), 1, source).col(0);
  };
  auto read_matrix = [&](const std::string& name, Matrix& destination) {
    destination = nn::require_tensor(archive, name, destination.rows(), destination.cols(), source);
  };
  read_vector("obs_norm/mean", obs_normalizer_.stats.mean);
  read_vector("obs_norm/var", obs_normalizer_.stats.var);
  read_vector("reward_norm/mean", reward_scaler_.stats.mean);
  read_vector("reward_norm/var", reward_scaler_.stats.var);
  read_vector("reward_norm/returns", reward_scaler_.discounted_returns);
  obs_normalizer_.stats.count = json_at<double>(meta, "/trainer/obs_norm_count", source);
  reward_scaler_.stats.count = json_at<double>(meta, "/trainer/reward_norm_count", source);
  read_matrix("rollout/next_obs", next_obs_);
  read_matrix("rollout/next_episode_starts", next_episode_starts_);
  for (std::size_t layer = 0; layer < hidden_.size(); ++layer) {
    read_matrix("rollout/hidden/" + std::to_string(layer), hidden_[layer]);
  }
  restore_env_states(archive, envs_, source);
  action_rng_ = rng_from_json(meta, "/trainer/rng_action", source);
  shuffle_rng_ = rng_from_json(meta, "/trainer/rng_shuffle", source);
  global_step_ = json_at<std::int64_t>(meta, "/trainer/global_step", source);
  iteration_ = json_at<std::int64_t>(meta, "/trainer/iteration", source);
  steps_at_start_ = global_step_;
  seconds_ = 0.0;
  if (correction_) correction_->load_state(archive, source);
}

}  // namespace cpo::rl
