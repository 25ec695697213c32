/// cpo-eval: evaluates a trained run (or an env's reference / random policy) over N episodes:
/// return mean ± sd and 95% CI, success, collision and cost rates, decision latency.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>

#include "core/app.hpp"
#include "core/config.hpp"
#include "core/error.hpp"
#include "core/run_dir.hpp"
#include "eval/env_evaluation.hpp"
#include "eval/run_evaluation.hpp"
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

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Evaluate a trained run, or an env's reference controller or a random policy.\n"
               "Writes eval.json into the run directory (--run) and prints a summary (or the JSON with --json).\n"
               "Registered envs:" + registered_env_list()};
  cpo::CommonOptions common;
  cpo::add_common_options(app, common);
  cpo::describe_seed_default(app, "with --run the run's /train/seed + 1 (episodes unseen in training), with --env " +
                                      std::to_string(cpo::kDefaultSeed));
  std::string run_path, env_name, policy_kind, condition, out;
  int episodes = 0;
  bool deterministic = false, stochastic = false;
  auto* run_option = app.add_option("--run", run_path, "run directory written by cpo-train")->type_name("DIR");
  auto* env_option = app.add_option("--env", env_name, "evaluate a policy on this env without a run")->type_name("NAME");
  app.add_option("--policy", policy_kind,
                 "with --env: the env's reference controller (on the true state), the reference controller on its "
                 "inputs as estimated from the observation alone (reference_observed), or a uniform random policy")
      ->check(CLI::IsMember(cpo::eval::env_policy_names()))
      ->needs(env_option);
  app.add_option("--episodes", episodes,
                 "episodes to run (default: the run's /eval/episodes, or " +
                     std::to_string(cpo::eval::EvalOptions{}.episodes) + " with --env)")
      ->type_name("N")
      ->check(CLI::Range(1, 100000000));
  app.add_option("--condition,--shift", condition,
                 "evaluate under this named condition of the env (distribution shift; default: the run's "
                 "/env/condition or the env's first); --shift is an alias")
      ->type_name("CONDITION");
  auto* deterministic_flag =
      app.add_flag("--deterministic", deterministic, "act with the policy's mode (default: the run's /eval/deterministic)");
  app.add_flag("--stochastic", stochastic, "sample actions from the policy")->excludes(deterministic_flag);
  bool explain = false;
  app.add_flag("--explain", explain, "explain every decision causally into RUN/traces.jsonl (latency includes it)");
  std::string explainer = "causal";
  app.add_option("--explainer", explainer,
                 "with --run: who explains the decisions (--explain) and gives the attribution CFS scores: the causal "
                 "explainer, or KernelSHAP / LIME post hoc (the PPO+SHAP / PPO+LIME baselines, docs/cfs.md)")
      ->check(CLI::IsMember({"causal", "shap", "lime"}))
      ->capture_default_str()
      ->needs(run_option);
  std::string screen;
  app.add_option("--screen", screen,
                 "with --run: act behind the decision-time causal screen (on) or without it (off); default: the "
                 "run's /cpo/screen/enabled. Its settings are the run's /cpo/screen section")
      ->check(CLI::IsMember({"on", "off"}))
      ->needs(run_option);
  std::vector<std::string> env_options;
  app.add_option("--env-option", env_options,
                 "with --run: set an env option for this evaluation over the run's /env/options, VALUE as JSON "
                 "(a number, true/false, or else a string), e.g. rain_intensity=0.5 (driving), sector_dropout=0.4 "
                 "(navigation), actuator_noise_sd=0.3 (manipulation); repeatable; recorded as \"env_options\"")
      ->type_name("KEY=VALUE")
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
      options.condition = condition;
      options.episodes = episodes;
      options.seed = common.seed;
      if (deterministic) options.deterministic = true;
      if (stochastic) options.deterministic = false;
      if (explain) options.traces = run.traces_jsonl();
      if (!screen.empty()) options.screen = screen == "on";
      options.explainer = cpo::explain::parse_explainer_kind(explainer, "<command line>", "--explainer");
      for (const std::string& setting : env_options) {
        const std::string source = "--env-option " + setting;
        const std::size_t equals = setting.find('=');
        if (equals == std::string::npos || equals == 0)
          throw cpo::InputError(source, "", "KEY=VALUE (an env option and its value)");
        const std::string key = setting.substr(0, equals);
        options.env_options[key] = cpo::parse_command_line_value(setting.substr(equals + 1), source, "/" + key);
      }
      report = cpo::eval::evaluate_run(run, options).document;
      cpo::write_json_atomic(run.eval_json(), report);
    } else {
      if (policy_kind.empty()) throw cpo::InputError("--policy", "", "reference or random together with --env");
      if (explain) throw cpo::InputError("--explain", "", "--run DIR (the traces go to RUN/traces.jsonl)");
      cpo::eval::EnvEvaluationOptions options;
      options.env = env_name;
      options.condition = condition;
      options.policy = cpo::eval::parse_env_policy(policy_kind);
      if (episodes > 0) options.eval.episodes = episodes;
      if (common.seed) options.eval.seed = *common.seed;
      report = cpo::eval::evaluate_env_policy(options).document;
    }
    if (!out.empty()) cpo::write_json_atomic(out, report);
    if (common.json) {
      cpo::print_json(report);
    } else {
      print_summary(report);
    }
  });
}
