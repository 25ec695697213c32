#include "nn/layers.hpp"

#include "nn/vector_tanh.hpp"

#include <Eigen/QR>
#include <algorithm>
#include <stdexcept>

namespace cpo::nn {

Matrix orthogonal(Index rows, Index cols, double gain, Rng& rng) {
  const Index tall = std::max(rows, cols);
  const Index narrow = std::min(rows, cols);
  Matrix gaussian(tall, narrow);
  for (Index j = 0; j < narrow; ++j)
    for (Index i = 0; i < tall; ++i) gaussian(i, j) = rng.normal();
  const Eigen::HouseholderQR<Matrix> qr(gaussian);
  Matrix q = qr.householderQ() * Matrix::Identity(tall, narrow);
  // QR is unique only up to column signs; fixing sign(R_jj) > 0 makes Q Haar-distributed.
  for (Index j = 0; j < narrow; ++j)
    if (qr.matrixQR()(j, j) < 0.0) q.col(j) *= -1.0;
  q *= gain;
  if (rows < cols) return q.transpose();
  return q;
}

std::optional<Activation> activation_from_name(std::string_view name) {
  if (name == "tanh") return Activation::tanh;
  if (name == "relu") return Activation::relu;
  return std::nullopt;
}

std::string_view activation_name(Activation activation) {
  return activation == Activation::tanh ? "tanh" : "relu";
}

namespace {
Parameter make_parameter(std::string name, Matrix value) {
  Matrix grad = Matrix::Zero(value.rows(), value.cols());
  return {std::move(name), std::move(value), std::move(grad)};
}

Var activate(Var x, Activation activation) { return activation == Activation::tanh ? tanh(x) : relu(x); }

// Eigen's matrix-matrix product packs its operands into a buffer that stays on the stack only
// below EIGEN_STACK_ALLOCATION_LIMIT (128 KiB) and is malloc'ed on every call beyond it. Blocks
// of 16 rows keep the packing small for inputs up to 256 wide; wider inputs go row by row
// (matrix-vector products pack nothing). Rows are independent, so the result is the same.
constexpr Index kRowsPerProduct = 16;
constexpr Index kMaxPackedDepth = 256;

/// out = in·Wᵀ without heap allocation (out keeps its storage when its shape is unchanged).
void multiply_transposed(const Eigen::Ref<const Matrix>& in, const Matrix& weight, Matrix& out) {
  const Index block = in.cols() <= kMaxPackedDepth ? kRowsPerProduct : 1;
  if (in.rows() <= block) {
    out.noalias() = in * weight.transpose();
    return;
  }
  out.resize(in.rows(), weight.rows());
  for (Index row = 0; row < in.rows(); row += block) {
    const Index rows = std::min(block, in.rows() - row);
    out.middleRows(row, rows).noalias() = in.middleRows(row, rows) * weight.transpose();
  }
}

/// out = in·Wᵀ + b, allocation-free like multiply_transposed.
void affine(const Eigen::Ref<const Matrix>& in, const Matrix& weight, const Matrix& bias, Matrix& out) {
  multiply_transposed(in, weight, out);
  out.rowwise() += bias.row(0);
}

void append(std::vector<Parameter*>& all, std::vector<Parameter*> more) {
  all.insert(all.end(), more.begin(), more.end());
}
}  // namespace

Linear::Linear(const std::string& name, Index in, Index out, double gain, Rng& rng)
    : weight(make_parameter(name + "/weight", orthogonal(out, in, gain, rng))),
      bias(make_parameter(name + "/bias", Matrix::Zero(1, out))) {}

Var Linear::forward(Tape& tape, Var x) { return linear(x, tape.parameter(weight), tape.parameter(bias)); }

std::vector<Parameter*> Linear::parameters() { return {&weight, &bias}; }

MLP::MLP(const std::string& name, const MLPDef& def, Rng& rng) : activation(def.activation) {
  if (def.input <= 0 || def.output <= 0) throw std::invalid_argument("cpo::nn::MLP: input and output sizes must be positive");
  Index in = def.input;
  for (std::size_t k = 0; k < def.hidden.size(); ++k) {
    layers.emplace_back(name + "/l" + std::to_string(k), in, def.hidden[k], def.hidden_gain, rng);
    in = def.hidden[k];
  }
  layers.emplace_back(name + "/l" + std::to_string(def.hidden.size()), in, def.output, def.output_gain, rng);
}

Var MLP::forward(Tape& tape, Var x) {
  for (std::size_t k = 0; k < layers.size(); ++k) {
    x = layers[k].forward(tape, x);
    if (k + 1 < layers.size()) x = activate(x, activation);
  }
  return x;
}

const Matrix& MLP::infer(const Eigen::Ref<const Matrix>& x, Workspace& workspace) const {
  if (x.cols() != input_size()) throw std::invalid_argument("cpo::nn::MLP::infer: input has the wrong number of columns");
  workspace.buffers.resize(layers.size());
  for (std::size_t k = 0; k < layers.size(); ++k) {
    Matrix& out = workspace.buffers[k];
    const Linear& layer = layers[k];
    multiply_transposed(k == 0 ? x : Eigen::Ref<const Matrix>(workspace.buffers[k - 1]), layer.weight.value, out);
    out.rowwise() += layer.bias.value.row(0);
    // In place on the plain matrix: a contiguous traversal that Eigen vectorizes at any batch size
    // (a fused rowwise expression is evaluated one coefficient at a time for a 1-row batch).
    if (k + 1 == layers.size()) continue;
    if (activation == Activation::tanh)
      out = vector_tanh(out.array()).matrix();
    else
      out = out.cwiseMax(0.0);
  }
  return workspace.buffers.back();
}

std::vector<Parameter*> MLP::parameters() {
  std::vector<Parameter*> all;
  for (Linear& layer : layers) append(all, layer.parameters());
  return all;
}

GRU::GRU(const std::string& name, const GRUDef& def, Rng& rng) {
  if (def.input <= 0 || def.hidden <= 0 || def.layers <= 0)
    throw std::invalid_argument("cpo::nn::GRU: input, hidden and layers must be positive");
  const Index h = def.hidden;
  for (int k = 0; k < def.layers; ++k) {
    const Index in = k == 0 ? def.input : h;
    const std::string prefix = name + "/l" + std::to_string(k) + "/";
    Matrix weight_ih(3 * h, in);
    Matrix weight_hh(3 * h, h);
    for (Index gate = 0; gate < 3; ++gate) {
      weight_ih.middleRows(gate * h, h) = orthogonal(h, in, 1.0, rng);
      weight_hh.middleRows(gate * h, h) = orthogonal(h, h, 1.0, rng);
    }
    layers.push_back({make_parameter(prefix + "weight_ih", std::move(weight_ih)),
                      make_parameter(prefix + "weight_hh", std::move(weight_hh)),
                      make_parameter(prefix + "bias_ih", Matrix::Zero(1, 3 * h)),
                      make_parameter(prefix + "bias_hh", Matrix::Zero(1, 3 * h))});
  }
}

GRU::Sequence GRU::forward(Tape& tape, std::span<const Var> inputs, std::span<const Var> initial_hidden,
                           std::span<const Matrix> resets) {
  if (initial_hidden.size() != layers.size())
    throw std::invalid_argument("cpo::nn::GRU::forward: need one initial hidden state per layer");
  if (!resets.empty() && resets.size() != inputs.size())
    throw std::invalid_argument("cpo::nn::GRU::forward: need one reset mask per step (or none)");
  const Index h = hidden_size();
  struct Recorded {
    Var weight_ih, weight_hh, bias_ih, bias_hh;
  };
  std::vector<Recorded> params;
  for (Layer& layer : layers)
    params.push_back({tape.parameter(layer.weight_ih), tape.parameter(layer.weight_hh),
                      tape.parameter(layer.bias_ih), tape.parameter(layer.bias_hh)});

  Sequence result;
  result.final_hidden.assign(initial_hidden.begin(), initial_hidden.end());
  for (std::size_t t = 0; t < inputs.size(); ++t) {
    std::optional<Var> keep;  // 0 on rows whose episode starts at this step, 1 elsewhere
    if (!resets.empty()) {
      const Matrix& reset = resets[t];
      if (reset.cols() != 1 || reset.rows() != inputs[t].rows())
        throw std::invalid_argument("cpo::nn::GRU::forward: reset masks must be batch x 1");
      keep = tape.constant((reset.array() == 0.0).cast<double>().matrix().replicate(1, h));
    }
    Var below = inputs[t];
    for (std::size_t k = 0; k < layers.size(); ++k) {
      Var state = result.final_hidden[k];
      if (keep) state = mul(state, *keep);
      const Var gi = linear(below, params[k].weight_ih, params[k].bias_ih);
      const Var gh = linear(state, params[k].weight_hh, params[k].bias_hh);
      const Var r = sigmoid(slice_cols(gi, 0, h) + slice_cols(gh, 0, h));
      const Var z = sigmoid(slice_cols(gi, h, h) + slice_cols(gh, h, h));
      const Var n = tanh(slice_cols(gi, 2 * h, h) + mul(r, slice_cols(gh, 2 * h, h)));
      state = n + mul(z, state - n);  // (1 - z) ⊙ n + z ⊙ h
      result.final_hidden[k] = state;
      below = state;
    }
    result.outputs.push_back(below);
  }
  return result;
}

const Matrix& GRU::step(const Eigen::Ref<const Matrix>& x, std::vector<Matrix>& hidden, Workspace& workspace,
                        const Matrix& reset) const {
  if (hidden.size() != layers.size()) throw std::invalid_argument("cpo::nn::GRU::step: need one hidden state per layer");
  if (reset.size() > 0 && (reset.rows() != x.rows() || reset.cols() != 1))
    throw std::invalid_argument("cpo::nn::GRU::step: the reset mask must be batch x 1");
  const Index h = hidden_size();
  workspace.buffers.resize(2);
  Matrix& gi = workspace.buffers[0];
  Matrix& gh = workspace.buffers[1];
  for (std::size_t k = 0; k < layers.size(); ++k) {
    Matrix& state = hidden[k];
    if (reset.size() > 0)
      for (Index i = 0; i < state.rows(); ++i)
        if (reset(i, 0) != 0.0) state.row(i).setZero();
    affine(k == 0 ? x : Eigen::Ref<const Matrix>(hidden[k - 1]), layers[k].weight_ih.value, layers[k].bias_ih.value, gi);
    affine(state, layers[k].weight_hh.value, layers[k].bias_hh.value, gh);
    // r and z overwrite their pre-activations in gi; n overwrites the third block.
    gi.leftCols(2 * h) = (1.0 / (1.0 + (-(gi.leftCols(2 * h) + gh.leftCols(2 * h)).array()).exp())).matrix();
    gi.rightCols(h) = vector_tanh(gi.rightCols(h).array() + gi.leftCols(h).array() * gh.rightCols(h).array()).matrix();
    state = (gi.rightCols(h).array() + gi.middleCols(h, h).array() * (state.array() - gi.rightCols(h).array())).matrix();
  }
  return hidden.back();
}

std::vector<Matrix> GRU::zero_hidden(Index batch) const {
  return std::vector<Matrix>(layers.size(), Matrix::Zero(batch, hidden_size()));
}

std::vector<Parameter*> GRU::parameters() {
  std::vector<Parameter*> all;
  for (Layer& layer : layers) append(all, {&layer.weight_ih, &layer.weight_hh, &layer.bias_ih, &layer.bias_hh});
  return all;
}

}  // namespace cpo::nn
