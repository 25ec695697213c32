#include "rl/experiment_config.hpp"
#include "rl/causal_advantage.hpp"

#include "core/error.hpp"

namespace cpo::rl {

void declare_ppo_experiment(ConfigSchema& schema) {
  const PpoConfig ppo;
  const TrainConfig train;
  const PolicyDef policy;
  const EvalConfig eval;

  schema.section("/env", "environment");
  schema.string("/env/name", "", "registered env name, e.g. cartpole, pendulum (cpo-eval --help lists them)")
      .required()
      .validated_by([](const json& value, const std::string& file, const std::string& location) {
        require_registered_env(value.get<std::string>(), file, location);
      });
  schema.string("/env/condition", "", "named condition of the env (empty: the env's default)");
  schema.object("/env/options", "env-specific options, validated by the env (cartpole: sutton_barto_reward; "
                                "pendulum: g)");

  schema.section("/train", "training run");
  schema.integer("/train/total_steps", train.total_steps, "environment steps over all envs (steps)").at_least(1);
  schema.integer("/train/num_envs", train.num_envs, "parallel environments (1)").in(1, 4096);
  schema.integer("/train/seed", static_cast<std::int64_t>(train.seed), "base seed of envs, init and sampling (1)")
      .at_least(0);
  schema.integer("/train/checkpoint_every", train.checkpoint_every,
                 "env steps between checkpoints, 0 = only at the end (steps)")
      .at_least(0);

  schema.section("/ppo", "PPO hyper-parameters (CleanRL names)");
  schema.number("/ppo/learning_rate", ppo.learning_rate, "Adam step size (1)").above(0).at_most(1);
  schema.boolean("/ppo/anneal_lr", ppo.anneal_lr, "anneal the learning rate linearly to 0 over the run");
  schema.number("/ppo/gamma", ppo.gamma, "discount factor (1)").in(0, 1);
  schema.number("/ppo/gae_lambda", ppo.gae_lambda, "GAE lambda (1)").in(0, 1);
  schema.integer("/ppo/num_steps", ppo.num_steps, "steps per env per rollout (steps)").in(1, 1 << 20);
  schema.integer("/ppo/num_minibatches", ppo.num_minibatches, "minibatches per epoch (1)").in(1, 1 << 20);
  schema.integer("/ppo/update_epochs", ppo.update_epochs, "epochs over each rollout (1)").in(1, 1000);
  schema.boolean("/ppo/norm_adv", ppo.norm_adv, "normalize advantages per minibatch");
  schema.number("/ppo/clip_coef", ppo.clip_coef, "surrogate clipping epsilon (1)").above(0).at_most(1);
  schema.boolean("/ppo/anneal_clip", ppo.anneal_clip, "anneal clip_coef linearly to 0 over the run, like the lr (SB3 zoo lin_0.2)");
  schema.boolean("/ppo/clip_vloss", ppo.clip_vloss, "clip the value loss like the surrogate");
  schema.number("/ppo/ent_coef", ppo.ent_coef, "entropy bonus coefficient (1)").at_least(0);
  schema.number("/ppo/vf_coef", ppo.vf_coef, "value loss coefficient (1)").at_least(0);
  schema.number("/ppo/max_grad_norm", ppo.max_grad_norm, "global gradient-norm clip (1)").above(0);
  schema.number("/ppo/target_kl", ppo.target_kl, "stop the epochs when approx KL exceeds it, 0 = never (nats)")
      .at_least(0);
  schema.boolean("/ppo/norm_obs", ppo.norm_obs, "running observation normalization, clipped to ±10");
  schema.boolean("/ppo/norm_reward", ppo.norm_reward, "scale rewards by the running std of the discounted return");
  schema.number("/ppo/adam_eps", ppo.adam_eps, "Adam epsilon (1)").above(0);

  schema.section("/policy", "policy network");
  schema.choice("/policy/type", {"mlp", "gru"}, "mlp", "separate actor/critic MLPs, or a GRU trunk with heads");
  schema.integer_array("/policy/hidden", {64, 64}, "hidden widths of the actor and critic MLPs (units)")
      .length(0, 8)
      .in(1, 4096);
  schema.choice("/policy/activation", {"tanh", "relu"}, "tanh", "hidden-layer activation");
  schema.integer("/policy/gru_layers", policy.gru_layers, "stacked GRU layers (gru) (1)").in(1, 8);
  schema.integer("/policy/gru_units", policy.gru_units, "GRU hidden units per layer (gru) (units)").in(1, 4096);
  schema.integer("/policy/seq_len", ppo.seq_len, "BPTT chunk length, divides /ppo/num_steps (gru) (steps)")
      .in(1, 1 << 20);
  schema.choice("/policy/precision", {"float32", "float64"}, "float32",
                "arithmetic of the MLP networks' training passes: float32 (fused, outside the tape) or float64 "
                "(the tape); acting, Adam and checkpoints stay double; a gru policy trains in float64");
  schema.number("/policy/init_log_std", policy.init_log_std, "initial log std of Gaussian actions (log units)")
      .in(-10, 5);

  schema.section("/eval", "evaluation (cpo-eval defaults)");
  schema.integer("/eval/episodes", eval.episodes, "episodes per evaluation (1)").in(1, 1000000);
  schema.boolean("/eval/deterministic", eval.deterministic, "act with the mode of the policy instead of sampling");
}

void declare_tune_section(ConfigSchema& schema) {
  const TuneConfig tune;
  schema.section("/tune", "λ tuning (cpo-train --tune-lambda): Bayesian optimization of /cpo/lambda over short runs");
  schema.integer("/tune/trials", tune.trials, "short runs in all, the initial design included (cpo-train --tune-budget) (1)")
      .in(2, 256);
  schema.integer("/tune/initial_points", tune.initial_points,
                 "space-filling trials before the GP proposes: lambda_min, lambda_max, the middle, ... (1)")
      .in(2, 64);
  schema.integer("/tune/steps", tune.steps, "env steps of every trial run (steps)").at_least(1);
  schema.number("/tune/lambda_min", tune.lambda_min, "lower end of the λ search interval (1)").at_least(0);
  schema.number("/tune/lambda_max", tune.lambda_max, "upper end of the λ search interval (1)").above(0);
  schema.number("/tune/gamma", tune.gamma, "weight γ of L_causal = 1 − CFS beside L_reward = −normalized return (1)")
      .at_least(0);
  schema.integer("/tune/episodes", tune.episodes, "deterministic evaluation episodes per trial (1)").in(1, 100000);
  schema.number("/tune/xi", tune.xi, "expected-improvement exploration margin (objective units)").at_least(0);
}

std::string to_string(Algo algo) {
  switch (algo) {
    case Algo::td3: return "td3";
    case Algo::dac: return "dac";
    default: return "ppo";
  }
}

void declare_off_policy_sections(ConfigSchema& schema) {
  const Td3Config td3;
  const DacConfig dac;
  schema.choice("/algo", {"ppo", "td3", "dac"}, "ppo",
                "training algorithm: ppo (CPO when /cpo/lambda > 0; sections /ppo, /cpo), td3 (section /td3), or dac "
                "(TD3 with one twin critic per reward term, masked by the SCM; sections /td3, /dac; docs/dac.md)");
  schema.section("/td3", "TD3 and DAC hyper-parameters (CleanRL td3_continuous_action names; /algo = td3 or dac)");
  schema.number("/td3/learning_rate", td3.learning_rate, "Adam step size of the actor and the critics (1)").above(0).at_most(1);
  schema.integer("/td3/buffer_size", td3.buffer_size, "replay buffer capacity (transitions)").in(1, 100000000);
  schema.number("/td3/gamma", td3.gamma, "discount factor (1)").in(0, 1);
  schema.number("/td3/tau", td3.tau, "Polyak coefficient of the target networks (1)").above(0).at_most(1);
  schema.integer("/td3/batch_size", td3.batch_size, "transitions sampled per gradient step (transitions)").in(1, 1 << 20);
  schema.number("/td3/policy_noise", td3.policy_noise,
                "target policy smoothing noise σ (half-ranges of each action dimension)")
      .at_least(0);
  schema.number("/td3/noise_clip", td3.noise_clip, "clip of the smoothing noise (half-ranges)").at_least(0);
  schema.number("/td3/exploration_noise", td3.exploration_noise,
                "σ of the Gaussian behaviour noise added to the actor's action (half-ranges)")
      .at_least(0);
  schema.integer("/td3/learning_starts", td3.learning_starts,
                 "env steps of uniform random actions before the first gradient step (steps)")
      .at_least(0);
  schema.integer("/td3/policy_frequency", td3.policy_frequency,
                 "critic updates per actor and target-network update (policy delay) (1)")
      .in(1, 1000);
  schema.integer("/td3/steps_per_iteration", td3.steps_per_iteration,
                 "env steps per iteration: one metrics.csv row; checkpoints and --stop-after fall on iteration ends "
                 "(steps)")
      .in(1, 100000000);
  schema.boolean("/td3/scale_obs", td3.scale_obs,
                 "map every observation feature with finite bounds linearly onto [-1, 1] (fixed, from the env's spec)");
  schema.section("/dac", "DAC: one TD3 twin critic per reward term, masked by the SCM (/algo = dac; docs/dac.md)");
  schema.choice("/dac/masks", {"scm", "none"}, dac.scm_masks ? "scm" : "none",
                "scm: each term's critic reads the observation features and action dimensions that are SCM ancestors "
                "of the term, and an action dimension's actor gradient sums the critics of the terms it causes; none: "
                "every critic reads everything (the ablation)");
  schema.string("/dac/scm", dac.scm, "the graph of the masks: ground_truth (the env's) or expert:FILE (an SCM spec)");
  schema.integer("/dac/counterfactual_rows", dac.counterfactual_rows,
                 "SCM counterfactual transitions per gradient step (0: off): stored states with a uniform random "
                 "action, each term the reward the SCM predicts for it (abduction of the stored term; docs/dac.md)")
      .in(0, 100000);
}

const ConfigSchema& ppo_experiment_schema() {
  static const ConfigSchema schema = [] {
    ConfigSchema built;
    declare_ppo_experiment(built);
    declare_cpo_section(built);  // /cpo/lambda = 0 by default: a PPO config stays PPO
    declare_tune_section(built);
    declare_off_policy_sections(built);  // /algo = ppo by default
    return built;
  }();
  return schema;
}

TuneConfig parse_tune_section(const json& resolved, const std::string& file) {
  TuneConfig tune;
  tune.trials = json_at<int>(resolved, "/tune/trials", file);
  tune.initial_points = json_at<int>(resolved, "/tune/initial_points", file);
  tune.steps = json_at<std::int64_t>(resolved, "/tune/steps", file);
  tune.lambda_min = json_at<double>(resolved, "/tune/lambda_min", file);
  tune.lambda_max = json_at<double>(resolved, "/tune/lambda_max", file);
  tune.gamma = json_at<double>(resolved, "/tune/gamma", file);
  tune.episodes = json_at<int>(resolved, "/tune/episodes", file);
  tune.xi = json_at<double>(resolved, "/tune/xi", file);
  if (tune.trials < tune.initial_points) {
    throw InputError(file, "/tune/trials", "at least /tune/initial_points = " + std::to_string(tune.initial_points));
  }
  if (!(tune.lambda_min < tune.lambda_max)) {
    throw InputError(file, "/tune/lambda_max", "a number above /tune/lambda_min = " + format_number(tune.lambda_min));
  }
  return tune;
}

namespace {

/// Reads each field from the resolved document as its own type: read(field, "/pointer").
class FieldReader {
 public:
  FieldReader(const json& resolved, const std::string& file) : resolved_(resolved), file_(file) {}
  template <class T>
  void operator()(T& field, std::string_view pointer) const {
    field = json_at<T>(resolved_, pointer, file_);
  }
  template <class T>
  T get(std::string_view pointer) const {
    return json_at<T>(resolved_, pointer, file_);
  }

