#include "rl/td3.hpp"

#include <Eigen/QR>

#include <algorithm>
#include <chrono>
#include <functional>
#include <cmath>
#include <optional>
#include <set>

#include "core/error.hpp"
#include "core/json.hpp"
#include "nn/fused_mlp.hpp"
#include "scm/graph.hpp"
#include "scm/scm.hpp"
#include "scm/simulate.hpp"

namespace cpo::rl {

CriticInputs unmasked_critic_inputs(const std::string& term, const EnvSpec& spec) {
  CriticInputs input{term, {}, {}};
  for (Eigen::Index i = 0; i < spec.observation_size(); ++i) input.observation.push_back(i);
  for (Eigen::Index j = 0; j < spec.action_size(); ++j) input.action.push_back(j);
  return input;
}

std::vector<CriticInputs> full_critic_inputs(const EnvSpec& spec) {
  std::vector<CriticInputs> inputs;
  for (const RewardTerm& term : spec.reward_term_list()) inputs.push_back(unmasked_critic_inputs(term.name, spec));
  return inputs;
}

std::vector<CriticInputs> scm_critic_inputs(const EnvSpec& spec, const scm::Scm& scm, const std::string& file,
                                            const std::string& pointer) {
  const std::vector<std::string> reward_variables = scm::variables_with_role(scm, scm::VariableRole::reward);
  // The critic reads the action, i.e. Q is of do(A = a): ancestors are taken in the mutilated
  // graph, without the edges into the actions (the reference controller's inputs reach a term
  // only through the action).
  std::set<std::string> actions;
  for (const std::string& name : scm::variables_with_role(scm, scm::VariableRole::action)) actions.insert(name);
  for (const Feature& dimension : spec.action) actions.insert(dimension.scm_variable.empty() ? dimension.name : dimension.scm_variable);
  scm::Scm intervened;
  intervened.variables = scm.variables;
  for (const scm::Edge& edge : scm.edges) {
    if (!actions.contains(edge.second)) intervened.edges.push_back(edge);
  }
  std::vector<CriticInputs> inputs;
  for (const RewardTerm& term : spec.reward_term_list()) {
    const std::vector<std::string>& named = term.scm_variables.empty() ? reward_variables : term.scm_variables;
    if (named.empty()) {
      throw InputError(file, pointer, "an SCM with a reward variable (reward term '" + term.name + "' of env '" +
                                          spec.name + "' names no SCM variable of its own)");
    }
    for (const std::string& node : named) {
      if (scm::variable_index(scm, node) < 0)
        throw InputError(file, pointer, "an SCM with the variable '" + node + "' (reward term '" + term.name +
                                            "' of env '" + spec.name + "')");
    }
    const std::set<std::string> causes = scm::ancestors(intervened, std::set<std::string>(named.begin(), named.end()));
    CriticInputs input{term.name, {}, {}};
    for (std::size_t i = 0; i < spec.observation.size(); ++i) {
      const std::string& variable = spec.observation[i].scm_variable;
      if (variable.empty() || causes.contains(variable)) input.observation.push_back(static_cast<Eigen::Index>(i));
    }
    for (std::size_t j = 0; j < spec.action.size(); ++j) {
      const Feature& dimension = spec.action[j];
      if (causes.contains(dimension.scm_variable.empty() ? dimension.name : dimension.scm_variable))
        input.action.push_back(static_cast<Eigen::Index>(j));
    }
    inputs.push_back(std::move(input));
  }
  return inputs;
}

json critic_inputs_to_json(const std::vector<CriticInputs>& inputs, const EnvSpec& spec) {
  json out = json::array();
  for (const CriticInputs& input : inputs) {
    json observation = json::array(), action = json::array();
    for (const Eigen::Index i : input.observation) observation.push_back(spec.observation[static_cast<std::size_t>(i)].name);
    for (const Eigen::Index j : input.action) action.push_back(spec.action[static_cast<std::size_t>(j)].name);
    out.push_back({{"term", input.term}, {"observation", observation}, {"action", action}});
  }
  return out;
}

void ReplayBuffer::allocate(Eigen::Index capacity_, Eigen::Index obs_size, Eigen::Index action_size, Eigen::Index terms,
                            Eigen::Index context_size) {
  capacity = capacity_;
  size = next = 0;
  obs.setZero(capacity, obs_size);
  next_obs.setZero(capacity, obs_size);
  actions.setZero(capacity, action_size);
  rewards.setZero(capacity, terms);
  terminated.setZero(capacity, 1);
  context.setZero(capacity, context_size);
}

void ReplayBuffer::add(const Eigen::Ref<const Eigen::RowVectorXd>& obs_row,
                       const Eigen::Ref<const Eigen::RowVectorXd>& next_obs_row,
                       const Eigen::Ref<const Eigen::RowVectorXd>& action, const Eigen::Ref<const Eigen::RowVectorXd>& reward,
                       bool terminal, const Eigen::Ref<const Eigen::RowVectorXd>& context_row) {
  obs.row(next) = obs_row;
  next_obs.row(next) = next_obs_row;
  actions.row(next) = action;
  rewards.row(next) = reward;
  terminated(next, 0) = terminal ? 1.0 : 0.0;
  if (context.cols() > 0) context.row(next) = context_row;
  next = (next + 1) % capacity;
  size = std::min(size + 1, capacity);
}

CounterfactualTransitions::CounterfactualTransitions(const EnvSpec& spec, const Env& env, scm::Scm model,
                                                     std::uint64_t seed, const std::string& file)
    : spec_(spec), scm_(std::make_unique<scm::Scm>(std::move(model))), rng_(Rng::stream(seed, 0xcf7a)) {
  const std::string pointer = "/dac/counterfactual_rows";
  const scm::Scm& graph = *scm_;
  for (const Feature& dimension : spec.action) {
    action_names_.push_back(dimension.scm_variable.empty() ? dimension.name : dimension.scm_variable);
    if (scm::variable_index(graph, action_names_.back()) < 0)
      throw InputError(file, pointer, "0 for an SCM without the action variable '" + action_names_.back() + "'");
  }
  const std::set<std::string> downstream =
      scm::descendants(graph, std::set<std::string>(action_names_.begin(), action_names_.end()));
  // The context: every variable the action does not cause, read from the env's scm_values() by
  // name (the env's ground-truth SCM names its columns).
  const std::optional<json> truth = env.ground_truth_scm();
  if (!truth) throw InputError(file, pointer, "0 for env '" + spec.name + "', which reports no SCM values");
  const json& columns = truth->at("variables");
  for (const scm::Variable& variable : graph.variables) {
    if (downstream.contains(variable.name)) continue;
    int column = -1;
    for (std::size_t c = 0; c < columns.size(); ++c)
      if (columns[c].at("name").get<std::string>() == variable.name) column = static_cast<int>(c);
    if (column < 0)
      throw InputError(file, pointer, "0 for an SCM whose context variable '" + variable.name + "' env '" + spec.name +
                                          "' does not report");
    context_columns_.push_back(column);
    context_names_.push_back(variable.name);
  }
  const std::vector<std::string> reward_variables = scm::variables_with_role(graph, scm::VariableRole::reward);
  std::size_t widest = 0;
  bool any_caused = false;
  for (const RewardTerm& term : spec.reward_term_list()) {
    const std::vector<std::string>& named = term.scm_variables.empty() ? reward_variables : term.scm_variables;
    std::vector<Eigen::Index> own;
    const bool caused = std::any_of(named.begin(), named.end(), [&](const std::string& node) { return downstream.contains(node); });
    if (caused) {
      for (const std::string& node : named) {
        if (scm::variable_index(graph, node) < 0)
          throw InputError(file, pointer, "0 for an SCM without the variable '" + node + "' (reward term '" + term.name + "')");
        const auto found = std::find(nodes_.begin(), nodes_.end(), node);
        own.push_back(static_cast<Eigen::Index>(found - nodes_.begin()));
        if (found == nodes_.end()) nodes_.push_back(node);
      }
    }
    any_caused = any_caused || caused;
    widest = std::max(widest, own.size());
    term_nodes_.push_back(std::move(own));
  }
  if (!any_caused)
    throw InputError(file, pointer, "0 for an SCM in which no action causes a reward term of env '" + spec.name + "'");
  std::vector<std::string> simulated;
  for (const std::string& name : downstream)
    if (std::find(action_names_.begin(), action_names_.end(), name) == action_names_.end()) simulated.push_back(name);
  noise_samples_ = scm::noise_free(graph, simulated) ? 1 : 8;
  beta_.setZero(static_cast<Eigen::Index>(term_nodes_.size()), 1 + static_cast<Eigen::Index>(widest));
  r2_.setConstant(static_cast<Eigen::Index>(term_nodes_.size()), std::nan(""));
}

CounterfactualTransitions::~CounterfactualTransitions() = default;

Eigen::RowVectorXd CounterfactualTransitions::context(const Eigen::Ref<const Eigen::RowVectorXd>& scm_values) const {
  Eigen::RowVectorXd row(context_size());
  for (std::size_t c = 0; c < context_columns_.size(); ++c) row(static_cast<Eigen::Index>(c)) = scm_values(context_columns_[c]);
  return row;
}

Matrix CounterfactualTransitions::predict(const Matrix& context, const Matrix& actions) {
  scm::Table table;
  table.columns = context_names_;
  table.values = context;
  const Matrix executed = clip_actions(spec_, actions);
  std::vector<scm::Intervention> interventions;
  for (std::size_t j = 0; j < action_names_.size(); ++j)
    interventions.push_back({action_names_[j], scm::InterventionKind::hard, executed.col(static_cast<Eigen::Index>(j))});
  return scm::expected_outcomes(*scm_, table, interventions, nodes_, noise_samples_, rng_);
}

void CounterfactualTransitions::fit(const ReplayBuffer& replay, Rng& rng) {
  const Eigen::Index rows = std::min<Eigen::Index>(replay.size, 4096);
  Matrix context(rows, replay.context.cols()), actions(rows, replay.actions.cols()), rewards(rows, replay.rewards.cols());
  for (Eigen::Index b = 0; b < rows; ++b) {
    const auto k = static_cast<Eigen::Index>(rng.below(static_cast<std::uint64_t>(replay.size)));
    context.row(b) = replay.context.row(k);
    actions.row(b) = replay.actions.row(k);
    rewards.row(b) = replay.rewards.row(k);
  }
  const Matrix predicted = predict(context, actions);
  for (std::size_t t = 0; t < term_nodes_.size(); ++t) {
    const auto k = static_cast<Eigen::Index>(t);
    const std::vector<Eigen::Index>& own = term_nodes_[t];
    if (own.empty()) continue;
    Matrix design(rows, 1 + static_cast<Eigen::Index>(own.size()));
    design.col(0).setOnes();
    for (std::size_t m = 0; m < own.size(); ++m) design.col(1 + static_cast<Eigen::Index>(m)) = predicted.col(own[m]);
    const Eigen::VectorXd y = rewards.col(k);
    const Eigen::VectorXd beta = design.colPivHouseholderQr().solve(y);
    beta_.row(k).head(beta.size()) = beta.transpose();
    const double total = (y.array() - y.mean()).square().sum();
    const double residual = (y - design * beta).squaredNorm();
    r2_(k) = total > 0.0 ? 1.0 - residual / total : 0.0;
  }
  fitted_ = true;
}

void CounterfactualTransitions::augment(ReplayBatch& batch, Eigen::Index rows, Rng& rng) {
  const Eigen::Index factual = batch.obs.rows();
  const Eigen::Index extra = std::min(rows, factual);
  Matrix context(2 * extra, batch.context.cols()), actions(2 * extra, batch.actions.cols());
  for (Eigen::Index b = 0; b < extra; ++b) {
    context.row(b) = context.row(extra + b) = batch.context.row(b);
    actions.row(b) = batch.actions.row(b);
    for (Eigen::Index j = 0; j < actions.cols(); ++j) {
      const Feature& dimension = spec_.action[static_cast<std::size_t>(j)];
      actions(extra + b, j) = rng.uniform(dimension.low, dimension.high);
    }
  }
  const Matrix predicted = predict(context, actions);
  const auto grow = [&](Matrix& m) {
    m.conservativeResize(factual + extra, m.cols());
    m.bottomRows(extra) = m.topRows(extra);
  };
  for (Matrix* m : {&batch.obs, &batch.next_obs, &batch.actions, &batch.rewards, &batch.terminated,
                    &batch.smoothing_noise, &batch.context})
    grow(*m);
  batch.actions.bottomRows(extra) = actions.bottomRows(extra);
  for (std::size_t t = 0; t < term_nodes_.size(); ++t) {
    const std::vector<Eigen::Index>& own = term_nodes_[t];
    for (std::size_t m = 0; m < own.size(); ++m) {
      const double beta = beta_(static_cast<Eigen::Index>(t), 1 + static_cast<Eigen::Index>(m));
      batch.rewards.col(static_cast<Eigen::Index>(t)).tail(extra) +=
          beta * (predicted.col(own[m]).tail(extra) - predicted.col(own[m]).head(extra));
    }
  }
}

json CounterfactualTransitions::state() const {
  json beta = json::array(), r2 = json::array();
  for (Eigen::Index k = 0; k < beta_.rows(); ++k) {
    json row = json::array();
    for (Eigen::Index c = 0; c < beta_.cols(); ++c) row.push_back(beta_(k, c));
    beta.push_back(row);
    r2.push_back(std::isfinite(r2_(k)) ? json(r2_(k)) : json());
  }
  return {{"fitted", fitted_}, {"beta", beta}, {"r2", r2}, {"rng", rng_to_json(rng_)}};
}

void CounterfactualTransitions::restore(const json& state, const std::string& source) {
  const std::string at = "/trainer/counterfactual";
  fitted_ = json_at<bool>(state, "/fitted", source);
  const json& beta = state.at("beta");
  if (!beta.is_array() || static_cast<Eigen::Index>(beta.size()) != beta_.rows())
    throw InputError(source, at + "/beta", "one row per reward term (" + std::to_string(beta_.rows()) + ")");
  for (Eigen::Index k = 0; k < beta_.rows(); ++k) {
    const json& row = beta[static_cast<std::size_t>(k)];
    if (!row.is_array() || static_cast<Eigen::Index>(row.size()) != beta_.cols())
      throw InputError(source, at + "/beta/" + std::to_string(k), std::to_string(beta_.cols()) + " numbers");
    for (Eigen::Index c = 0; c < beta_.cols(); ++c) beta_(k, c) = row[static_cast<std::size_t>(c)].get<double>();
    const json& r2 = state.at("r2").at(static_cast<std::size_t>(k));
    r2_(k) = r2.is_null() ? std::nan("") : r2.get<double>();
  }
  rng_ = rng_from_json(state, "/rng", source);
}

void Td3Networks::soft_update(double tau) {
  std::vector<nn::Parameter*> online = actor_parameters;
  online.insert(online.end(), critic_parameters.begin(), critic_parameters.end());
  for (std::size_t k = 0; k < online.size(); ++k) {
    nn::Matrix& target = target_parameters[k]->value;
    target = tau * online[k]->value + (1.0 - tau) * target;
  }
}

namespace {

/// The critic inputs of a batch: [obs columns, action columns] of `inputs` (a zero column when
/// the term reads nothing).
template <typename MatrixS>
void gather_inputs(const MatrixS& obs, const MatrixS& actions, const CriticInputs& inputs, MatrixS& out) {
  out.resize(obs.rows(), inputs.width());
  if (inputs.observation.empty() && inputs.action.empty()) {
    out.setZero();
    return;
  }
  Eigen::Index column = 0;
  for (const Eigen::Index i : inputs.observation) out.col(column++) = obs.col(i);
  for (const Eigen::Index j : inputs.action) out.col(column++) = actions.col(j);
}

/// Runs body(i) for i in [0, n), on the pool when there is one (each index writes only its own
/// state, so the result does not depend on the thread count).
void for_each_index(ThreadPool* pool, std::size_t n, const std::function<void(std::size_t)>& body) {
  const auto range = [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) body(i);
  };
  if (pool != nullptr && n > 1) {
    pool->parallel_for(n, range);
  } else {
    range(0, n);
  }
}

template <typename Scalar>
class FusedTd3Learner final : public Td3Learner {
 public:
  using MatrixS = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using RowS = Eigen::Matrix<Scalar, 1, Eigen::Dynamic>;

