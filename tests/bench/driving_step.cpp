/// Driving tier throughput on one thread, with its breakdown in the same run: the full env step
/// (reference controller driving, resets included), the Box2D world step alone, and the LiDAR
/// ray casts alone. Goals (issue 5): full step <= 2x (physics + rays), >= 20,000 steps/s.
///   build/bin/bench_driving_step --benchmark_min_time=2
#include <benchmark/benchmark.h>

#include "envs/driving/driving_env.hpp"

namespace cpo::envs::driving {
namespace {

void BM_EnvStep(benchmark::State& state) {
  DrivingEnv env("train");
  std::uint64_t seed = 0;
  env.reset(seed);
  for (auto _ : state) {
    const rl::Step step = env.step(*env.reference_action());
    benchmark::DoNotOptimize(step.obs.data());
    if (step.terminated || step.truncated) env.reset(++seed);
  }
  state.counters["steps_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_EnvStep);

void BM_Box2dWorldStep(benchmark::State& state) {
  DrivingEnv env("train");
  env.reset(0);
  DrivingSim& sim = env.mutable_sim();
  int steps = 0;
  for (auto _ : state) {
    sim.integrate(0.0, 0.05);
    if (++steps == 300) {  // stay on the road segment, among its bodies
      state.PauseTiming();
      env.reset(0);
      steps = 0;
      state.ResumeTiming();
    }
  }
  state.counters["steps_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Box2dWorldStep);

void BM_LidarRayCasts(benchmark::State& state) {
  DrivingEnv env("train");
  env.reset(0);
  for (int i = 0; i < 60; ++i) env.step(*env.reference_action());  // among parked cars and people
  const DrivingSim& sim = env.sim();
  for (auto _ : state) {
    const std::vector<double> rays = sim.cast_rays(sim.ego_pose(), sim.tracked());
    benchmark::DoNotOptimize(rays.data());
  }
  state.counters["scans_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_LidarRayCasts);

}  // namespace
}  // namespace cpo::envs::driving

BENCHMARK_MAIN();
