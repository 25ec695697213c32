#include "rl/ppo.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>

#include "core/error.hpp"
#include "core/json.hpp"

namespace cpo::rl {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double mean_or_nan(const std::vector<double>& values) {
  if (values.empty()) return kNaN;
  return std::accumulate(values.begin(), values.end(), 0.0) / static_cast<double>(values.size());
}

json rng_to_json(const Rng& rng) {
  const Rng::State state = rng.state();
  return {{"s", state.s}, {"spare", state.spare}, {"has_spare", state.has_spare}};
}

Rng rng_from_json(const json& meta, const std::string& pointer, const std::string& source) {
  const auto s = json_at<std::vector<std::uint64_t>>(meta, pointer + "/s", source);
  if (s.size() != 4) throw InputError(source, pointer + "/s", "4 words of RNG state");
  Rng rng;
  rng.set_state({{s[0], s[1], s[2], s[3]}, json_at<double>(meta, pointer + "/spare", source),
                 json_at<bool>(meta, pointer + "/has_spare", source)});
  return rng;
}

Matrix column(const Eigen::VectorXd& vector) { return vector; }

/// Fraction of the variance of `targets` that `predictions` explain (CleanRL's explained_variance).
double explained_variance(const Matrix& predictions, const Matrix& targets) {
  const double n = static_cast<double>(targets.size());
  const double target_mean = targets.mean();
  const double target_var = (targets.array() - target_mean).square().sum() / n;
  if (target_var == 0.0) return kNaN;
  const Eigen::ArrayXXd residual = (targets - predictions).array();
  const double residual_var = (residual - residual.mean()).square().sum() / n;
  return 1.0 - residual_var / target_var;
}

}  // namespace

PpoLoss ppo_loss(nn::Tape& tape, const PolicyEvaluation& evaluation, const MinibatchTargets& targets,
                 const PpoConfig& config) {
  Matrix advantages = targets.advantages;
  if (config.norm_adv && advantages.rows() > 1) {
    // torch's Tensor.std() is the unbiased (n - 1) estimate.
    const double mean = advantages.mean();
    const double sd = std::sqrt((advantages.array() - mean).square().sum() / static_cast<double>(advantages.size() - 1));
    advantages = (advantages.array() - mean) / (sd + 1e-8);
  }
  PpoLoss result;
  const nn::Var log_ratio = evaluation.log_probs - tape.constant(targets.old_log_probs);
  const nn::Var ratio = nn::exp(log_ratio);
  {
    const Eigen::ArrayXXd lr = log_ratio.value().array();
    const Eigen::ArrayXXd r = ratio.value().array();
    result.old_approx_kl = (-lr).mean();
    result.approx_kl = ((r - 1.0) - lr).mean();
    result.clipfrac = ((r - 1.0).abs() > config.clip_coef).cast<double>().mean();
  }
  const nn::Var negative_advantages = tape.constant(-advantages);
  const nn::Var pg_loss1 = nn::mul(negative_advantages, ratio);
  const nn::Var pg_loss2 =
      nn::mul(negative_advantages, nn::clamp(ratio, 1.0 - config.clip_coef, 1.0 + config.clip_coef));
  const nn::Var pg_loss = nn::mean(nn::maximum(pg_loss1, pg_loss2));

  const nn::Var returns = tape.constant(targets.returns);
  const nn::Var v_loss_unclipped = nn::square(evaluation.values - returns);
  nn::Var v_loss;
  if (config.clip_vloss) {
    const nn::Var old_values = tape.constant(targets.old_values);
    const nn::Var v_clipped =
        old_values + nn::clamp(evaluation.values - old_values, -config.clip_coef, config.clip_coef);
    v_loss = 0.5 * nn::mean(nn::maximum(v_loss_unclipped, nn::square(v_clipped - returns)));
  } else {
    v_loss = 0.5 * nn::mean(v_loss_unclipped);
  }
  const nn::Var entropy_loss = nn::mean(evaluation.entropy);
  result.loss = pg_loss - config.ent_coef * entropy_loss + config.vf_coef * v_loss;
  result.policy_loss = pg_loss.item();
  result.value_loss = v_loss.item();
  result.entropy = entropy_loss.item();
  return result;
}

