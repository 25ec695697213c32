#include "rl/ppo.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>

#include "core/error.hpp"

namespace cpo::rl {

PpoTrainer::PpoTrainer(const ExperimentConfig& config, ThreadPool* pool, std::shared_ptr<AdvantageCorrection> correction)
    : config_(config),
      pool_(pool),
      correction_(std::move(correction)),
      envs_(make_experiment_envs(config), config.train.seed, pool),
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

    // The unclipped sample is what π assigned a log-prob to; the env gets it clipped.
    env_actions_ = acting_.actions;
    clip_actions_in_place(spec, env_actions_);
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
  indices_.resize(static_cast<std::size_t>(units));
  std::iota(indices_.begin(), indices_.end(), 0);
  // Advantages are normalized over the whole minibatch in minibatch_step, so every shard sees
  // the same Â.
  PpoConfig shard_config = ppo;
  shard_config.norm_adv = false;
  shard_config.clip_coef = clip_coef;
  optimizer_.def.lr = learning_rate;

  PpoLoss last;
  std::vector<double> clipfracs;
  double grad_norm = 0.0;
  int epochs_done = 0;
  for (int epoch = 0; epoch < ppo.update_epochs; ++epoch) {
    for (std::size_t k = indices_.size() - 1; k > 0; --k) {
      std::swap(indices_[k], indices_[static_cast<std::size_t>(shuffle_rng_.below(k + 1))]);
    }
    for (std::int64_t start = 0; start < units; start += minibatch_units) {
      const std::span<const std::int64_t> minibatch(indices_.data() + start, static_cast<std::size_t>(minibatch_units));
      last = minibatch_step(minibatch, shard_config, epoch, grad_norm);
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

PpoLoss PpoTrainer::minibatch_step(std::span<const std::int64_t> indices, const PpoConfig& shard_config, int epoch,
                                   double& grad_norm) {
  const std::size_t shard_count = std::min(shards_.size(), indices.size());
  const std::vector<double> weights = gather_shards(indices, shard_count);
  if (config_.ppo.norm_adv) {
    std::vector<Matrix*> parts;
    for (std::size_t s = 0; s < shard_count; ++s) parts.push_back(&shards_[s].data.targets.advantages);
    normalize_advantages(parts);
  }
  auto run_shards = [&](std::size_t begin, std::size_t end) {
    for (std::size_t s = begin; s < end; ++s) backward_shard(shards_[s], weights[s], shard_config);
  };
  if (pool_ != nullptr) {
    pool_->parallel_for(shard_count, run_shards);
  } else {
    run_shards(0, shard_count);
  }
  double loss = 0.0;
  const PpoLoss parts = reduce_shards(weights, loss);
  const auto where = [&] { return " at iteration " + std::to_string(iteration_) + ", epoch " + std::to_string(epoch + 1); };
  if (!std::isfinite(loss)) {
    throw TrainingDiverged("PPO loss is " + std::to_string(loss) + where() + " (policy_loss " +
                           std::to_string(parts.policy_loss) + ", value_loss " + std::to_string(parts.value_loss) + ")");
  }
  grad_norm = nn::clip_grad_norm(parameters_, config_.ppo.max_grad_norm);
  if (!std::isfinite(grad_norm)) throw TrainingDiverged("gradient norm is " + std::to_string(grad_norm) + where());
  optimizer_.step(parameters_);
  return parts;
}

std::vector<double> PpoTrainer::gather_shards(std::span<const std::int64_t> indices, std::size_t shard_count) {
  // The minibatch is cut into a fixed number of shards whatever the thread count, so the
  // floating-point sums (hence the results) do not depend on --threads.
  double samples = 0.0;
  for (std::size_t s = 0; s < shard_count; ++s) {
    const std::size_t begin = s * indices.size() / shard_count;
    const std::size_t end = (s + 1) * indices.size() / shard_count;
    gather_minibatch(indices.subspan(begin, end - begin), shards_[s].data);
    samples += static_cast<double>(shards_[s].data.targets.advantages.size());
  }
  std::vector<double> weights(shard_count);
  for (std::size_t s = 0; s < shard_count; ++s) {
    weights[s] = static_cast<double>(shards_[s].data.targets.advantages.size()) / samples;
  }
  return weights;
}

PpoLoss PpoTrainer::reduce_shards(std::span<const double> weights, double& loss) {
  PpoLoss sum;
  loss = 0.0;
  for (std::size_t s = 0; s < weights.size(); ++s) {
    const PpoLoss& part = shards_[s].loss;
    loss += weights[s] * part.loss.item();
    sum.policy_loss += weights[s] * part.policy_loss;
    sum.value_loss += weights[s] * part.value_loss;
    sum.entropy += weights[s] * part.entropy;
    sum.old_approx_kl += weights[s] * part.old_approx_kl;
    sum.approx_kl += weights[s] * part.approx_kl;
    sum.clipfrac += weights[s] * part.clipfrac;
    if (s > 0) {
      for (std::size_t k = 0; k < parameters_.size(); ++k) parameters_[k]->grad += shards_[s].parameters[k]->grad;
    }
  }
  return sum;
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

  seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  MetricsRow row = {{"charts/learning_rate", learning_rate}, {"charts/clip_coef", clip_coef}};
  const MetricsRow episodes = episode_metrics(finished);
  row.insert(row.end(), episodes.begin(), episodes.end());
  row.insert(row.end(), losses.begin(), losses.end());
  row.insert(row.end(), correction_metrics.begin(), correction_metrics.end());
  row.emplace_back("charts/sps", static_cast<double>(global_step_ - steps_at_start_) / seconds_);
  return row;
}

}  // namespace cpo::rl
