#include "eval/lambda_tuning.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "core/error.hpp"
#include "core/log.hpp"
#include "core/run_dir.hpp"
#include "eval/run_evaluation.hpp"
#include "rl/bayes_opt.hpp"
#include "scm/table.hpp"

namespace cpo::eval {

namespace {

/// EI is maximized over this many points of [lambda_min, lambda_max].
constexpr int kGridPoints = 512;

std::vector<double> trial_values(const LambdaTrial& t) {
  return {static_cast<double>(t.k), t.lambda, t.return_mean, t.return_sd, t.normalized_return, t.success_rate,
          t.collision_rate, t.cfs, t.latency_p50_ms, t.latency_p99_ms, t.objective, t.seconds};
}

LambdaTrial trial_from_values(const Eigen::VectorXd& v) {
  LambdaTrial t;
  t.k = static_cast<int>(v(0));
  t.lambda = v(1);
  t.return_mean = v(2);
  t.return_sd = v(3);
  t.normalized_return = v(4);
  t.success_rate = v(5);
  t.collision_rate = v(6);
  t.cfs = v(7);
  t.latency_p50_ms = v(8);
  t.latency_p99_ms = v(9);
  t.objective = v(10);
  t.seconds = v(11);
  return t;
}

std::vector<std::string> column_names() { return {kTrialColumns.begin(), kTrialColumns.end()}; }

void write_trials(const std::filesystem::path& path, const std::vector<LambdaTrial>& trials) {
  scm::Table table;
  table.columns = column_names();
  table.values.resize(static_cast<Eigen::Index>(trials.size()), static_cast<Eigen::Index>(kTrialColumns.size()));
  for (std::size_t r = 0; r < trials.size(); ++r) {
    const std::vector<double> values = trial_values(trials[r]);
    for (std::size_t c = 0; c < values.size(); ++c) {
      table.values(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = values[c];
    }
  }
  scm::write_csv(table, path);
}

/// The finished trials of an interrupted tuning (none when there is no table yet).
std::vector<LambdaTrial> read_trials(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path)) return {};
  const scm::Table table = scm::read_csv(path);
  if (table.columns != column_names()) {
    std::string header;
    for (const std::string_view column : kTrialColumns) {
      if (!header.empty()) header += ',';
      header += column;
    }
    throw InputError(path.string(), "line 1", "the trials header " + header);
  }
  std::vector<LambdaTrial> trials;
  for (Eigen::Index r = 0; r < table.values.rows(); ++r) {
    trials.push_back(trial_from_values(table.values.row(r).transpose()));
    if (trials.back().k != static_cast<int>(r) + 1) {
      throw InputError(path.string(), "line " + std::to_string(r + 2) + ", column 1",
                       "trial number " + std::to_string(r + 1) + " (rows in trial order)");
    }
  }
  return trials;
}

/// The config a tuning compares on resume: everything but the budget, which may grow.
json comparable_config(json resolved) {
  resolved["tune"].erase("trials");
  return resolved;
}

/// Records the config of a new tuning, or checks that a continued one has the same config.
void check_or_record_config(const std::filesystem::path& path, const json& resolved) {
  if (!std::filesystem::exists(path)) {
    write_json_atomic(path, resolved);
    return;
  }
  const json differences = json::diff(comparable_config(read_json_file(path)), comparable_config(resolved));
  if (!differences.empty()) {
    throw InputError(path.string(), differences.front().at("path").get<std::string>(),
                     "the config of the interrupted tuning in this directory (re-run the same command; only "
                     "--tune-budget may change), or another --out");
  }
}

/// Fills the measured columns of `trial` from the deterministic evaluation of its finished run, as
/// cpo-eval --run does it (without --explain: the latency is the policy's decision alone), and
/// writes the run's eval.json.
void evaluate_trial(const RunDir& run, int episodes, std::uint64_t seed, LambdaTrial& trial) {
  RunEvaluationOptions options;
  options.episodes = episodes;
  options.seed = seed;
  options.deterministic = true;
  const RunEvaluation evaluation = evaluate_run(run, options);
  write_json_atomic(run.eval_json(), evaluation.document);
  const EvalReport& report = evaluation.report;
  trial.return_mean = report.returns.mean;
  trial.return_sd = report.returns.sd;
  trial.success_rate = report.success_rate;
  trial.collision_rate = report.collision_rate;
  // tune_lambda checked that the env has a ground-truth SCM; an undefined CFS (the reference's
  // effects zero at every state measured) counts as no fidelity.
  trial.cfs = evaluation.cfs.value_or(0.0);
  trial.latency_p50_ms = report.latency_p50_ms;
  trial.latency_p99_ms = report.latency_p99_ms;
}

std::size_t best_trial(const std::vector<LambdaTrial>& trials) {
  return static_cast<std::size_t>(
      std::min_element(trials.begin(), trials.end(), [](const auto& a, const auto& b) { return a.objective < b.objective; }) -
      trials.begin());
}

/// InputError unless λ can be tuned on `env` with `tune`: the objective needs a ground-truth SCM
/// (CFS) and a reference controller (the normalized return), a trial at least one rollout.
void check_tunable(const rl::Env& env, const rl::ExperimentConfig& config, const rl::TuneConfig& tune,
                   const std::string& file) {
  if (!env.ground_truth_scm() || !env.reference_action()) {
    throw InputError(file, "/env/name",
                     "an env with a ground-truth SCM and a reference controller to tune λ against, but '" +
                         config.env.name + "' has " + (env.ground_truth_scm() ? "no reference controller" : "no SCM"));
  }
  if (tune.steps < config.batch_size()) {
    throw InputError(file, "/tune/steps",
                     "at least one rollout of /train/num_envs x /ppo/num_steps = " + std::to_string(config.batch_size()) +
                         " steps");
  }
}

/// The normalized return's end points, the reference controller's and a random policy's
/// returns, on the very episodes every trial is evaluated on.
void measure_return_range(rl::Env& env, const rl::ExperimentConfig& config, const rl::TuneConfig& tune,
                          LambdaTuningResult& result) {
  result.eval_seed = config.train.seed + 1;
  const EvalOptions episodes{tune.episodes, result.eval_seed, config.ppo.gamma};
  ReferenceAgent reference(env);
  RandomAgent random(result.eval_seed);
  result.reference_return = evaluate(env, reference, episodes).returns.mean;
  result.random_return = evaluate(env, random, episodes).returns.mean;
  if (!(result.reference_return > result.random_return)) {
    throw std::runtime_error("λ tuning: the reference controller's return (" + format_number(result.reference_return) +
                             ") is not above the random policy's (" + format_number(result.random_return) +
                             "), so the normalized return is undefined");
  }
}

/// Trains and evaluates trial `k` at `lambda` (from scratch: an unfinished run of it is
/// deleted) and computes its objective.
LambdaTrial run_trial(int k, double lambda, const json& resolved, const std::string& file,
                      const LambdaTuningResult& result, const rl::TrainingRunOptions& trial_options) {
  const rl::TuneConfig& tune = result.tune;
  const auto started = std::chrono::steady_clock::now();
  LambdaTrial trial;
  trial.k = k;
  trial.lambda = lambda;
  const std::filesystem::path trial_dir = result.dir / ("trial-" + std::to_string(trial.k));
  if (std::filesystem::exists(trial_dir)) {
    spdlog::info("trial {}: deleting the unfinished run {} to run it again", trial.k, trial_dir.string());
    std::filesystem::remove_all(trial_dir);
  }
  json trial_config = with_lambda(resolved, trial.lambda);
  trial_config["train"]["total_steps"] = tune.steps;
  trial_config["train"]["checkpoint_every"] = 0;  // a killed trial re-runs from scratch anyway
  const rl::TrainingRunResult run = rl::start_training(trial_config, file, trial_dir, trial_options);

  evaluate_trial(run.run, tune.episodes, result.eval_seed, trial);
  trial.normalized_return = (trial.return_mean - result.random_return) / (result.reference_return - result.random_return);
  trial.objective = -trial.normalized_return + tune.gamma * (1.0 - trial.cfs);
  trial.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  if (!std::isfinite(trial.objective)) {
    throw std::runtime_error("λ tuning: trial " + std::to_string(trial.k) + " has a non-finite objective");
  }
  return trial;
}

}  // namespace

