/// cpo-deploy's decision latency (issue 18, goal: decision + explanation p99 <= 1 ms): the shipped
/// navigation policy (tests/data/deploy/navigation_ppo) deciding and explaining, from the
/// observation alone, the observations of a sim run (the robot driven by the policy itself to the
/// goal, 3 episodes). Each iteration is one decision; the counters are the p50/p99/max of the
/// per-decision wall time (ms), with and without the explanation, and one whole sim-target loop
/// cycle (poll, observation, decision, explanation, safety layer, command). The cpu_ counters are
/// the same percentiles of the thread's CPU time: on a shared machine the wall-clock tail is the
/// scheduler's (report the load average with the figures).
///   build/bin/bench_deploy_decision --benchmark_min_time=2
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <string>
#include <vector>

#include "core/stats.hpp"
#include "deploy/decision.hpp"
#include "deploy/runtime.hpp"
#include "deploy/sim_target.hpp"

namespace {

using namespace cpo;

const std::filesystem::path kRun = std::filesystem::path(CPO_SOURCE_DIR) / "tests/data/deploy/navigation_ppo";

/// Observations of sim runs of the policy (the trace's, so they are what the robot saw).
std::vector<Eigen::VectorXd> sim_observations(deploy::DecisionMaker& maker) {
  std::vector<Eigen::VectorXd> observations;
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    deploy::SimTargetOptions sim_options;
    sim_options.seed = seed;
    sim_options.robot = maker.robot();
    deploy::SimTarget target(sim_options);
    deploy::RuntimeOptions options;
    options.goal_x = target.goal_x();
    options.goal_y = target.goal_y();
    options.duration_s = 60.0;
    options.explain = false;
    options.on_decision = [&observations](const deploy::TraceRecord& record) { observations.push_back(record.observation); };
    deploy::Runtime(maker, target, deploy::SafetyLayer(deploy::safety_options(maker.robot())), options).run();
  }
  return observations;
}

void report(benchmark::State& state, std::vector<double>& ms, const std::string& prefix = "") {
  state.counters[prefix + "p50_ms"] = percentile(ms, 50.0);
  state.counters[prefix + "p99_ms"] = percentile(ms, 99.0);
  state.counters[prefix + "max_ms"] = *std::max_element(ms.begin(), ms.end());
}

/// This thread's CPU time (ms): what a decision costs without the waits a loaded machine adds.
double thread_cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return 1e3 * static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_nsec);
}

void decide(benchmark::State& state, bool explain) {
  deploy::DecisionMaker maker(kRun);
  const std::vector<Eigen::VectorXd> observations = sim_observations(maker);
  std::vector<double> ms, cpu_ms;
  std::size_t k = 0;
  for (auto _ : state) {
    const double cpu_start = thread_cpu_ms();
    const auto start = std::chrono::steady_clock::now();
    deploy::Proposal proposal = maker.decide(observations[k % observations.size()], explain, k);
    benchmark::DoNotOptimize(proposal);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
    cpu_ms.push_back(thread_cpu_ms() - cpu_start);
    ++k;
  }
  state.counters["observations"] = static_cast<double>(observations.size());
  report(state, ms);
  report(state, cpu_ms, "cpu_");
}

void decision_and_explanation(benchmark::State& state) { decide(state, true); }
void decision_only(benchmark::State& state) { decide(state, false); }

/// Whole sim-target cycles: the runtime's own sensor-to-command latency (the summary's figure).
void sim_cycle(benchmark::State& state) {
  deploy::DecisionMaker maker(kRun);
  std::vector<double> ms;
  std::uint64_t seed = 1;
  for (auto _ : state) {
    state.PauseTiming();
    deploy::SimTargetOptions sim_options;
    sim_options.seed = seed++;
    sim_options.robot = maker.robot();
    deploy::SimTarget target(sim_options);
    deploy::RuntimeOptions options;
    options.goal_x = target.goal_x();
    options.goal_y = target.goal_y();
    options.duration_s = 5.0;
    state.ResumeTiming();
    const deploy::RuntimeSummary summary =
        deploy::Runtime(maker, target, deploy::SafetyLayer(deploy::safety_options(maker.robot())), options).run();
    ms.insert(ms.end(), summary.sensor_to_command_ms.begin(), summary.sensor_to_command_ms.end());
  }
  report(state, ms);
}

}  // namespace

BENCHMARK(decision_and_explanation)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(decision_only)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(sim_cycle)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(10);
BENCHMARK_MAIN();
