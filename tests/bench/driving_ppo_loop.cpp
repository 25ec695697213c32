/// PPO's whole training loop against the work it cannot avoid, side by side in one run
/// (issue 13, goal 3: training <= 3x env + inference on one thread for configs/driving_ppo.json).
/// Each benchmark iteration runs, on one thread and alternately:
///   - one PpoTrainer::iterate() (rollout with sampled actions + GAE + the PPO update), and
///   - the same number of env steps driven by the same policy's no-grad inference (observation
///     normalization, act() with sampling, action clipping, VectorEnv::step with auto-reset),
/// and reports both per env step in thread CPU time (robust to a loaded machine) and in wall
/// time, and their ratio. The config is CPO_BENCH_CONFIG (default configs/driving_ppo.json).
///   build/bin/bench_driving_ppo_loop --benchmark_min_time=20x
///   CPO_BENCH_CONFIG=FILE.json: another driving config (the bench links only the driving envs)
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdlib>
#include <ctime>
#include <string>

#include "core/json.hpp"
#include "rl/ppo.hpp"

namespace {

using namespace cpo;
using Matrix = Eigen::MatrixXd;

double thread_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string config_path() {
  const char* chosen = std::getenv("CPO_BENCH_CONFIG");
  if (chosen != nullptr && *chosen != '\0') return chosen;
  return std::string(CPO_SOURCE_DIR) + "/configs/driving_ppo.json";
}

rl::ExperimentConfig load_config() {
  const std::string path = config_path();
  return rl::parse_experiment(rl::ppo_experiment_schema().resolve(read_json_file(path), path), path);
}

/// Env stepping + the policy's inference alone, for the trainer's rollout length.
struct EnvAndInference {
  Rng init;  // the trainer's initialization stream, so both loops run the same network
  rl::VectorEnv envs;
  rl::ActorCritic policy;
  rl::ObservationNormalizer normalizer;
  Rng rng;
  Matrix obs, starts, clipped;
  std::vector<Matrix> hidden;
  rl::PolicyOutput out;
  rl::VectorStep step;
  std::vector<rl::EpisodeRecord> finished;

  static std::vector<std::unique_ptr<rl::Env>> make(const rl::ExperimentConfig& config) {
    std::vector<std::unique_ptr<rl::Env>> envs;
    for (int i = 0; i < config.train.num_envs; ++i) envs.push_back(rl::make_experiment_env(config));
    return envs;
  }
  explicit EnvAndInference(const rl::ExperimentConfig& config)
      : init(Rng::stream(config.train.seed, 3)),
        envs(make(config), config.train.seed, nullptr),
        policy(config.policy, envs.spec(), init),
        normalizer(envs.spec().observation_size(), config.ppo.norm_obs),
        rng(Rng::stream(config.train.seed, 1)) {
    normalizer.update_and_normalize(envs.reset(), obs);
    starts = Matrix::Ones(static_cast<Eigen::Index>(envs.size()), 1);
    hidden = policy.initial_hidden(static_cast<Eigen::Index>(envs.size()));
  }

  void run(std::int64_t steps) {
    const rl::EnvSpec& spec = envs.spec();
    for (std::int64_t t = 0; t < steps; ++t) {
      policy.act(obs, hidden, starts, &rng, out);
      clipped = out.actions;
      if (spec.action_kind == rl::ActionKind::continuous) {
        for (Eigen::Index j = 0; j < clipped.cols(); ++j) {
          const rl::Feature& bounds = spec.action[static_cast<std::size_t>(j)];
          clipped.col(j) = clipped.col(j).cwiseMax(bounds.low).cwiseMin(bounds.high);
        }
      }
      finished.clear();
      envs.step(clipped, step, finished);
      for (std::size_t i = 0; i < envs.size(); ++i)
        starts(static_cast<Eigen::Index>(i), 0) = step.terminated[i] || step.truncated[i] ? 1.0 : 0.0;
      normalizer.update_and_normalize(step.obs, obs);
    }
  }
};

void BM_TrainingVsEnvAndInference(benchmark::State& state) {
  const rl::ExperimentConfig config = load_config();
  rl::PpoTrainer trainer(config, nullptr);
  EnvAndInference baseline(config);
  const double steps_per_iteration = static_cast<double>(config.batch_size());
  double train_cpu = 0.0, train_wall = 0.0, env_cpu = 0.0, env_wall = 0.0;
  for (auto _ : state) {
    double c = thread_seconds(), w = wall_seconds();
    if (trainer.finished()) state.SkipWithError("the config's total_steps ran out");
    benchmark::DoNotOptimize(trainer.iterate());
    train_cpu += thread_seconds() - c;
    train_wall += wall_seconds() - w;
    c = thread_seconds();
    w = wall_seconds();
    baseline.run(config.ppo.num_steps);
    env_cpu += thread_seconds() - c;
    env_wall += wall_seconds() - w;
  }
  const double steps = steps_per_iteration * static_cast<double>(state.iterations());
  state.counters["train_us_per_step"] = 1e6 * train_cpu / steps;
  state.counters["env_infer_us_per_step"] = 1e6 * env_cpu / steps;
  state.counters["ratio"] = train_cpu / env_cpu;
  state.counters["train_wall_us_per_step"] = 1e6 * train_wall / steps;
  state.counters["env_infer_wall_us_per_step"] = 1e6 * env_wall / steps;
  state.counters["wall_ratio"] = train_wall / env_wall;
  state.SetLabel(config_path());
}
BENCHMARK(BM_TrainingVsEnvAndInference)->Unit(benchmark::kMillisecond)->Iterations(8);

}  // namespace

BENCHMARK_MAIN();
