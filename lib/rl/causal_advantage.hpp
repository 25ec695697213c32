#pragma once
/// The causal advantage of CPO (DESIGN.md §3, docs/cfs.md "The causal advantage"):
///   A_causal = A_GAE + λ · Φ,  Φ(s_t, a_t) = E[R | do(A = a_t), C = c_t] − E_obs[R | A = a_t]
/// with C the SCM's non-descendants of the action variables (their values at t are the rollout's
/// stored scm_values), the interventional term by batched SCM simulation over K noise samples,
/// and the observational term under A ~ π(·|s_t) (`policy`, the default: one actor pass, antithetic
/// draws, all candidates in one batched SCM simulation) or by Nadaraya–Watson kernel regression
/// over the rollout batch in action space (`kernel`). Φ is normalized over the batch
/// (zero mean, unit sd) before it is added. λ = 0 does nothing at all (PPO bit for bit).
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/config.hpp"
#include "core/rng.hpp"
#include "rl/ppo.hpp"
#include "scm/learn.hpp"
#include "scm/scm.hpp"

namespace cpo::rl {

enum class ObservationalEstimator {
  policy,  ///< E over actions from the current policy at the same state (the default)
  kernel,  ///< Nadaraya–Watson over the batch's (action, outcome) pairs (kept for study)
};

/// How Φ is put on the scale of the GAE advantages before λ weighs it (/cpo/phi_scale).
enum class PhiScale {
  batch,   ///< (Φ − mean) / sd over the rollout batch (the default): every batch's Φ has sd 1
  reward,  ///< Φ × the trainer's reward scale (scaled / raw rewards over the batch): Φ stays in
           ///< the reward's units, so an action that changes R little changes A little
};

struct CausalAdvantageConfig {
  double lambda = 0.0;          ///< weight of Φ (0: plain PPO)
  PhiScale phi_scale = PhiScale::batch;
  int k_samples = 8;            ///< noise draws per interventional expectation
  ObservationalEstimator observational = ObservationalEstimator::policy;
  int policy_samples = 4;       ///< actions drawn per state by the `policy` estimator
  /// `ground_truth` (the env's SCM), `expert:FILE` (a spec JSON), `learned` (the env's graph,
  /// mechanisms fit on rollouts), `learned:FILE` (the graph of a spec) or `discovered` (the graph
  /// learned by NOTEARS from the first rollout, the env's SCM lending only the variables' roles
  /// and the background knowledge of discovery_background; then refit like `learned`).
  std::string scm = "ground_truth";
  int refit_every = 10;         ///< learned: updates between refits (the first rollout fits)
  /// discovered: the structure learner run on the first rollout (/cpo/discovery/method).
  scm::LearnMethod discovery_method = scm::LearnMethod::notears;
  std::string discovery_table;  ///< discovered: CSV to write the first rollout's table to ("" = none)
  std::uint64_t seed = kDefaultSeed;  ///< the correction's own noise stream (never the trainer's)
};

/// Declares the /cpo section (lambda, k_samples, observational, policy_samples, scm,
/// refit_every) in `schema`, after declare_ppo_experiment (ppo_experiment_schema() does).
/// /cpo/lambda defaults to 0, so a PPO config read with this schema stays PPO.
void declare_cpo_section(ConfigSchema& schema);
/// The typed /cpo section of a resolved config (seed = /train/seed); `file` names errors.
CausalAdvantageConfig parse_cpo_section(const json& resolved, const std::string& file);

/// The SCM a `/cpo/scm` source names: the env's ground truth, an expert spec file, or (learned,
/// learned:FILE; `learned` is set) the graph whose mechanisms are to be fit. InputError at
/// `pointer`/scm for a bad source.
scm::Scm resolve_scm_source(const std::string& source, const Env& env, const std::string& file,
                            const std::string& pointer, bool& learned);

/// The edges `/cpo/scm = discovered` forbids, as scm::LearnOptions::forbid rules, from a role
/// template: nothing causes the template's roots ("*->district"); an action's parents are observed
/// variables; the reward causes nothing.
std::vector<std::string> discovery_background(const scm::Scm& roles);

/// InputError(file, pointer + "/scm", ...) unless CPO can use `scm` on an env with `spec`: an
/// action variable for every action feature, a reward variable caused by the action and (unless
/// its mechanisms are to be `learned`) an evaluable mechanism for every variable between them.
void check_cpo_scm(const scm::Scm& scm, const EnvSpec& spec, bool learned, const std::string& file,
                   const std::string& pointer);

/// Parses an `observational` name ("kernel" | "policy"); InputError(file, pointer, ...) otherwise.
ObservationalEstimator parse_observational(const std::string& name, const std::string& file,
                                           const std::string& pointer);

/// Silverman's rule of thumb per column: h = σ · (4 / ((d + 2) n))^(1 / (d + 4)) for n samples
/// of d dimensions (σ the column's sd; a constant column gets h = 1 so that it weighs equally).
Eigen::VectorXd silverman_bandwidth(const Eigen::MatrixXd& points);

/// Nadaraya–Watson estimate at every row of `points` of E[outcome | point], from the same rows:
/// Σ_s K(p_t − p_s) y_s / Σ_s K(p_t − p_s) with a product Gaussian kernel of `bandwidth`;
/// `discrete` actions use the exact-match kernel (the mean outcome of the same action).
Eigen::VectorXd kernel_regression(const Eigen::MatrixXd& points, const Eigen::VectorXd& outcomes,
                                  const Eigen::VectorXd& bandwidth, bool discrete);

/// Φ and its parts for one batch (one entry per transition, row order t·N + i).
struct CausalTerms {
  Eigen::VectorXd interventional;  ///< E[R | do(A = a_t), C = c_t]
  Eigen::VectorXd observational;   ///< E_obs[R | A = a_t]
  Eigen::VectorXd phi;             ///< interventional − observational (before normalization)
};

class CausalAdvantage final : public AdvantageCorrection {
 public:
  /// Resolves the SCM source against `env` (ground truth, expert file, or the graph to learn)
  /// and checks it (check_cpo_scm). Its variables are read from the env's scm_values() by name
  /// (the env's ground-truth SCM names the columns), so an expert SCM may omit variables (an
  /// omitted confounder) as long as the env reports every one it reads.
  /// `file`/`pointer` locate config errors (InputError).
  CausalAdvantage(const CausalAdvantageConfig& config, const Env& env, const std::string& file = "<config>",
                  const std::string& pointer = "/cpo");
  /// The correction a CPO experiment config asks for (its /cpo section, on its env).
  static std::shared_ptr<CausalAdvantage> from_experiment(const ExperimentConfig& config);

