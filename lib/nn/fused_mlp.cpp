#include "nn/fused_mlp.hpp"

#include <stdexcept>

#include "nn/vector_tanh.hpp"

namespace cpo::nn {

namespace {
// tanh in place: Eigen's vectorized float tanh; for double the library's vector_tanh (the one
// the tape and MLP::infer use, so FusedMLP<double> computes what the tape computes).
template <typename Matrix_>
void tanh_in_place(Matrix_& m) {
  if constexpr (std::is_same_v<typename Matrix_::Scalar, float>) {
    m.array() = m.array().tanh();
  } else {
    m = vector_tanh(m.array()).matrix();
  }
}
}  // namespace

template <typename Scalar>
void FusedMLP<Scalar>::load(const MLP& mlp) {
  activation_ = mlp.activation;
  const std::size_t layers = mlp.layers.size();
  weights_.resize(layers);
  biases_.resize(layers);
  activations_.resize(layers);
  for (std::size_t k = 0; k < layers; ++k) {
    weights_[k] = mlp.layers[k].weight.value.cast<Scalar>();
    biases_[k] = mlp.layers[k].bias.value.cast<Scalar>();
  }
}

template <typename Scalar>
const typename FusedMLP<Scalar>::MatrixS& FusedMLP<Scalar>::forward(const Eigen::Ref<const MatrixS>& x) {
  if (weights_.empty()) throw std::logic_error("cpo::nn::FusedMLP::forward: load() the weights first");
  if (x.cols() != weights_.front().cols())
    throw std::invalid_argument("cpo::nn::FusedMLP::forward: input has the wrong number of columns");
  input_ = x;
  for (std::size_t k = 0; k < weights_.size(); ++k) {
    MatrixS& out = activations_[k];
    const MatrixS& in = k == 0 ? input_ : activations_[k - 1];
    out.noalias() = in * weights_[k].transpose();
    out.rowwise() += biases_[k].row(0);
    if (k + 1 == weights_.size()) break;
    if (activation_ == Activation::tanh)
      tanh_in_place(out);
    else
      out = out.cwiseMax(Scalar(0));
  }
  return activations_.back();
}

template <typename Scalar>
void FusedMLP<Scalar>::backward(const Eigen::Ref<const MatrixS>& d_output, MLP& mlp) {
  const MatrixS& last = activations_.back();
  if (d_output.rows() != last.rows() || d_output.cols() != last.cols())
    throw std::invalid_argument("cpo::nn::FusedMLP::backward: d_output must have the output's shape");
  if (mlp.layers.size() != weights_.size())
    throw std::invalid_argument("cpo::nn::FusedMLP::backward: not the MLP that was loaded");
  delta_ = d_output;
  for (std::size_t k = weights_.size(); k-- > 0;) {
    const MatrixS& in = k == 0 ? input_ : activations_[k - 1];
    Linear& layer = mlp.layers[k];
    weight_grad_.noalias() = delta_.transpose() * in;
    layer.weight.grad += weight_grad_.template cast<double>();
    layer.bias.grad += delta_.colwise().sum().template cast<double>();
    if (k == 0) break;
    next_delta_.noalias() = delta_ * weights_[k];
    // Through the activation of layer k - 1, from its output `in`.
    if (activation_ == Activation::tanh)
      next_delta_.array() *= Scalar(1) - in.array().square();
    else
      next_delta_ = (in.array() > Scalar(0)).select(next_delta_, Scalar(0));
    delta_.swap(next_delta_);
  }
}

template <typename Scalar>
const typename FusedMLP<Scalar>::MatrixS& FusedMLP<Scalar>::input_gradient(const Eigen::Ref<const MatrixS>& d_output) {
  const MatrixS& last = activations_.back();
  if (d_output.rows() != last.rows() || d_output.cols() != last.cols())
    throw std::invalid_argument("cpo::nn::FusedMLP::input_gradient: d_output must have the output's shape");
  delta_ = d_output;
  for (std::size_t k = weights_.size(); k-- > 0;) {
    if (k == 0) {
      input_gradient_.noalias() = delta_ * weights_[0];
      break;
    }
    next_delta_.noalias() = delta_ * weights_[k];
    const MatrixS& in = activations_[k - 1];
    if (activation_ == Activation::tanh)
      next_delta_.array() *= Scalar(1) - in.array().square();
    else
      next_delta_ = (in.array() > Scalar(0)).select(next_delta_, Scalar(0));
    delta_.swap(next_delta_);
  }
  return input_gradient_;
}

template class FusedMLP<float>;
template class FusedMLP<double>;

}  // namespace cpo::nn