  FusedTd3Learner(const std::vector<CriticInputs>& inputs, const Td3Config& td3, const EnvSpec& spec,
                  const ActorCritic& policy, ThreadPool* pool)
      : inputs_(inputs), td3_(td3), pool_(pool), terms_(inputs.size()) {
    centre_ = policy.action_centre().cast<Scalar>();
    half_ = policy.action_half_range().cast<Scalar>();
    low_.resize(spec.action_size());
    high_.resize(spec.action_size());
    for (Eigen::Index j = 0; j < spec.action_size(); ++j) {
      low_(j) = static_cast<Scalar>(spec.action[static_cast<std::size_t>(j)].low);
      high_(j) = static_cast<Scalar>(spec.action[static_cast<std::size_t>(j)].high);
    }
  }

  Td3Losses step(Td3Networks& nets, const ReplayBatch& batch, bool actor_step) override {
    const auto rows = static_cast<Scalar>(batch.obs.rows());
    obs_ = batch.obs.cast<Scalar>();
    next_obs_ = batch.next_obs.cast<Scalar>();
    actions_ = batch.actions.cast<Scalar>();
    live_ = (1.0 - batch.terminated.array()).matrix().cast<Scalar>();

    // Target actions: the target actor plus clipped smoothing noise, inside the bounds.
    target_actor_.load(nets.target_actor);
    next_actions_ = squash(target_actor_.forward(next_obs_));
    next_actions_ += (batch.smoothing_noise.cast<Scalar>().array().rowwise() * half_.array()).matrix();
    for (Eigen::Index j = 0; j < next_actions_.cols(); ++j) {
      next_actions_.col(j) = next_actions_.col(j).cwiseMax(low_(j)).cwiseMin(high_(j));
    }

    // Per term: y_k = r_k + γ(1 − d)·min(Q'_k1, Q'_k2)(s', ã); then each twin's squared error.
    for_each_index(pool_, terms_.size(), [&](std::size_t k) {
      TermWork& term = terms_[k];
      gather_inputs(next_obs_, next_actions_, inputs_[k], term.x);
      term.target.load(nets.target_critics[k][0]);
      term.q_next = term.target.forward(term.x);
      term.target.load(nets.target_critics[k][1]);
      term.q_next = term.q_next.cwiseMin(term.target.forward(term.x));
      term.y = batch.rewards.col(static_cast<Eigen::Index>(k)).cast<Scalar>() +
               static_cast<Scalar>(td3_.gamma) * live_.cwiseProduct(term.q_next);
      gather_inputs(obs_, actions_, inputs_[k], term.x);
    });
    nn::zero_grad(nets.critic_parameters);
    for_each_index(pool_, 2 * terms_.size(), [&](std::size_t index) {
      TermWork& term = terms_[index / 2];
      const std::size_t twin = index % 2;
      nn::FusedMLP<Scalar>& critic = term.critics[twin];
      critic.load(nets.critics[index / 2][twin]);
      const MatrixS& q = critic.forward(term.x);
      term.value[twin] = static_cast<double>(q.mean());
      const MatrixS error = q - term.y;
      term.loss[twin] = static_cast<double>(error.squaredNorm() / rows);
      critic.backward((static_cast<Scalar>(2) / rows) * error, nets.critics[index / 2][twin]);
    });
    Td3Losses losses;
    for (const TermWork& term : terms_) {
      losses.qf1_loss += term.loss[0];
      losses.qf2_loss += term.loss[1];
      losses.qf1_value += term.value[0];
      losses.qf2_value += term.value[1];
      losses.term_q1.push_back(term.value[0]);
    }
    if (!std::isfinite(losses.qf1_loss + losses.qf2_loss))
      throw TrainingDiverged("TD3 critic loss is " + std::to_string(losses.qf1_loss + losses.qf2_loss));
    nets.critic_optimizer.step(nets.critic_parameters);
    if (!actor_step) return losses;

    // The actor's loss −mean Σ_k Q_k1(s, μ(s)) through the updated critics (which it does not
    // train); a term no action causes gives no gradient and is left out.
    losses.actor_step = true;
    actor_.load(nets.policy->actor_network());
    tanh_head_ = actor_.forward(obs_).array().tanh().matrix();
    policy_actions_ = ((tanh_head_.array().rowwise() * half_.array()).rowwise() + centre_.array()).matrix();
    const MatrixS d_q = MatrixS::Constant(obs_.rows(), 1, static_cast<Scalar>(-1) / rows);
    for_each_index(pool_, terms_.size(), [&](std::size_t k) {
      TermWork& term = terms_[k];
      if (inputs_[k].action.empty()) return;
      term.critics[0].load(nets.critics[k][0]);
      gather_inputs(obs_, policy_actions_, inputs_[k], term.x);
      term.value[0] = static_cast<double>(term.critics[0].forward(term.x).mean());
      term.d_input = term.critics[0].input_gradient(d_q);
    });
    d_action_.setZero(policy_actions_.rows(), policy_actions_.cols());
    double actor_loss = 0.0;
    for (std::size_t k = 0; k < terms_.size(); ++k) {  // in term order: the sum does not depend on threads
      if (inputs_[k].action.empty()) continue;
      actor_loss -= terms_[k].value[0];
      const auto first_action = static_cast<Eigen::Index>(inputs_[k].observation.size());
      for (std::size_t p = 0; p < inputs_[k].action.size(); ++p) {
        d_action_.col(inputs_[k].action[p]) += terms_[k].d_input.col(first_action + static_cast<Eigen::Index>(p));
      }
    }
    losses.actor_loss = actor_loss;
    if (!std::isfinite(actor_loss)) throw TrainingDiverged("TD3 actor loss is " + std::to_string(actor_loss));
    // Through a = centre + half ⊙ tanh(head).
    d_head_ = (d_action_.array().rowwise() * half_.array() * (Scalar(1) - tanh_head_.array().square())).matrix();
    nn::zero_grad(nets.actor_parameters);
    actor_.backward(d_head_, nets.policy->actor_network());
    nets.actor_optimizer.step(nets.actor_parameters);
    nets.soft_update(td3_.tau);
    return losses;
  }