json with_lambda(json resolved, double lambda) {
  resolved["cpo"]["lambda"] = lambda;
  return resolved;
}

LambdaTuningResult tune_lambda(const json& resolved, const std::string& file, const std::filesystem::path& out,
                               const rl::TrainingRunOptions& training) {
  const rl::ExperimentConfig config = rl::parse_experiment(resolved, file);
  LambdaTuningResult result;
  result.tune = rl::parse_tune_section(resolved, file);
  const rl::TuneConfig& tune = result.tune;
  const std::unique_ptr<rl::Env> env = rl::make_experiment_env(config);
  check_tunable(*env, config, tune, file);
  result.dir = out / "tuning";
  std::filesystem::create_directories(result.dir);
  check_or_record_config(result.dir / "config.json", resolved);
  measure_return_range(*env, config, tune, result);
  spdlog::info("λ tuning in {}: {} trials of {} steps, λ in [{}, {}]; reference return {:.3f}, random {:.3f}",
               result.dir.string(), tune.trials, tune.steps, tune.lambda_min, tune.lambda_max,
               result.reference_return, result.random_return);

  const std::filesystem::path table = result.dir / "trials.csv";
  result.trials = read_trials(table);
  if (result.trials.size() > static_cast<std::size_t>(tune.trials)) result.trials.resize(static_cast<std::size_t>(tune.trials));
  result.reused_trials = static_cast<int>(result.trials.size());
  if (result.reused_trials > 0) spdlog::info("continuing: {} finished trials reused from {}", result.reused_trials, table.string());

  rl::TrainingRunOptions trial_options = training;
  trial_options.stop_after_steps = 0;
  const rl::BayesOptOptions bayes{tune.initial_points, kGridPoints, tune.xi};
  while (result.trials.size() < static_cast<std::size_t>(tune.trials)) {
    std::vector<rl::BayesObservation> observations;
    for (const LambdaTrial& done : result.trials) observations.push_back({done.lambda, done.objective});
    const double lambda = rl::propose_next(observations, tune.lambda_min, tune.lambda_max, bayes);
    const LambdaTrial trial =
        run_trial(static_cast<int>(result.trials.size()) + 1, lambda, resolved, file, result, trial_options);
    result.trials.push_back(trial);
    result.best = best_trial(result.trials);
    write_trials(table, result.trials);
    write_json_atomic(result.dir / "result.json", tuning_to_json(result));
    spdlog::info("trial {}/{}: λ = {:.4f}: return {:.3f} (normalized {:.3f}), success {:.0f}%, CFS {:.3f}, "
                 "objective {:.4f} ({:.0f} s); best so far λ = {:.4f}",
                 trial.k, tune.trials, trial.lambda, trial.return_mean, trial.normalized_return,
                 100.0 * trial.success_rate, trial.cfs, trial.objective, trial.seconds, result.lambda());
  }
  result.best = best_trial(result.trials);
  write_json_atomic(result.dir / "result.json", tuning_to_json(result));
  spdlog::info("λ* = {:.4f} (trial {}, objective {:.4f}), the lowest observed objective", result.lambda(),
               result.trials[result.best].k, result.trials[result.best].objective);
  return result;
}

