/// Throughput of the SCM engine: ancestral sampling (samples/s) and the batched do-query that is
/// the inner loop of CPO's causal advantage (E[R | do(A = a_t), C = c_t], K noise draws per state).
#include <benchmark/benchmark.h>

#include "scm/graph.hpp"
#include "scm/simulate.hpp"

namespace {

using namespace cpo::scm;

/// `n` variables; variable i has up to 3 parents among the previous 6; the last is the reward.
/// Mechanisms are linear (β = 0.3) or, for non-roots, mlps with two hidden layers of 32 tanh units.
Scm chain_model(int n, bool mlp) {
  cpo::Rng rng(1);
  Scm scm;
  scm.name = mlp ? "bench_mlp" : "bench_linear";
  for (int i = 0; i < n; ++i)
    scm.variables.push_back({"X" + std::to_string(i), VariableKind::continuous,
                             i == n - 1 ? VariableRole::reward : VariableRole::observed, {}, ""});
  for (int i = 1; i < n; ++i)
    for (int back = 1; back <= std::min(i, 6); back += 2)
      scm.edges.push_back({"X" + std::to_string(i - back), "X" + std::to_string(i)});
  for (const Variable& variable : scm.variables) {
    Mechanism mechanism;
    mechanism.parents = parents_of(scm, variable.name);
    mechanism.noise = {NoiseType::gaussian, 0.5, 0.0, 0.0};
    const auto inputs = static_cast<Eigen::Index>(mechanism.parents.size());
    if (mlp && inputs > 0) {
      mechanism.type = MechanismType::mlp;
      mechanism.hidden = {32, 32};
      cpo::nn::MLPDef def;
      def.input = inputs;
      def.hidden = {32, 32};
      mechanism.network = cpo::nn::MLP("mechanisms/" + variable.name, def, rng);
    } else {
      mechanism.coef = Eigen::VectorXd::Constant(inputs, 0.3);
    }
    scm.mechanisms[variable.name] = mechanism;
  }
  validate_scm(scm);
  return scm;
}

void sample_throughput(benchmark::State& state, bool mlp) {
  const Scm scm = chain_model(static_cast<int>(state.range(0)), mlp);
  const Eigen::Index batch = state.range(1);
  cpo::Rng rng(2);
  for (auto _ : state) benchmark::DoNotOptimize(sample(scm, batch, rng).values.data());
  state.SetItemsProcessed(state.iterations() * batch);  // items/s = samples/s
}

void BM_SampleLinear(benchmark::State& state) { sample_throughput(state, false); }
void BM_SampleMlp(benchmark::State& state) { sample_throughput(state, true); }
BENCHMARK(BM_SampleLinear)->Args({50, 4096})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SampleMlp)->Args({20, 4096})->Unit(benchmark::kMillisecond);

/// One do-query: 2048 states, the action in the middle of the graph intervened per row, the
/// context = every variable that is not a descendant of the action, K = 16 noise draws each.
void do_query(benchmark::State& state, bool mlp) {
  const Scm scm = chain_model(static_cast<int>(state.range(0)), mlp);
  const Eigen::Index states = state.range(1);
  const int k = static_cast<int>(state.range(2));
  const std::string action = scm.variables[scm.variables.size() / 2].name;
  const std::set<std::string> downstream = descendants(scm, {action});
  cpo::Rng rng(3);
  const Table observed = sample(scm, states, rng);
  Table context;
  for (std::size_t c = 0; c < observed.columns.size(); ++c)
    if (downstream.count(observed.columns[c]) == 0) context.columns.push_back(observed.columns[c]);
  context.values.resize(states, static_cast<Eigen::Index>(context.columns.size()));
  for (std::size_t c = 0; c < context.columns.size(); ++c)
    context.values.col(static_cast<Eigen::Index>(c)) = observed.values.col(observed.column(context.columns[c]));
  const Eigen::VectorXd actions = observed.values.col(observed.column(action));
  const std::string reward = scm.variables.back().name;
  for (auto _ : state)
    benchmark::DoNotOptimize(
        expected_outcome(scm, context, {{action, InterventionKind::hard, actions}}, reward, k, rng).data());
  state.SetItemsProcessed(state.iterations() * states);  // items/s = states answered per second
}

void BM_DoQueryLinear(benchmark::State& state) { do_query(state, false); }
void BM_DoQueryMlp(benchmark::State& state) { do_query(state, true); }
BENCHMARK(BM_DoQueryLinear)->Args({50, 2048, 16})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DoQueryMlp)->Args({20, 2048, 16})->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