 private:
  /// One reward term's scratch: its networks in Scalar, its inputs, targets and results.
  struct TermWork {
    nn::FusedMLP<Scalar> target;
    std::array<nn::FusedMLP<Scalar>, 2> critics;
    MatrixS x, q_next, y, d_input;
    std::array<double, 2> value{}, loss{};
  };

  MatrixS squash(const MatrixS& head) const {
    return ((head.array().tanh().rowwise() * half_.array()).rowwise() + centre_.array()).matrix();
  }

  std::vector<CriticInputs> inputs_;
  Td3Config td3_;
  ThreadPool* pool_;
  RowS centre_, half_, low_, high_;
  nn::FusedMLP<Scalar> actor_, target_actor_;
  std::vector<TermWork> terms_;
  MatrixS obs_, next_obs_, actions_, live_, next_actions_, tanh_head_, policy_actions_, d_action_, d_head_;
};

/// InputError at /algo unless the env's actions are continuous with finite bounds.
void require_off_policy_env(const ExperimentConfig& config, const EnvSpec& spec) {
  const std::string algo = to_string(config.algo);
  if (spec.action_kind != ActionKind::continuous) {
    throw InputError(config.file, "/algo",
                     "ppo for env '" + spec.name + "', whose actions are discrete (td3 and dac need continuous "
                     "actions), got \"" + algo + "\"");
  }
  for (const Feature& dimension : spec.action) {
    if (!std::isfinite(dimension.low) || !std::isfinite(dimension.high)) {
      throw InputError(config.file, "/algo",
                       "ppo for env '" + spec.name + "', whose action '" + dimension.name +
                           "' is unbounded (td3 and dac squash the actor into finite bounds), got \"" + algo + "\"");
    }
  }
}

/// The graph of DAC's masks: /dac/scm = ground_truth (the env's) or expert:FILE.
scm::Scm dac_scm(const ExperimentConfig& config, const Env& env) {
  constexpr std::string_view expert = "expert:";
  const std::string& source = config.dac.scm;
  if (source.starts_with(expert)) return scm::load_scm_file(source.substr(expert.size()));
  if (source != "ground_truth")
    throw InputError(config.file, "/dac/scm", "ground_truth or expert:FILE (got \"" + source + "\")");
  const std::optional<json> spec = env.ground_truth_scm();
  if (!spec) {
    throw InputError(config.file, "/dac/masks",
                     "none for env '" + env.spec().name + "', which has no ground-truth SCM to derive the masks from "
                     "(or an SCM spec in /dac/scm = expert:FILE), got \"scm\"");
  }
  return scm::load_scm(*spec, "<ground truth of " + env.spec().name + ">");
}

/// A copy of `mlp` whose parameters are named "<prefix><name>".
nn::MLP renamed(const nn::MLP& mlp, const std::string& prefix) {
  nn::MLP copy = mlp;
  for (nn::Parameter* parameter : copy.parameters()) parameter->name = prefix + parameter->name;
  return copy;
}

}  // namespace

