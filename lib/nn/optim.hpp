#pragma once
/// Optimization: Adam, global gradient-norm clipping, zeroing gradients.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "nn/archive.hpp"
#include "nn/tape.hpp"

namespace cpo::nn {

/// Adam hyper-parameters (Kingma & Ba). CleanRL's PPO uses lr 2.5e-4 and eps 1e-5.
struct AdamDef {
  double lr = 3e-4;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
};

/// Adam with bias correction. The state (moments and step count) is plain data so it can be
/// checkpointed; `def.lr` may be changed before any step (learning-rate annealing).
struct Adam {
  AdamDef def;
  std::vector<Matrix> first_moment;   ///< one per parameter, parameter-shaped
  std::vector<Matrix> second_moment;  ///< one per parameter
  std::int64_t steps = 0;

  Adam() = default;
  /// Zero moments shaped like `params` (the same list, in the same order, goes to step()).
  Adam(const AdamDef& def, std::span<Parameter* const> params);
  /// One update of every parameter from its grad, with learning rate def.lr.
  /// Throws std::invalid_argument if `params` does not match the construction list's shapes.
  void step(std::span<Parameter* const> params);
};

/// Scales all gradients together so their global L2 norm is at most `max_norm`; returns the
/// norm before clipping.
double clip_grad_norm(std::span<Parameter* const> params, double max_norm);

/// Sets every gradient to zero, shaped like its value.
void zero_grad(std::span<Parameter* const> params);

/// Stores Adam's moments as "<prefix>/m/<param name>", "<prefix>/v/<param name>" and its step
/// count in meta[prefix]["steps"].
void store_adam(TensorArchive& archive, const Adam& adam, std::span<Parameter* const> params,
                const std::string& prefix);
/// Restores what store_adam wrote into `adam` (shapes checked; InputError naming `source`).
void restore_adam(const TensorArchive& archive, Adam& adam, std::span<Parameter* const> params,
                  const std::string& prefix, const std::string& source);

}  // namespace cpo::nn
