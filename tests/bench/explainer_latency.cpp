/// The causal explainer against KernelSHAP and LIME on the same driving policy and the same 100
/// states, side by side in one run (issue 14, goal: the causal explanation >= 20x faster than
/// KernelSHAP at its default budget; the paper: 122 ms vs 318 ms). Each iteration explains one
/// state with all three, interleaved, so machine load hits them alike; the counters are the
/// median wall time of each and the ratios of the medians.
///   build/bin/bench_explainer_latency --benchmark_min_time=100x
/// The policy is a 64x64 tanh MLP at its seeded initialization (what is timed is the explainers'
/// work per decision, which does not depend on the weights); the background is the k-means
/// summary (k = 10) of the states of two reference-driven episodes.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>

#include "explain/attribution.hpp"
#include "explain/explainer.hpp"
#include "explain/post_hoc.hpp"
#include "rl/env.hpp"
#include "rl/policy.hpp"

namespace {

using namespace cpo;

class ReferenceActor : public explain::Agent {
 public:
  Eigen::VectorXd act(const Eigen::VectorXd&, const rl::Env& env) override { return *env.reference_action(); }
};

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

double median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values[values.size() / 2];
}

void explainers(benchmark::State& state) {
  std::unique_ptr<rl::Env> env = rl::make_env("driving");
  const rl::EnvSpec spec = env->spec();
  ReferenceActor actor;
  const Eigen::MatrixXd background = explain::rollout_observations(*env, actor, 2, 1);
  // The 100 states: every 3rd state of reference-driven episodes from seed 11 on.
  std::vector<std::unique_ptr<rl::Env>> states;
  for (std::uint64_t seed = 11; states.size() < 100; ++seed) {
    env->reset(seed);
    for (int t = 0; states.size() < 100; ++t) {
      if (t % 3 == 0) states.push_back(env->clone());
      const rl::Step step = env->step(*env->reference_action());
      if (step.terminated || step.truncated) break;
    }
  }
  Rng init(1);
  rl::ActorCritic policy(rl::PolicyDef{}, spec, init);
  const rl::ObservationNormalizer normalizer(spec.observation_size(), false);
  const explain::ExplainPolicy view = explain::actor_critic_policy(policy, normalizer, spec);
  const scm::Scm scm = explain::ground_truth_scm(*env);
  explain::CausalExplainer causal(scm, spec, explain::default_explainer_options(spec));
  const explain::PostHocExplainer shap(explain::ExplainerKind::shap, spec, causal.observed_variables(), background);
  const explain::PostHocExplainer lime(explain::ExplainerKind::lime, spec, causal.observed_variables(), background);
  Rng rng(2);
  std::vector<double> causal_s, shap_s, lime_s;
  long coalitions = 0;
  std::size_t next = 0;
  for (auto _ : state) {
    const rl::Env& at = *states[next++ % states.size()];
    const Eigen::VectorXd values = at.scm_values();
    const Eigen::VectorXd obs = at.observe(values);
    auto start = std::chrono::steady_clock::now();
    const explain::Explanation e = causal.explain(at, values, view, rng);
    causal_s.push_back(seconds_since(start));
    benchmark::DoNotOptimize(e.sentence.data());
    nlohmann::json record;
    start = std::chrono::steady_clock::now();
    const Eigen::MatrixXd s = shap.attribution(view, obs, rng, &record);
    shap_s.push_back(seconds_since(start));
    coalitions = record.at("coalitions").get<long>();
    benchmark::DoNotOptimize(s.data());
    start = std::chrono::steady_clock::now();
    const Eigen::MatrixXd l = lime.attribution(view, obs, rng);
    lime_s.push_back(seconds_since(start));
    benchmark::DoNotOptimize(l.data());
  }
  const double c = median(causal_s), s = median(shap_s), l = median(lime_s);
  state.counters["causal_ms"] = 1e3 * c;
  state.counters["shap_ms"] = 1e3 * s;
  state.counters["lime_ms"] = 1e3 * l;
  state.counters["shap_over_causal"] = s / c;
  state.counters["lime_over_causal"] = l / c;
  state.counters["shap_coalitions"] = static_cast<double>(coalitions);
  state.counters["players"] = static_cast<double>(explain::observation_players(spec).names.size());
}

BENCHMARK(explainers)->Unit(benchmark::kMillisecond)->Iterations(100);

}  // namespace

BENCHMARK_MAIN();
