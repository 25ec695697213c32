#include "rl/policy.hpp"

#include <cmath>
#include <stdexcept>

namespace cpo::rl {

namespace {
constexpr double kHiddenGain = 1.4142135623730951;  // √2
constexpr double kPolicyHeadGain = 0.01;
constexpr double kValueHeadGain = 1.0;
}  // namespace

ActorCritic::ActorCritic(const PolicyDef& def, const EnvSpec& spec, Rng& rng)
    : def_(def), action_kind_(spec.action_kind) {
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

void ActorCritic::act(const Eigen::MatrixXd& obs, std::vector<Eigen::MatrixXd>& hidden,
                      const Eigen::MatrixXd& episode_starts, Rng* rng, PolicyOutput& out) {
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
  if (!recurrent()) return actor_.infer(obs, actor_workspace_);
  return actor_.infer(trunk_->step(obs, hidden, trunk_workspace_, episode_starts), actor_workspace_);
}

Eigen::MatrixXd ActorCritic::value(const Eigen::MatrixXd& obs, const std::vector<Eigen::MatrixXd>& hidden) {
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
  if (action_kind_ == ActionKind::continuous) all.push_back(&log_std_);
  for (nn::Parameter* p : critic_.parameters()) all.push_back(p);
  return all;
}

}  // namespace cpo::rl