json spec_to_json(const EnvSpec& spec) {
  auto features = [](const std::vector<Feature>& list) {
    json out = json::array();
    for (const Feature& f : list) {
      // JSON has no infinity: unbounded sides are written as null.
      out.push_back({{"name", f.name},
                     {"low", std::isfinite(f.low) ? json(f.low) : json(nullptr)},
                     {"high", std::isfinite(f.high) ? json(f.high) : json(nullptr)},
                     {"scm_variable", f.scm_variable}});
    }
    return out;
  };
  return {{"name", spec.name},
          {"observation", features(spec.observation)},
          {"action_kind", spec.action_kind == ActionKind::discrete ? "discrete" : "continuous"},
          {"action", features(spec.action)},
          {"action_count", spec.action_count},
          {"max_episode_steps", spec.max_episode_steps},
          {"conditions", spec.conditions}};
}

namespace {
std::vector<std::unique_ptr<Env>> make_envs(const ExperimentConfig& config) {
  std::vector<std::unique_ptr<Env>> envs;
  for (int i = 0; i < config.train.num_envs; ++i) envs.push_back(make_experiment_env(config));
  return envs;
}
}  // namespace

PpoTrainer::PpoTrainer(const ExperimentConfig& config, ThreadPool* pool, std::shared_ptr<AdvantageCorrection> correction)
    : config_(config),
      pool_(pool),
      correction_(std::move(correction)),
      envs_(make_envs(config), config.train.seed, pool),
      action_rng_(Rng::stream(config.train.seed, 1)),
      shuffle_rng_(Rng::stream(config.train.seed, 2)) {
  Rng init_rng = Rng::stream(config.train.seed, 3);
  policy_ = std::make_unique<ActorCritic>(config.policy, envs_.spec(), init_rng);
  parameters_ = policy_->parameters();
  if (correction_) correction_->bind_policy(*policy_);
  shards_.resize(kGradientShards);
  shards_[0].parameters = parameters_;
  for (std::size_t s = 1; s < shards_.size(); ++s) {
    Rng replica_rng = Rng::stream(config.train.seed, 3);
    shards_[s].replica = std::make_unique<ActorCritic>(config.policy, envs_.spec(), replica_rng);
    shards_[s].parameters = shards_[s].replica->parameters();
  }
  optimizer_ = nn::Adam(nn::AdamDef{config.ppo.learning_rate, 0.9, 0.999, config.ppo.adam_eps}, parameters_);
  const Eigen::Index n = static_cast<Eigen::Index>(envs_.size());
  obs_normalizer_ = ObservationNormalizer(envs_.spec().observation_size(), config.ppo.norm_obs);
  reward_scaler_ = RewardScaler(n, config.ppo.gamma, config.ppo.norm_reward);

  const Matrix& first_obs = envs_.reset();
  obs_normalizer_.update_and_normalize(first_obs, next_obs_);
  next_episode_starts_ = Matrix::Ones(n, 1);
  hidden_ = policy_->initial_hidden(n);
  buffer_.allocate(config.ppo.num_steps, n, envs_.spec().observation_size(), envs_.spec().action_size(),
                   envs_.scm_size(), policy_->hidden_sizes());
}

