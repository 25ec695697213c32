/// Decision latency on the driving tier (issues 6, 10): one decision = the policy's action
/// (behind the decision-time causal screen in the screened case: read_observation, the SCM
/// completion and one batched SCM prediction of the candidates) + the full causal explanation (every observed variable intervened, the SCM
/// propagated, observe() re-rendering the LiDAR, one batched policy call for the effects and
/// one for the counterfactual, the sentence). Reports p50/p99 per decision and the breakdown (interventions,
/// observe(), policy calls) as counters. Goal: p99 <= 1 ms on one core.
/// Named so that it links cpo::cpo (the driving env and lib/explain together).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>

#include "explain/attribution.hpp"
#include "explain/causal_screen.hpp"
#include "explain/explainer.hpp"
#include "rl/env.hpp"
#include "rl/policy.hpp"

namespace {

using namespace cpo;

/// Env copies at every 4th state of two reference-driven episodes.
std::vector<std::unique_ptr<rl::Env>> driving_states() {
  std::unique_ptr<rl::Env> env = rl::make_env("driving");
  std::vector<std::unique_ptr<rl::Env>> states;
  for (std::uint64_t seed = 1; seed <= 2; ++seed) {
    env->reset(seed);
    for (int t = 0;; ++t) {
      if (t % 4 == 0) states.push_back(env->clone());
      const rl::Step step = env->step(*env->reference_action());
      if (step.terminated || step.truncated) break;
    }
  }
  return states;
}

/// `screened`: the action passes the causal screen and the explanation is of the screened policy.
void decisions(benchmark::State& state, bool screened) {
  const std::vector<std::unique_ptr<rl::Env>> states = driving_states();
  const rl::EnvSpec& spec = states.front()->spec();
  Rng init(1);
  rl::ActorCritic policy(rl::PolicyDef{}, spec, init);  // 64x64 tanh MLP, CleanRL's default
  const rl::ObservationNormalizer normalizer(spec.observation_size(), false);
  const scm::Scm scm = explain::ground_truth_scm(*states.front());
  const explain::CausalScreen screen(scm, spec, explain::ScreenOptions{});
  const explain::ExplainPolicy raw = explain::actor_critic_policy(policy, normalizer, spec);
  const explain::ExplainPolicy view = screened ? explain::screened_policy(raw, screen, *states.front()) : raw;
  explain::CausalExplainer explainer(scm, spec, explain::default_explainer_options(spec));
  Rng rng(2);
  std::vector<double> latencies;
  std::size_t next = 0;
  rl::PolicyOutput out;
  std::vector<Eigen::MatrixXd> hidden;
  for (auto _ : state) {
    const rl::Env& env = *states[next++ % states.size()];
    const auto start = std::chrono::steady_clock::now();
    const Eigen::VectorXd values = env.scm_values();
    const Eigen::VectorXd obs = env.observe(values);
    policy.act(normalizer.normalize(obs.transpose()), hidden, Eigen::MatrixXd::Zero(1, 1), nullptr, out);
    if (screened) {
      const explain::ScreenDecision decision = screen.screen(env.read_observation(obs), out.actions.row(0).transpose(), rng);
      benchmark::DoNotOptimize(decision.executed.data());
    }
    const explain::Explanation e = explainer.explain(env, values, view, rng);
    latencies.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    benchmark::DoNotOptimize(e.sentence.data());
    benchmark::DoNotOptimize(out.actions.data());
  }
  std::sort(latencies.begin(), latencies.end());
  const auto at = [&](double q) { return latencies[static_cast<std::size_t>(q * static_cast<double>(latencies.size() - 1))]; };
  const explain::ExplainTiming& timing = explainer.timing();
  const double per = 1e3 / static_cast<double>(std::max(1L, timing.explanations));
  state.counters["p50_ms"] = 1e3 * at(0.5);
  state.counters["p99_ms"] = 1e3 * at(0.99);
  state.counters["interventions_ms"] = timing.interventions_seconds * per;
  state.counters["observe_ms"] = timing.observe_seconds * per;
  state.counters["policy_ms"] = timing.policy_seconds * per;
  state.counters["states"] = static_cast<double>(states.size());
}
void BM_DecisionWithExplanation(benchmark::State& state) { decisions(state, false); }
void BM_ScreenedDecisionWithExplanation(benchmark::State& state) { decisions(state, true); }
BENCHMARK(BM_DecisionWithExplanation)->Unit(benchmark::kMicrosecond)->MinTime(2.0);
BENCHMARK(BM_ScreenedDecisionWithExplanation)->Unit(benchmark::kMicrosecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