Td3Trainer::Td3Trainer(const ExperimentConfig& config, ThreadPool* pool)
    : config_(config),
      envs_(make_experiment_envs(config), config.train.seed, pool),
      action_rng_(Rng::stream(config.train.seed, 1)),
      sample_rng_(Rng::stream(config.train.seed, 2)) {
  const EnvSpec& spec = envs_.spec();
  require_off_policy_env(config, spec);
  if (config.algo == Algo::td3) {
    inputs_ = {unmasked_critic_inputs("reward", spec)};  // one critic of the summed reward
  } else if (config.dac.scm_masks) {
    inputs_ = scm_critic_inputs(spec, dac_scm(config, envs_.env(0)), config.file, "/dac/scm");
  } else {
    inputs_ = full_critic_inputs(spec);
  }

  Rng init_rng = Rng::stream(config.train.seed, 3);
  nets_.policy = std::make_unique<ActorCritic>(config.policy, spec, init_rng);
  nets_.actor_parameters = nets_.policy->parameters();
  for (const CriticInputs& input : inputs_) {
    std::array<nn::MLP, 2> twins;
    for (std::size_t i = 0; i < 2; ++i) {
      twins[i] = nn::MLP("critic/" + input.term + "/q" + std::to_string(i + 1),
                         {input.width(), config.policy.hidden, 1, config.policy.activation, 1.4142135623730951, 1.0},
                         init_rng);
    }
    nets_.critics.push_back(std::move(twins));
  }
  nets_.target_actor = renamed(nets_.policy->actor_network(), "target/");
  for (const auto& twins : nets_.critics) nets_.target_critics.push_back({renamed(twins[0], "target/"), renamed(twins[1], "target/")});
  for (auto& twins : nets_.critics) {
    for (nn::MLP& critic : twins) {
      for (nn::Parameter* parameter : critic.parameters()) nets_.critic_parameters.push_back(parameter);
    }
  }
  nets_.target_parameters = nets_.target_actor.parameters();
  for (auto& twins : nets_.target_critics) {
    for (nn::MLP& critic : twins) {
      for (nn::Parameter* parameter : critic.parameters()) nets_.target_parameters.push_back(parameter);
    }
  }
  const nn::AdamDef adam{config.td3.learning_rate, 0.9, 0.999, 1e-8};
  nets_.actor_optimizer = nn::Adam(adam, nets_.actor_parameters);
  nets_.critic_optimizer = nn::Adam(adam, nets_.critic_parameters);
  if (config.policy.precision == Precision::float32) {
    learner_ = std::make_unique<FusedTd3Learner<float>>(inputs_, config.td3, spec, *nets_.policy, pool);
  } else {
    learner_ = std::make_unique<FusedTd3Learner<double>>(inputs_, config.td3, spec, *nets_.policy, pool);
  }

  // /td3/scale_obs: a fixed affine map of each bounded feature onto [-1, 1], kept in an
  // ObservationNormalizer (mean = centre, var = half range²) so a run loads it like PPO's.
  const Eigen::Index obs_size = spec.observation_size();
  obs_scaler_ = ObservationNormalizer(obs_size, config.td3.scale_obs);
  for (Eigen::Index i = 0; i < obs_size; ++i) {
    const Feature& feature = spec.observation[static_cast<std::size_t>(i)];
    if (!std::isfinite(feature.low) || !std::isfinite(feature.high) || !(feature.low < feature.high)) continue;
    obs_scaler_.stats.mean(i) = 0.5 * (feature.high + feature.low);
    obs_scaler_.stats.var(i) = 0.25 * (feature.high - feature.low) * (feature.high - feature.low);
  }
  // A ring larger than the run never wraps: hold only what the run can fill (the same results).
  const std::int64_t run_steps = config.train.total_steps + config.train.num_envs;
  if (config.dac.counterfactual_rows > 0) {
    counterfactual_ = std::make_unique<CounterfactualTransitions>(spec, envs_.env(0), dac_scm(config, envs_.env(0)),
                                                                  config.train.seed, config.file);
  }
  replay_.allocate(std::min(config.td3.buffer_size, run_steps), obs_size, spec.action_size(),
                   static_cast<Eigen::Index>(inputs_.size()), counterfactual_ ? counterfactual_->context_size() : 0);
  obs_ = obs_scaler_.normalize(envs_.reset());
}