void PpoTrainer::collect_rollout(std::vector<EpisodeRecord>& finished) {
  const Eigen::Index n = buffer_.num_envs;
  const EnvSpec& spec = envs_.spec();
  const bool continuous = spec.action_kind == ActionKind::continuous;
  std::vector<Eigen::Index> truncated_rows;
  for (Eigen::Index t = 0; t < buffer_.num_steps; ++t) {
    global_step_ += n;
    buffer_.obs.middleRows(t * n, n) = next_obs_;
    buffer_.episode_starts.row(t) = next_episode_starts_.transpose();
    for (std::size_t layer = 0; layer < hidden_.size(); ++layer) buffer_.hidden[layer].middleRows(t * n, n) = hidden_[layer];

    policy_->act(next_obs_, hidden_, next_episode_starts_, &action_rng_, acting_);
    buffer_.actions.middleRows(t * n, n) = acting_.actions;
    buffer_.values.row(t) = acting_.values.transpose();
    buffer_.log_probs.row(t) = acting_.log_probs.transpose();

    env_actions_ = acting_.actions;
    if (continuous) {
      // The unclipped sample is what π assigned a log-prob to; the env gets it clipped.
      for (Eigen::Index j = 0; j < env_actions_.cols(); ++j) {
        const Feature& bounds = spec.action[static_cast<std::size_t>(j)];
        env_actions_.col(j) = env_actions_.col(j).cwiseMax(bounds.low).cwiseMin(bounds.high);
      }
    }
    envs_.step(env_actions_, step_, finished);
    if (envs_.scm_size() > 0) buffer_.scm_values.middleRows(t * n, n) = step_.scm_values;
    buffer_.raw_rewards.row(t) = step_.rewards.transpose();
    buffer_.costs.row(t) = step_.costs.transpose();
    Eigen::VectorXd rewards = step_.rewards;
    reward_scaler_.update_and_scale(rewards, step_.terminated);
    buffer_.rewards.row(t) = rewards.transpose();

    truncated_rows.clear();
    for (Eigen::Index i = 0; i < n; ++i) {
      const bool terminated = step_.terminated[static_cast<std::size_t>(i)];
      const bool truncated = step_.truncated[static_cast<std::size_t>(i)] && !terminated;
      buffer_.terminated(t, i) = terminated ? 1.0 : 0.0;
      buffer_.truncated(t, i) = truncated ? 1.0 : 0.0;
      buffer_.final_values(t, i) = 0.0;
      next_episode_starts_(i, 0) = terminated || step_.truncated[static_cast<std::size_t>(i)] ? 1.0 : 0.0;
      if (truncated) truncated_rows.push_back(i);
    }
    if (!truncated_rows.empty()) {
      // Bootstrap a time-limit cut from V(final observation), normalized with the current stats.
      const auto count = static_cast<Eigen::Index>(truncated_rows.size());
      Matrix final_obs(count, step_.final_obs.cols());
      std::vector<Matrix> final_hidden;
      for (const Matrix& layer : hidden_) final_hidden.emplace_back(count, layer.cols());
      for (Eigen::Index k = 0; k < count; ++k) {
        final_obs.row(k) = step_.final_obs.row(truncated_rows[static_cast<std::size_t>(k)]);
        for (std::size_t layer = 0; layer < hidden_.size(); ++layer) {
          final_hidden[layer].row(k) = hidden_[layer].row(truncated_rows[static_cast<std::size_t>(k)]);
        }
      }
      const Matrix final_values = policy_->value(obs_normalizer_.normalize(final_obs), final_hidden);
      for (Eigen::Index k = 0; k < count; ++k) buffer_.final_values(t, truncated_rows[static_cast<std::size_t>(k)]) = final_values(k, 0);
    }
    obs_normalizer_.update_and_normalize(step_.obs, next_obs_);
  }
}

void PpoTrainer::compute_advantages() {
  const Matrix last_values = policy_->value(next_obs_, hidden_);
  compute_gae(buffer_.rewards, buffer_.values, buffer_.terminated, buffer_.truncated, buffer_.final_values,
              last_values.col(0), config_.ppo.gamma, config_.ppo.gae_lambda, buffer_.advantages, buffer_.returns);
}

