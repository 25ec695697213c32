#include "explain/root_cause.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <stdexcept>

#include "core/error.hpp"
#include "core/json.hpp"
#include "explain/attribution.hpp"
#include "explain/explainer.hpp"
#include "scm/graph.hpp"
#include "scm/mechanism.hpp"
#include "scm/simulate.hpp"

namespace cpo::explain {
namespace {

/// The nominal value of every variable: the mean (continuous) or the most frequent value
/// (discrete) over rows of the nominal model, unless overridden; and its sd there (`spread`).
std::map<std::string, double> nominal_values_of(const scm::Scm& model, const RootCauseOptions& options,
                                                std::map<std::string, double>& spread) {
  scm::require_mechanisms(model, "<nominal model " + model.name + ">");
  Rng rng(0x6e6f6d696e616cULL);  // the nominal values do not depend on the evaluation's seed
  const scm::Table rows = scm::sample(model, options.nominal_samples, rng);
  std::map<std::string, double> nominal;
  for (std::size_t v = 0; v < model.variables.size(); ++v) {
    const scm::Variable& variable = model.variables[v];
    const Eigen::VectorXd column = rows.values.col(static_cast<Eigen::Index>(v));
    spread[variable.name] = std::sqrt((column.array() - column.mean()).square().mean());
    if (!scm::is_discrete(variable.kind)) {
      nominal[variable.name] = column.mean();
      continue;
    }
    std::map<double, int> counts;
    for (const double x : column) ++counts[std::round(x)];
    nominal[variable.name] =
        std::max_element(counts.begin(), counts.end(), [](const auto& a, const auto& b) { return a.second < b.second; })
            ->first;
  }
  for (const auto& [name, value] : options.nominal_values) {
    if (!nominal.contains(name))
      throw std::invalid_argument("root cause: a nominal value for '" + name + "', which is not an SCM variable");
    nominal[name] = value;
  }
  return nominal;
}

/// How an action value reads (the explainer's decision labels of the env), "" when unlabelled.
std::string decision_label(const rl::EnvSpec& spec, const std::string& action, double value) {
  for (const DecisionLabels& labels : default_explainer_options(spec).decisions) {
    if (labels.action != action) continue;
    if (value < labels.centre - labels.dead_band) return labels.below;
    if (value > labels.centre + labels.dead_band) return labels.above;
    return labels.within;
  }
  return "";
}

}  // namespace

RootCauseAnalyzer::RootCauseAnalyzer(scm::Scm truth, const scm::Scm& nominal_model, const rl::EnvSpec& spec,
                                     RootCauseOptions options)
    : truth_(std::move(truth)), spec_(spec), options_(std::move(options)) {
  if (options_.noise_samples < 1 || options_.max_lookback < 1 || options_.nominal_samples < 1)
    throw std::invalid_argument("root cause: noise_samples, max_lookback and nominal_samples must be >= 1");
  nominal_ = nominal_values_of(nominal_model, options_, nominal_sd_);
  for (const rl::Feature& action : spec_.action) {
    if (scm::variable_index(truth_, action.scm_variable) < 0)
      throw InputError("<ground truth of " + spec_.name + ">", "/variables",
                       "the action variable '" + action.scm_variable + "' the env's action spec names");
    action_variables_.push_back(action.scm_variable);
  }
  for (const rl::FailureMode& mode : spec_.failure_modes) {
    if (!mode.scm_variable.empty() && scm::variable_index(truth_, mode.scm_variable) < 0)
      throw InputError("<ground truth of " + spec_.name + ">", "/variables",
                       "the failure node '" + mode.scm_variable + "' of failure mode '" + mode.name + "'");
  }
}

std::vector<std::string> RootCauseAnalyzer::candidates(const rl::FailureMode& mode) const {
  const std::string& failure_variable = mode.scm_variable;
  const std::set<std::string> upstream = scm::ancestors(truth_, {failure_variable});
  const std::set<std::string> downstream_of_actions =
      scm::descendants(truth_, std::set<std::string>(action_variables_.begin(), action_variables_.end()));
  std::vector<std::string> result;
  for (const scm::Variable& variable : truth_.variables) {
    if (variable.name == failure_variable || !upstream.contains(variable.name)) continue;
    if (downstream_of_actions.contains(variable.name)) continue;  // the actions and their effects
    if (std::find(mode.given.begin(), mode.given.end(), variable.name) != mode.given.end()) continue;
    result.push_back(variable.name);
  }
  return result;
}

double RootCauseAnalyzer::failure_probability(const RecordedDecision& decision, const std::string& failure_variable,
                                              const std::map<std::string, double>& extra, Rng& rng) const {
  std::vector<scm::Intervention> interventions;
  std::set<std::string> intervened;
  for (std::size_t j = 0; j < action_variables_.size(); ++j) {
    const std::string& name = action_variables_[j];
    const auto found = extra.find(name);
    const double value = found != extra.end() ? found->second : decision.action(static_cast<Eigen::Index>(j));
    interventions.push_back(scm::set_value(name, value));
    intervened.insert(name);
  }
  for (const auto& [name, value] : extra) {
    if (intervened.contains(name)) continue;
    interventions.push_back(scm::set_value(name, value));
    intervened.insert(name);
  }
  // The evidence: every recorded value except what the counterfactual world cannot pin down —
  // the descendants of the interventions whose noise is not additive (threshold mechanisms),
  // and everything downstream of those (their noise is drawn from its prior instead).
  const std::set<std::string> downstream = scm::descendants(truth_, intervened);
  std::set<std::string> unpinned;
  for (const int v : scm::topological_order(truth_)) {
    const std::string& name = truth_.variables[static_cast<std::size_t>(v)].name;
    if (!downstream.contains(name)) continue;
    // An intervened variable keeps its set value whatever its parents; it leaves the evidence
    // only when a parent does (the evidence must stay closed under ancestors).
    const auto mechanism = truth_.mechanisms.find(name);
    bool drop = !intervened.contains(name) &&
                (mechanism == truth_.mechanisms.end() || !scm::is_additive_noise(mechanism->second));
    for (const std::string& parent : scm::parents_of(truth_, name)) drop = drop || unpinned.contains(parent);
    if (drop) unpinned.insert(name);
  }
  std::map<std::string, double> evidence;
  for (std::size_t v = 0; v < truth_.variables.size(); ++v) {
    const std::string& name = truth_.variables[v].name;
    if (!unpinned.contains(name)) evidence[name] = decision.values(static_cast<Eigen::Index>(v));
  }
  const scm::CounterfactualResult result =
      scm::counterfactual(truth_, evidence, interventions, failure_variable, options_.noise_samples, rng);
  return std::clamp(result.estimate, 0.0, 1.0);
}

FailureAnalysis RootCauseAnalyzer::analyze(const std::vector<RecordedDecision>& decisions, int failure,
                                           int failure_step, Rng& rng) const {
  if (failure < 0 || failure >= static_cast<int>(spec_.failure_modes.size()))
    throw std::invalid_argument("root cause: failure mode index out of range");
  const rl::FailureMode& mode = spec_.failure_modes[static_cast<std::size_t>(failure)];
  FailureAnalysis analysis;
  analysis.event = mode.name;
  analysis.failure_variable = mode.scm_variable;
  analysis.step = failure_step;
  if (mode.scm_variable.empty()) {
    analysis.reason = "the SCM has no node for this failure";
    analysis.sentence = "Failure (" + mode.name + ") at step " + std::to_string(failure_step) + ": " + analysis.reason + ".";
    return analysis;
  }
  if (decisions.empty()) {
    analysis.reason = "no decision was recorded";
    analysis.sentence = "Failure (" + mode.name + "): " + analysis.reason + ".";
    return analysis;
  }
  // The analyzed decision: the onset of the final run of likely-failure decisions.
  const int last = static_cast<int>(decisions.size()) - 1;
  const int earliest = std::max(0, last - options_.max_lookback + 1);
  int analyzed = last;
  double probability = failure_probability(decisions[static_cast<std::size_t>(last)], mode.scm_variable, {}, rng);
  // A failure can show some decisions after its cause (a slipping object is lost by the fingers
  // only after it slid): the final run is then the latest one within the lookback.
  for (int k = last - 1; probability < options_.onset && k >= earliest; --k) {
    const double p = failure_probability(decisions[static_cast<std::size_t>(k)], mode.scm_variable, {}, rng);
    if (p >= options_.onset) {
      analyzed = k;
      probability = p;
    }
  }
  if (probability >= options_.onset) {
    for (int k = analyzed - 1; k >= earliest; --k) {
      const double p = failure_probability(decisions[static_cast<std::size_t>(k)], mode.scm_variable, {}, rng);
      if (p < options_.onset) break;
      analyzed = k;
      probability = p;
    }
  }
  analysis.analyzed_step = analyzed;
  analysis.probability = probability;
  const RecordedDecision& decision = decisions[static_cast<std::size_t>(analyzed)];
  if (probability <= 1e-12) {
    analysis.reason = "the SCM gives the failure probability 0 at the analyzed decision";
    analysis.sentence = "Failure (" + mode.name + ") at step " + std::to_string(failure_step) + ": " + analysis.reason + ".";
    return analysis;
  }

  double necessity_sum = 0.0;
  for (const std::string& name : candidates(mode)) {
    CauseEstimate cause;
    cause.variable = name;
    cause.value = decision.values(scm::variable_index(truth_, name));
    cause.nominal = nominal_.at(name);
    const double distance = std::abs(cause.value - cause.nominal), sd = nominal_sd_.at(name);
    cause.deviation = distance == 0.0 ? 0.0 : sd > 0.0 ? distance / sd : std::numeric_limits<double>::infinity();
    cause.probability_after =
        cause.value == cause.nominal ? probability
                                     : failure_probability(decision, mode.scm_variable, {{name, cause.nominal}}, rng);
    cause.necessity = std::max(0.0, (probability - cause.probability_after) / probability);
    necessity_sum += cause.necessity;
    analysis.causes.push_back(cause);
  }
  for (CauseEstimate& cause : analysis.causes) cause.phi = necessity_sum > 0.0 ? cause.necessity / necessity_sum : 0.0;
  // By Φ; equal Φ (within rounding) by abnormality, the value furthest from its default first.
  // (Φ compared on a 1e-9 grid, so the order is a strict weak one.)
  const auto grid = [](double phi) { return std::round(phi * 1e9); };
  std::stable_sort(analysis.causes.begin(), analysis.causes.end(), [&](const CauseEstimate& a, const CauseEstimate& b) {
    if (grid(a.phi) != grid(b.phi)) return grid(a.phi) > grid(b.phi);
    return a.deviation > b.deviation;
  });

  // The compensatory strategy: one action changed, the one that lowers p the most.
  for (std::size_t j = 0; j < action_variables_.size(); ++j) {
    const rl::Feature& bounds = spec_.action[j];
    std::vector<double> values;
    if (spec_.action_kind == rl::ActionKind::discrete) {
      for (int k = 0; k < spec_.action_count; ++k) values.push_back(k);
    } else {
      const double low = std::isfinite(bounds.low) ? bounds.low : -1.0;
      const double high = std::isfinite(bounds.high) ? bounds.high : 1.0;
      for (const double fraction : options_.action_grid) values.push_back(low + fraction * (high - low));
    }
    const double taken = decision.action(static_cast<Eigen::Index>(j));
    for (const double value : values) {
      if (value == taken) continue;
      const double after = failure_probability(decision, mode.scm_variable, {{action_variables_[j], value}}, rng);
      if (analysis.strategy && after >= analysis.strategy->probability_after) continue;
      CompensatoryStrategy strategy;
      strategy.action = action_variables_[j];
      strategy.taken = taken;
      strategy.value = value;
      strategy.probability_after = after;
      strategy.beta = (probability - after) / probability;
      strategy.decision = decision_label(spec_, bounds.name, value);
      analysis.strategy = strategy;
    }
  }
  if (analysis.strategy && analysis.strategy->beta <= 0.0) analysis.strategy.reset();  // nothing helps

  analysis.attributed = necessity_sum > 0.0;
  std::string sentence = "Failure (" + mode.name + ") at step " + std::to_string(failure_step);
  if (analysis.attributed) {
    const CauseEstimate& top = analysis.causes.front();
    sentence += " attributed to " + top.variable + " = " + format_fixed(top.value) + " (nominal " + format_fixed(top.nominal) +
                "; Φ = " + format_fixed(top.phi) + ")";
  } else {
    analysis.reason = "no candidate at its nominal value lowers the failure probability";
    sentence += ": " + analysis.reason;
  }
  sentence += ", failure probability " + format_fixed(probability) + " from step " + std::to_string(analyzed) + ".";
  if (analysis.strategy) {
    const CompensatoryStrategy& s = *analysis.strategy;
    sentence += " Compensatory strategy: " + s.action + " = " + format_fixed(s.value) +
                (s.decision.empty() ? "" : " (" + s.decision + ")") + " instead of " + format_fixed(s.taken) +
                " (β = " + format_fixed(s.beta) + ").";
  } else {
    sentence += " No single action change lowers it.";
  }
  analysis.sentence = sentence;
  return analysis;
}

scm::Scm nominal_scm(const rl::Env& env) {
  std::unique_ptr<rl::Env> copy = env.clone();
  copy->set_condition(env.spec().default_condition());
  return ground_truth_scm(*copy);
}

json failure_analysis_to_json(const FailureAnalysis& analysis) {
  json causes = json::array();
  for (const CauseEstimate& cause : analysis.causes) {
    causes.push_back({{"variable", cause.variable},
                      {"value", cause.value},
                      {"nominal", cause.nominal},
                      {"probability_after", cause.probability_after},
                      {"necessity", cause.necessity},
                      {"phi", cause.phi},
                      {"deviation", std::isfinite(cause.deviation) ? json(cause.deviation) : json(nullptr)}});
  }
  json record = {{"type", "failure"},
                 {"event", analysis.event},
                 {"failure_variable", analysis.failure_variable},
                 {"episode", analysis.episode},
                 {"step", analysis.step},
                 {"attributed", analysis.attributed},
                 {"causes", causes},
                 {"sentence", analysis.sentence}};
  if (analysis.analyzed_step >= 0) {
    record["analyzed_step"] = analysis.analyzed_step;
    record["probability"] = analysis.probability;
  }
  if (!analysis.reason.empty()) record["reason"] = analysis.reason;
  if (analysis.attributed) record["top_cause"] = analysis.causes.front().variable;
  if (analysis.strategy) {
    const CompensatoryStrategy& s = *analysis.strategy;
    record["strategy"] = {{"action", s.action},       {"taken", s.taken}, {"value", s.value},
                          {"probability_after", s.probability_after}, {"beta", s.beta}, {"decision", s.decision}};
  }
  return record;
}

void FailureSummary::add(const FailureAnalysis& analysis) {
  ++failures_;
  ++events_[analysis.event];
  if (analysis.attributed) {
    ++attributed_;
    ++top_causes_[analysis.causes.front().variable];
    top_phi_sum_ += analysis.causes.front().phi;
  }
  if (analysis.strategy) {
    ++strategies_found_;
    ++strategies_[analysis.strategy->action + (analysis.strategy->decision.empty() ? "" : ":" + analysis.strategy->decision)];
    beta_sum_ += analysis.strategy->beta;
  }
}

json FailureSummary::to_json() const {
  json summary = {{"count", failures_},
                  {"attributed", attributed_},
                  {"by_event", events_},
                  {"top_causes", top_causes_},
                  {"strategies", strategies_}};
  summary["mean_top_phi"] = attributed_ > 0 ? json(top_phi_sum_ / attributed_) : json(nullptr);
  summary["mean_strategy_beta"] = strategies_found_ > 0 ? json(beta_sum_ / strategies_found_) : json(nullptr);
  return summary;
}

}  // namespace cpo::explain