void Td3Trainer::collect(std::vector<EpisodeRecord>& finished) {
  const EnvSpec& spec = envs_.spec();
  const auto n = static_cast<Eigen::Index>(envs_.size());
  actions_.resize(n, spec.action_size());
  if (global_step_ < config_.td3.learning_starts) {
    for (Eigen::Index i = 0; i < n; ++i) {
      for (Eigen::Index j = 0; j < actions_.cols(); ++j) {
        const Feature& dimension = spec.action[static_cast<std::size_t>(j)];
        actions_(i, j) = action_rng_.uniform(dimension.low, dimension.high);
      }
    }
  } else {
    std::vector<Matrix> no_hidden;
    nets_.policy->act(obs_, no_hidden, Matrix::Zero(n, 1), &action_rng_, acting_);
    actions_ = acting_.actions;
    clip_actions_in_place(spec, actions_);
  }
  envs_.step(actions_, step_, finished);
  next_obs_ = obs_scaler_.normalize(step_.obs);
  const Matrix final_obs = obs_scaler_.normalize(step_.final_obs);
  const bool summed = config_.algo == Algo::td3;  // TD3's one critic learns the reward itself
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto env = static_cast<std::size_t>(i);
    const bool ended = step_.terminated[env] || step_.truncated[env];
    const Eigen::RowVectorXd rewards =
        summed ? Eigen::RowVectorXd::Constant(1, step_.rewards(i)) : Eigen::RowVectorXd(step_.reward_terms.row(i));
    const Matrix& next = ended ? final_obs : next_obs_;
    if (counterfactual_) {
      replay_.add(obs_.row(i), next.row(i), actions_.row(i), rewards, step_.terminated[env],
                  counterfactual_->context(step_.scm_values.row(i)));
    } else {
      replay_.add(obs_.row(i), next.row(i), actions_.row(i), rewards, step_.terminated[env]);
    }
  }
  obs_ = next_obs_;
  global_step_ += n;
}