void PpoTrainer::gather_minibatch(std::span<const std::int64_t> indices, Minibatch& out) const {
  const Eigen::Index n = buffer_.num_envs;
  const auto count = static_cast<Eigen::Index>(indices.size());
  const bool recurrent = policy_->recurrent();
  const Eigen::Index length = recurrent ? config_.ppo.seq_len : 1;
  const Eigen::Index samples = length * count;
  MinibatchTargets& targets = out.targets;
  out.actions.resize(samples, buffer_.actions.cols());
  targets.old_log_probs.resize(samples, 1);
  targets.advantages.resize(samples, 1);
  targets.returns.resize(samples, 1);
  targets.old_values.resize(samples, 1);
  auto take = [&](Eigen::Index sample, Eigen::Index t, Eigen::Index i) {
    out.actions.row(sample) = buffer_.actions.row(buffer_.row(t, i));
    targets.old_log_probs(sample, 0) = buffer_.log_probs(t, i);
    targets.advantages(sample, 0) = buffer_.advantages(t, i);
    targets.returns(sample, 0) = buffer_.returns(t, i);
    targets.old_values(sample, 0) = buffer_.values(t, i);
  };
  if (!recurrent) {
    // Index k is transition (t, i) = (k / N, k % N), stored in row k of the per-sample matrices.
    out.obs.resize(count, buffer_.obs.cols());
    for (Eigen::Index m = 0; m < count; ++m) {
      const std::int64_t k = indices[static_cast<std::size_t>(m)];
      out.obs.row(m) = buffer_.obs.row(k);
      take(m, k / n, k % n);
    }
    return;
  }
  // Recurrent: index c is the BPTT chunk of env c % N starting at step (c / N)·seq_len; the
  // minibatch is `count` sequences of seq_len steps, sample row s·count + b.
  out.sequence_obs.assign(static_cast<std::size_t>(length), Matrix(count, buffer_.obs.cols()));
  out.resets.assign(static_cast<std::size_t>(length), Matrix(count, 1));
  out.initial_hidden.clear();
  for (const Matrix& layer : buffer_.hidden) out.initial_hidden.emplace_back(count, layer.cols());
  for (Eigen::Index b = 0; b < count; ++b) {
    const std::int64_t chunk = indices[static_cast<std::size_t>(b)];
    const Eigen::Index i = chunk % n, start = (chunk / n) * length;
    for (std::size_t layer = 0; layer < buffer_.hidden.size(); ++layer) {
      out.initial_hidden[layer].row(b) = buffer_.hidden[layer].row(buffer_.row(start, i));
    }
    for (Eigen::Index s = 0; s < length; ++s) {
      const Eigen::Index t = start + s;
      out.sequence_obs[static_cast<std::size_t>(s)].row(b) = buffer_.obs.row(buffer_.row(t, i));
      out.resets[static_cast<std::size_t>(s)](b, 0) = buffer_.episode_starts(t, i);
      take(s * count + b, t, i);
    }
  }
}

void PpoTrainer::backward_shard(GradientShard& shard, double weight, const PpoConfig& shard_config) {
  ActorCritic& policy = shard.replica ? *shard.replica : *policy_;
  if (shard.replica) {
    // The replica computes gradients at the current parameters.
    for (std::size_t k = 0; k < parameters_.size(); ++k) shard.parameters[k]->value = parameters_[k]->value;
  }
  shard.tape.clear();
  nn::zero_grad(shard.parameters);
  const Minibatch& data = shard.data;
  const PolicyEvaluation evaluation =
      policy.recurrent() ? policy.evaluate_sequences(shard.tape, data.sequence_obs, data.initial_hidden, data.resets,
                                                     data.actions)
                         : policy.evaluate(shard.tape, data.obs, data.actions);
  shard.loss = ppo_loss(shard.tape, evaluation, data.targets, shard_config);
  shard.tape.backward(shard.loss.loss * weight);
  policy.finish_backward();
}

