#pragma once
/// The experiment config of cpo-train (configs/*.json): /env, /train, /ppo, /policy, /eval,
/// declared once with the core config schema (validation, --set overrides, docs/config.md).
/// Later methods extend it: declare_ppo_experiment(schema) then add their own section (/cpo).
#include <cstdint>
#include <string>

#include "core/config.hpp"
#include "core/rng.hpp"
#include "rl/policy.hpp"

namespace cpo::rl {

struct EnvConfig {
  std::string name;
  std::string condition;  ///< empty: the env's default condition
  json options = json::object();
};

struct TrainConfig {
  std::int64_t total_steps = 100000;    ///< env steps over all envs
  int num_envs = 4;
  std::uint64_t seed = kDefaultSeed;
  std::int64_t checkpoint_every = 0;   ///< env steps between checkpoints (0: only at the end)
};

/// PPO hyper-parameters, named as in CleanRL's ppo.py.
struct PpoConfig {
  double learning_rate = 2.5e-4;
  bool anneal_lr = true;
  double gamma = 0.99;
  double gae_lambda = 0.95;
  int num_steps = 128;  ///< steps per env per rollout
  int num_minibatches = 4;
  int update_epochs = 4;
  bool norm_adv = true;
  double clip_coef = 0.2;
  bool anneal_clip = false;  ///< clip_coef annealed linearly to 0 like the lr (SB3 zoo's lin_0.2)
  bool clip_vloss = true;
  double ent_coef = 0.01;
  double vf_coef = 0.5;
  double max_grad_norm = 0.5;
  double target_kl = 0.0;  ///< 0: no early stop
  bool norm_obs = false;
  bool norm_reward = false;
  double adam_eps = 1e-5;
  int seq_len = 16;  ///< BPTT chunk length of recurrent policies (/policy/seq_len)
};

/// The training algorithm (/algo): PPO (CPO when /cpo/lambda > 0), TD3, or DAC (docs/dac.md).
enum class Algo { ppo, td3, dac };

/// "ppo" | "td3" | "dac".
std::string to_string(Algo algo);

/// TD3 hyper-parameters (/td3; DAC uses them too), named as in CleanRL's td3_continuous_action.py.
struct Td3Config {
  double learning_rate = 3e-4;          ///< Adam step size of the actor and of the critics
  std::int64_t buffer_size = 1000000;   ///< replay capacity (transitions)
  double gamma = 0.99;
  double tau = 0.005;                   ///< Polyak coefficient of the target networks
  int batch_size = 256;                 ///< transitions per gradient step
  double policy_noise = 0.2;            ///< target policy smoothing σ (half-ranges)
  double noise_clip = 0.5;              ///< clip of the smoothing noise (half-ranges)
  double exploration_noise = 0.1;       ///< σ of the behaviour noise (half-ranges)
  std::int64_t learning_starts = 25000; ///< env steps of uniform random actions before learning
  int policy_frequency = 2;             ///< critic updates per actor (and target) update
  std::int64_t steps_per_iteration = 1000;  ///< env steps per iteration (one metrics.csv row)
  bool scale_obs = false;               ///< map bounded observation features onto [-1, 1]
};

/// DAC (/dac): TD3 with one twin critic per reward term, each masked by the SCM (docs/dac.md).
struct DacConfig {
  bool scm_masks = true;          ///< /dac/masks = scm (false: none, every critic reads everything)
  std::string scm = "ground_truth";  ///< the graph the masks come from: ground_truth | expert:FILE
  /// SCM counterfactual transitions added to each gradient step's critic batch (0: off, the
  /// default; docs/dac.md "SCM counterfactual transitions").
  int counterfactual_rows = 0;
};

struct EvalConfig {
  int episodes = 100;
  bool deterministic = true;
};

struct ExperimentConfig {
  Algo algo = Algo::ppo;
  EnvConfig env;
  TrainConfig train;
  PpoConfig ppo;
  Td3Config td3;
  DacConfig dac;
  PolicyDef policy;
  EvalConfig eval;
  json resolved;            ///< the whole resolved document (later sections read their part)
  std::string file = "<defaults>";  ///< where it came from, for error messages
  /// Transitions per rollout (num_envs · num_steps).
  std::int64_t batch_size() const { return static_cast<std::int64_t>(train.num_envs) * ppo.num_steps; }
  /// Rollout/update iterations: total_steps / batch_size (CleanRL's num_iterations).
  std::int64_t num_iterations() const { return train.total_steps / batch_size(); }
  /// The discount of the configured algorithm (/ppo/gamma or /td3/gamma).
  double gamma() const { return algo == Algo::ppo ? ppo.gamma : td3.gamma; }
  /// Whether the policy reads normalized observations: PPO's running statistics (/ppo/norm_obs)
  /// or TD3's fixed bounds scaling (/td3/scale_obs), both stored as an ObservationNormalizer.
  bool normalizes_observations() const { return algo == Algo::ppo ? ppo.norm_obs : td3.scale_obs; }
};

/// The λ tuning of `cpo-train --tune-lambda` (/tune, DESIGN.md §3): Bayesian optimization of
/// /cpo/lambda over short runs, minimizing −normalized return + γ·(1 − CFS).
struct TuneConfig {
  int trials = 8;               ///< short runs in all (the budget), the initial design included
  int initial_points = 3;       ///< space-filling trials (λ_min, λ_max, the middle, ...) before the GP
  std::int64_t steps = 100000;  ///< env steps of every trial run
  double lambda_min = 0.0;
  double lambda_max = 2.0;
  double gamma = 1.0;           ///< weight of L_causal = 1 − CFS beside L_reward = −normalized return
  int episodes = 20;            ///< deterministic evaluation episodes per trial
  double xi = 0.01;             ///< expected-improvement margin (objective units)
};

/// Declares /env, /train, /ppo, /policy and /eval in `schema`.
void declare_ppo_experiment(ConfigSchema& schema);
/// Declares the /tune section (TuneConfig's fields, with its defaults).
void declare_tune_section(ConfigSchema& schema);
/// Declares /algo and the /td3 and /dac sections.
void declare_off_policy_sections(ConfigSchema& schema);
/// The schema of every experiment, built once: declare_ppo_experiment plus CPO's /cpo section
/// (declare_cpo_section; /cpo/lambda = 0 by default, so a PPO config trains PPO exactly), the
/// /tune section of its λ tuning, and /algo with the /td3 and /dac sections (/algo = ppo by
/// default).
const ConfigSchema& ppo_experiment_schema();
/// The typed /tune section; InputError(file, pointer, ...) when trials < initial_points or
/// lambda_max <= lambda_min.
TuneConfig parse_tune_section(const json& resolved, const std::string& file);

/// The typed view of a resolved config; throws InputError(file, pointer, ...) for combinations
/// the schema cannot express (minibatches that do not divide the batch, an unknown condition,
/// /algo = td3 with a GRU policy or /cpo/lambda > 0). With /algo = td3 or dac the policy is a
/// deterministic actor (PolicyDef::actor) with /td3/exploration_noise.
ExperimentConfig parse_experiment(const json& resolved, const std::string& file);

}  // namespace cpo::rl

namespace cpo::rl {

/// Builds the configured env and selects its condition (`condition` when not empty, else
/// /env/condition, else the env's default). Errors name the config file and pointer, or
/// --condition for an unknown `condition`.
std::unique_ptr<Env> make_experiment_env(const ExperimentConfig& config, const std::string& condition = "");

}  // namespace cpo::rl