  /// The `policy` estimator samples actions from `policy` (not owned) at the rollout's stored
  /// (normalized) observations and recurrent states; PpoTrainer binds the policy it trains.
  /// Needed before the first correction when observational == policy.
  void bind_policy(ActorCritic& policy) override { policy_ = &policy; }

  /// A += λ · scaled(Φ) (PhiScale), logging causal/phi_mean, causal/phi_sd (before scaling),
  /// causal/interventional_mean, causal/observational_mean and causal/seconds. λ = 0: nothing.
  void correct_advantages(RolloutBuffer& rollout, VectorEnv& envs, MetricsRow& metrics) override;

  /// Φ's parts for a rollout (refits a learned SCM when due).
  CausalTerms causal_terms(const RolloutBuffer& rollout);

  const scm::Scm& scm() const { return scm_; }
  /// discovered: the SHD of the discovered graph to the env's (-1 before the first rollout or
  /// for other sources). Logged as causal/discovered_shd with causal/discovered_edges.
  double discovered_shd() const;
  /// Whether the reward descends from an action in the graph in use (without it Φ is 0: a
  /// discovered graph can lose that path; logged as causal/action_reaches_reward).
  bool action_reaches_reward() const;
  /// The context variables C (non-descendants of the action), in SCM order.
  const std::vector<std::string>& context_variables() const { return context_names_; }

  void save_state(nn::TensorArchive& archive) const override;
  void load_state(const nn::TensorArchive& archive, const std::string& source) override;

 private:
  /// value_columns_ and env_variables_ from the env's ground-truth SCM (the identity without one).
  void map_value_columns(const Env& env, const std::string& file, const std::string& pointer);
  /// The action values the SCM sees for the rollout's actions (clipped to the spec's bounds).
  Eigen::MatrixXd scm_actions(const Eigen::MatrixXd& actions) const;
  Eigen::VectorXd interventional(const Eigen::MatrixXd& scm_values, const Eigen::MatrixXd& actions);
  /// E_{a ~ π(·|s_t)}[E[R | do(A = a), C = c_t]] for every transition of the rollout.
  Eigen::VectorXd policy_expectation(const RolloutBuffer& rollout);
  void refit(const Eigen::MatrixXd& scm_values);
  /// downstream_ and the context C from scm_'s graph (again once a graph is discovered).
  void derive_context(const std::string& file, const std::string& pointer);
  /// K, or 1 when every variable the interventional term simulates is noise-free (exact).
  int noise_samples() const;

  CausalAdvantageConfig config_;
  EnvSpec spec_;
  scm::Scm scm_;
  scm::Scm graph_;             // learned: the graph the mechanisms are fit for
  bool learned_ = false;
  bool discovered_ = false;         // the graph too is learned (on the first rollout)
  std::vector<scm::Edge> truth_edges_;  // discovered: the env's graph, for the SHD it reports
  bool fitted_ = false;
  std::int64_t updates_ = 0;
  std::vector<int> action_columns_;   // SCM index of each action feature
  std::vector<int> value_columns_;    // per SCM variable, its column of the env's scm_values (-1: not reported)
  Eigen::Index env_variables_ = 0;    // columns of the env's scm_values
  std::vector<int> context_columns_;  // columns of C in the env's scm_values
  std::vector<std::string> context_names_;
  std::vector<std::string> downstream_;  // descendants of the action (the simulated variables)
  std::string reward_;
  ActorCritic* policy_ = nullptr;
  Rng rng_;
};

}  // namespace cpo::rl