MetricsRow PpoTrainer::update(double learning_rate, double clip_coef) {
  const PpoConfig& ppo = config_.ppo;
  const std::int64_t units =
      policy_->recurrent() ? config_.batch_size() / ppo.seq_len : config_.batch_size();  // chunks or samples
  const std::int64_t minibatch_units = units / ppo.num_minibatches;
  const std::size_t shard_count = std::min<std::size_t>(shards_.size(), static_cast<std::size_t>(minibatch_units));
  indices_.resize(static_cast<std::size_t>(units));
  std::iota(indices_.begin(), indices_.end(), 0);
  // Advantages are normalized over the whole minibatch here, so every shard sees the same Â.
  PpoConfig shard_config = ppo;
  shard_config.norm_adv = false;
  shard_config.clip_coef = clip_coef;

  PpoLoss last;
  std::vector<double> clipfracs;
  double grad_norm = 0.0;
  int epochs_done = 0;
  for (int epoch = 0; epoch < ppo.update_epochs; ++epoch) {
    for (std::size_t k = indices_.size() - 1; k > 0; --k) {
      std::swap(indices_[k], indices_[static_cast<std::size_t>(shuffle_rng_.below(k + 1))]);
    }
    for (std::int64_t start = 0; start < units; start += minibatch_units) {
      // The minibatch is cut into a fixed number of shards whatever the thread count, so the
      // floating-point sums (hence the results) do not depend on --threads.
      std::vector<double> weights(shard_count);
      double advantage_sum = 0.0, advantage_count = 0.0;
      for (std::size_t s = 0; s < shard_count; ++s) {
        const std::size_t begin = s * static_cast<std::size_t>(minibatch_units) / shard_count;
        const std::size_t end = (s + 1) * static_cast<std::size_t>(minibatch_units) / shard_count;
        gather_minibatch(std::span<const std::int64_t>(indices_.data() + start + begin, end - begin), shards_[s].data);
        advantage_sum += shards_[s].data.targets.advantages.sum();
        advantage_count += static_cast<double>(shards_[s].data.targets.advantages.size());
      }
      for (std::size_t s = 0; s < shard_count; ++s) {
        weights[s] = static_cast<double>(shards_[s].data.targets.advantages.size()) / advantage_count;
      }
      if (ppo.norm_adv && advantage_count > 1) {
        // torch's Tensor.std() is the unbiased (n - 1) estimate.
        const double mean = advantage_sum / advantage_count;
        double squares = 0.0;
        for (std::size_t s = 0; s < shard_count; ++s) {
          squares += (shards_[s].data.targets.advantages.array() - mean).square().sum();
        }
        const double sd = std::sqrt(squares / (advantage_count - 1.0));
        for (std::size_t s = 0; s < shard_count; ++s) {
          Matrix& advantages = shards_[s].data.targets.advantages;
          advantages = (advantages.array() - mean) / (sd + 1e-8);
        }
      }
      auto run_shards = [&](std::size_t begin, std::size_t end) {
        for (std::size_t s = begin; s < end; ++s) backward_shard(shards_[s], weights[s], shard_config);
      };
      if (pool_ != nullptr) {
        pool_->parallel_for(shard_count, run_shards);
      } else {
        run_shards(0, shard_count);
      }
      last = PpoLoss{};
      double loss = 0.0;
      for (std::size_t s = 0; s < shard_count; ++s) {
        const PpoLoss& part = shards_[s].loss;
        loss += weights[s] * part.loss.item();
        last.policy_loss += weights[s] * part.policy_loss;
        last.value_loss += weights[s] * part.value_loss;
        last.entropy += weights[s] * part.entropy;
        last.old_approx_kl += weights[s] * part.old_approx_kl;
        last.approx_kl += weights[s] * part.approx_kl;
        last.clipfrac += weights[s] * part.clipfrac;
        if (s > 0) {
          for (std::size_t k = 0; k < parameters_.size(); ++k) parameters_[k]->grad += shards_[s].parameters[k]->grad;
        }
      }
      if (!std::isfinite(loss)) {
        throw TrainingDiverged("PPO loss is " + std::to_string(loss) + " at iteration " + std::to_string(iteration_) +
                               ", epoch " + std::to_string(epoch + 1) + " (policy_loss " +
                               std::to_string(last.policy_loss) + ", value_loss " + std::to_string(last.value_loss) +
                               ")");
      }
      grad_norm = nn::clip_grad_norm(parameters_, ppo.max_grad_norm);
      if (!std::isfinite(grad_norm)) {
        throw TrainingDiverged("gradient norm is " + std::to_string(grad_norm) + " at iteration " +
                               std::to_string(iteration_) + ", epoch " + std::to_string(epoch + 1));
      }
      optimizer_.def.lr = learning_rate;
      optimizer_.step(parameters_);
      clipfracs.push_back(last.clipfrac);
    }
    ++epochs_done;
    if (ppo.target_kl > 0.0 && last.approx_kl > ppo.target_kl) break;
  }
  return {{"losses/value_loss", last.value_loss},
          {"losses/policy_loss", last.policy_loss},
          {"losses/entropy", last.entropy},
          {"losses/old_approx_kl", last.old_approx_kl},
          {"losses/approx_kl", last.approx_kl},
          {"losses/clipfrac", mean_or_nan(clipfracs)},
          {"losses/explained_variance", explained_variance(buffer_.values, buffer_.returns)},
          {"losses/grad_norm", grad_norm},
          {"charts/update_epochs", static_cast<double>(epochs_done)}};
}

