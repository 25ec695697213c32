/// Success, collision and return of the reference controller and of a uniform random policy
/// in every driving condition (the big-count version of tests/envs/driving/reference_test.cpp).
///   build/bin/bench_driving_policies --benchmark_filter=. (episodes: CPO_DRIVING_EPISODES, default 200)
#include <benchmark/benchmark.h>

#include <cstdlib>

#include "core/rng.hpp"
#include "envs/driving/driving_env.hpp"

namespace cpo::envs::driving {
namespace {

int episodes() {
  const char* text = std::getenv("CPO_DRIVING_EPISODES");
  return text != nullptr ? std::max(1, std::atoi(text)) : 200;
}

/// Runs `episodes()` episodes (seeds 1..n) in `condition`; reference policy or random.
void evaluate(benchmark::State& state, const std::string& condition, bool reference) {
  for (auto _ : state) {
    DrivingEnv env(condition);
    Rng rng(12345);
    double successes = 0, collisions = 0, returns = 0, steps = 0;
    const int n = episodes();
    for (int i = 1; i <= n; ++i) {
      env.reset(static_cast<std::uint64_t>(i));
      while (true) {
        Eigen::VectorXd action = *env.reference_action();
        if (!reference) action << rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0);
        const rl::Step step = env.step(action);
        returns += step.reward;
        ++steps;
        if (step.terminated || step.truncated) {
          successes += step.success;
          collisions += step.cost;
          break;
        }
      }
    }
    state.counters["episodes"] = n;
    state.counters["success_rate"] = successes / n;
    state.counters["collision_rate"] = collisions / n;
    state.counters["mean_return"] = returns / n;
    state.counters["mean_steps"] = steps / n;
  }
}

void register_all() {
  for (const char* condition : {"train", "clear", "fog", "monsoon", "decoy", "sensor_dropout", "occlusion"}) {
    for (bool reference : {true, false}) {
      benchmark::RegisterBenchmark((std::string(reference ? "reference/" : "random/") + condition).c_str(),
                                   [condition, reference](benchmark::State& s) { evaluate(s, condition, reference); })
          ->Iterations(1)
          ->Unit(benchmark::kSecond);
    }
  }
}

}  // namespace
}  // namespace cpo::envs::driving

int main(int argc, char** argv) {
  cpo::envs::driving::register_all();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
