#include "explain/post_hoc.hpp"

#include <algorithm>
#include <stdexcept>

#include "core/error.hpp"

namespace cpo::explain {

ExplainerKind parse_explainer_kind(const std::string& name, const std::string& file, const std::string& location) {
  if (name == "causal") return ExplainerKind::causal;
  if (name == "shap") return ExplainerKind::shap;
  if (name == "lime") return ExplainerKind::lime;
  throw InputError(file, location, "an explainer: causal, shap or lime (got \"" + name + "\")");
}

std::string to_string(ExplainerKind kind) {
  switch (kind) {
    case ExplainerKind::causal: return "causal";
    case ExplainerKind::shap: return "shap";
    case ExplainerKind::lime: return "lime";
  }
  return "causal";
}

ObservationFunction observation_function(const ExplainPolicy& policy) {
  if (!policy.reads_observation) {
    throw std::invalid_argument("a post-hoc explainer needs a policy that acts on observations");
  }
  return [&policy](const Eigen::MatrixXd& obs) {
    // The policies that read observations ignore the SCM values they are given.
    return policy.evaluate(obs, Eigen::MatrixXd(obs.rows(), 0));
  };
}

PostHocExplainer::PostHocExplainer(ExplainerKind kind, const rl::EnvSpec& spec,
                                   std::vector<std::string> observed_variables, const Eigen::MatrixXd& background,
                                   PostHocOptions options)
    : kind_(kind), observed_(std::move(observed_variables)) {
  if (kind == ExplainerKind::causal) throw InputError("<explainer>", "", "shap or lime (the causal explainer is CausalExplainer)");
  if (background.rows() < std::max(2, options.background_k)) {
    throw InputError("<background>", "", "at least " + std::to_string(std::max(2, options.background_k)) +
                                             " background states (k = " + std::to_string(options.background_k) +
                                             "), got " + std::to_string(background.rows()));
  }
  Players players = observation_players(spec, options.per_feature);
  for (const std::string& name : players.names) {
    const auto found = std::find(observed_.begin(), observed_.end(), name);
    player_row_.push_back(found == observed_.end() ? -1 : static_cast<Eigen::Index>(found - observed_.begin()));
  }
  if (kind == ExplainerKind::shap) {
    shap_ = std::make_unique<KernelShap>(std::move(players), kmeans_background(background, options.background_k, options.seed),
                                         options.shap);
  } else {
    lime_ = std::make_unique<LimeTabular>(std::move(players), background, options.lime);
  }
}

Eigen::MatrixXd PostHocExplainer::attribution(const ExplainPolicy& policy, const Eigen::VectorXd& obs, Rng& rng,
                                              nlohmann::json* record) const {
  const ObservationFunction f = observation_function(policy);
  Eigen::MatrixXd per_player;
  Eigen::VectorXd fx;
  nlohmann::json details = nlohmann::json::object();
  details["explainer"] = to_string(kind_);
  if (shap_) {
    const ShapValues values = shap_->explain(f, obs, rng);
    per_player = values.phi;
    fx = values.fx;
    details["fx"] = std::vector<double>(values.fx.data(), values.fx.data() + values.fx.size());
    details["expected"] = std::vector<double>(values.expected.data(), values.expected.data() + values.expected.size());
    details["coalitions"] = values.coalitions;
    details["sampled"] = values.sampled;
    details["exact"] = values.exact;
  } else {
    const LimeValues values = lime_->explain(f, obs, rng);
    per_player = values.coefficients;
    fx = values.fx;
    details["intercept"] = std::vector<double>(values.intercept.data(), values.intercept.data() + values.intercept.size());
  }
  Eigen::MatrixXd result = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(observed_.size()), per_player.cols());
  for (std::size_t p = 0; p < player_row_.size(); ++p) {
    if (player_row_[p] >= 0) result.row(player_row_[p]) += per_player.row(static_cast<Eigen::Index>(p)).cwiseAbs();
  }
  if (record != nullptr) {
    nlohmann::json attributions = nlohmann::json::object();
    for (std::size_t v = 0; v < observed_.size(); ++v) {
      nlohmann::json row = nlohmann::json::object();
      for (std::size_t j = 0; j < policy.outputs.size(); ++j)
        row[policy.outputs[j]] = result(static_cast<Eigen::Index>(v), static_cast<Eigen::Index>(j));
      attributions[observed_[v]] = row;
    }
    details["attributions"] = attributions;
    nlohmann::json action = nlohmann::json::object();
    for (std::size_t j = 0; j < policy.outputs.size(); ++j) action[policy.outputs[j]] = fx(static_cast<Eigen::Index>(j));
    details["action"] = action;
    *record = details;
  }
  return result;
}

Eigen::MatrixXd rollout_observations(rl::Env& env, Agent& agent, int episodes, std::uint64_t seed) {
  std::vector<Eigen::VectorXd> rows;
  for (int episode = 0; episode < episodes; ++episode) {
    Eigen::VectorXd obs = env.reset(seed + static_cast<std::uint64_t>(episode));
    agent.begin_episode();
    while (true) {
      rows.push_back(obs);
      const rl::Step step = env.step(agent.act(obs, env));
      obs = step.obs;
      if (step.terminated || step.truncated) break;
    }
  }
  Eigen::MatrixXd data(static_cast<Eigen::Index>(rows.size()), env.spec().observation_size());
  for (std::size_t r = 0; r < rows.size(); ++r) data.row(static_cast<Eigen::Index>(r)) = rows[r].transpose();
  return data;
}

}  // namespace cpo::explain