MetricsRow PpoTrainer::iterate() {
  const auto started = std::chrono::steady_clock::now();
  ++iteration_;
  const double fraction = 1.0 - static_cast<double>(iteration_ - 1) / static_cast<double>(config_.num_iterations());
  const double learning_rate = config_.ppo.anneal_lr ? fraction * config_.ppo.learning_rate : config_.ppo.learning_rate;
  const double clip_coef = config_.ppo.anneal_clip ? fraction * config_.ppo.clip_coef : config_.ppo.clip_coef;

  std::vector<EpisodeRecord> finished;
  collect_rollout(finished);
  compute_advantages();
  MetricsRow correction_metrics;
  if (correction_) correction_->correct_advantages(buffer_, envs_, correction_metrics);
  const MetricsRow losses = update(learning_rate, clip_coef);

  std::vector<double> returns, lengths, costs, successes;
  for (const EpisodeRecord& episode : finished) {
    returns.push_back(episode.episode_return);
    lengths.push_back(episode.length);
    costs.push_back(episode.episode_cost);
    successes.push_back(episode.success ? 1.0 : 0.0);
  }
  seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  MetricsRow row = {{"charts/learning_rate", learning_rate},
                    {"charts/clip_coef", clip_coef},
                    {"charts/episodic_return", mean_or_nan(returns)},
                    {"charts/episodic_length", mean_or_nan(lengths)},
                    {"charts/episodic_cost", mean_or_nan(costs)},
                    {"charts/success_rate", mean_or_nan(successes)},
                    {"charts/episodes", static_cast<double>(finished.size())}};
  row.insert(row.end(), losses.begin(), losses.end());
  row.insert(row.end(), correction_metrics.begin(), correction_metrics.end());
  row.emplace_back("charts/sps", static_cast<double>(global_step_ - steps_at_start_) / seconds_);
  return row;
}

nn::TensorArchive PpoTrainer::checkpoint() const {
  nn::TensorArchive archive;
  store_parameters(archive, parameters_);
  store_adam(archive, optimizer_, parameters_, "adam");
  archive.tensors["obs_norm/mean"] = column(obs_normalizer_.stats.mean);
  archive.tensors["obs_norm/var"] = column(obs_normalizer_.stats.var);
  archive.tensors["reward_norm/mean"] = column(reward_scaler_.stats.mean);
  archive.tensors["reward_norm/var"] = column(reward_scaler_.stats.var);
  archive.tensors["reward_norm/returns"] = column(reward_scaler_.discounted_returns);
  archive.tensors["rollout/next_obs"] = next_obs_;
  archive.tensors["rollout/next_episode_starts"] = next_episode_starts_;
  for (std::size_t layer = 0; layer < hidden_.size(); ++layer) {
    archive.tensors["rollout/hidden/" + std::to_string(layer)] = hidden_[layer];
  }
  const VectorEnv::State env_state = envs_.state();
  for (std::size_t i = 0; i < env_state.actions_since_reset.size(); ++i) {
    archive.tensors["envs/" + std::to_string(i) + "/actions"] = env_state.actions_since_reset[i];
  }
  archive.meta["trainer"] = {{"format_version", kCheckpointFormatVersion},
                               {"env", config_.env.name},
                               {"global_step", global_step_},
                               {"iteration", iteration_},
                               {"rng_action", rng_to_json(action_rng_)},
                               {"rng_shuffle", rng_to_json(shuffle_rng_)},
                               {"obs_norm_count", obs_normalizer_.stats.count},
                               {"reward_norm_count", reward_scaler_.stats.count},
                               {"env_episodes", env_state.episodes},
                               {"env_episode_returns", env_state.episode_returns},
                               {"env_episode_costs", env_state.episode_costs},
                               {"env_episode_lengths", env_state.episode_lengths},
                               {"env_state_hashes", env_state.state_hashes}};
  archive.meta["header"] = checkpoint_header();
  if (correction_) correction_->save_state(archive);
  return archive;
}

