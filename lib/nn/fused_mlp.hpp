#pragma once
/// An MLP's forward and backward pass written out by hand, outside the tape, in float or double
/// (issue 13). Training an actor-critic MLP on the tape costs one node, one value and one
/// gradient matrix per operation and runs in double; this computes the same function with one
/// matrix product per layer and direction into preallocated buffers, in `Scalar`. The weights
/// stay double in the MLP (the master copy that Adam updates and checkpoints store): load()
/// converts them, backward() adds the gradients back into each Parameter::grad in double.
/// The tape keeps the rest of a loss (distributions, PPO's clipping): the MLP's output enters it
/// as a leaf (a Parameter whose grad is d loss / d output), see rl::ActorCritic.
#include <Eigen/Core>
#include <vector>

#include "nn/layers.hpp"

namespace cpo::nn {

template <typename Scalar>
class FusedMLP {
 public:
  using MatrixS = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;

  /// Copies (converts) the current weights of `mlp`; call after every change of its parameters.
  void load(const MLP& mlp);
  /// Forward pass of x (N x input), keeping every layer's activation for backward(); the
  /// result (N x output) stays valid until the next forward().
  const MatrixS& forward(const Eigen::Ref<const MatrixS>& x);
  /// Back-propagates d loss / d output (N x output) of the last forward() and adds the
  /// gradients into `mlp`'s weight and bias grads (double). The input's gradient is not formed.
  void backward(const Eigen::Ref<const MatrixS>& d_output, MLP& mlp);
  /// Back-propagates d loss / d output (N x output) of the last forward() to its input and
  /// returns d loss / d input (N x input), forming no parameter gradient (e.g. TD3's actor loss
  /// through a critic that it does not train). Valid until the next call.
  const MatrixS& input_gradient(const Eigen::Ref<const MatrixS>& d_output);

 private:
  Activation activation_ = Activation::tanh;
  std::vector<MatrixS> weights_;      // out x in per layer
  std::vector<MatrixS> biases_;       // 1 x out per layer
  std::vector<MatrixS> activations_;  // N x out per layer (post-activation; the last is linear)
  MatrixS input_;                     // N x input, copied by forward()
  MatrixS delta_, next_delta_;        // N x width, back-propagated through the layers
  MatrixS input_gradient_;            // N x input (input_gradient())
  MatrixS weight_grad_;               // out x in scratch
};

extern template class FusedMLP<float>;
extern template class FusedMLP<double>;

}  // namespace cpo::nn
