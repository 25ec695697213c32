#include "rl/trained_policy.hpp"

#include <filesystem>

#include "core/error.hpp"
#include "core/json.hpp"
#include "nn/archive.hpp"
#include "rl/checkpoint_format.hpp"

namespace cpo::rl {

TrainedPolicy load_trained_policy(const RunDir& run) {
  TrainedPolicy trained;
  const std::string config_file = run.config_json().string();
  trained.config = parse_experiment(ppo_experiment_schema().resolve(read_run_config(run), config_file), config_file);
  trained.spec = make_experiment_env(trained.config)->spec();

  const std::string source = run.checkpoint_bin().string();
  if (!std::filesystem::exists(run.checkpoint_bin())) {
    throw InputError(source, "", "a checkpoint (the run has not written one yet)");
  }
  // The header inside the archive, written in the same rename as the parameters it describes.
  const nn::TensorArchive archive = nn::load_archive(run.checkpoint_bin());
  const std::string header_file = source + " (header)";
  const json header = json_at_or<json>(archive.meta, "/header", json(), header_file);
  if (!header.is_object() || json_at_or<int>(header, "/format_version", 0, header_file) != kCheckpointFormatVersion) {
    throw InputError(header_file, "/format_version",
                     "checkpoint format version " + std::to_string(kCheckpointFormatVersion));
  }
  const json expected = spec_to_json(trained.spec);
  for (const char* part : {"/observation", "/action_kind", "/action", "/action_count"}) {
    const std::string pointer = std::string("/spec") + part;
    const json stored = json_at<json>(header, pointer, header_file);
    const json& current = expected.at(json::json_pointer(part));
    if (stored != current) {
      throw InputError(header_file, pointer,
                       "the spec of env '" + trained.spec.name + "' (" + current.dump() + "), but the checkpoint has " +
                           stored.dump());
    }
  }
  Rng unused_init(0);
  trained.policy = std::make_unique<ActorCritic>(trained.config.policy, trained.spec, unused_init);
  nn::restore_parameters(archive, trained.policy->parameters(), source);
  const Eigen::Index obs_size = trained.spec.observation_size();
  trained.normalizer = ObservationNormalizer(obs_size, trained.config.normalizes_observations());
  trained.normalizer.stats.mean = nn::require_tensor(archive, "obs_norm/mean", obs_size, 1, source).col(0);
  trained.normalizer.stats.var = nn::require_tensor(archive, "obs_norm/var", obs_size, 1, source).col(0);
  trained.normalizer.stats.count = json_at<double>(archive.meta, "/trainer/obs_norm_count", source);
  trained.global_step = json_at<std::int64_t>(archive.meta, "/trainer/global_step", source);
  return trained;
}

}  // namespace cpo::rl