json PpoTrainer::checkpoint_header() const {
  return {{"format_version", kCheckpointFormatVersion},
          {"env", config_.env.name},
          {"condition", envs_.env(0).condition()},
          {"spec", spec_to_json(envs_.spec())},
          {"policy", config_.resolved.at("policy")},
          {"global_step", global_step_},
          {"iteration", iteration_}};
}

void PpoTrainer::restore(const nn::TensorArchive& archive, const std::string& source) {
  const json& meta = archive.meta;
  if (json_at_or<json>(meta, "/trainer/format_version", json(), source) != json(kCheckpointFormatVersion)) {
    throw InputError(source, "/trainer/format_version",
                     "a PPO checkpoint of format version " + std::to_string(kCheckpointFormatVersion));
  }
  if (const auto env = json_at<std::string>(meta, "/trainer/env", source); env != config_.env.name) {
    throw InputError(source, "/trainer/env", "a checkpoint of env '" + config_.env.name + "', not '" + env + "'");
  }
  nn::restore_parameters(archive, parameters_, source);
  nn::restore_adam(archive, optimizer_, parameters_, "adam", source);
  auto read_vector = [&](const std::string& name, Eigen::VectorXd& destination) {
    destination = nn::require_tensor(archive, name, destination.size(), 1, source).col(0);
  };
  auto read_matrix = [&](const std::string& name, Matrix& destination) {
    destination = nn::require_tensor(archive, name, destination.rows(), destination.cols(), source);
  };
  read_vector("obs_norm/mean", obs_normalizer_.stats.mean);
  read_vector("obs_norm/var", obs_normalizer_.stats.var);
  read_vector("reward_norm/mean", reward_scaler_.stats.mean);
  read_vector("reward_norm/var", reward_scaler_.stats.var);
  read_vector("reward_norm/returns", reward_scaler_.discounted_returns);
  obs_normalizer_.stats.count = json_at<double>(meta, "/trainer/obs_norm_count", source);
  reward_scaler_.stats.count = json_at<double>(meta, "/trainer/reward_norm_count", source);
  read_matrix("rollout/next_obs", next_obs_);
  read_matrix("rollout/next_episode_starts", next_episode_starts_);
  for (std::size_t layer = 0; layer < hidden_.size(); ++layer) {
    read_matrix("rollout/hidden/" + std::to_string(layer), hidden_[layer]);
  }
  VectorEnv::State env_state;
  env_state.episodes = json_at<std::vector<std::uint64_t>>(meta, "/trainer/env_episodes", source);
  env_state.episode_returns = json_at<std::vector<double>>(meta, "/trainer/env_episode_returns", source);
  env_state.episode_costs = json_at<std::vector<double>>(meta, "/trainer/env_episode_costs", source);
  env_state.episode_lengths = json_at<std::vector<int>>(meta, "/trainer/env_episode_lengths", source);
  env_state.state_hashes = json_at<std::vector<std::uint64_t>>(meta, "/trainer/env_state_hashes", source);
  for (const std::size_t size : {env_state.episode_returns.size(), env_state.episode_costs.size(),
                                 env_state.episode_lengths.size(), env_state.state_hashes.size()}) {
    if (size != envs_.size() || env_state.episodes.size() != envs_.size()) {
      throw InputError(source, "/trainer/env_episodes", "the state of " + std::to_string(envs_.size()) + " envs");
    }
  }
  for (std::size_t i = 0; i < env_state.episodes.size(); ++i) {
    const std::string name = "envs/" + std::to_string(i) + "/actions";
    const auto found = archive.tensors.find(name);
    if (found == archive.tensors.end()) throw InputError(source, "tensor " + name, "the actions since reset of env " + std::to_string(i));
    env_state.actions_since_reset.push_back(found->second);
  }
  envs_.restore(env_state);
  action_rng_ = rng_from_json(meta, "/trainer/rng_action", source);
  shuffle_rng_ = rng_from_json(meta, "/trainer/rng_shuffle", source);
  global_step_ = json_at<std::int64_t>(meta, "/trainer/global_step", source);
  iteration_ = json_at<std::int64_t>(meta, "/trainer/iteration", source);
  steps_at_start_ = global_step_;
  seconds_ = 0.0;
  if (correction_) correction_->load_state(archive, source);
}

