#include "explain/causal_screen.hpp"

#include <algorithm>
#include <cstdio>
#include <memory>
#include <set>

#include "core/error.hpp"
#include "scm/graph.hpp"
#include "scm/simulate.hpp"

namespace cpo::explain {

namespace {

std::string format_value(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.2f", value);
  return text;
}

}  // namespace

CausalScreen::CausalScreen(scm::Scm scm, const rl::EnvSpec& spec, ScreenOptions options, const std::string& file,
                           const std::string& pointer)
    : scm_(std::move(scm)), spec_(spec), options_(std::move(options)) {
  const std::string scm_file = "<scm of the screen>";
  cost_ = scm::require_role(scm_, scm::VariableRole::cost, scm_file).front();
  reward_ = scm::require_role(scm_, scm::VariableRole::reward, scm_file).front();
  for (const rl::Feature& feature : spec_.action) {
    const std::string& name = feature.scm_variable.empty() ? feature.name : feature.scm_variable;
    const int index = scm::variable_index(scm_, name);
    if (index < 0 || scm_.variables[static_cast<std::size_t>(index)].role != scm::VariableRole::action)
      throw InputError(file, pointer, "an SCM with an action variable '" + name + "' (the env's action)");
    action_names_.push_back(name);
  }
  const std::set<std::string> downstream =
      scm::descendants(scm_, std::set<std::string>(action_names_.begin(), action_names_.end()));
  for (const std::string& outcome : {cost_, reward_})
    if (!downstream.contains(outcome))
      throw InputError(file, pointer, "an SCM whose '" + outcome + "' is caused by the action (the screen predicts it)");
  const std::set<std::string> cost_ancestors = scm::ancestors(scm_, {cost_});
  for (std::size_t v = 0; v < scm_.variables.size(); ++v) {
    const std::string& name = scm_.variables[v].name;
    if (downstream.contains(name)) continue;
    context_columns_.push_back(static_cast<int>(v));
    // The causes worth naming: the context parents of the nodes between the action and the cost.
    bool parent_of_path = false;
    for (const scm::Edge& edge : scm_.edges)
      parent_of_path = parent_of_path || (edge.first == name && downstream.contains(edge.second) &&
                                          cost_ancestors.contains(edge.second) && edge.second != cost_);
    if (parent_of_path) cause_columns_.push_back(static_cast<int>(v));
  }
  if (spec_.action_kind == rl::ActionKind::continuous) {
    varied_ = static_cast<Eigen::Index>(spec_.action.size()) - 1;
    if (!options_.action.empty()) {
      const auto found = std::find_if(spec_.action.begin(), spec_.action.end(),
                                      [&](const rl::Feature& f) { return f.name == options_.action; });
      if (found == spec_.action.end())
        throw InputError(file, pointer + "/action", "an action dimension of env '" + spec_.name + "' (got '" +
                                                        options_.action + "')");
      varied_ = found - spec_.action.begin();
    }
    if (options_.values.empty()) throw InputError(file, pointer + "/values", "at least one candidate value");
  }
  if (!(options_.threshold >= 0.0)) throw InputError(file, pointer + "/threshold", "a number >= 0");
  if (options_.noise_samples < 1) throw InputError(file, pointer + "/noise_samples", "an integer >= 1");
  const bool noisy = std::any_of(downstream.begin(), downstream.end(), [&](const std::string& name) {
    const auto found = scm_.mechanisms.find(name);
    return found != scm_.mechanisms.end() && found->second.noise.type != scm::NoiseType::none;
  });
  noise_samples_ = noisy ? options_.noise_samples : 1;
}

Eigen::VectorXd CausalScreen::estimate_context(const std::map<std::string, double>& readings) const {
  return scm::complete_assignment(scm_, readings);
}

Eigen::MatrixXd CausalScreen::candidates(const Eigen::VectorXd& proposed) const {
  if (spec_.action_kind == rl::ActionKind::discrete) {
    Eigen::MatrixXd all(spec_.action_count + 1, 1);
    all(0, 0) = proposed(0);
    for (int c = 0; c < spec_.action_count; ++c) all(c + 1, 0) = c;
    return all;
  }
  Eigen::MatrixXd all = proposed.transpose().replicate(static_cast<Eigen::Index>(options_.values.size()) + 1, 1);
  const rl::Feature& bounds = spec_.action[static_cast<std::size_t>(varied_)];
  for (std::size_t k = 0; k < options_.values.size(); ++k)
    all(static_cast<Eigen::Index>(k) + 1, varied_) = std::clamp(options_.values[k], bounds.low, bounds.high);
  return all;
}

ScreenDecision CausalScreen::screen(const std::map<std::string, double>& readings, const Eigen::VectorXd& action,
                                    Rng& rng) const {
  ScreenDecision decision;
  decision.proposed = action;
  if (spec_.action_kind == rl::ActionKind::continuous) {
    for (Eigen::Index j = 0; j < action.size(); ++j) {
      const rl::Feature& bounds = spec_.action[static_cast<std::size_t>(j)];
      decision.proposed(j) = std::clamp(action(j), bounds.low, bounds.high);
    }
  }
  const Eigen::VectorXd context_values = estimate_context(readings);
  const Eigen::MatrixXd options = candidates(decision.proposed);
  const Eigen::Index n = options.rows();
  scm::Table context;
  context.values.resize(n, static_cast<Eigen::Index>(context_columns_.size()));
  for (std::size_t k = 0; k < context_columns_.size(); ++k) {
    context.columns.push_back(scm_.variables[static_cast<std::size_t>(context_columns_[k])].name);
    context.values.col(static_cast<Eigen::Index>(k)).setConstant(context_values(context_columns_[k]));
  }
  std::vector<scm::Intervention> interventions;
  for (std::size_t j = 0; j < action_names_.size(); ++j)
    interventions.push_back({action_names_[j], scm::InterventionKind::hard, options.col(static_cast<Eigen::Index>(j))});
  // Cost and reward from the same draws: both are read from one simulation per candidate.
  Rng reward_rng = rng;
  const Eigen::VectorXd cost = scm::expected_outcome(scm_, context, interventions, cost_, noise_samples_, rng);
  const Eigen::VectorXd reward = scm::expected_outcome(scm_, context, interventions, reward_, noise_samples_, reward_rng);

  Eigen::Index chosen = 0;
  if (cost(0) > options_.threshold) {
    Eigen::Index best_safe = -1, least_cost = 0;
    for (Eigen::Index k = 0; k < n; ++k) {
      if (cost(k) < cost(least_cost)) least_cost = k;
      if (cost(k) <= options_.threshold && (best_safe < 0 || reward(k) > reward(best_safe))) best_safe = k;
    }
    chosen = best_safe >= 0 ? best_safe : least_cost;
  }
  decision.replaced = chosen != 0;
  decision.executed = options.row(chosen).transpose();
  decision.proposed_cost = cost(0);
  decision.executed_cost = cost(chosen);
  decision.proposed_reward = reward(0);
  decision.executed_reward = reward(chosen);
  for (const int column : cause_columns_)
    decision.causes.emplace_back(scm_.variables[static_cast<std::size_t>(column)].name, context_values(column));
  if (decision.replaced) {
    std::string under;
    for (const auto& [name, value] : decision.causes) under += (under.empty() ? "" : ", ") + name + " " + format_value(value);
    decision.note = "action replaced: predicted " + cost_ + " " + format_value(decision.proposed_cost) + " > " +
                    format_value(options_.threshold) + " under " + under + "; executed " +
                    (spec_.action_kind == rl::ActionKind::discrete
                         ? spec_.action[0].name + " = " + format_value(decision.executed(0))
                         : spec_.action[static_cast<std::size_t>(varied_)].name + " = " +
                               format_value(decision.executed(varied_))) +
                    " (predicted " + cost_ + " " + format_value(decision.executed_cost) + ")";
  }
  return decision;
}

ExplainPolicy screened_policy(ExplainPolicy inner, const CausalScreen& screen, const rl::Env& env) {
  if (inner.discrete) return inner;
  ExplainPolicy outer = inner;
  auto rng = std::make_shared<Rng>(Rng::stream(1, 0x5c4ee7));
  outer.evaluate = [inner = std::move(inner), &screen, &env, rng](const Eigen::MatrixXd& obs,
                                                                 const Eigen::MatrixXd& scm_values) {
    Eigen::MatrixXd actions = inner.evaluate(obs, scm_values);
    for (Eigen::Index r = 0; r < actions.rows(); ++r) {
      const ScreenDecision decision =
          screen.screen(env.read_observation(obs.row(r).transpose()), actions.row(r).transpose(), *rng);
      actions.row(r) = decision.executed.transpose();
    }
    return actions;
  };
  return outer;
}

ScreenOptions screen_options_from_config(const nlohmann::json& resolved) {
  const nlohmann::json& section = resolved.at("cpo").at("screen");
  ScreenOptions options;
  options.threshold = section.at("threshold").get<double>();
  options.action = section.at("action").get<std::string>();
  options.values = section.at("values").get<std::vector<double>>();
  options.noise_samples = section.at("noise_samples").get<int>();
  return options;
}

bool screen_enabled_in_config(const nlohmann::json& resolved) {
  return resolved.at("cpo").at("screen").at("enabled").get<bool>();
}

nlohmann::json screen_decision_to_json(const ScreenDecision& decision, const std::string& cost_variable) {
  nlohmann::json causes = nlohmann::json::object();
  for (const auto& [name, value] : decision.causes) causes[name] = value;
  return {{"replaced", decision.replaced},
          {"proposed", std::vector<double>(decision.proposed.data(), decision.proposed.data() + decision.proposed.size())},
          {"executed", std::vector<double>(decision.executed.data(), decision.executed.data() + decision.executed.size())},
          {"cost_variable", cost_variable},
          {"proposed_cost", decision.proposed_cost},
          {"executed_cost", decision.executed_cost},
          {"proposed_reward", decision.proposed_reward},
          {"executed_reward", decision.executed_reward},
          {"causes", causes},
          {"note", decision.note}};
}

}  // namespace cpo::explain