 private:
  const json& resolved_;
  const std::string& file_;
};

void read_env_and_train(const FieldReader& read, ExperimentConfig& config) {
  read(config.env.name, "/env/name");
  read(config.env.condition, "/env/condition");
  read(config.env.options, "/env/options");
  read(config.train.total_steps, "/train/total_steps");
  read(config.train.num_envs, "/train/num_envs");
  read(config.train.seed, "/train/seed");
  read(config.train.checkpoint_every, "/train/checkpoint_every");
  read(config.eval.episodes, "/eval/episodes");
  read(config.eval.deterministic, "/eval/deterministic");
}

void read_ppo(const FieldReader& read, PpoConfig& ppo) {
  read(ppo.learning_rate, "/ppo/learning_rate");
  read(ppo.anneal_lr, "/ppo/anneal_lr");
  read(ppo.gamma, "/ppo/gamma");
  read(ppo.gae_lambda, "/ppo/gae_lambda");
  read(ppo.num_steps, "/ppo/num_steps");
  read(ppo.num_minibatches, "/ppo/num_minibatches");
  read(ppo.update_epochs, "/ppo/update_epochs");
  read(ppo.norm_adv, "/ppo/norm_adv");
  read(ppo.clip_coef, "/ppo/clip_coef");
  read(ppo.anneal_clip, "/ppo/anneal_clip");
  read(ppo.clip_vloss, "/ppo/clip_vloss");
  read(ppo.ent_coef, "/ppo/ent_coef");
  read(ppo.vf_coef, "/ppo/vf_coef");
  read(ppo.max_grad_norm, "/ppo/max_grad_norm");
  read(ppo.target_kl, "/ppo/target_kl");
  read(ppo.norm_obs, "/ppo/norm_obs");
  read(ppo.norm_reward, "/ppo/norm_reward");
  read(ppo.adam_eps, "/ppo/adam_eps");
  read(ppo.seq_len, "/policy/seq_len");
}

void read_policy(const FieldReader& read, PolicyDef& policy) {
  policy.kind = read.get<std::string>("/policy/type") == "gru" ? PolicyKind::gru : PolicyKind::mlp;
  policy.hidden.clear();
  for (const std::int64_t width : read.get<std::vector<std::int64_t>>("/policy/hidden")) {
    policy.hidden.push_back(static_cast<Eigen::Index>(width));
  }
  policy.activation = *nn::activation_from_name(read.get<std::string>("/policy/activation"));
  read(policy.gru_layers, "/policy/gru_layers");
  read(policy.gru_units, "/policy/gru_units");
  read(policy.init_log_std, "/policy/init_log_std");
  policy.precision = read.get<std::string>("/policy/precision") == "float64" ? Precision::float64 : Precision::float32;
}

void read_td3(const FieldReader& read, Td3Config& td3) {
  read(td3.learning_rate, "/td3/learning_rate");
  read(td3.buffer_size, "/td3/buffer_size");
  read(td3.gamma, "/td3/gamma");
  read(td3.tau, "/td3/tau");
  read(td3.batch_size, "/td3/batch_size");
  read(td3.policy_noise, "/td3/policy_noise");
  read(td3.noise_clip, "/td3/noise_clip");
  read(td3.exploration_noise, "/td3/exploration_noise");
  read(td3.learning_starts, "/td3/learning_starts");
  read(td3.policy_frequency, "/td3/policy_frequency");
  read(td3.steps_per_iteration, "/td3/steps_per_iteration");
  read(td3.scale_obs, "/td3/scale_obs");
}

/// The off-policy algorithms' combinations: an MLP (deterministic) actor, no causal advantage,
/// iterations of whole vector steps, a batch the buffer can hold.
void check_off_policy(const ExperimentConfig& config, const json& resolved, const std::string& file) {
  const std::string algo = to_string(config.algo);
  if (config.policy.kind != PolicyKind::mlp)
    throw InputError(file, "/policy/type", "mlp with /algo = " + algo + " (its actor and critics are MLPs), got \"gru\"");
  if (const double lambda = json_at_or<double>(resolved, "/cpo/lambda", 0.0, file); lambda != 0.0)
    throw InputError(file, "/cpo/lambda", "0 with /algo = " + algo + " (the causal advantage corrects PPO's advantage; "
                                          "set /algo = ppo for CPO), got " + format_number(lambda));
  if (config.td3.steps_per_iteration % config.train.num_envs != 0)
    throw InputError(file, "/td3/steps_per_iteration",
                     "a multiple of /train/num_envs = " + std::to_string(config.train.num_envs) +
                         " (an iteration is whole steps of every env)");
  if (config.td3.batch_size > config.td3.buffer_size)
    throw InputError(file, "/td3/batch_size", "at most /td3/buffer_size = " + std::to_string(config.td3.buffer_size));
}

/// InputError unless a rollout fits the run and cuts into whole minibatches (of samples, or
/// of BPTT chunks for a recurrent policy).
void check_batch_shape(const ExperimentConfig& config, const std::string& file) {
  const PpoConfig& ppo = config.ppo;
  if (config.batch_size() > config.train.total_steps) {
    throw InputError(file, "/train/total_steps",
                     "at least one rollout of /train/num_envs x /ppo/num_steps = " +
                         std::to_string(config.batch_size()) + " steps");
  }
  if (config.policy.kind == PolicyKind::gru) {
    if (ppo.num_steps % ppo.seq_len != 0) {
      throw InputError(file, "/policy/seq_len", "a divisor of /ppo/num_steps (" + std::to_string(ppo.num_steps) + ")");
    }
    const std::int64_t chunks = config.batch_size() / ppo.seq_len;
    if (chunks % ppo.num_minibatches != 0) {
      throw InputError(file, "/ppo/num_minibatches",
                       "a divisor of the " + std::to_string(chunks) +
                           " BPTT chunks per rollout (num_envs x num_steps / seq_len)");
    }
  } else if (config.batch_size() % ppo.num_minibatches != 0) {
    throw InputError(file, "/ppo/num_minibatches",
                     "a divisor of the batch size num_envs x num_steps = " + std::to_string(config.batch_size()));
  }
}

}  // namespace

ExperimentConfig parse_experiment(const json& resolved, const std::string& file) {
  ExperimentConfig config;
  config.resolved = resolved;
  config.file = file;
  const FieldReader read(resolved, file);
  read_env_and_train(read, config);
  read_ppo(read, config.ppo);
  read_policy(read, config.policy);
  // A document resolved without /algo (a schema of PPO's sections alone) is PPO.
  const std::string algo = json_at_or<std::string>(resolved, "/algo", "ppo", file);
  if (algo == "ppo") {
    check_batch_shape(config, file);
    return config;
  }
  config.algo = algo == "td3" ? Algo::td3 : Algo::dac;
  read_td3(read, config.td3);
  config.dac.scm_masks = json_at_or<std::string>(resolved, "/dac/masks", "scm", file) == "scm";
  config.dac.scm = json_at_or<std::string>(resolved, "/dac/scm", config.dac.scm, file);
  config.dac.counterfactual_rows = json_at_or<int>(resolved, "/dac/counterfactual_rows", 0, file);
  if (config.dac.counterfactual_rows > 0 && config.algo != Algo::dac)
    throw InputError(file, "/dac/counterfactual_rows", "0 with /algo = td3 (counterfactual transitions are DAC's, per reward term)");
  config.policy.actor = ActorKind::deterministic;
  config.policy.exploration_noise = config.td3.exploration_noise;
  check_off_policy(config, resolved, file);
  return config;
}

}  // namespace cpo::rl

namespace cpo::rl {

std::unique_ptr<Env> make_experiment_env(const ExperimentConfig& config, const std::string& condition) {
  std::unique_ptr<Env> env = make_env(config.env.name, config.env.options, config.file, "/env/name");
  const std::string selected = !condition.empty() ? condition
                               : !config.env.condition.empty() ? config.env.condition
                                                               : env->spec().default_condition();
  try {
    env->set_condition(selected);
  } catch (const InputError& error) {
    // --condition names a condition on the command line; the config's own value names the file.
    if (condition.empty()) throw InputError(config.file, "/env/condition", error.expected());
    throw InputError("<command line>", "--condition", error.expected());
  }
  return env;
}

}  // namespace cpo::rl
