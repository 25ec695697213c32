/// Structure-learning recovery and wall time (issue 20): NOTEARS-linear beside NOTEARS-MLP on
/// NOTEARS's nonlinear "mlp" SEM (tests/scm/learn_data.hpp), ER graphs with k·d edges, n rows.
/// Each run is one learn; the counters are its SHD, TPR and FDR against the true graph, the
/// time is its wall time. docs/scm-format.md "Learning a graph" has the figures:
///   bench_scm_learn --benchmark_filter='d:10'   (d = 10, 3 seeds × ER1/ER2 × both methods)
#include <benchmark/benchmark.h>

#include "../scm/learn_data.hpp"
#include "scm/learn.hpp"

namespace {

using namespace cpo::scm;

/// Args: d, edges per node k, seed, method (0 notears, 1 notears-mlp), rows n.
void BM_LearnNonlinearSem(benchmark::State& state) {
  const auto d = static_cast<int>(state.range(0));
  const auto k = static_cast<int>(state.range(1));
  const auto seed = static_cast<std::uint64_t>(state.range(2));
  const bool mlp = state.range(3) == 1;
  const auto n = static_cast<int>(state.range(4));
  cpo::Rng rng(seed);
  const Eigen::MatrixXd truth = test_data::random_er_dag(rng, d, k * d);
  const Eigen::MatrixXd x = test_data::simulate_mlp_sem(rng, truth, n);
  NotearsResult learned;
  for (auto _ : state) {
    if (mlp) {
      NotearsMlpOptions options;
      options.seed = seed;
      learned = notears_mlp(x, options);
    } else {
      learned = notears_linear(x, NotearsOptions{});
    }
    benchmark::DoNotOptimize(learned.weights.data());
  }
  const GraphAccuracy accuracy = graph_accuracy(test_data::edges_of(truth), test_data::edges_of(learned.weights));
  state.counters["shd"] = accuracy.shd;
  state.counters["tpr"] = accuracy.tpr;
  state.counters["fdr"] = accuracy.fdr;
  state.counters["true_edges"] = accuracy.true_edges;
  state.counters["predicted"] = accuracy.predicted_edges;
  state.counters["outer"] = learned.outer_iterations;
  state.counters["inner"] = learned.inner_iterations;
  state.SetLabel(mlp ? "notears-mlp" : "notears");
}

void Settings(benchmark::internal::Benchmark* bench) {
  bench->ArgNames({"d", "k", "seed", "mlp", "n"});
  for (const int d : {10, 20})
    for (const int k : {1, 2})
      for (const int seed : {1, 2, 3})
        for (const int method : {0, 1}) bench->Args({d, k, seed, method, 1000});
  bench->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
}
BENCHMARK(BM_LearnNonlinearSem)->Apply(Settings);

}  // namespace

BENCHMARK_MAIN();
