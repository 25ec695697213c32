// Linear / MLP / GRU: initialization, tape vs no-grad paths, gradient checks.
#include <gtest/gtest.h>

#include <cmath>

#include "gradcheck.hpp"
#include "nn/layers.hpp"
#include "nn/optim.hpp"

namespace cpo::nn {
namespace {

using testing::gradient_error;
using testing::kGradTolerance;
using testing::make_param;
using testing::random_matrix;
using testing::weighted_sum;

TEST(Orthogonal, ColumnsAreOrthonormalTimesGainForSquareAndTallShapes) {
  Rng rng(1);
  for (const auto& [rows, cols] : {std::pair<Index, Index>{8, 8}, {10, 4}, {64, 8}}) {
    const double gain = std::sqrt(2.0);
    const Matrix w = orthogonal(rows, cols, gain, rng);
    ASSERT_EQ(w.rows(), rows);
    ASSERT_EQ(w.cols(), cols);
    EXPECT_TRUE((w.transpose() * w).isApprox(gain * gain * Matrix::Identity(cols, cols), 1e-12)) << rows << "x" << cols;
  }
}

TEST(Orthogonal, WideMatricesHaveOrthonormalRows) {
  Rng rng(2);
  const Matrix w = orthogonal(4, 10, 0.5, rng);
  EXPECT_TRUE((w * w.transpose()).isApprox(0.25 * Matrix::Identity(4, 4), 1e-12));
}

TEST(Orthogonal, IsDeterministicPerSeedAndDiffersAcrossSeeds) {
  Rng a(5), b(5), c(6);
  const Matrix wa = orthogonal(6, 3, 1.0, a);
  EXPECT_EQ(wa, orthogonal(6, 3, 1.0, b));
  EXPECT_GT((wa - orthogonal(6, 3, 1.0, c)).norm(), 0.1);
}

TEST(Linear, HasNamedOrthogonalWeightAndZeroBias) {
  Rng rng(3);
  Linear layer("policy/l0", 8, 64, 2.0, rng);
  EXPECT_EQ(layer.weight.name, "policy/l0/weight");
  EXPECT_EQ(layer.bias.name, "policy/l0/bias");
  EXPECT_EQ(layer.weight.value.rows(), 64);
  EXPECT_EQ(layer.weight.value.cols(), 8);
  EXPECT_TRUE((layer.weight.value.transpose() * layer.weight.value).isApprox(4.0 * Matrix::Identity(8, 8), 1e-12));
  EXPECT_EQ(layer.bias.value, Matrix::Zero(1, 64));
  EXPECT_EQ(layer.parameters(), (std::vector<Parameter*>{&layer.weight, &layer.bias}));
}

TEST(MLP, LayersParametersAndGainsFollowTheDefinition) {
  Rng rng(4);
  MLPDef def;
  def.input = 5;
  def.hidden = {16, 8};
  def.output = 3;
  def.output_gain = 0.01;
  MLP mlp("critic", def, rng);
  ASSERT_EQ(mlp.layers.size(), 3u);
  EXPECT_EQ(mlp.input_size(), 5);
  EXPECT_EQ(mlp.output_size(), 3);
  const std::vector<Parameter*> params = mlp.parameters();
  ASSERT_EQ(params.size(), 6u);
  EXPECT_EQ(params[0]->name, "critic/l0/weight");
  EXPECT_EQ(params[5]->name, "critic/l2/bias");
  EXPECT_EQ(params[2]->value.rows(), 8);
  EXPECT_EQ(params[2]->value.cols(), 16);
  // The output layer is 3x8 (wide): orthonormal rows scaled by 0.01.
  const Matrix& out = params[4]->value;
  EXPECT_TRUE((out * out.transpose()).isApprox(1e-4 * Matrix::Identity(3, 3), 1e-12));
}

class MLPActivation : public ::testing::TestWithParam<Activation> {};

TEST_P(MLPActivation, InferMatchesTheTapeAndGradientsMatchFiniteDifferences) {
  Rng rng(5);
  MLPDef def;
  def.input = 3;
  def.hidden = {5, 4};
  def.output = 2;
  def.activation = GetParam();
  MLP mlp("net", def, rng);
  for (Parameter* p : mlp.parameters()) p->value += 0.1 * random_matrix(p->value.rows(), p->value.cols(), rng);
  Parameter input = make_param("input", random_matrix(7, 3, rng));

  Tape tape;
  const Matrix on_tape = mlp.forward(tape, tape.constant(input.value)).value();
  Workspace workspace;
  EXPECT_TRUE(mlp.infer(input.value, workspace).isApprox(on_tape, 1e-14));
  Matrix manual = input.value;
  for (std::size_t k = 0; k < mlp.layers.size(); ++k) {
    manual = (manual * mlp.layers[k].weight.value.transpose()).rowwise() + mlp.layers[k].bias.value.row(0);
    if (k + 1 == mlp.layers.size()) break;
    if (GetParam() == Activation::tanh)
      manual = manual.array().tanh().matrix();
    else
      manual = manual.cwiseMax(0.0);
  }
  EXPECT_TRUE(on_tape.isApprox(manual, 1e-14));

  std::vector<Parameter*> checked = mlp.parameters();
  checked.push_back(&input);
  EXPECT_LT(gradient_error(checked, [&](Tape& t) { return weighted_sum(t, mlp.forward(t, t.parameter(input))); }),
            kGradTolerance);
}

INSTANTIATE_TEST_SUITE_P(Activations, MLPActivation, ::testing::Values(Activation::tanh, Activation::relu));

TEST(MLP, ActivationNamesRoundTrip) {
  EXPECT_EQ(activation_from_name("tanh"), Activation::tanh);
  EXPECT_EQ(activation_from_name("relu"), Activation::relu);
  EXPECT_FALSE(activation_from_name("gelu").has_value());
  EXPECT_EQ(activation_name(Activation::relu), "relu");
}

/// A GRU with non-trivial biases (the constructor zeroes them, which would hide bias bugs).
GRU make_gru(Index input, Index hidden, int layers, Rng& rng) {
  GRU gru("memory", {input, hidden, layers}, rng);
  for (Parameter* p : gru.parameters()) p->value += 0.3 * random_matrix(p->value.rows(), p->value.cols(), rng);
  return gru;
}

TEST(GRU, OneStepFollowsTheGateEquations) {
  Rng rng(6);
  GRU gru = make_gru(3, 4, 1, rng);
  const Matrix x = random_matrix(2, 3, rng);
  const Matrix h = random_matrix(2, 4, rng);
  const GRU::Layer& l = gru.layers[0];
  auto gate = [&](Index g, const Matrix& in, const Parameter& w, const Parameter& b) -> Matrix {
    return (in * w.value.middleRows(g * 4, 4).transpose()).rowwise() + b.value.middleCols(g * 4, 4).row(0);
  };
  auto sigma = [](const Matrix& v) -> Matrix { return (1.0 / (1.0 + (-v.array()).exp())).matrix(); };
  const Matrix r = sigma(gate(0, x, l.weight_ih, l.bias_ih) + gate(0, h, l.weight_hh, l.bias_hh));
  const Matrix z = sigma(gate(1, x, l.weight_ih, l.bias_ih) + gate(1, h, l.weight_hh, l.bias_hh));
  const Matrix n = (gate(2, x, l.weight_ih, l.bias_ih).array() + r.array() * gate(2, h, l.weight_hh, l.bias_hh).array()).tanh().matrix();
  const Matrix expected = ((1.0 - z.array()) * n.array() + z.array() * h.array()).matrix();

  std::vector<Matrix> hidden = {h};
  Workspace workspace;
  EXPECT_TRUE(gru.step(x, hidden, workspace).isApprox(expected, 1e-14));
  Tape tape;
  const Var xs[] = {tape.constant(x)};
  const Var hs[] = {tape.constant(h)};
  EXPECT_TRUE(gru.forward(tape, xs, hs).outputs[0].value().isApprox(expected, 1e-14));
}

TEST(GRU, StepMatchesForwardOverASequenceWithResets) {
  Rng rng(7);
  GRU gru = make_gru(3, 4, 2, rng);
  const Index batch = 3, steps = 5;
  std::vector<Matrix> xs, resets;
  for (Index t = 0; t < steps; ++t) {
    xs.push_back(random_matrix(batch, 3, rng));
    Matrix reset = Matrix::Zero(batch, 1);
    if (t == 2) reset(1, 0) = 1.0;
    if (t == 3) reset(0, 0) = reset(2, 0) = 1.0;
    resets.push_back(reset);
  }
  std::vector<Matrix> h0 = {random_matrix(batch, 4, rng), random_matrix(batch, 4, rng)};

  Tape tape;
  std::vector<Var> inputs, initial;
  for (const Matrix& x : xs) inputs.push_back(tape.constant(x));
  for (const Matrix& h : h0) initial.push_back(tape.constant(h));
  const GRU::Sequence seq = gru.forward(tape, inputs, initial, resets);
  ASSERT_EQ(seq.outputs.size(), static_cast<std::size_t>(steps));
  ASSERT_EQ(seq.final_hidden.size(), 2u);

  std::vector<Matrix> hidden = h0;
  Workspace workspace;
  for (Index t = 0; t < steps; ++t) {
    const Matrix& out = gru.step(xs[static_cast<std::size_t>(t)], hidden, workspace, resets[static_cast<std::size_t>(t)]);
    EXPECT_TRUE(out.isApprox(seq.outputs[static_cast<std::size_t>(t)].value(), 1e-13)) << "step " << t;
  }
  EXPECT_TRUE(hidden[0].isApprox(seq.final_hidden[0].value(), 1e-13));
  EXPECT_TRUE(hidden[1].isApprox(seq.final_hidden[1].value(), 1e-13));

  // Row 1 restarts at t = 2: from then on it must equal a fresh run from zero state.
  std::vector<Matrix> fresh = gru.zero_hidden(1);
  for (Index t = 2; t < steps; ++t) {
    const Matrix out = gru.step(xs[static_cast<std::size_t>(t)].row(1), fresh, workspace);
    EXPECT_TRUE(out.isApprox(seq.outputs[static_cast<std::size_t>(t)].value().row(1), 1e-13)) << "step " << t;
  }
}

TEST(GRU, BackpropagationThroughTimeMatchesFiniteDifferences) {
  Rng rng(8);
  GRU gru = make_gru(2, 3, 2, rng);
  const Index batch = 2, steps = 4;
  std::vector<Parameter> xs;
  std::vector<Matrix> resets;
  for (Index t = 0; t < steps; ++t) {
    xs.push_back(make_param(std::string("x").append(std::to_string(t)), random_matrix(batch, 2, rng)));
    Matrix reset = Matrix::Zero(batch, 1);
    if (t == 2) reset(0, 0) = 1.0;  // row 0 starts a new episode in the middle of the sequence
    resets.push_back(reset);
  }
  std::vector<Parameter> h0 = {make_param("h0_l0", random_matrix(batch, 3, rng)), make_param("h0_l1", random_matrix(batch, 3, rng))};
  std::vector<Parameter*> checked = gru.parameters();
  for (Parameter& x : xs) checked.push_back(&x);
  for (Parameter& h : h0) checked.push_back(&h);

  // Outputs from step `first` on (plus the final state of layer 0).
  auto loss_from = [&](std::size_t first) {
    return [&, first](Tape& t) {
      std::vector<Var> inputs, initial;
      for (Parameter& x : xs) inputs.push_back(t.parameter(x));
      for (Parameter& h : h0) initial.push_back(t.parameter(h));
      const GRU::Sequence seq = gru.forward(t, inputs, initial, resets);
      Var total = weighted_sum(t, seq.final_hidden[0], 1);
      for (std::size_t k = first; k < seq.outputs.size(); ++k) total = total + weighted_sum(t, seq.outputs[k], 10 + k);
      return total;
    };
  };
  EXPECT_LT(gradient_error(checked, loss_from(0)), kGradTolerance);

  // After the reset at step 2, row 0 no longer depends on its initial state.
  zero_grad(checked);
  Tape tape;
  tape.backward(loss_from(2)(tape));
  EXPECT_EQ(h0[0].grad.row(0).norm(), 0.0);
  EXPECT_EQ(h0[1].grad.row(0).norm(), 0.0);
  EXPECT_GT(h0[0].grad.row(1).norm(), 0.0);
  EXPECT_GT(h0[1].grad.row(1).norm(), 0.0);
}

TEST(GRU, ParametersAreNamedPerLayerInAFixedOrder) {
  Rng rng(9);
  GRU gru("memory", {5, 8, 2}, rng);
  const std::vector<Parameter*> params = gru.parameters();
  ASSERT_EQ(params.size(), 8u);
  EXPECT_EQ(params[0]->name, "memory/l0/weight_ih");
  EXPECT_EQ(params[0]->value.rows(), 24);
  EXPECT_EQ(params[0]->value.cols(), 5);
  EXPECT_EQ(params[4]->name, "memory/l1/weight_ih");
  EXPECT_EQ(params[4]->value.cols(), 8);
  EXPECT_EQ(params[7]->name, "memory/l1/bias_hh");
  EXPECT_EQ(gru.input_size(), 5);
  EXPECT_EQ(gru.hidden_size(), 8);
}

}  // namespace
}  // namespace cpo::nn