void Td3Trainer::sample(ReplayBatch& batch) {
  const Td3Config& td3 = config_.td3;
  const Eigen::Index rows = td3.batch_size;
  batch.obs.resize(rows, replay_.obs.cols());
  batch.next_obs.resize(rows, replay_.obs.cols());
  batch.actions.resize(rows, replay_.actions.cols());
  batch.rewards.resize(rows, replay_.rewards.cols());
  batch.terminated.resize(rows, 1);
  batch.context.resize(rows, replay_.context.cols());
  for (Eigen::Index b = 0; b < rows; ++b) {
    const auto k = static_cast<Eigen::Index>(sample_rng_.below(static_cast<std::uint64_t>(replay_.size)));
    batch.context.row(b) = replay_.context.row(k);
    batch.obs.row(b) = replay_.obs.row(k);
    batch.next_obs.row(b) = replay_.next_obs.row(k);
    batch.actions.row(b) = replay_.actions.row(k);
    batch.rewards.row(b) = replay_.rewards.row(k);
    batch.terminated(b, 0) = replay_.terminated(k, 0);
  }
  batch.smoothing_noise.resize(rows, replay_.actions.cols());
  for (Eigen::Index b = 0; b < rows; ++b) {
    for (Eigen::Index j = 0; j < batch.smoothing_noise.cols(); ++j) {
      batch.smoothing_noise(b, j) = std::clamp(sample_rng_.normal() * td3.policy_noise, -td3.noise_clip, td3.noise_clip);
    }
  }
}

