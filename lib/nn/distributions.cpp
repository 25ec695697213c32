#include "nn/distributions.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

namespace cpo::nn {

namespace {
const double kLog2Pi = std::log(2.0 * std::numbers::pi);

/// The class index of every row of an N x 1 action matrix, checked against `classes`.
std::vector<Index> class_indices(const Matrix& actions, Index rows, Index classes) {
  if (actions.rows() != rows || actions.cols() != 1)
    throw std::invalid_argument("cpo::nn: categorical actions must be " + std::to_string(rows) + "x1");
  std::vector<Index> index(static_cast<std::size_t>(rows));
  for (Index i = 0; i < rows; ++i) {
    const double a = actions(i, 0);
    if (!(a >= 0.0 && a < static_cast<double>(classes)) || a != std::floor(a))
      throw std::invalid_argument("cpo::nn: categorical action " + std::to_string(a) + " is not a class index below " +
                                  std::to_string(classes));
    index[static_cast<std::size_t>(i)] = static_cast<Index>(a);
  }
  return index;
}

Matrix log_softmax_rows(const Matrix& logits) {
  const Eigen::VectorXd max = logits.rowwise().maxCoeff();
  Matrix shifted = logits.colwise() - max;
  const Eigen::VectorXd log_norm = shifted.array().exp().rowwise().sum().log().matrix();
  shifted.colwise() -= log_norm;
  return shifted;
}

void check_gaussian(Index mean_cols, const Matrix& log_std) {
  if (log_std.rows() != 1 || log_std.cols() != mean_cols)
    throw std::invalid_argument("cpo::nn: log_std must be 1x" + std::to_string(mean_cols));
}
}  // namespace

Categorical::Categorical(Var logits) : log_probs(log_softmax(logits)) {}

Var Categorical::log_prob(const Matrix& actions) const {
  const std::vector<Index> index = class_indices(actions, log_probs.rows(), log_probs.cols());
  return gather(log_probs, index);
}

Var Categorical::entropy() const { return -rowwise_sum(mul(exp(log_probs), log_probs)); }

DiagGaussian::DiagGaussian(Var mean_, Var log_std_) : mean(mean_), log_std(log_std_) {
  check_gaussian(mean.cols(), log_std.value());
}

Var DiagGaussian::log_prob(const Matrix& actions) const {
  if (actions.rows() != mean.rows() || actions.cols() != mean.cols())
    throw std::invalid_argument("cpo::nn::DiagGaussian::log_prob: actions must have the mean's shape");
  const Var log_std_rows = broadcast_rows(log_std, mean.rows());
  const Var z = div(mean.tape->constant(actions) - mean, exp(log_std_rows));
  const double d = static_cast<double>(mean.cols());
  return -0.5 * rowwise_sum(square(z)) - rowwise_sum(log_std_rows) - 0.5 * d * kLog2Pi;
}

Var DiagGaussian::entropy() const {
  const double d = static_cast<double>(mean.cols());
  return rowwise_sum(broadcast_rows(log_std, mean.rows())) + 0.5 * d * (1.0 + kLog2Pi);
}

Matrix softmax(const Matrix& logits) { return log_softmax_rows(logits).array().exp().matrix(); }

Matrix categorical_sample(const Matrix& logits, Rng& rng) {
  const Matrix probs = softmax(logits);
  Matrix actions(logits.rows(), 1);
  for (Index i = 0; i < probs.rows(); ++i) {
    const double u = rng.uniform();
    double cumulative = 0.0;
    Index chosen = probs.cols() - 1;  // rounding can leave the total a hair below u
    for (Index k = 0; k < probs.cols(); ++k) {
      cumulative += probs(i, k);
      if (u < cumulative) {
        chosen = k;
        break;
      }
    }
    actions(i, 0) = static_cast<double>(chosen);
  }
  return actions;
}

Matrix categorical_mode(const Matrix& logits) {
  Matrix actions(logits.rows(), 1);
  for (Index i = 0; i < logits.rows(); ++i) {
    Index best = 0;
    logits.row(i).maxCoeff(&best);
    actions(i, 0) = static_cast<double>(best);
  }
  return actions;
}

Matrix categorical_log_prob(const Matrix& logits, const Matrix& actions) {
  const std::vector<Index> index = class_indices(actions, logits.rows(), logits.cols());
  const Matrix log_probs = log_softmax_rows(logits);
  Matrix result(logits.rows(), 1);
  for (Index i = 0; i < logits.rows(); ++i) result(i, 0) = log_probs(i, index[static_cast<std::size_t>(i)]);
  return result;
}

Matrix gaussian_sample(const Matrix& mean, const Matrix& log_std, Rng& rng) {
  check_gaussian(mean.cols(), log_std);
  Matrix actions(mean.rows(), mean.cols());
  for (Index i = 0; i < mean.rows(); ++i)
    for (Index j = 0; j < mean.cols(); ++j) actions(i, j) = mean(i, j) + std::exp(log_std(0, j)) * rng.normal();
  return actions;
}

Matrix gaussian_log_prob(const Matrix& mean, const Matrix& log_std, const Matrix& actions) {
  check_gaussian(mean.cols(), log_std);
  if (actions.rows() != mean.rows() || actions.cols() != mean.cols())
    throw std::invalid_argument("cpo::nn::gaussian_log_prob: actions must have the mean's shape");
  const Eigen::RowVectorXd inv_std = (-log_std.array()).exp().matrix();
  const Matrix z = ((actions - mean).array().rowwise() * inv_std.array()).matrix();
  const double d = static_cast<double>(mean.cols());
  return ((-0.5 * z.array().square().rowwise().sum()) - log_std.sum() - 0.5 * d * kLog2Pi).matrix();
}

}  // namespace cpo::nn
