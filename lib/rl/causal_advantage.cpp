#include "rl/causal_advantage.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <set>
#include <stdexcept>
#include <string_view>

#include "core/error.hpp"
#include "core/stats.hpp"
#include "nn/distributions.hpp"
#include "scm/fit.hpp"
#include "scm/graph.hpp"
#include "scm/learn.hpp"
#include "scm/simulate.hpp"

namespace cpo::rl {

namespace {

/// What CleanRL adds to the sd when it normalizes advantages.
constexpr double kNormalizeEpsilon = 1e-8;

}  // namespace

scm::Scm resolve_scm_source(const std::string& source, const Env& env, const std::string& file,
                            const std::string& pointer, bool& learned) {
  const std::string where = pointer + "/scm";
  const auto env_scm = [&] {
    const std::optional<json> spec = env.ground_truth_scm();
    if (!spec) throw InputError(file, where, "an SCM file (expert:FILE or learned:FILE): env '" + env.spec().name +
                                                 "' has no ground-truth SCM");
    return scm::load_scm(*spec, "<ground truth of " + env.spec().name + ">");
  };
  constexpr std::string_view expert = "expert:", learned_from = "learned:";
  learned = source == "learned" || source == "discovered" || source.starts_with(learned_from);
  if (source == "ground_truth" || source == "learned" || source == "discovered") return env_scm();
  if (source.starts_with(expert)) return scm::load_scm_file(source.substr(expert.size()));
  if (source.starts_with(learned_from)) return scm::load_scm_file(source.substr(learned_from.size()));
  throw InputError(file, where,
                   "ground_truth, expert:FILE, learned, learned:FILE or discovered (got \"" + source + "\")");
}

namespace {

double mean_of(const Eigen::VectorXd& v) { return v.size() > 0 ? v.mean() : 0.0; }

double sd_of(const Eigen::VectorXd& v) { return standard_deviation(v, Divisor::population); }

}  // namespace

void declare_cpo_section(ConfigSchema& schema) {
  schema.section("/cpo", "CPO: the causal advantage A = A_GAE + λ·Φ (docs/cfs.md)");
  schema.number("/cpo/lambda", 0.0, "weight λ of the normalized causal term Φ (1; 0 = PPO exactly)").at_least(0.0);
  schema.choice("/cpo/phi_scale", {"batch", "reward"}, "batch",
                "how Φ meets the GAE advantages: standardized over the rollout batch (every batch's Φ gets sd 1, "
                "however little the action moves R), or kept in the reward node's units times the trainer's reward "
                "scale (scaled / raw rewards of the batch), so that λ weighs a reward difference against the rewards");
  schema.integer("/cpo/k_samples", 8, "noise draws K per interventional expectation (1)").at_least(1);
  schema.choice("/cpo/observational", {"policy", "kernel"}, "policy",
                "estimator of E_obs[R | A = a_t]: the SCM's expectation under A ~ π(·|s_t) (Φ is an SCM-model "
                "advantage of a_t over the policy's own action), or kernel regression over the batch (kept for "
                "study: its Φ is mostly state-dependent, docs/cfs.md)");
  schema.integer("/cpo/policy_samples", 4,
                 "actions drawn per state by the policy estimator, in antithetic pairs μ ± σε (continuous; a "
                 "categorical policy is summed exactly) (1)").at_least(1);
  schema.string("/cpo/scm", "ground_truth",
                "SCM source: ground_truth, expert:FILE, learned (the env's graph, mechanisms fit on rollouts), "
                "learned:FILE, or discovered (the graph too is learned, by /cpo/discovery/method on the first rollout)");
  schema.choice("/cpo/discovery/method", {"notears", "notears-mlp"}, "notears",
                "discovered SCM: how the graph is learned from the first rollout: NOTEARS for linear SEMs, or "
                "NOTEARS-MLP (one MLP per variable, hidden [10]); either way the mechanisms are then fit like "
                "learned (docs/scm-format.md)");
  schema.string("/cpo/discovery/table", "",
                "discovered SCM: also write the rollout table the graph is learned from to this CSV file (the "
                "variables' raw values; \"\" = none), e.g. to rerun cpo-scm learn on it");
  schema.integer("/cpo/refit_every", 10, "learned SCM: updates between refits of its mechanisms (1)").at_least(1);
  schema.boolean("/cpo/screen/enabled", false,
                 "decision-time causal screen (docs/cfs.md): replace an action whose predicted cost E[cost | do(a), ĉ] "
                 "exceeds the threshold, ĉ from the observation alone; used when acting (cpo-eval, deployment), "
                 "training is unchanged");
  schema.number("/cpo/screen/threshold", 0.3, "predicted cost above which the screen replaces an action (cost units)")
      .at_least(0.0);
  schema.string("/cpo/screen/action", "", "action dimension the screen's candidates vary (\"\" = the last one)");
  schema.number_array("/cpo/screen/values", {0.0, -0.25, -0.5, -0.75, -1.0},
                      "candidate values of that dimension, besides the policy's own action (action units)");
  schema.integer("/cpo/screen/noise_samples", 8, "noise draws K per predicted expectation (1)").at_least(1);
}

std::shared_ptr<CausalAdvantage> CausalAdvantage::from_experiment(const ExperimentConfig& config) {
  return std::make_shared<CausalAdvantage>(parse_cpo_section(config.resolved, config.file), *make_experiment_env(config),
                                           config.file);
}

CausalAdvantageConfig parse_cpo_section(const json& resolved, const std::string& file) {
  const json& section = resolved.at("cpo");
  CausalAdvantageConfig config;
  config.lambda = section.at("lambda").get<double>();
  config.phi_scale = section.at("phi_scale").get<std::string>() == "reward" ? PhiScale::reward : PhiScale::batch;
  config.k_samples = section.at("k_samples").get<int>();
  config.observational = parse_observational(section.at("observational").get<std::string>(), file, "/cpo/observational");
  config.policy_samples = section.at("policy_samples").get<int>();
  config.scm = section.at("scm").get<std::string>();
  config.refit_every = section.at("refit_every").get<int>();
  const std::string method = section.at("discovery").at("method").get<std::string>();
  const std::optional<scm::LearnMethod> discovery = scm::learn_method_from_name(method);
  if (!discovery) throw InputError(file, "/cpo/discovery/method", "notears or notears-mlp (got \"" + method + "\")");
  config.discovery_method = *discovery;
  config.discovery_table = section.at("discovery").at("table").get<std::string>();
  config.seed = resolved.at("train").at("seed").get<std::uint64_t>();
  return config;
}

ObservationalEstimator parse_observational(const std::string& name, const std::string& file,
                                           const std::string& pointer) {
  if (name == "kernel") return ObservationalEstimator::kernel;
  if (name == "policy") return ObservationalEstimator::policy;
  throw InputError(file, pointer, "one of: kernel, policy (got \"" + name + "\")");
}

Eigen::VectorXd silverman_bandwidth(const Eigen::MatrixXd& points) {
  const auto n = static_cast<double>(points.rows());
  const auto d = static_cast<double>(points.cols());
  const double factor = std::pow(4.0 / ((d + 2.0) * std::max(n, 1.0)), 1.0 / (d + 4.0));
  Eigen::VectorXd bandwidth(points.cols());
  for (Eigen::Index j = 0; j < points.cols(); ++j) {
    const double sd = sd_of(points.col(j));
    bandwidth(j) = sd > 0.0 ? sd * factor : 1.0;
  }
  return bandwidth;
}

Eigen::VectorXd kernel_regression(const Eigen::MatrixXd& points, const Eigen::VectorXd& outcomes,
                                  const Eigen::VectorXd& bandwidth, bool discrete) {
  const Eigen::Index n = points.rows();
  Eigen::VectorXd estimate(n);
  if (discrete) {
    for (Eigen::Index t = 0; t < n; ++t) {
      double sum = 0.0, count = 0.0;
      for (Eigen::Index s = 0; s < n; ++s) {
        if (points.row(s) == points.row(t)) {
          sum += outcomes(s);
          count += 1.0;
        }
      }
      estimate(t) = sum / count;
    }
    return estimate;
  }
  const Eigen::MatrixXd scaled = points * bandwidth.cwiseInverse().asDiagonal();
  const Eigen::VectorXd squared_norms = scaled.rowwise().squaredNorm();
  // Blocks of rows at a time: ‖x_t − x_s‖² = ‖x_t‖² + ‖x_s‖² − 2 x_t·x_s (in bandwidth units)
  // by one matrix product, then one vectorized exp, without an n x n matrix in memory.
  constexpr Eigen::Index kBlock = 256;
  for (Eigen::Index first = 0; first < n; first += kBlock) {
    const Eigen::Index rows = std::min(kBlock, n - first);
    Eigen::MatrixXd weights = -2.0 * scaled.middleRows(first, rows) * scaled.transpose();
    weights.colwise() += squared_norms.segment(first, rows);
    weights.rowwise() += squared_norms.transpose();
    weights = (-0.5 * weights.array().max(0.0)).exp().matrix();
    estimate.segment(first, rows) = (weights * outcomes).cwiseQuotient(weights.rowwise().sum());
  }
  return estimate;
}

void check_cpo_scm(const scm::Scm& model, const EnvSpec& spec, bool learned, const std::string& file,
                   const std::string& pointer) {
  const std::string scm_file = "<scm of " + pointer + "/scm>";
  const std::vector<std::string> actions = scm::require_role(model, scm::VariableRole::action, scm_file);
  const std::string reward = scm::require_role(model, scm::VariableRole::reward, scm_file).front();
  for (const Feature& feature : spec.action) {
    const std::string& name = feature.scm_variable.empty() ? feature.name : feature.scm_variable;
    const int index = scm::variable_index(model, name);
    if (index < 0 || model.variables[static_cast<std::size_t>(index)].role != scm::VariableRole::action)
      throw InputError(file, pointer + "/scm", "an SCM with an action variable '" + name + "' (the env's action)");
  }
  const std::set<std::string> downstream = scm::descendants(model, std::set<std::string>(actions.begin(), actions.end()));
  if (!downstream.contains(reward) || std::find(actions.begin(), actions.end(), reward) != actions.end())
    throw InputError(file, pointer + "/scm", "an SCM whose reward '" + reward + "' is caused by the action");
  if (learned) return;
  for (const std::string& name : downstream) {
    if (std::find(actions.begin(), actions.end(), name) != actions.end()) continue;
    const auto found = model.mechanisms.find(name);
    if (found == model.mechanisms.end() || !scm::is_evaluable(found->second))
      throw InputError(file, pointer + "/scm", "a mechanism for '" + name + "' (it lies between the action and the reward)");
  }
}

CausalAdvantage::CausalAdvantage(const CausalAdvantageConfig& config, const Env& env, const std::string& file,
                                 const std::string& pointer)
    : config_(config), spec_(env.spec()), rng_(Rng::stream(config.seed, 0xca05a1)) {
  if (config_.lambda < 0.0) throw InputError(file, pointer + "/lambda", "a number >= 0");
  if (config_.k_samples < 1) throw InputError(file, pointer + "/k_samples", "an integer >= 1");
  if (config_.policy_samples < 1) throw InputError(file, pointer + "/policy_samples", "an integer >= 1");
  if (config_.refit_every < 1) throw InputError(file, pointer + "/refit_every", "an integer >= 1");
  scm_ = resolve_scm_source(config_.scm, env, file, pointer, learned_);
  discovered_ = config_.scm == "discovered";
  if (learned_) {
    scm_.mechanisms.clear();  // nothing is known about the mechanisms until the first fit
    graph_ = scm_;
  }
  if (discovered_) truth_edges_ = scm_.edges;  // only to report the discovered graph's SHD
  check_cpo_scm(scm_, spec_, learned_, file, pointer);
  reward_ = scm::variables_with_role(scm_, scm::VariableRole::reward).front();
  for (const Feature& feature : spec_.action)
    action_columns_.push_back(scm::variable_index(scm_, feature.scm_variable.empty() ? feature.name : feature.scm_variable));
  map_value_columns(env, file, pointer);
  derive_context(file, pointer);
}

void CausalAdvantage::derive_context(const std::string& file, const std::string& pointer) {
  const std::vector<std::string> actions = scm::variables_with_role(scm_, scm::VariableRole::action);
  const std::set<std::string> downstream = scm::descendants(scm_, std::set<std::string>(actions.begin(), actions.end()));
  downstream_.clear();
  context_columns_.clear();
  context_names_.clear();
  for (const std::string& name : downstream)
    if (std::find(actions.begin(), actions.end(), name) == actions.end()) downstream_.push_back(name);
  for (std::size_t v = 0; v < scm_.variables.size(); ++v) {
    if (downstream.contains(scm_.variables[v].name)) continue;
    if (value_columns_[v] < 0)
      throw InputError(file, pointer + "/scm", "an SCM whose context variables the env reports ('" +
                                                   scm_.variables[v].name + "' is not one of the env's SCM variables)");
    context_columns_.push_back(value_columns_[v]);
    context_names_.push_back(scm_.variables[v].name);
  }
}

std::vector<std::string> discovery_background(const scm::Scm& roles) {
  // What is known without the graph: the template's roots are exogenous (nothing causes the
  // episode's context, e.g. district, or the state the simulator sets); the action's parents are
  // what the policy can observe (no latent, action, reward or cost variable); the reward causes
  // nothing within a step.
  std::vector<std::string> forbid;
  std::set<std::string> has_parent;
  for (const auto& [from, to] : roles.edges) has_parent.insert(to);
  for (const scm::Variable& variable : roles.variables) {
    if (!has_parent.contains(variable.name)) forbid.push_back("*->" + variable.name);
    if (variable.role == scm::VariableRole::reward) forbid.push_back(variable.name + "->*");
    if (variable.role != scm::VariableRole::action) continue;
    for (const scm::Variable& cause : roles.variables)
      if (cause.role != scm::VariableRole::observed && cause.name != variable.name)
        forbid.push_back(cause.name + "->" + variable.name);
  }
  return forbid;
}

void CausalAdvantage::map_value_columns(const Env& env, const std::string& file, const std::string& pointer) {
  // The env's scm_values() follow its ground-truth SCM's variables; an expert SCM may leave some
  // out (an omitted confounder) or order them otherwise, so its variables are found by name.
  value_columns_.clear();
  const std::optional<json> truth = env.ground_truth_scm();
  if (!truth) {
    env_variables_ = static_cast<Eigen::Index>(scm_.variables.size());
    for (std::size_t v = 0; v < scm_.variables.size(); ++v) value_columns_.push_back(static_cast<int>(v));
    return;
  }
  const json& variables = truth->at("variables");
  env_variables_ = static_cast<Eigen::Index>(variables.size());
  for (const scm::Variable& variable : scm_.variables) {
    int column = -1;
    for (std::size_t c = 0; c < variables.size(); ++c)
      if (variables[c].at("name").get<std::string>() == variable.name) column = static_cast<int>(c);
    if (column < 0 && learned_)
      throw InputError(file, pointer + "/scm", "a graph whose variables the env reports, to fit them from rollouts ('" +
                                                   variable.name + "' is not one of the env's SCM variables)");
    value_columns_.push_back(column);
  }
}

Eigen::MatrixXd CausalAdvantage::scm_actions(const Eigen::MatrixXd& actions) const {
  return clip_actions(spec_, actions);  // what the env executes
}

Eigen::VectorXd CausalAdvantage::interventional(const Eigen::MatrixXd& scm_values, const Eigen::MatrixXd& actions) {
  scm::Table context;
  context.columns = context_names_;
  context.values.resize(scm_values.rows(), static_cast<Eigen::Index>(context_columns_.size()));
  for (std::size_t k = 0; k < context_columns_.size(); ++k)
    context.values.col(static_cast<Eigen::Index>(k)) = scm_values.col(context_columns_[k]);
  std::vector<scm::Intervention> interventions;
  for (std::size_t j = 0; j < action_columns_.size(); ++j) {
    interventions.push_back({scm_.variables[static_cast<std::size_t>(action_columns_[j])].name,
                             scm::InterventionKind::hard, actions.col(static_cast<Eigen::Index>(j))});
  }
  return scm::expected_outcome(scm_, context, interventions, reward_, noise_samples(), rng_);
}

int CausalAdvantage::noise_samples() const {
  // Between the action and R only the descendants of the action are simulated; when none of
  // them has noise, every draw gives the same value and one is exact.
  return scm::noise_free(scm_, downstream_) ? 1 : config_.k_samples;
}

void CausalAdvantage::refit(const Eigen::MatrixXd& scm_values) {
  scm::Table data;
  for (const scm::Variable& variable : graph_.variables) data.columns.push_back(variable.name);
  data.values.resize(scm_values.rows(), static_cast<Eigen::Index>(value_columns_.size()));
  for (std::size_t v = 0; v < value_columns_.size(); ++v)
    data.values.col(static_cast<Eigen::Index>(v)) = scm_values.col(value_columns_[v]);
  scm::FitOptions options;
  options.seed = config_.seed + static_cast<std::uint64_t>(updates_);
  if (discovered_ && !fitted_) {
    // The first rollout: learn the graph (then fit it as `learned` does from here on).
    scm::LearnOptions learn;
    learn.forbid = discovery_background(graph_);
    learn.fit = options;
    learn.strict = false;  // a context constant in this condition (e.g. no sensor faults) gets no edges
    learn.notears.standardize = true;  // metres, m/s and probabilities side by side
    learn.method = config_.discovery_method;
    learn.mlp.notears.standardize = true;
    learn.mlp.seed = config_.seed;
    learn.mlp_mechanisms = false;  // the graph only: its mechanisms are fit like `learned` (every refit the same kind)
    if (!config_.discovery_table.empty()) scm::write_csv(data, config_.discovery_table);
    scm::LearnResult learned = scm::learn_scm(data, graph_, learn, "<rollout scm_values>");
    scm_ = std::move(learned.scm);
    graph_ = scm_;
    graph_.mechanisms.clear();
    fitted_ = true;
    derive_context("<rollout scm_values>", "/cpo");
    return;
  }
  scm_ = scm::fit(graph_, data, options, "<rollout scm_values>").scm;
  fitted_ = true;
}

double CausalAdvantage::discovered_shd() const {
  return discovered_ && fitted_ ? scm::structural_hamming_distance(truth_edges_, scm_.edges) : -1.0;
}

bool CausalAdvantage::action_reaches_reward() const {
  for (const std::string& name : downstream_)
    if (name == reward_) return true;
  return false;
}

Eigen::VectorXd CausalAdvantage::policy_expectation(const RolloutBuffer& rollout) {
  if (policy_ == nullptr) throw std::logic_error("CausalAdvantage: the policy estimator needs bind_policy() (PpoTrainer calls it)");
  const Eigen::Index n = rollout.obs.rows();
  Eigen::MatrixXd starts(n, 1);
  for (Eigen::Index t = 0; t < rollout.num_steps; ++t)
    for (Eigen::Index i = 0; i < rollout.num_envs; ++i) starts(rollout.row(t, i), 0) = rollout.episode_starts(t, i);
  // π(·|s_t) exactly as it acted: the stored observations are the normalized ones it saw, and a
  // recurrent policy takes one step from the stored h_{t-1}, reset where an episode started.
  // One pass of the actor gives the distribution; the candidates are drawn from it.
  std::vector<Eigen::MatrixXd> hidden = rollout.hidden;
  const Eigen::MatrixXd head = policy_->action_head(rollout.obs, hidden, starts);
  // Block b of `candidates` holds one candidate action for every state, weighted by weights.col(b).
  Eigen::MatrixXd candidates, weights;
  if (spec_.action_kind == ActionKind::discrete) {
    // The expectation over a categorical policy is a finite sum: exact, no sampling.
    weights = nn::softmax(head);
    candidates.resize(n * head.cols(), 1);
    for (Eigen::Index c = 0; c < head.cols(); ++c)
      candidates.middleRows(c * n, n).setConstant(static_cast<double>(c));
  } else {
    // Antithetic pairs μ ± σε: the same unbiased average with less variance for outcomes that
    // are monotone in the action around the mean (an odd count leaves the last draw unpaired).
    const Eigen::RowVectorXd sigma = policy_->log_std().row(0).array().exp();
    const int samples = config_.policy_samples;
    weights = Eigen::MatrixXd::Constant(n, samples, 1.0 / samples);
    candidates.resize(n * samples, head.cols());
    Eigen::MatrixXd draw(n, head.cols());
    for (int m = 0; m < samples; ++m) {
      if (m % 2 == 0) {
        for (Eigen::Index r = 0; r < n; ++r)
          for (Eigen::Index j = 0; j < head.cols(); ++j) draw(r, j) = rng_.normal();
      }
      const double sign = m % 2 == 0 ? 1.0 : -1.0;
      candidates.middleRows(m * n, n) = head + sign * (draw.array().rowwise() * sigma.array()).matrix();
    }
  }
  // Every candidate of every state in one batched SCM simulation, at the state's own context.
  const Eigen::Index blocks = weights.cols();
  const Eigen::VectorXd outcomes = interventional(rollout.scm_values.replicate(blocks, 1), scm_actions(candidates));
  Eigen::VectorXd expectation = Eigen::VectorXd::Zero(n);
  for (Eigen::Index b = 0; b < blocks; ++b) expectation += weights.col(b).cwiseProduct(outcomes.segment(b * n, n));
  return expectation;
}

CausalTerms CausalAdvantage::causal_terms(const RolloutBuffer& rollout) {
  if (rollout.scm_values.cols() != env_variables_)
    throw InputError("<rollout>", "scm_values", "one column per SCM variable of the env (" +
                                                    std::to_string(env_variables_) + "), got " +
                                                    std::to_string(rollout.scm_values.cols()));
  if (learned_ && (!fitted_ || updates_ % config_.refit_every == 0)) refit(rollout.scm_values);
  ++updates_;
  const Eigen::MatrixXd actions = scm_actions(rollout.actions);
  CausalTerms terms;
  terms.interventional = interventional(rollout.scm_values, actions);
  if (config_.observational == ObservationalEstimator::kernel) {
    terms.observational = kernel_regression(actions, terms.interventional, silverman_bandwidth(actions),
                                            spec_.action_kind == ActionKind::discrete);
  } else {
    terms.observational = policy_expectation(rollout);
  }
  terms.phi = terms.interventional - terms.observational;
  return terms;
}

void CausalAdvantage::correct_advantages(RolloutBuffer& rollout, VectorEnv&, MetricsRow& metrics) {
  if (config_.lambda == 0.0) return;  // PPO exactly: no draws, no logs, no changes
  const auto start = std::chrono::steady_clock::now();
  const CausalTerms terms = causal_terms(rollout);
  const double mean = mean_of(terms.phi), sd = sd_of(terms.phi);
  // batch: (Φ − mean) / sd; reward: Φ times the reward scale of the batch (1 when unscaled).
  const bool reward_units = config_.phi_scale == PhiScale::reward;
  double reward_scale = 1.0;
  if (reward_units && rollout.raw_rewards.norm() > 0.0) reward_scale = rollout.rewards.norm() / rollout.raw_rewards.norm();
  for (Eigen::Index t = 0; t < rollout.num_steps; ++t) {
    for (Eigen::Index i = 0; i < rollout.num_envs; ++i) {
      const double phi = terms.phi(rollout.row(t, i));
      const double scaled = reward_units ? reward_scale * phi : (phi - mean) / (sd + kNormalizeEpsilon);
      rollout.advantages(t, i) += config_.lambda * scaled;
    }
  }
  metrics.emplace_back("causal/phi_mean", mean);
  metrics.emplace_back("causal/phi_sd", sd);
  if (reward_units) metrics.emplace_back("causal/reward_scale", reward_scale);
  metrics.emplace_back("causal/interventional_mean", mean_of(terms.interventional));
  metrics.emplace_back("causal/observational_mean", mean_of(terms.observational));
  if (discovered_) {
    metrics.emplace_back("causal/discovered_shd", discovered_shd());
    metrics.emplace_back("causal/discovered_edges", static_cast<double>(scm_.edges.size()));
    metrics.emplace_back("causal/action_reaches_reward", action_reaches_reward() ? 1.0 : 0.0);
  }
  metrics.emplace_back("causal/seconds",
                       std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
}

void CausalAdvantage::save_state(nn::TensorArchive& archive) const {
  if (config_.lambda == 0.0) return;  // a λ = 0 checkpoint is a PPO checkpoint
  json saved = {{"rng", rng_to_json(rng_)}, {"updates", updates_}};
  if (learned_ && fitted_) saved["learned_scm"] = scm::scm_to_json(scm_);
  archive.meta["cpo"] = saved;
}

void CausalAdvantage::load_state(const nn::TensorArchive& archive, const std::string& source) {
  if (config_.lambda == 0.0) return;
  if (!archive.meta.contains("cpo")) throw InputError(source, "cpo", "the causal advantage's state (a CPO checkpoint)");
  const json& saved = archive.meta["cpo"];
  rng_ = rng_from_json(archive.meta, "/cpo/rng", source);
  updates_ = json_at<std::int64_t>(archive.meta, "/cpo/updates", source);
  if (learned_ && saved.contains("learned_scm")) {
    scm_ = scm::load_scm(saved["learned_scm"], source);
    fitted_ = true;
    if (discovered_) {  // the discovered graph is the checkpoint's, not the template's
      graph_ = scm_;
      graph_.mechanisms.clear();
      derive_context(source, "/cpo");
    }
  }
}

}  // namespace cpo::rl
