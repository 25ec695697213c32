// FusedMLP: the hand-written forward/backward against the tape (double: same function to
// rounding; float: within float's precision), for tanh and relu, and the gradients it adds.
#include <gtest/gtest.h>

#include "gradcheck.hpp"
#include "nn/fused_mlp.hpp"
#include "nn/optim.hpp"

namespace cpo::nn {
namespace {

using testing::random_matrix;

MLP make_mlp(Activation activation, std::uint64_t seed) {
  Rng rng(seed);
  MLPDef def;
  def.input = 7;
  def.hidden = {16, 12};
  def.output = 3;
  def.activation = activation;
  MLP mlp("net", def, rng);
  for (Linear& layer : mlp.layers) layer.bias.value = random_matrix(1, layer.bias.value.cols(), rng, -0.3, 0.3);
  return mlp;
}

/// Tape gradients of Σ c ⊙ mlp(x) (weights c fixed), and the output.
Matrix tape_gradients(MLP& mlp, const Matrix& x, const Matrix& c, std::vector<Matrix>& grads) {
  std::vector<Parameter*> params = mlp.parameters();
  zero_grad(params);
  Tape tape;
  const Var y = mlp.forward(tape, tape.constant(x));
  tape.backward(sum(mul(y, tape.constant(c))));
  grads.clear();
  for (Parameter* p : params) grads.push_back(p->grad);
  return y.value();
}

template <typename Scalar>
Matrix fused_gradients(MLP& mlp, const Matrix& x, const Matrix& c, std::vector<Matrix>& grads) {
  std::vector<Parameter*> params = mlp.parameters();
  zero_grad(params);
  FusedMLP<Scalar> fused;
  fused.load(mlp);
  using MatrixS = typename FusedMLP<Scalar>::MatrixS;
  const MatrixS xs = x.cast<Scalar>();
  const Matrix y = fused.forward(xs).template cast<double>();
  const MatrixS cs = c.cast<Scalar>();
  fused.backward(cs, mlp);
  grads.clear();
  for (Parameter* p : params) grads.push_back(p->grad);
  return y;
}

class FusedMLPTest : public ::testing::TestWithParam<Activation> {};

TEST_P(FusedMLPTest, DoubleMatchesTheTapeToRounding) {
  MLP mlp = make_mlp(GetParam(), 3);
  Rng rng(4);
  const Matrix x = random_matrix(37, 7, rng);
  const Matrix c = random_matrix(37, 3, rng, 0.5, 1.5);
  std::vector<Matrix> expected, got;
  const Matrix y_tape = tape_gradients(mlp, x, c, expected);
  const Matrix y_fused = fused_gradients<double>(mlp, x, c, got);
  EXPECT_TRUE(y_fused.isApprox(y_tape, 1e-13));
  ASSERT_EQ(got.size(), expected.size());
  for (std::size_t k = 0; k < got.size(); ++k) EXPECT_TRUE(got[k].isApprox(expected[k], 1e-12)) << k;
}

TEST_P(FusedMLPTest, FloatMatchesTheTapeToFloatPrecision) {
  MLP mlp = make_mlp(GetParam(), 5);
  Rng rng(6);
  const Matrix x = random_matrix(64, 7, rng);
  const Matrix c = random_matrix(64, 3, rng, 0.5, 1.5);
  std::vector<Matrix> expected, got;
  const Matrix y_tape = tape_gradients(mlp, x, c, expected);
  const Matrix y_fused = fused_gradients<float>(mlp, x, c, got);
  EXPECT_LT((y_fused - y_tape).norm(), 1e-5 * y_tape.norm());
  for (std::size_t k = 0; k < got.size(); ++k) EXPECT_LT((got[k] - expected[k]).norm(), 1e-5 * expected[k].norm()) << k;
}

TEST_P(FusedMLPTest, AddsIntoExistingGradientsAndIsDeterministic) {
  MLP mlp = make_mlp(GetParam(), 7);
  Rng rng(8);
  const Matrix x = random_matrix(20, 7, rng);
  const Matrix c = random_matrix(20, 3, rng);
  std::vector<Matrix> once, again;
  fused_gradients<float>(mlp, x, c, once);
  fused_gradients<float>(mlp, x, c, again);
  for (std::size_t k = 0; k < once.size(); ++k) EXPECT_EQ(once[k], again[k]);  // bit-identical
  // A second backward adds: twice the gradient.
  std::vector<Parameter*> params = mlp.parameters();
  zero_grad(params);
  FusedMLP<float> fused;
  fused.load(mlp);
  const Eigen::MatrixXf xf = x.cast<float>(), cf = c.cast<float>();
  fused.forward(xf);
  fused.backward(cf, mlp);
  fused.backward(cf, mlp);
  for (std::size_t k = 0; k < params.size(); ++k) EXPECT_TRUE(params[k]->grad.isApprox(2.0 * once[k], 1e-12)) << k;
}

TEST_P(FusedMLPTest, InputGradientMatchesTheTapeAndFormsNoParameterGradient) {
  MLP mlp = make_mlp(GetParam(), 11);
  Rng rng(12);
  Parameter x{"x", random_matrix(29, 7, rng), Matrix::Zero(29, 7)};
  const Matrix c = random_matrix(29, 3, rng, 0.5, 1.5);
  // The tape's d(Σ c ⊙ mlp(x))/dx (x a parameter of the tape), checked by central differences;
  // gradient_error leaves it in x.grad.
  EXPECT_LT(testing::gradient_error({&x}, [&](Tape& t) { return sum(mul(mlp.forward(t, t.parameter(x)), t.constant(c))); }),
            testing::kGradTolerance);
  std::vector<Parameter*> params = mlp.parameters();
  zero_grad(params);
  FusedMLP<double> fused;
  fused.load(mlp);
  fused.forward(x.value);
  EXPECT_TRUE(fused.input_gradient(c).isApprox(x.grad, 1e-12));
  for (Parameter* p : params) EXPECT_TRUE(p->grad.isZero(0.0)) << p->name;
  FusedMLP<float> single;
  single.load(mlp);
  single.forward(x.value.cast<float>());
  EXPECT_LT((single.input_gradient(c.cast<float>()).cast<double>() - x.grad).norm(), 1e-5 * x.grad.norm());
  EXPECT_THROW(single.input_gradient(Eigen::MatrixXf::Zero(3, 3)), std::invalid_argument);
}

INSTANTIATE_TEST_SUITE_P(Activations, FusedMLPTest, ::testing::Values(Activation::tanh, Activation::relu));

TEST(FusedMLP, RejectsAnUnloadedNetworkAndWrongShapes) {
  FusedMLP<float> fused;
  EXPECT_THROW(fused.forward(Eigen::MatrixXf::Zero(2, 7)), std::logic_error);
  MLP mlp = make_mlp(Activation::tanh, 9);
  fused.load(mlp);
  EXPECT_THROW(fused.forward(Eigen::MatrixXf::Zero(2, 6)), std::invalid_argument);
  fused.forward(Eigen::MatrixXf::Zero(2, 7));
  EXPECT_THROW(fused.backward(Eigen::MatrixXf::Zero(3, 3), mlp), std::invalid_argument);
}

}  // namespace
}  // namespace cpo::nn
