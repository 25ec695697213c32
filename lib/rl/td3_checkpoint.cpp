#include "core/error.hpp"
#include "core/json.hpp"
#include "rl/checkpoint_format.hpp"
#include "rl/td3.hpp"

// Td3Trainer's checkpoint I/O (declared in td3.hpp): the same archive format as PPO's, with the
// target networks, both Adam states, the replay buffer and the two RNG streams.
namespace cpo::rl {

namespace {
Matrix column(const Eigen::VectorXd& vector) { return vector; }

/// Every network parameter, online and target, in a fixed order.
std::vector<nn::Parameter*> all_parameters(const Td3Networks& nets) {
  std::vector<nn::Parameter*> all = nets.actor_parameters;
  all.insert(all.end(), nets.critic_parameters.begin(), nets.critic_parameters.end());
  all.insert(all.end(), nets.target_parameters.begin(), nets.target_parameters.end());
  return all;
}

constexpr const char* kReplayTensors[] = {"obs", "next_obs", "actions", "rewards", "terminated", "context"};

/// The replay matrix `name` (const or not, like `replay`).
template <class Buffer>
auto& replay_matrix(Buffer& replay, std::string_view name) {
  if (name == "obs") return replay.obs;
  if (name == "next_obs") return replay.next_obs;
  if (name == "actions") return replay.actions;
  if (name == "rewards") return replay.rewards;
  if (name == "context") return replay.context;
  return replay.terminated;
}
}  // namespace

nn::TensorArchive Td3Trainer::checkpoint() const {
  nn::TensorArchive archive;
  const std::vector<nn::Parameter*> parameters = all_parameters(nets_);
  store_parameters(archive, parameters);
  store_adam(archive, nets_.actor_optimizer, nets_.actor_parameters, "adam/actor");
  store_adam(archive, nets_.critic_optimizer, nets_.critic_parameters, "adam/critic");
  archive.tensors["obs_norm/mean"] = column(obs_scaler_.stats.mean);
  archive.tensors["obs_norm/var"] = column(obs_scaler_.stats.var);
  archive.tensors["rollout/next_obs"] = obs_;
  // The ring's filled rows only (all of them once it has wrapped).
  for (const char* name : kReplayTensors) {
    if (replay_matrix(replay_, name).cols() == 0) continue;  // no context without counterfactuals
    archive.tensors[std::string("replay/") + name] = replay_matrix(replay_, name).topRows(replay_.size);
  }
  archive.meta["trainer"] = {{"format_version", kCheckpointFormatVersion},
                               {"algo", to_string(config_.algo)},
                               {"env", config_.env.name},
                               {"global_step", global_step_},
                               {"iteration", iteration_},
                               {"gradient_steps", updates_},
                               {"rng_action", rng_to_json(action_rng_)},
                               {"rng_sample", rng_to_json(sample_rng_)},
                               {"obs_norm_count", obs_scaler_.stats.count},
                               {"replay_size", replay_.size},
                               {"replay_next", replay_.next}};
  if (counterfactual_) archive.meta["trainer"]["counterfactual"] = counterfactual_->state();
  store_env_states(envs_, archive);
  archive.meta["header"] = checkpoint_header();
  return archive;
}

json Td3Trainer::checkpoint_header() const {
  json terms = json::array();
  for (const CriticInputs& input : inputs_) terms.push_back(input.term);
  return {{"format_version", kCheckpointFormatVersion},
          {"algo", to_string(config_.algo)},
          {"env", config_.env.name},
          {"condition", envs_.env(0).condition()},
          {"spec", spec_to_json(envs_.spec())},
          {"policy", config_.resolved.at("policy")},
          {"reward_terms", terms},
          {"critic_inputs", critic_inputs_to_json(inputs_, envs_.spec())},
          {"global_step", global_step_},
          {"iteration", iteration_}};
}

void Td3Trainer::restore(const nn::TensorArchive& archive, const std::string& source) {
  const json& meta = archive.meta;
  const std::string algo = to_string(config_.algo);
  if (json_at_or<json>(meta, "/trainer/format_version", json(), source) != json(kCheckpointFormatVersion) ||
      json_at_or<std::string>(meta, "/trainer/algo", "ppo", source) != algo) {
    throw InputError(source, "/trainer/algo",
                     "a " + algo + " checkpoint of format version " + std::to_string(kCheckpointFormatVersion));
  }
  if (const auto env = json_at<std::string>(meta, "/trainer/env", source); env != config_.env.name) {
    throw InputError(source, "/trainer/env", "a checkpoint of env '" + config_.env.name + "', not '" + env + "'");
  }
  nn::restore_parameters(archive, all_parameters(nets_), source);
  nn::restore_adam(archive, nets_.actor_optimizer, nets_.actor_parameters, "adam/actor", source);
  nn::restore_adam(archive, nets_.critic_optimizer, nets_.critic_parameters, "adam/critic", source);
  obs_ = nn::require_tensor(archive, "rollout/next_obs", obs_.rows(), obs_.cols(), source);

  const auto size = json_at<Eigen::Index>(meta, "/trainer/replay_size", source);
  const auto next = json_at<Eigen::Index>(meta, "/trainer/replay_next", source);
  if (size < 0 || size > replay_.capacity || next < 0 || next >= replay_.capacity ||
      (size < replay_.capacity && next != size)) {
    throw InputError(source, "/trainer/replay_size",
                     "a replay state within the buffer's capacity of " + std::to_string(replay_.capacity) + " transitions");
  }
  for (const char* name : kReplayTensors) {
    Matrix& destination = replay_matrix(replay_, name);
    if (destination.cols() == 0) continue;
    destination.topRows(size) =
        nn::require_tensor(archive, std::string("replay/") + name, size, destination.cols(), source);
  }
  replay_.size = size;
  replay_.next = next;

  if (counterfactual_) {
    if (!meta.contains("trainer") || !meta["trainer"].contains("counterfactual"))
      throw InputError(source, "/trainer/counterfactual", "the state of DAC's counterfactual transitions (/dac/counterfactual_rows > 0)");
    counterfactual_->restore(meta["trainer"]["counterfactual"], source);
  }
  restore_env_states(archive, envs_, source);
  action_rng_ = rng_from_json(meta, "/trainer/rng_action", source);
  sample_rng_ = rng_from_json(meta, "/trainer/rng_sample", source);
  global_step_ = json_at<std::int64_t>(meta, "/trainer/global_step", source);
  iteration_ = json_at<std::int64_t>(meta, "/trainer/iteration", source);
  updates_ = json_at<std::int64_t>(meta, "/trainer/gradient_steps", source);
  steps_at_start_ = global_step_;
  seconds_ = 0.0;
}

}  // namespace cpo::rl
