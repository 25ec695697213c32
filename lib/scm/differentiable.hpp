#pragma once
/// Mechanisms on the nn autodiff tape, so that losses back-propagate into their parameters
/// (fitting SCMs from data, learning them inside CPO).
#include <string>
#include <vector>

#include "nn/tape.hpp"
#include "scm/mechanism.hpp"

namespace cpo::scm {

/// A mechanism whose parameters are nn::Parameters: linear and threshold (coef P x 1,
/// intercept 1 x 1, for the score), product (scale 1 x 1) and mlp (the network's own weights).
/// Holds pointers into itself once parameters() is called: do not move it after that.
struct TrainableMechanism {
  Mechanism mechanism;     ///< the mechanism being trained; mlp weights live in its network
  nn::Parameter coef;      ///< linear, threshold: P x 1
  nn::Parameter intercept; ///< linear, threshold: 1 x 1
  nn::Parameter scale;     ///< product: 1 x 1

  /// The trainable parameters in a fixed order (what an optimizer steps).
  std::vector<nn::Parameter*> parameters();
  /// Records the noise-free value (the score for threshold) for N x P `parents` -> N x 1.
  nn::Var forward(nn::Tape& tape, nn::Var parents);
  /// The mechanism with the current parameter values written back.
  Mechanism trained() const;
};

/// Wraps `mechanism` for training; parameters are named "<name>/coef", "<name>/intercept",
/// "<name>/scale" (mlp parameters keep their network's names). Throws std::invalid_argument for
/// a custom mechanism (a C++ function has no parameters to train) or an mlp without weights.
TrainableMechanism make_trainable(const Mechanism& mechanism, const std::string& name);

}  // namespace cpo::scm
