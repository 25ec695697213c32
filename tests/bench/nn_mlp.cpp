// MLP 8-64-64-2 (tanh): the library against a hand-written Eigen implementation of the same
// network, in the same run. Goals (issue 2): inference at batch 1 <= 1.2x hand-written,
// tape forward+backward at batch 512 <= 1.5x hand-written.
//   build-nn/bin/bench_nn_mlp --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include "core/rng.hpp"
#include "nn/layers.hpp"
#include "nn/optim.hpp"
#include "nn/vector_tanh.hpp"

namespace {

using cpo::nn::Matrix;

constexpr Eigen::Index kInput = 8, kHidden = 64, kOutput = 2;

cpo::nn::MLP make_mlp() {
  cpo::Rng rng(42);
  cpo::nn::MLPDef def;
  def.input = kInput;
  def.hidden = {kHidden, kHidden};
  def.output = kOutput;
  return cpo::nn::MLP("bench", def, rng);
}

Matrix random_batch(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed) {
  cpo::Rng rng(seed);
  Matrix m(rows, cols);
  for (Eigen::Index k = 0; k < m.size(); ++k) m.data()[k] = rng.normal();
  return m;
}

/// The same network written directly in Eigen: preallocated activations, noalias products.
struct HandWritten {
  const Matrix &w0, &b0, &w1, &b1, &w2, &b2;
  Matrix h0, h1, out;                              // activations
  Matrix d_out, d_h1, d_h0;                        // backward intermediates
  Matrix g_w0, g_b0, g_w1, g_b1, g_w2, g_b2;       // parameter gradients

  explicit HandWritten(const cpo::nn::MLP& mlp)
      : w0(mlp.layers[0].weight.value), b0(mlp.layers[0].bias.value), w1(mlp.layers[1].weight.value),
        b1(mlp.layers[1].bias.value), w2(mlp.layers[2].weight.value), b2(mlp.layers[2].bias.value) {}

  const Matrix& forward(const Matrix& x) {
    h0.noalias() = x * w0.transpose();
    h0.rowwise() += b0.row(0);
    h0 = cpo::nn::vector_tanh(h0.array()).matrix();  // the library's tanh, so only the structure differs
    h1.noalias() = h0 * w1.transpose();
    h1.rowwise() += b1.row(0);
    h1 = cpo::nn::vector_tanh(h1.array()).matrix();
    out.noalias() = h1 * w2.transpose();
    out.rowwise() += b2.row(0);
    return out;
  }

  /// Gradients of mean((out - target)²) after forward().
  void backward(const Matrix& x, const Matrix& target) {
    d_out = (2.0 / static_cast<double>(out.size())) * (out - target);
    g_w2.noalias() = d_out.transpose() * h1;
    g_b2 = d_out.colwise().sum();
    d_h1.noalias() = d_out * w2;
    d_h1.array() *= 1.0 - h1.array().square();
    g_w1.noalias() = d_h1.transpose() * h0;
    g_b1 = d_h1.colwise().sum();
    d_h0.noalias() = d_h1 * w1;
    d_h0.array() *= 1.0 - h0.array().square();
    g_w0.noalias() = d_h0.transpose() * x;
    g_b0 = d_h0.colwise().sum();
  }
};

void BM_Infer_Library(benchmark::State& state) {
  const cpo::nn::MLP mlp = make_mlp();
  const Matrix x = random_batch(1, kInput, 1);
  cpo::nn::Workspace workspace;
  for (auto _ : state) benchmark::DoNotOptimize(mlp.infer(x, workspace).data());
}

void BM_Infer_HandWritten(benchmark::State& state) {
  const cpo::nn::MLP mlp = make_mlp();
  HandWritten net(mlp);
  const Matrix x = random_batch(1, kInput, 1);
  for (auto _ : state) benchmark::DoNotOptimize(net.forward(x).data());
}

void BM_TrainStep_Tape(benchmark::State& state) {
  cpo::nn::MLP mlp = make_mlp();
  const std::vector<cpo::nn::Parameter*> params = mlp.parameters();
  const Matrix x = random_batch(state.range(0), kInput, 1);
  const Matrix target = random_batch(state.range(0), kOutput, 2);
  cpo::nn::Tape tape;
  for (auto _ : state) {
    tape.clear();
    cpo::nn::zero_grad(params);
    const cpo::nn::Var out = mlp.forward(tape, tape.constant(x));
    tape.backward(mean(square(out - tape.constant(target))));
    benchmark::DoNotOptimize(params.front()->grad.data());
  }
}

void BM_TrainStep_HandWritten(benchmark::State& state) {
  const cpo::nn::MLP mlp = make_mlp();
  HandWritten net(mlp);
  const Matrix x = random_batch(state.range(0), kInput, 1);
  const Matrix target = random_batch(state.range(0), kOutput, 2);
  for (auto _ : state) {
    net.forward(x);
    net.backward(x, target);
    benchmark::DoNotOptimize(net.g_w0.data());
  }
}

}  // namespace

BENCHMARK(BM_Infer_Library);
BENCHMARK(BM_Infer_HandWritten);
BENCHMARK(BM_TrainStep_Tape)->Arg(512);
BENCHMARK(BM_TrainStep_HandWritten)->Arg(512);
BENCHMARK_MAIN();
