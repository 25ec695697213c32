#pragma once
/// Layers on the tape (training) and on plain matrices (no-grad inference): Linear, MLP, GRU.
/// Weights follow the PyTorch convention (out x in), biases are 1 x out rows, activations are
/// batch x features. Every module lists its parameters in a fixed order (`parameters()`), which
/// is the order optimizers and checkpoints see.
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/rng.hpp"
#include "nn/tape.hpp"

namespace cpo::nn {

/// A rows x cols matrix with orthonormal columns (rows >= cols) or rows (rows < cols), times
/// `gain`: the QR factor of a Gaussian matrix, sign-corrected so it is uniformly distributed.
Matrix orthogonal(Index rows, Index cols, double gain, Rng& rng);

/// Preallocated buffers for no-grad inference; reused across calls (allocates only when the
/// batch size changes). Use one workspace per module.
struct Workspace {
  std::vector<Matrix> buffers;
};

/// y = x·Wᵀ + b.
struct Linear {
  Parameter weight;  ///< out x in
  Parameter bias;    ///< 1 x out

  Linear() = default;
  /// Orthogonal weights with `gain`, zero bias; parameters named "<name>/weight", "<name>/bias".
  Linear(const std::string& name, Index in, Index out, double gain, Rng& rng);

  /// Records the layer on `tape`: x is N x in -> N x out.
  Var forward(Tape& tape, Var x);
  Index input_size() const { return weight.value.cols(); }
  Index output_size() const { return weight.value.rows(); }
  /// {weight, bias}.
  std::vector<Parameter*> parameters();
};

enum class Activation { tanh, relu };

/// "tanh" | "relu"; nullopt for anything else (callers report the error with their location).
std::optional<Activation> activation_from_name(std::string_view name);
/// The config name of an activation.
std::string_view activation_name(Activation activation);

/// Shape and initialization of an MLP. CleanRL's PPO: hidden_gain √2, output_gain 0.01 for a
/// policy head and 1 for a value head.
struct MLPDef {
  Index input = 0;
  std::vector<Index> hidden = {64, 64};
  Index output = 1;
  Activation activation = Activation::tanh;
  double hidden_gain = 1.4142135623730951;
  double output_gain = 1.0;
};

/// Linear layers with an activation after every layer but the last (which stays linear).
struct MLP {
  Activation activation = Activation::tanh;
  std::vector<Linear> layers;

  MLP() = default;
  /// Layers named "<name>/l0", "<name>/l1", ... (so "policy/l0/weight").
  MLP(const std::string& name, const MLPDef& def, Rng& rng);

  /// Records the network on `tape`: x is N x input -> N x output.
  Var forward(Tape& tape, Var x);
  /// No-grad forward pass. Allocates nothing once `workspace` has seen this batch size; the
  /// result is a view into `workspace`, valid until its next use.
  const Matrix& infer(const Eigen::Ref<const Matrix>& x, Workspace& workspace) const;
  Index input_size() const { return layers.front().input_size(); }
  Index output_size() const { return layers.back().output_size(); }
  /// Every layer's {weight, bias}, first layer first.
  std::vector<Parameter*> parameters();
};

/// Shape of a GRU stack: layer 0 reads `input` features, the others the layer below.
struct GRUDef {
  Index input = 0;
  Index hidden = 64;
  int layers = 1;
};

/// Multi-layer GRU with PyTorch's gate equations (r, z, n):
///   r = σ(x W_irᵀ + b_ir + h W_hrᵀ + b_hr),  z = σ(x W_izᵀ + b_iz + h W_hzᵀ + b_hz),
///   n = tanh(x W_inᵀ + b_in + r ⊙ (h W_hnᵀ + b_hn)),  h' = (1 - z) ⊙ n + z ⊙ h.
struct GRU {
  struct Layer {
    Parameter weight_ih;  ///< 3H x in, gate blocks r, z, n
    Parameter weight_hh;  ///< 3H x H
    Parameter bias_ih;    ///< 1 x 3H
    Parameter bias_hh;    ///< 1 x 3H
  };
  std::vector<Layer> layers;

  /// The result of forward(): per-step outputs of the top layer and final hidden per layer.
  struct Sequence {
    std::vector<Var> outputs;       ///< T entries, each batch x hidden
    std::vector<Var> final_hidden;  ///< one per layer, batch x hidden
  };

  GRU() = default;
  /// Orthogonal weights per gate block (gain 1), zero biases; parameters named
  /// "<name>/l<k>/weight_ih" etc.
  GRU(const std::string& name, const GRUDef& def, Rng& rng);

  /// Records T steps on `tape` (back-propagation through time). `inputs[t]` is batch x input;
  /// `initial_hidden` has one batch x hidden Var per layer; `resets`, if not empty, has one
  /// batch x 1 mask per step (1, or any nonzero = episode starts: every layer's hidden state of
  /// that row is zeroed before that step).
  Sequence forward(Tape& tape, std::span<const Var> inputs, std::span<const Var> initial_hidden,
                   std::span<const Matrix> resets = {});
  /// One no-grad step: updates `hidden` (one batch x hidden matrix per layer) in place and
  /// returns the top layer's new state. `reset` is empty or a batch x 1 mask as in forward().
  /// Allocates nothing once `workspace` has seen this batch size.
  const Matrix& step(const Eigen::Ref<const Matrix>& x, std::vector<Matrix>& hidden,
                     Workspace& workspace, const Matrix& reset = Matrix()) const;
  /// Zero hidden states for a batch: one batch x hidden matrix per layer.
  std::vector<Matrix> zero_hidden(Index batch) const;
  Index input_size() const { return layers.front().weight_ih.value.cols(); }
  Index hidden_size() const { return layers.front().weight_hh.value.cols(); }
  /// Per layer, bottom first: weight_ih, weight_hh, bias_ih, bias_hh.
  std::vector<Parameter*> parameters();
};

}  // namespace cpo::nn
