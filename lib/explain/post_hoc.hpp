#pragma once
/// The post-hoc explainers (KernelSHAP, LIME) on the same path as the causal one: each turns a
/// decision into the same attribution shape — observed SCM variables × action outputs,
/// non-negative (|φ| or |coefficient|) — so that one CFS code scores every explainer against the
/// same E_SCM (docs/cfs.md "Post-hoc baselines").
#include <Eigen/Core>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/rng.hpp"
#include "explain/explainer.hpp"
#include "explain/kernel_shap.hpp"
#include "explain/lime.hpp"

namespace cpo::explain {

/// Which explainer explains a policy's decisions.
enum class ExplainerKind { causal, shap, lime };

/// "causal", "shap", "lime" -> the kind; InputError(file, location, ...) naming the choices.
ExplainerKind parse_explainer_kind(const std::string& name, const std::string& file, const std::string& location);
std::string to_string(ExplainerKind kind);

/// `policy` as a black box on observations (B x obs -> B x outputs). std::invalid_argument for
/// a policy that does not read observations (a controller on SCM values has none to perturb).
ObservationFunction observation_function(const ExplainPolicy& policy);

struct PostHocOptions {
  int background_k = 10;      ///< k-means centres summarizing the background states (SHAP)
  std::uint64_t seed = 1;     ///< k-means seed
  KernelShapOptions shap;
  LimeOptions lime;
  bool per_feature = false;   ///< one player per observation feature instead of per variable
};

/// A KernelSHAP or LIME explainer of one env's observation, with its background.
class PostHocExplainer {
 public:
  /// `background` (n x obs): observations of the policy's own rollouts (the train condition);
  /// SHAP summarizes them by k-means, LIME takes its quartile statistics from them.
  /// `observed_variables`: the attribution rows (CausalExplainer::observed_variables()).
  /// InputError when kind is causal, or the background has fewer rows than background_k.
  PostHocExplainer(ExplainerKind kind, const rl::EnvSpec& spec, std::vector<std::string> observed_variables,
                   const Eigen::MatrixXd& background, PostHocOptions options = {});

  /// The attribution of `policy`'s outputs at observation `obs`: observed variables × outputs,
  /// each entry the |φ| (|coefficient|) of the player(s) measuring that variable, 0 for a
  /// variable no feature measures. `record` (may be null) receives the trace's details:
  /// {"explainer", "action": {output: f(x)}, "attributions": {variable: {output: value}}, and for SHAP "fx", "expected",
  /// "coalitions", "sampled", "exact"; for LIME "intercept", "samples"}.
  Eigen::MatrixXd attribution(const ExplainPolicy& policy, const Eigen::VectorXd& obs, Rng& rng,
                              nlohmann::json* record = nullptr) const;

  ExplainerKind kind() const { return kind_; }
  const std::vector<std::string>& observed_variables() const { return observed_; }

 private:
  ExplainerKind kind_;
  std::vector<std::string> observed_;
  std::vector<Eigen::Index> player_row_;  // per player: its row in the attribution (-1: none)
  std::unique_ptr<KernelShap> shap_;
  std::unique_ptr<LimeTabular> lime_;
};

/// Observations of `episodes` episodes of `env` played by `agent` (every state), seeds
/// seed, seed + 1, ...: the background of the post-hoc explainers.
Eigen::MatrixXd rollout_observations(rl::Env& env, Agent& agent, int episodes, std::uint64_t seed);

}  // namespace cpo::explain