MetricsRow Td3Trainer::iterate() {
  const auto started = std::chrono::steady_clock::now();
  ++iteration_;
  const auto n = static_cast<std::int64_t>(envs_.size());
  const std::int64_t steps = std::min(config_.td3.steps_per_iteration, config_.train.total_steps - global_step_);
  std::vector<EpisodeRecord> finished;
  Td3Losses sum;
  sum.term_q1.assign(inputs_.size(), 0.0);
  std::int64_t critic_steps = 0, actor_steps = 0;
  for (std::int64_t done = 0; done < steps; done += n) {
    collect(finished);
    if (global_step_ <= config_.td3.learning_starts) continue;
    sample(batch_);
    if (counterfactual_) {
      if (!counterfactual_->fitted()) counterfactual_->fit(replay_, sample_rng_);
      counterfactual_->augment(batch_, config_.dac.counterfactual_rows, sample_rng_);
    }
    ++updates_;
    Td3Losses losses;
    try {
      losses = learner_->step(nets_, batch_, updates_ % config_.td3.policy_frequency == 0);
    } catch (const TrainingDiverged& error) {
      throw TrainingDiverged(std::string(error.what()) + " at iteration " + std::to_string(iteration_) +
                             ", gradient step " + std::to_string(updates_));
    }
    ++critic_steps;
    sum.qf1_value += losses.qf1_value;
    sum.qf2_value += losses.qf2_value;
    sum.qf1_loss += losses.qf1_loss;
    sum.qf2_loss += losses.qf2_loss;
    for (std::size_t k = 0; k < inputs_.size(); ++k) sum.term_q1[k] += losses.term_q1[k];
    if (losses.actor_step) {
      ++actor_steps;
      sum.actor_loss += losses.actor_loss;
    }
  }
  seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  const auto mean = [](double total, std::int64_t count) {
    return count > 0 ? total / static_cast<double>(count) : std::nan("");
  };
  MetricsRow row = episode_metrics(finished);
  row.insert(row.end(), {{"losses/qf1_values", mean(sum.qf1_value, critic_steps)},
                         {"losses/qf2_values", mean(sum.qf2_value, critic_steps)},
                         {"losses/qf1_loss", mean(sum.qf1_loss, critic_steps)},
                         {"losses/qf2_loss", mean(sum.qf2_loss, critic_steps)},
                         {"losses/qf_loss", mean(0.5 * (sum.qf1_loss + sum.qf2_loss), critic_steps)},
                         {"losses/actor_loss", mean(sum.actor_loss, actor_steps)}});
  if (config_.algo == Algo::dac) {
    for (std::size_t k = 0; k < inputs_.size(); ++k) row.emplace_back("dac/q1/" + inputs_[k].term, mean(sum.term_q1[k], critic_steps));
  }
  if (counterfactual_) {  // how well the SCM's nodes, mapped by β, predict each term (NaN: not caused, or not yet fit)
    for (std::size_t k = 0; k < inputs_.size(); ++k)
      row.emplace_back("dac/counterfactual_r2/" + inputs_[k].term, counterfactual_->fit_r2()(static_cast<Eigen::Index>(k)));
  }
  row.emplace_back("charts/gradient_steps", static_cast<double>(critic_steps));
  row.emplace_back("charts/sps", static_cast<double>(global_step_ - steps_at_start_) / seconds_);
  return row;
}

}  // namespace cpo::rl
