// Every tape op: forward values against Eigen, backward against central differences.
#include <gtest/gtest.h>

#include <cmath>

#include "gradcheck.hpp"
#include "nn/tape.hpp"

namespace cpo::nn {
namespace {

using testing::gradient_error;
using testing::kGradTolerance;
using testing::make_param;
using testing::random_matrix;
using testing::weighted_sum;

/// Two 3x4 parameters in [lo, hi) and the check of a unary or binary elementwise op.
struct OpFixture : ::testing::Test {
  Rng rng{7};
  Parameter a = make_param("a", random_matrix(3, 4, rng));
  Parameter b = make_param("b", random_matrix(3, 4, rng));
};

TEST_F(OpFixture, Matmul) {
  Parameter x = make_param("x", random_matrix(3, 4, rng));
  Parameter y = make_param("y", random_matrix(4, 2, rng));
  Tape tape;
  EXPECT_TRUE(matmul(tape.parameter(x), tape.parameter(y)).value().isApprox(x.value * y.value, 1e-15));
  EXPECT_LT(gradient_error({&x, &y}, [&](Tape& t) { return weighted_sum(t, matmul(t.parameter(x), t.parameter(y))); }),
            kGradTolerance);
}

TEST_F(OpFixture, Transpose) {
  Tape tape;
  EXPECT_EQ(transpose(tape.parameter(a)).value(), a.value.transpose());
  EXPECT_LT(gradient_error({&a}, [&](Tape& t) { return weighted_sum(t, transpose(t.parameter(a))); }), kGradTolerance);
}

TEST_F(OpFixture, Linear) {
  Parameter w = make_param("w", random_matrix(2, 4, rng));
  Parameter bias = make_param("bias", random_matrix(1, 2, rng));
  Tape tape;
  const Matrix expected = (a.value * w.value.transpose()).rowwise() + bias.value.row(0);
  EXPECT_TRUE(linear(tape.parameter(a), tape.parameter(w), tape.parameter(bias)).value().isApprox(expected, 1e-15));
  EXPECT_LT(gradient_error({&a, &w, &bias},
                           [&](Tape& t) { return weighted_sum(t, linear(t.parameter(a), t.parameter(w), t.parameter(bias))); }),
            kGradTolerance);
}

TEST_F(OpFixture, AddBias) {
  Parameter bias = make_param("bias", random_matrix(1, 4, rng));
  Tape tape;
  EXPECT_EQ(add_bias(tape.parameter(a), tape.parameter(bias)).value(), a.value.rowwise() + bias.value.row(0));
  EXPECT_LT(gradient_error({&a, &bias}, [&](Tape& t) { return weighted_sum(t, add_bias(t.parameter(a), t.parameter(bias))); }),
            kGradTolerance);
}

TEST_F(OpFixture, ElementwiseBinary) {
  b.value.array() += 2.0;  // keeps div away from zero and minimum/maximum away from ties
  struct Case {
    const char* name;
    Var (*op)(Var, Var);
    Matrix expected;
  };
  const Case cases[] = {
      {"add", add, a.value + b.value},
      {"sub", sub, a.value - b.value},
      {"mul", mul, a.value.cwiseProduct(b.value)},
      {"div", div, a.value.cwiseQuotient(b.value)},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    Tape tape;
    EXPECT_TRUE(c.op(tape.parameter(a), tape.parameter(b)).value().isApprox(c.expected, 1e-15));
    EXPECT_LT(gradient_error({&a, &b}, [&](Tape& t) { return weighted_sum(t, c.op(t.parameter(a), t.parameter(b))); }),
              kGradTolerance);
  }
}

TEST_F(OpFixture, MinimumMaximumRouteGradientToTheChosenOperand) {
  // Interleave which operand wins, with gaps far larger than the difference step.
  for (Index k = 0; k < a.value.size(); ++k) b.value.data()[k] = a.value.data()[k] + (k % 2 == 0 ? 0.3 : -0.3);
  Tape tape;
  EXPECT_EQ(minimum(tape.parameter(a), tape.parameter(b)).value(), a.value.cwiseMin(b.value));
  EXPECT_EQ(maximum(tape.parameter(a), tape.parameter(b)).value(), a.value.cwiseMax(b.value));
  EXPECT_LT(gradient_error({&a, &b}, [&](Tape& t) { return weighted_sum(t, minimum(t.parameter(a), t.parameter(b))); }),
            kGradTolerance);
  EXPECT_LT(gradient_error({&a, &b}, [&](Tape& t) { return weighted_sum(t, maximum(t.parameter(a), t.parameter(b))); }),
            kGradTolerance);
}

TEST_F(OpFixture, ElementwiseUnary) {
  // Inputs in [0.2, 1.2) with random signs: away from relu's kink, valid for log/sqrt after abs.
  for (Index k = 0; k < a.value.size(); ++k) a.value.data()[k] = (k % 3 == 0 ? -1.0 : 1.0) * (0.2 + std::abs(a.value.data()[k]));
  const Matrix positive = a.value.cwiseAbs();
  const auto x = a.value.array();
  struct Case {
    const char* name;
    Var (*op)(Var);
    Matrix input;
    Matrix expected;
  };
  const Case cases[] = {
      {"neg", neg, a.value, -a.value},
      {"tanh", tanh, a.value, x.tanh().matrix()},
      {"sigmoid", sigmoid, a.value, (1.0 / (1.0 + (-x).exp())).matrix()},
      {"relu", relu, a.value, x.max(0.0).matrix()},
      {"exp", exp, a.value, x.exp().matrix()},
      {"log", log, positive, positive.array().log().matrix()},
      {"softplus", softplus, a.value, (1.0 + x.exp()).log().matrix()},
      {"square", square, a.value, x.square().matrix()},
      {"sqrt", sqrt, positive, positive.array().sqrt().matrix()},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    Parameter input = make_param("input", c.input);
    Tape tape;
    EXPECT_TRUE(c.op(tape.parameter(input)).value().isApprox(c.expected, 1e-14));
    EXPECT_LT(gradient_error({&input}, [&](Tape& t) { return weighted_sum(t, c.op(t.parameter(input))); }), kGradTolerance);
  }
}

TEST_F(OpFixture, SoftplusStaysFiniteForLargeInputs) {
  Tape tape;
  Matrix big(1, 3);
  big << -800.0, 0.0, 800.0;
  const Matrix y = softplus(tape.constant(big)).value();
  EXPECT_NEAR(y(0, 0), 0.0, 1e-300);
  EXPECT_DOUBLE_EQ(y(0, 1), std::log(2.0));
  EXPECT_DOUBLE_EQ(y(0, 2), 800.0);
}

TEST_F(OpFixture, ScalarOpsAndOperators) {
  Tape tape;
  const Var x = tape.parameter(a);
  const Var y = tape.parameter(b);
  EXPECT_TRUE(scale(x, 2.5).value().isApprox(2.5 * a.value));
  EXPECT_TRUE(add_scalar(x, -0.5).value().isApprox((a.value.array() - 0.5).matrix()));
  EXPECT_TRUE((x + y).value().isApprox(a.value + b.value));
  EXPECT_TRUE((x - y).value().isApprox(a.value - b.value));
  EXPECT_TRUE((-x).value().isApprox(-a.value));
  EXPECT_TRUE((3.0 * x).value().isApprox(3.0 * a.value));
  EXPECT_TRUE((x / 4.0).value().isApprox(0.25 * a.value));
  EXPECT_TRUE((1.0 - x).value().isApprox((1.0 - a.value.array()).matrix()));
  EXPECT_TRUE((x - 1.0).value().isApprox((a.value.array() - 1.0).matrix()));
  EXPECT_LT(gradient_error({&a, &b},
                           [&](Tape& t) {
                             const Var p = t.parameter(a), q = t.parameter(b);
                             return weighted_sum(t, 2.0 * (1.0 - p) + scale(q, -1.5) / 3.0 + add_scalar(p, 0.7) - q);
                           }),
            kGradTolerance);
}

TEST_F(OpFixture, Reductions) {
  struct Case {
    const char* name;
    Var (*op)(Var);
    Matrix expected;
  };
  const Case cases[] = {
      {"sum", sum, Matrix::Constant(1, 1, a.value.sum())},
      {"mean", mean, Matrix::Constant(1, 1, a.value.mean())},
      {"rowwise_sum", rowwise_sum, a.value.rowwise().sum()},
      {"colwise_sum", colwise_sum, a.value.colwise().sum()},
      {"rowwise_mean", rowwise_mean, a.value.rowwise().mean()},
      {"colwise_mean", colwise_mean, a.value.colwise().mean()},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    Tape tape;
    EXPECT_TRUE(c.op(tape.parameter(a)).value().isApprox(c.expected, 1e-14));
    EXPECT_LT(gradient_error({&a}, [&](Tape& t) { return weighted_sum(t, c.op(t.parameter(a))); }), kGradTolerance);
  }
}

TEST_F(OpFixture, ConcatAndSlice) {
  Parameter tall = make_param("tall", random_matrix(2, 4, rng));
  Parameter wide = make_param("wide", random_matrix(3, 2, rng));
  Tape tape;
  Matrix by_cols(3, 6), by_rows(5, 4);
  by_cols << a.value, wide.value;
  by_rows << a.value, tall.value;
  EXPECT_EQ(concat_cols(tape.parameter(a), tape.parameter(wide)).value(), by_cols);
  EXPECT_EQ(concat_rows(tape.parameter(a), tape.parameter(tall)).value(), by_rows);
  EXPECT_EQ(slice_cols(tape.parameter(a), 1, 2).value(), a.value.middleCols(1, 2));
  EXPECT_EQ(slice_rows(tape.parameter(a), 1, 2).value(), a.value.middleRows(1, 2));
  EXPECT_LT(gradient_error({&a, &wide}, [&](Tape& t) { return weighted_sum(t, concat_cols(t.parameter(a), t.parameter(wide))); }),
            kGradTolerance);
  EXPECT_LT(gradient_error({&a, &tall}, [&](Tape& t) { return weighted_sum(t, concat_rows(t.parameter(a), t.parameter(tall))); }),
            kGradTolerance);
  // Two overlapping slices of one parameter: their gradients must add.
  EXPECT_LT(gradient_error({&a},
                           [&](Tape& t) {
                             const Var x = t.parameter(a);
                             return weighted_sum(t, slice_cols(x, 1, 2), 3) + weighted_sum(t, slice_cols(x, 0, 3), 4) +
                                    weighted_sum(t, slice_rows(x, 2, 1), 5);
                           }),
            kGradTolerance);
}

TEST_F(OpFixture, LogSoftmax) {
  a.value.row(0) *= 300.0;  // exp would overflow without the max shift
  Tape tape;
  const Matrix y = log_softmax(tape.parameter(a)).value();
  ASSERT_TRUE(y.allFinite());
  for (Index i = 0; i < y.rows(); ++i) EXPECT_NEAR(y.row(i).array().exp().sum(), 1.0, 1e-14);
  const Matrix expected = a.value.row(1).array() - std::log(a.value.row(1).array().exp().sum());
  EXPECT_TRUE(y.row(1).isApprox(expected, 1e-14));
  a.value.row(0) /= 300.0;
  EXPECT_LT(gradient_error({&a}, [&](Tape& t) { return weighted_sum(t, log_softmax(t.parameter(a))); }), kGradTolerance);
}

TEST_F(OpFixture, Gather) {
  const std::vector<Index> column = {2, 0, 2};
  Tape tape;
  const Matrix y = gather(tape.parameter(a), column).value();
  ASSERT_EQ(y.rows(), 3);
  ASSERT_EQ(y.cols(), 1);
  for (Index i = 0; i < 3; ++i) EXPECT_EQ(y(i, 0), a.value(i, column[static_cast<std::size_t>(i)]));
  EXPECT_LT(gradient_error({&a}, [&](Tape& t) { return weighted_sum(t, gather(t.parameter(a), column)); }), kGradTolerance);
  const std::vector<Index> outside = {0, 4, 1};
  EXPECT_THROW(gather(tape.parameter(a), outside), std::invalid_argument);
}

TEST_F(OpFixture, ClampPassesGradientOnlyInside) {
  // Entries at ±0.9 or ±0.1 around bounds ±0.5: far from the bounds relative to h.
  for (Index k = 0; k < a.value.size(); ++k) a.value.data()[k] = (k % 2 == 0 ? 1.0 : -1.0) * (k % 3 == 0 ? 0.9 : 0.1);
  Tape tape;
  EXPECT_EQ(clamp(tape.parameter(a), -0.5, 0.5).value(), a.value.cwiseMax(-0.5).cwiseMin(0.5));
  EXPECT_LT(gradient_error({&a}, [&](Tape& t) { return weighted_sum(t, clamp(t.parameter(a), -0.5, 0.5)); }), kGradTolerance);
  tape.clear();
  a.grad.setZero();
  tape.backward(sum(clamp(tape.parameter(a), -0.5, 0.5)));
  for (Index k = 0; k < a.value.size(); ++k) EXPECT_EQ(a.grad.data()[k], std::abs(a.value.data()[k]) < 0.5 ? 1.0 : 0.0);
}

TEST_F(OpFixture, BroadcastRows) {
  Parameter row = make_param("row", random_matrix(1, 4, rng));
  Tape tape;
  EXPECT_EQ(broadcast_rows(tape.parameter(row), 5).value(), row.value.replicate(5, 1));
  EXPECT_LT(gradient_error({&row}, [&](Tape& t) { return weighted_sum(t, broadcast_rows(t.parameter(row), 5)); }),
            kGradTolerance);
}

TEST_F(OpFixture, BlockMatmulIsABlockDiagonalProduct) {
  // 3 groups of 2 inputs -> 2 outputs each: the same as x times the block-diagonal matrix.
  Parameter x = make_param("x", random_matrix(5, 6, rng));
  Parameter w = make_param("w", random_matrix(6, 2, rng));
  Matrix block_diagonal = Matrix::Zero(6, 6);
  for (Index k = 0; k < 3; ++k) block_diagonal.block(2 * k, 2 * k, 2, 2) = w.value.middleRows(2 * k, 2);
  Tape tape;
  EXPECT_TRUE(block_matmul(tape.parameter(x), tape.parameter(w), 3).value().isApprox(x.value * block_diagonal, 1e-14));
  EXPECT_LT(gradient_error({&x, &w}, [&](Tape& t) { return weighted_sum(t, block_matmul(t.parameter(x), t.parameter(w), 3)); }),
            kGradTolerance);
  // One output per group (NOTEARS-MLP's last layer), used twice so gradients accumulate.
  Parameter v = make_param("v", random_matrix(6, 1, rng));
  EXPECT_LT(gradient_error({&x, &v},
                           [&](Tape& t) {
                             const Var y = block_matmul(sigmoid(t.parameter(x)), t.parameter(v), 3);
                             return weighted_sum(t, square(y)) + weighted_sum(t, y, 5);
                           }),
            kGradTolerance);
  EXPECT_THROW(block_matmul(tape.parameter(x), tape.parameter(w), 4), std::invalid_argument);
}

TEST_F(OpFixture, SharedSubexpressionsAccumulate) {
  // x used three times, one intermediate used twice: a PPO-like clipped objective.
  Parameter adv = make_param("adv", random_matrix(3, 4, rng));
  EXPECT_LT(gradient_error({&a, &adv},
                           [&](Tape& t) {
                             const Var x = t.parameter(a);
                             const Var ratio = exp(x - 0.1 * square(x));
                             const Var weight = t.parameter(adv);
                             return mean(maximum(neg(mul(weight, ratio)), neg(mul(weight, clamp(ratio, 0.8, 1.2))))) +
                                    mean(mul(x, x));
                           }),
            kGradTolerance);
}

TEST(Tape, GradientsAccumulateAcrossBackwardCalls) {
  Parameter p = make_param("p", Matrix::Constant(2, 2, 3.0));
  Tape tape;
  tape.backward(sum(square(tape.parameter(p))));
  tape.clear();
  tape.backward(sum(square(tape.parameter(p))));
  EXPECT_EQ(p.grad, Matrix::Constant(2, 2, 12.0));  // 2 · (2 · 3)
}

TEST(Tape, ConstantsGetNoGradientAndALossWithoutParametersIsANoOp) {
  Tape tape;
  const Var c = tape.constant(Matrix::Ones(2, 2));
  EXPECT_NO_THROW(tape.backward(sum(c)));
  Parameter p = make_param("p", Matrix::Ones(2, 2));
  tape.backward(sum(mul(tape.parameter(p), c)));
  EXPECT_EQ(p.grad, Matrix::Ones(2, 2));
}

TEST(Tape, ClearKeepsNodeStorage) {
  Rng rng(3);
  Parameter w = make_param("w", random_matrix(16, 8, rng));
  const Matrix input = random_matrix(32, 8, rng);
  Tape tape;
  auto record = [&] { return tanh(matmul(tape.constant(input), transpose(tape.parameter(w)))); };
  const double* first = record().value().data();
  const std::size_t nodes = tape.size();
  tape.clear();
  EXPECT_EQ(tape.size(), 0u);
  const Var again = record();
  EXPECT_EQ(tape.size(), nodes);
  EXPECT_EQ(again.value().data(), first) << "the re-recorded node reallocated its value";
  EXPECT_TRUE(again.value().isApprox((input * w.value.transpose()).array().tanh().matrix()));
}

TEST(Tape, ValuesStayValidWhileRecording) {
  Tape tape;
  const Var first = tape.constant(Matrix::Constant(1, 1, 2.0));
  const Matrix& value = first.value();
  for (int k = 0; k < 10000; ++k) add_scalar(first, 1.0);
  EXPECT_EQ(value(0, 0), 2.0);
}

TEST(Tape, ShapeErrorsThrow) {
  Tape tape;
  const Var a = tape.constant(Matrix::Ones(2, 3));
  const Var b = tape.constant(Matrix::Ones(3, 2));
  EXPECT_THROW(add(a, b), std::invalid_argument);
  EXPECT_THROW(matmul(a, a), std::invalid_argument);
  EXPECT_THROW(tape.backward(a), std::invalid_argument);
  EXPECT_THROW(slice_cols(a, 2, 2), std::invalid_argument);
  Tape other;
  EXPECT_THROW(add(a, other.constant(Matrix::Ones(2, 3))), std::invalid_argument);
}

}  // namespace
}  // namespace cpo::nn
