/// cpo-eval: evaluates a trained run (or an env's reference / random policy) over N episodes:
/// return mean ± sd and 95% CI, success, collision and cost rates, decision latency.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <iostream>

#include "core/app.hpp"
#include "core/error.hpp"
#include "core/log.hpp"
#include "core/run_dir.hpp"
#include "eval/episodes.hpp"
#include "eval/run_evaluation.hpp"
#include "explain/attribution.hpp"
#include "rl/env.hpp"

namespace {

std::string registered_env_list() {
  std::string text;
  for (const auto& [name, description] : cpo::rl::registered_envs()) text += "\n  " + name + ": " + description;
  return text;
}

void print_summary(const cpo::json& report) {
  const cpo::json& ret = report.at("return");
  std::printf("%s [%s] over %d episodes: return %.2f ± %.2f (95%% CI %.2f .. %.2f), success %.1f%%, collision "
              "%.1f%%, cost %.4f/step, latency %.3f ms (p50 %.3f, p99 %.3f)\n",
              report.at("env").get<std::string>().c_str(), report.at("condition").get<std::string>().c_str(),
              report.at("episodes").get<int>(), ret.value("mean", 0.0), ret.value("sd", 0.0),
              ret.at("ci95")[0].is_number() ? ret.at("ci95")[0].get<double>() : 0.0,
              ret.at("ci95")[1].is_number() ? ret.at("ci95")[1].get<double>() : 0.0,
              100.0 * report.at("success_rate").get<double>(), 100.0 * report.at("collision_rate").get<double>(),
              report.at("cost_rate").get<double>(), report.at("latency_ms").value("mean", 0.0),
              report.at("latency_ms").value("p50", 0.0), report.at("latency_ms").value("p99", 0.0));
}

/// Episodes over which cpo-eval measures CFS (each state of them is explained twice).
constexpr int kCfsEpisodes = 5;

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Evaluate a trained run, or an env's reference controller or a random policy.\n"
               "Writes eval.json into the run directory (--run) and prints a summary (or the JSON with --json).\n"
               "Registered envs:" + registered_env_list()};
  cpo::CommonOptions common;
  cpo::add_common_options(app, common);
  std::string run_path, env_name, policy_kind, shift, out;
  int episodes = 0;
  bool deterministic = false, stochastic = false;
  auto* run_option = app.add_option("--run", run_path, "run directory written by cpo-train")->type_name("DIR");
  auto* env_option = app.add_option("--env", env_name, "evaluate a policy on this env without a run")->type_name("NAME");
  app.add_option("--policy", policy_kind,
                 "with --env: the env's reference controller (on the true state), the reference controller on its "
                 "inputs as estimated from the observation alone (reference_observed), or a uniform random policy")
      ->check(CLI::IsMember({"reference", "reference_observed", "random"}))
      ->needs(env_option);
  app.add_option("--episodes", episodes, "episodes to run (default: the run's /eval/episodes, or 100)")
      ->type_name("N")
      ->check(CLI::Range(1, 100000000));
  app.add_option("--shift", shift, "evaluate under this named condition of the env (distribution shift)")
      ->type_name("CONDITION");
  auto* deterministic_flag =
      app.add_flag("--deterministic", deterministic, "act with the policy's mode (default: the run's /eval/deterministic)");
  app.add_flag("--stochastic", stochastic, "sample actions from the policy")->excludes(deterministic_flag);
  bool explain = false;
  app.add_flag("--explain", explain, "explain every decision causally into RUN/traces.jsonl (latency includes it)");
  std::string screen;
  app.add_option("--screen", screen,
                 "with --run: act behind the decision-time causal screen (on) or without it (off); default: the "
                 "run's /cpo/screen/enabled. Its settings are the run's /cpo/screen section")
      ->check(CLI::IsMember({"on", "off"}))
      ->needs(run_option);
  app.add_option("--out", out, "also write the eval JSON here (default with --run: RUN/eval.json)")->type_name("FILE");
  run_option->excludes(env_option);

  return cpo::run_app(argc, argv, app, [&] {
    if (run_path.empty() && env_name.empty()) {
      throw cpo::InputError("<command line>", "", "--run DIR, or --env NAME with --policy reference|random");
    }
    cpo::json report;
    if (!run_path.empty()) {
      const cpo::RunDir run = cpo::open_run_dir(run_path);
      cpo::eval::RunEvaluationOptions options;
      options.condition = shift;
      options.episodes = episodes;
      options.seed = common.seed;
      if (deterministic) options.deterministic = true;
      if (stochastic) options.deterministic = false;
      if (explain) options.traces = run.traces_jsonl();
      options.cfs_episodes = kCfsEpisodes;
      if (!screen.empty()) options.screen = screen == "on";
      report = cpo::eval::evaluate_run(run, options).document;
      cpo::write_json_atomic(run.eval_json(), report);
    } else {
      if (policy_kind.empty()) throw cpo::InputError("--policy", "", "reference or random together with --env");
      if (explain) throw cpo::InputError("--explain", "", "--run DIR (the traces go to RUN/traces.jsonl)");
      std::unique_ptr<cpo::rl::Env> env = cpo::rl::make_env(env_name, {}, "--env", "");
      if (!shift.empty()) {
        try {
          env->set_condition(shift);
        } catch (const cpo::InputError& error) {
          throw cpo::InputError("--shift", "", error.expected());
        }
      }
      const std::uint64_t seed = common.seed.value_or(0);
      std::unique_ptr<cpo::eval::Agent> agent;
      if (policy_kind == "reference") {
        agent = std::make_unique<cpo::eval::ReferenceAgent>(*env);
      } else if (policy_kind == "reference_observed") {
        agent = std::make_unique<cpo::eval::ObservedReferenceAgent>(*env);
      } else {
        agent = std::make_unique<cpo::eval::RandomAgent>(seed);
      }
      const int count = episodes > 0 ? episodes : 100;
      report = cpo::eval::report_to_json(cpo::eval::evaluate(*env, *agent, {count, seed, 0.99}));
      if (env->ground_truth_scm()) {
        const cpo::explain::ExplainPolicy view =
            policy_kind == "reference"
                ? cpo::explain::scm_controller_policy(cpo::explain::ground_truth_scm(*env), env->spec())
            : policy_kind == "reference_observed"
                ? static_cast<const cpo::eval::ObservedReferenceAgent&>(*agent).view()
                : cpo::explain::constant_policy(env->spec());
        cpo::explain::CfsRunOptions cfs_options;
        cfs_options.episodes = std::min(kCfsEpisodes, count);
        cfs_options.seed = seed;
        const cpo::explain::CfsReport cfs =
            cpo::explain::measure_cfs(*env, view, *agent, cfs_options, "causal:" + policy_kind);
        report["cfs"] = cfs.cfs.cfs;
        report["cfs_states"] = cfs.states;
      }
      report["policy"] = policy_kind;
      report["seed"] = seed;
    }
    if (!out.empty()) cpo::write_json_atomic(out, report);
    if (common.json) {
      cpo::print_json(report);
    } else {
      print_summary(report);
    }
  });
}
