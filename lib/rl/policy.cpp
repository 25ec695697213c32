#include "rl/policy.hpp"

#include <cmath>
#include <stdexcept>

namespace cpo::rl {

namespace {
constexpr double kHiddenGain = 1.4142135623730951;  // √2
constexpr double kPolicyHeadGain = 0.01;
constexpr double kValueHeadGain = 1.0;
}  // namespace

namespace {
void require_deterministic_actor_spec(const PolicyDef& def, const EnvSpec& spec) {
  if (def.kind != PolicyKind::mlp) throw std::invalid_argument("a deterministic actor is an MLP (not a GRU)");
  if (spec.action_kind != ActionKind::continuous)
    throw std::invalid_argument("a deterministic actor needs continuous actions (env '" + spec.name + "')");
  for (const Feature& dimension : spec.action) {
    if (!std::isfinite(dimension.low) || !std::isfinite(dimension.high) || !(dimension.low < dimension.high))
      throw std::invalid_argument("a deterministic actor needs finite action bounds (env '" + spec.name +
                                  "', action '" + dimension.name + "')");
  }
}
}  // namespace

ActorCritic::ActorCritic(const PolicyDef& def, const EnvSpec& spec, Rng& rng)
    : def_(def), action_kind_(spec.action_kind) {
  if (deterministic()) {
    require_deterministic_actor_spec(def, spec);
    const auto dims = static_cast<Eigen::Index>(spec.action.size());
    action_centre_.resize(dims);
    action_half_range_.resize(dims);
    for (Eigen::Index j = 0; j < dims; ++j) {
      const Feature& dimension = spec.action[static_cast<std::size_t>(j)];
      action_centre_(j) = 0.5 * (dimension.high + dimension.low);
      action_half_range_(j) = 0.5 * (dimension.high - dimension.low);
    }
    actor_ = nn::MLP("actor", {spec.observation_size(), def.hidden, dims, def.activation, kHiddenGain, kPolicyHeadGain}, rng);
    return;
  }
  Eigen::Index features = spec.observation_size();
  if (recurrent()) {
    trunk_.emplace("trunk", nn::GRUDef{features, def.gru_units, def.gru_layers}, rng);
    features = def.gru_units;
  }
  const Eigen::Index action_outputs =
      action_kind_ == ActionKind::discrete ? spec.action_count : spec.action_size();
  actor_ = nn::MLP("actor", {features, def.hidden, action_outputs, def.activation, kHiddenGain, kPolicyHeadGain}, rng);
  critic_ = nn::MLP("critic", {features, def.hidden, 1, def.activation, kHiddenGain, kValueHeadGain}, rng);
  if (action_kind_ == ActionKind::continuous) {
    log_std_.name = "actor/log_std";
    log_std_.value = Eigen::MatrixXd::Constant(1, action_outputs, def.init_log_std);
    log_std_.grad = Eigen::MatrixXd::Zero(1, action_outputs);
  }
}

std::vector<Eigen::Index> ActorCritic::hidden_sizes() const {
  if (!recurrent()) return {};
  return std::vector<Eigen::Index>(static_cast<std::size_t>(def_.gru_layers), def_.gru_units);
}

std::vector<Eigen::MatrixXd> ActorCritic::initial_hidden(Eigen::Index batch) const {
  if (!recurrent()) return {};
  return trunk_->zero_hidden(batch);
}

void ActorCritic::distribution_outputs(const Eigen::MatrixXd& head, Rng* rng, PolicyOutput& out) const {
  if (action_kind_ == ActionKind::discrete) {
    out.actions = rng != nullptr ? nn::categorical_sample(head, *rng) : nn::categorical_mode(head);
    out.log_probs = nn::categorical_log_prob(head, out.actions);
  } else {
    out.actions = rng != nullptr ? nn::gaussian_sample(head, log_std_.value, *rng) : head;
    out.log_probs = nn::gaussian_log_prob(head, log_std_.value, out.actions);
  }
}

Eigen::MatrixXd ActorCritic::squash(const Eigen::MatrixXd& head) const {
  return ((head.array().tanh().rowwise() * action_half_range_.array()).rowwise() + action_centre_.array()).matrix();
}

void ActorCritic::act(const Eigen::MatrixXd& obs, std::vector<Eigen::MatrixXd>& hidden,
                      const Eigen::MatrixXd& episode_starts, Rng* rng, PolicyOutput& out) {
  if (deterministic()) {
    out.actions = squash(actor_.infer(obs, actor_workspace_));
    if (rng != nullptr) {
      for (Eigen::Index i = 0; i < out.actions.rows(); ++i) {
        for (Eigen::Index j = 0; j < out.actions.cols(); ++j) {
          out.actions(i, j) += def_.exploration_noise * action_half_range_(j) * rng->normal();
        }
      }
    }
    out.log_probs.setZero(obs.rows(), 1);
    out.values.setZero(obs.rows(), 1);
    return;
  }
  if (recurrent()) {
    const Eigen::MatrixXd& features = trunk_->step(obs, hidden, trunk_workspace_, episode_starts);
    distribution_outputs(actor_.infer(features, actor_workspace_), rng, out);
    out.values = critic_.infer(features, critic_workspace_);
  } else {
    distribution_outputs(actor_.infer(obs, actor_workspace_), rng, out);
    out.values = critic_.infer(obs, critic_workspace_);
  }
}

Eigen::MatrixXd ActorCritic::action_head(const Eigen::MatrixXd& obs, std::vector<Eigen::MatrixXd>& hidden,
                                         const Eigen::MatrixXd& episode_starts) {
  if (deterministic()) return squash(actor_.infer(obs, actor_workspace_));
  if (!recurrent()) return actor_.infer(obs, actor_workspace_);
  return actor_.infer(trunk_->step(obs, hidden, trunk_workspace_, episode_starts), actor_workspace_);
}

Eigen::MatrixXd ActorCritic::value(const Eigen::MatrixXd& obs, const std::vector<Eigen::MatrixXd>& hidden) {
  if (deterministic()) throw std::logic_error("ActorCritic::value: a deterministic actor has no critic");
  if (!recurrent()) return critic_.infer(obs, critic_workspace_);
  std::vector<Eigen::MatrixXd> scratch = hidden;
  nn::Workspace workspace;
  const Eigen::MatrixXd& features = trunk_->step(obs, scratch, workspace);
  return critic_.infer(features, critic_workspace_);
}

void ActorCritic::distribution_terms(nn::Tape& tape, nn::Var head, const Eigen::MatrixXd& actions,
                                     PolicyEvaluation& result) {
  if (action_kind_ == ActionKind::discrete) {
    const nn::Categorical distribution(head);
    result.log_probs = distribution.log_prob(actions);
    result.entropy = distribution.entropy();
  } else {
    const nn::DiagGaussian distribution(head, tape.parameter(log_std_));
    result.log_probs = distribution.log_prob(actions);
    result.entropy = distribution.entropy();
  }
}

PolicyEvaluation ActorCritic::heads(nn::Tape& tape, nn::Var actor_features, nn::Var critic_features,
                                    const Eigen::MatrixXd& actions) {
  PolicyEvaluation result;
  distribution_terms(tape, actor_.forward(tape, actor_features), actions, result);
  result.values = critic_.forward(tape, critic_features);
  return result;
}

PolicyEvaluation ActorCritic::evaluate(nn::Tape& tape, const Eigen::MatrixXd& obs, const Eigen::MatrixXd& actions) {
  if (recurrent()) throw std::logic_error("ActorCritic::evaluate: a recurrent policy needs evaluate_sequences");
  if (deterministic()) throw std::logic_error("ActorCritic::evaluate: a deterministic actor has no likelihood or critic");
  fused_pending_ = false;
  if (def_.precision == Precision::float64) {
    const nn::Var x = tape.constant(obs);
    return heads(tape, x, x, actions);
  }
  // The parameters change after every optimizer step: convert them for this pass.
  fused_actor_.load(actor_);
  fused_critic_.load(critic_);
  obs_float_ = obs.cast<float>();
  actor_output_.value = fused_actor_.forward(obs_float_).cast<double>();
  critic_output_.value = fused_critic_.forward(obs_float_).cast<double>();
  actor_output_.grad.setZero(actor_output_.value.rows(), actor_output_.value.cols());
  critic_output_.grad.setZero(critic_output_.value.rows(), critic_output_.value.cols());
  PolicyEvaluation result;
  distribution_terms(tape, tape.parameter(actor_output_), actions, result);
  result.values = tape.parameter(critic_output_);
  fused_pending_ = true;
  return result;
}

void ActorCritic::finish_backward() {
  if (!fused_pending_) return;
  fused_pending_ = false;
  d_output_float_ = actor_output_.grad.cast<float>();
  fused_actor_.backward(d_output_float_, actor_);
  d_output_float_ = critic_output_.grad.cast<float>();
  fused_critic_.backward(d_output_float_, critic_);
}

PolicyEvaluation ActorCritic::evaluate_sequences(nn::Tape& tape, const std::vector<Eigen::MatrixXd>& obs,
                                                 const std::vector<Eigen::MatrixXd>& initial_hidden,
                                                 const std::vector<Eigen::MatrixXd>& resets,
                                                 const Eigen::MatrixXd& actions) {
  if (!recurrent()) throw std::logic_error("ActorCritic::evaluate_sequences: the policy is not recurrent");
  std::vector<nn::Var> inputs, hidden;
  inputs.reserve(obs.size());
  for (const auto& step_obs : obs) inputs.push_back(tape.constant(step_obs));
  for (const auto& layer_hidden : initial_hidden) hidden.push_back(tape.constant(layer_hidden));
  const nn::GRU::Sequence sequence = trunk_->forward(tape, inputs, hidden, resets);
  // The heads read every step at once: stack the T outputs (B x H each) into T·B x H.
  nn::Var features = sequence.outputs.front();
  for (std::size_t t = 1; t < sequence.outputs.size(); ++t) features = nn::concat_rows(features, sequence.outputs[t]);
  return heads(tape, features, features, actions);
}

std::vector<nn::Parameter*> ActorCritic::parameters() {
  std::vector<nn::Parameter*> all;
  if (recurrent()) {
    for (nn::Parameter* p : trunk_->parameters()) all.push_back(p);
  }
  for (nn::Parameter* p : actor_.parameters()) all.push_back(p);
  if (action_kind_ == ActionKind::continuous && !deterministic()) all.push_back(&log_std_);
  for (nn::Parameter* p : critic_.parameters()) all.push_back(p);
  return all;
}

}  // namespace cpo::rl
