#pragma once
/// Attribution matrices (observed SCM variables x action outputs, columns L1-normalized) and the
/// Causal Fidelity Score CFS = 1 − ‖E_policy − E_SCM‖_F / ‖E_SCM‖_F (DESIGN.md §3, docs/cfs.md),
/// with E_SCM the same causal extraction applied to the env's reference controller.
#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/rng.hpp"
#include "explain/explainer.hpp"
#include "explain/post_hoc.hpp"

namespace cpo::explain {

struct AttributionMatrix {
  std::vector<std::string> variables;  ///< rows: observed SCM variables
  std::vector<std::string> outputs;    ///< columns: action outputs
  Eigen::MatrixXd values;              ///< variables x outputs, each column unit L1 (or all zero)
  long states = 0;                     ///< states averaged over
  std::string source;                  ///< what produced it (e.g. "causal:reference")
};

/// Scales every column of `matrix` to unit L1 norm; an all-zero column stays zero.
void normalize_columns(Eigen::MatrixXd& matrix);

/// The matrix of `effects` (a sum or mean of raw explainer effects over `states` states).
AttributionMatrix attribution_matrix(const Eigen::MatrixXd& effects, const CausalExplainer& explainer,
                                     const ExplainPolicy& policy, long states, std::string source);

/// The JSON form (docs/cfs.md): {"format": "cpo-attribution", "version": 1, "variables": [...],
/// "outputs": [...], "values": [[row of variable 0], ...], "states": n, "source": "..."}.
nlohmann::json attribution_to_json(const AttributionMatrix& matrix);
/// Parses the JSON form; InputError(file, pointer, expected) on any deviation (negative or
/// non-finite entries, ragged rows, duplicate names, a column whose L1 norm is neither 0 nor 1).
AttributionMatrix attribution_from_json(const nlohmann::json& document, const std::string& file);
/// Reads and parses a matrix file.
AttributionMatrix load_attribution_file(const std::filesystem::path& path);

/// One observed variable's part of the distance ‖E_policy − E_SCM‖_F.
struct VariableContribution {
  std::string variable;
  double row_distance = 0.0;  ///< ‖E_policy[i] − E_SCM[i]‖_2
  /// row_distance² / (‖E_policy − E_SCM‖_F · ‖E_SCM‖_F): the contributions sum to 1 − CFS.
  double cfs_loss = 0.0;
  double policy_mass = 0.0;   ///< Σ_j E_policy[i][j]
  double truth_mass = 0.0;    ///< Σ_j E_SCM[i][j]
};

struct CfsResult {
  double cfs = 0.0;
  double distance = 0.0;    ///< ‖E_policy − E_SCM‖_F
  double truth_norm = 0.0;  ///< ‖E_SCM‖_F
  std::vector<VariableContribution> contributions;  ///< in the truth's variable order
};

/// CFS of `policy` against `truth`. Rows and columns are matched by name (in any order); a
/// missing or extra name is InputError(policy_file, "/variables" or "/outputs", ...), an
/// all-zero truth InputError(truth_file, "/values", ...).
CfsResult causal_fidelity(const AttributionMatrix& policy, const AttributionMatrix& truth,
                          const std::string& policy_file = "<policy matrix>",
                          const std::string& truth_file = "<truth matrix>");
/// {"cfs", "distance", "truth_norm", "contributions": [{"variable", "row_distance", "cfs_loss",
/// "policy_mass", "truth_mass"}, ...]}.
nlohmann::json cfs_to_json(const CfsResult& result);

/// The env's ground-truth SCM (InputError naming the env when it has none).
scm::Scm ground_truth_scm(const rl::Env& env);

/// Episodes CFS is measured over unless told otherwise (cpo-cfs --episodes, and the first
/// episodes of every cpo-eval).
inline constexpr int kCfsEpisodes = 5;

struct CfsRunOptions {
  int episodes = kCfsEpisodes;
  int state_stride = 5;               ///< every stride-th step of an episode is an explained state
  std::uint64_t seed = kDefaultSeed;  ///< episode e is reset with seed + e; noise draws from seed
  ExplainerOptions explainer;         ///< K, step fraction
};

/// What measure_cfs found.
struct CfsReport {
  AttributionMatrix policy;  ///< E_policy
  AttributionMatrix truth;   ///< E_SCM (the reference controller at the same states)
  CfsResult cfs;
  long states = 0;
  double mean_return = 0.0;  ///< of the episodes played
  double seconds = 0.0;
};

/// Plays `options.episodes` episodes of `env` with `agent`, and at every stride-th state, before
/// the agent acts on it, extracts the causal effects of `policy` (the view of the agent's
/// decisions, e.g. PolicyAgent::explain_policy()) and of the env's reference controller (the
/// action mechanisms of its ground-truth SCM), averaging each into an attribution matrix;
/// returns both and their CFS. `source` labels the policy's matrix. With `post_hoc`, the
/// policy's attributions at those states are that explainer's (KernelSHAP or LIME, at the
/// agent's observation) instead of the causal effects; E_SCM is the causal extraction either way.
/// When E_SCM is zero at every visited state, CFS is undefined: cfs.cfs is NaN (the callers
/// write it as null with the reason, cfs_undefined_reason).
/// The evaluation document's CFS fields of `report`: "cfs" (null when undefined, with
/// "cfs_undefined" saying why) and "cfs_states".
nlohmann::json cfs_document_fields(const CfsReport& report);

CfsReport measure_cfs(rl::Env& env, const ExplainPolicy& policy, Agent& agent, const CfsRunOptions& options,
                      const std::string& source, const PostHocExplainer* post_hoc = nullptr);

}  // namespace cpo::explain
