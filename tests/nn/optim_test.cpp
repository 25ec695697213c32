// Adam, gradient clipping and the optimizer's checkpoint state.
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include "core/error.hpp"
#include "gradcheck.hpp"
#include "nn/optim.hpp"

namespace cpo::nn {
namespace {

using testing::make_param;
using testing::random_matrix;

/// Mean squared residual of A·w - b on the tape.
Var least_squares(Tape& tape, const Matrix& a, const Matrix& b, Parameter& w) {
  return mean(square(matmul(tape.constant(a), tape.parameter(w)) - tape.constant(b)));
}

TEST(Adam, ReachesTheLeastSquaresSolution) {
  Rng rng(1);
  const Matrix a = random_matrix(60, 5, rng);
  const Matrix b = random_matrix(60, 1, rng);
  const Matrix solution = a.colPivHouseholderQr().solve(b);
  Parameter w = make_param("w", Matrix::Zero(5, 1));
  const std::vector<Parameter*> params = {&w};
  Adam adam({.lr = 0.05}, params);
  Tape tape;
  const int steps = 3000;
  for (int k = 0; k < steps; ++k) {
    adam.def.lr = 0.05 * (1.0 - static_cast<double>(k) / steps);  // linear annealing, as PPO does
    zero_grad(params);
    tape.clear();
    tape.backward(least_squares(tape, a, b, w));
    adam.step(params);
  }
  EXPECT_EQ(adam.steps, steps);
  EXPECT_LT((w.value - solution).norm(), 1e-6) << w.value.transpose() << " vs " << solution.transpose();
}

TEST(Adam, FirstStepMovesEachParameterByTheLearningRate) {
  // With bias correction, step one is lr · g / (|g| + eps) per entry, whatever the scale of g.
  Parameter p = make_param("p", Matrix::Zero(1, 3));
  p.grad << 1e-3, -50.0, 2.0;
  const std::vector<Parameter*> params = {&p};
  Adam adam({.lr = 0.1, .eps = 1e-12}, params);
  adam.step(params);
  EXPECT_NEAR(p.value(0, 0), -0.1, 1e-9);
  EXPECT_NEAR(p.value(0, 1), 0.1, 1e-9);
  EXPECT_NEAR(p.value(0, 2), -0.1, 1e-9);
  EXPECT_NEAR(adam.first_moment[0](0, 1), -5.0, 1e-12);       // (1 - β1) g
  EXPECT_NEAR(adam.second_moment[0](0, 1), 2.5, 1e-12);       // (1 - β2) g²
}

TEST(Adam, RejectsAParameterListOfAnotherShape) {
  Parameter p = make_param("p", Matrix::Zero(2, 2));
  Parameter q = make_param("q", Matrix::Zero(3, 1));
  Adam adam({}, std::vector<Parameter*>{&p});
  EXPECT_THROW(adam.step(std::vector<Parameter*>{&p, &q}), std::invalid_argument);
  EXPECT_THROW(adam.step(std::vector<Parameter*>{&q}), std::invalid_argument);
}

TEST(ClipGradNorm, ScalesToTheMaximumAndReturnsTheNormBefore) {
  Parameter p = make_param("p", Matrix::Zero(1, 1));
  Parameter q = make_param("q", Matrix::Zero(1, 1));
  p.grad(0, 0) = 3.0;
  q.grad(0, 0) = 4.0;
  const std::vector<Parameter*> params = {&p, &q};
  EXPECT_DOUBLE_EQ(clip_grad_norm(params, 10.0), 5.0);
  EXPECT_EQ(p.grad(0, 0), 3.0);  // under the limit: untouched
  EXPECT_DOUBLE_EQ(clip_grad_norm(params, 0.5), 5.0);
  EXPECT_NEAR(std::hypot(p.grad(0, 0), q.grad(0, 0)), 0.5, 1e-6);
  EXPECT_NEAR(p.grad(0, 0) / q.grad(0, 0), 0.75, 1e-12);  // direction kept
  zero_grad(params);
  EXPECT_EQ(p.grad(0, 0), 0.0);
  EXPECT_DOUBLE_EQ(clip_grad_norm(params, 0.5), 0.0);
}

TEST(ZeroGrad, ShapesUntouchedGradientsLikeTheirValues) {
  Parameter p{"p", Matrix::Ones(2, 3), Matrix()};
  zero_grad(std::vector<Parameter*>{&p});
  EXPECT_EQ(p.grad, Matrix::Zero(2, 3));
}

TEST(Adam, ResumingFromAnArchiveContinuesBitExactly) {
  Rng rng(2);
  const Matrix a = random_matrix(20, 3, rng);
  const Matrix b = random_matrix(20, 1, rng);
  auto train = [&](Parameter& w, Adam& adam, int steps) {
    const std::vector<Parameter*> params = {&w};
    Tape tape;
    for (int k = 0; k < steps; ++k) {
      zero_grad(params);
      tape.clear();
      tape.backward(least_squares(tape, a, b, w));
      adam.step(params);
    }
  };
  Parameter straight = make_param("w", Matrix::Zero(3, 1));
  Adam straight_adam({.lr = 0.01}, std::vector<Parameter*>{&straight});
  train(straight, straight_adam, 20);

  Parameter first = make_param("w", Matrix::Zero(3, 1));
  Adam first_adam({.lr = 0.01}, std::vector<Parameter*>{&first});
  train(first, first_adam, 10);
  TensorArchive archive;
  const std::vector<Parameter*> first_params = {&first};
  store_parameters(archive, first_params);
  store_adam(archive, first_adam, first_params, "adam");
  const TensorArchive reloaded = decode_archive(encode_archive(archive), "memory");

  Parameter resumed = make_param("w", Matrix::Constant(3, 1, 9.0));
  const std::vector<Parameter*> resumed_params = {&resumed};
  Adam resumed_adam({.lr = 0.01}, resumed_params);
  restore_parameters(reloaded, resumed_params, "memory");
  restore_adam(reloaded, resumed_adam, resumed_params, "adam", "memory");
  EXPECT_EQ(resumed_adam.steps, 10);
  train(resumed, resumed_adam, 10);
  EXPECT_EQ(resumed.value, straight.value);

  TensorArchive missing = reloaded;
  missing.meta.erase("adam");
  EXPECT_THROW(restore_adam(missing, resumed_adam, resumed_params, "adam", "memory"), InputError);
}

}  // namespace
}  // namespace cpo::nn
