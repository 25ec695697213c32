#pragma once
/// What the checkpoints' writers (PpoTrainer, ppo_checkpoint.cpp; Td3Trainer, td3_checkpoint.cpp)
/// and their readers (load_trained_policy) agree on.
#include "core/json.hpp"
#include "rl/env.hpp"

namespace cpo::rl {

/// Version of checkpoint.bin / checkpoint.json written by the trainers. 2: the archive is
/// checksummed and holds the header (checkpoint.json is a readable copy of it, never read back).
inline constexpr int kCheckpointFormatVersion = 2;

/// The JSON description of a spec stored in checkpoint.json (features, bounds, action kind).
json spec_to_json(const EnvSpec& spec);

}  // namespace cpo::rl