json tuning_to_json(const LambdaTuningResult& result) {
  json trials = json::array();
  for (const LambdaTrial& trial : result.trials) {
    json row = json::object();
    const std::vector<double> values = trial_values(trial);
    for (std::size_t c = 0; c < values.size(); ++c) row[std::string(kTrialColumns[c])] = values[c];
    row["k"] = trial.k;
    trials.push_back(std::move(row));
  }
  const rl::TuneConfig& tune = result.tune;
  json document = {{"selection", "the lambda of the trial with the lowest observed objective"},
                   {"objective", "-normalized_return + gamma * (1 - cfs); normalized_return = (return - "
                                 "random_return) / (reference_return - random_return)"},
                   {"trials", std::move(trials)},
                   {"completed_trials", result.trials.size()},
                   {"reused_trials", result.reused_trials},
                   {"budget", tune.trials},
                   {"initial_points", tune.initial_points},
                   {"steps", tune.steps},
                   {"episodes", tune.episodes},
                   {"lambda_min", tune.lambda_min},
                   {"lambda_max", tune.lambda_max},
                   {"gamma", tune.gamma},
                   {"xi", tune.xi},
                   {"reference_return", result.reference_return},
                   {"random_return", result.random_return},
                   {"eval_seed", result.eval_seed},
                   {"latency", "the policy's decision alone (no explanation), ms"},
                   {"trials_csv", (result.dir / "trials.csv").string()}};
  if (!result.trials.empty()) {
    document["lambda"] = result.lambda();
    document["best_trial"] = result.trials[result.best].k;
  }
  return document;
}

}  // namespace cpo::eval