void PpoTrainer::save_checkpoint(const RunDir& run) const {
  const nn::TensorArchive archive = checkpoint();
  nn::save_archive(run.checkpoint_bin(), archive);
  write_json_atomic(run.checkpoint_json(), archive.meta.at("header"));
}

}  // namespace cpo::rl

namespace cpo::rl {

TrainedPolicy load_trained_policy(const RunDir& run) {
  TrainedPolicy trained;
  const std::string config_file = run.config_json().string();
  trained.config = parse_experiment(ppo_experiment_schema().resolve(read_run_config(run), config_file), config_file);
  trained.spec = make_experiment_env(trained.config)->spec();

  const std::string source = run.checkpoint_bin().string();
  if (!std::filesystem::exists(run.checkpoint_bin())) {
    throw InputError(source, "", "a checkpoint (the run has not written one yet)");
  }
  // The header inside the archive, written in the same rename as the parameters it describes.
  const nn::TensorArchive archive = nn::load_archive(run.checkpoint_bin());
  const std::string header_file = source + " (header)";
  const json header = json_at_or<json>(archive.meta, "/header", json(), header_file);
  if (!header.is_object() || json_at_or<int>(header, "/format_version", 0, header_file) != kCheckpointFormatVersion) {
    throw InputError(header_file, "/format_version",
                     "checkpoint format version " + std::to_string(kCheckpointFormatVersion));
  }
  const json expected = spec_to_json(trained.spec);
  for (const char* part : {"/observation", "/action_kind", "/action", "/action_count"}) {
    const std::string pointer = std::string("/spec") + part;
    const json stored = json_at<json>(header, pointer, header_file);
    const json& current = expected.at(json::json_pointer(part));
    if (stored != current) {
      throw InputError(header_file, pointer,
                       "the spec of env '" + trained.spec.name + "' (" + current.dump() + "), but the checkpoint has " +
                           stored.dump());
    }
  }
  Rng unused_init(0);
  trained.policy = std::make_unique<ActorCritic>(trained.config.policy, trained.spec, unused_init);
  nn::restore_parameters(archive, trained.policy->parameters(), source);
  const Eigen::Index obs_size = trained.spec.observation_size();
  trained.normalizer = ObservationNormalizer(obs_size, trained.config.ppo.norm_obs);
  trained.normalizer.stats.mean = nn::require_tensor(archive, "obs_norm/mean", obs_size, 1, source).col(0);
  trained.normalizer.stats.var = nn::require_tensor(archive, "obs_norm/var", obs_size, 1, source).col(0);
  trained.normalizer.stats.count = json_at<double>(archive.meta, "/trainer/obs_norm_count", source);
  trained.global_step = json_at<std::int64_t>(archive.meta, "/trainer/global_step", source);
  return trained;
}

}  // namespace cpo::rl
