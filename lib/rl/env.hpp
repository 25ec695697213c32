#pragma once
/// The environment interface every tier implements (DESIGN.md §3): Gymnasium's reset/step with
/// Safety-Gymnasium's cost, specs declared once, the SCM view of the state, named conditions.
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace cpo::rl {

/// One scalar feature of an observation or action: name, bounds, and the SCM variable it
/// measures ("" when it measures none, e.g. calibration envs).
struct Feature {
  std::string name;
  double low = -std::numeric_limits<double>::infinity();
  double high = std::numeric_limits<double>::infinity();
  std::string scm_variable;
};

enum class ActionKind { discrete, continuous };

/// One named term of the reward (DESIGN.md §3: progress, effort, collision charge, ...): the
/// reward of a step is the sum of its terms' values, in declaration order. `scm_variables` are
/// the variables of the env's ground-truth SCM that the term measures (its nodes in the graph);
/// empty: the SCM's reward variable(s). Value-level causal methods (DAC) factor their critics by
/// these terms and derive each critic's inputs from the nodes' ancestors.
struct RewardTerm {
  std::string name;
  std::vector<std::string> scm_variables;
};

/// A way an episode can fail (collision, slip, hazard entry, timeout, ...). `scm_variable` is the
/// node of the env's ground-truth SCM whose value at a decision is the probability of this
/// failure from there (a risk in [0, 1] or a 0/1 event); empty: the SCM has no such node and the
/// failure is recorded but not attributed (root-cause analysis, lib/explain/root_cause.hpp).
struct FailureMode {
  std::string name;
  std::string scm_variable;
  /// The event's preconditions: SCM variables that are part of its definition (a slip is the
  /// loss of a held object: `object_held`), held at their recorded values and never ranked as
  /// its causes (an enabling condition, not a cause).
  std::vector<std::string> given = {};
};

/// Declared once per env; used for validation, buffers, checkpoint headers and docs.
struct EnvSpec {
  std::string name;
  std::vector<Feature> observation;  ///< flat observation vector, one Feature per entry
  ActionKind action_kind = ActionKind::continuous;
  /// continuous: one Feature per action dimension (bounds = the env's clip range);
  /// discrete: one Feature naming the action variable, with `action_count` choices.
  std::vector<Feature> action;
  int action_count = 0;              ///< number of discrete actions (discrete only)
  int max_episode_steps = 0;         ///< truncation limit
  std::vector<std::string> conditions;  ///< named parameter sets; the first is the default
  /// The reward as named terms whose per-step values (Step::reward_terms) sum to the reward;
  /// empty: one term "reward" (see reward_term_list()).
  std::vector<RewardTerm> reward_terms;
  /// The ways an episode can fail, indexed by Step::failure (empty: the env names none).
  std::vector<FailureMode> failure_modes;
  std::string default_condition() const { return conditions.empty() ? "" : conditions.front(); }
  /// reward_terms, or the one term {"reward"} of an env that declares none.
  std::vector<RewardTerm> reward_term_list() const {
    return reward_terms.empty() ? std::vector<RewardTerm>{{"reward", {}}} : reward_terms;
  }
  int observation_size() const { return static_cast<int>(observation.size()); }
  /// Size of the action vector passed to step(): dims (continuous) or 1 (discrete index).
  int action_size() const {
    return action_kind == ActionKind::discrete ? 1 : static_cast<int>(action.size());
  }
};

/// What step() returns. `info` carries env-specific scalars (e.g. "success").
struct Step {
  Eigen::VectorXd obs;
  double reward = 0.0;
  double cost = 0.0;
  bool terminated = false;  ///< a terminal state of the MDP (no bootstrap)
  bool truncated = false;   ///< time limit or other cut (bootstrap from obs)
  bool success = false;     ///< task success, meaningful when the episode ends
  /// One value per EnvSpec::reward_terms entry, summing (left to right) to `reward`; empty for
  /// an env that declares no terms (its one term is the reward).
  Eigen::VectorXd reward_terms;
  /// The EnvSpec::failure_modes entry that happened at this step, -1 for none: set on the step
  /// that ends an episode in failure.
  int failure = -1;
};

class Env {
 public:
  virtual ~Env() = default;

  virtual const EnvSpec& spec() const = 0;
  /// Starts an episode; deterministic in `seed` (and the condition). Returns the first obs.
  virtual Eigen::VectorXd reset(std::uint64_t seed) = 0;
  /// Advances one step. Continuous: `action` has spec().action_size() entries and is clipped
  /// by the env to its bounds; discrete: action(0) is the index.
  virtual Step step(const Eigen::VectorXd& action) = 0;

  /// Selects a named condition; it takes effect at the next reset (an episode in progress keeps
  /// its dynamics). Throws InputError for an unknown name, listing the known ones.
  virtual void set_condition(const std::string& condition) = 0;
  /// The selected condition: the last set_condition's (the constructor's before any), i.e. the
  /// one the next reset() uses — and the current episode's, unless set_condition was called
  /// during it. So an env reports the condition it was configured with before its first reset.
  virtual const std::string& condition() const = 0;

  /// The ground-truth SCM (DESIGN.md §3 spec format) of condition(): the SCM that generates the
  /// episodes reset from now on; nullopt for envs without one (calibration envs).
  virtual std::optional<nlohmann::json> ground_truth_scm() const { return std::nullopt; }
  /// Current value of every SCM variable, in the order of ground_truth_scm()["variables"].
  virtual Eigen::VectorXd scm_values() const { return {}; }
  /// The observation that an assignment of the SCM variables (same order) would produce.
  virtual Eigen::VectorXd observe(const Eigen::VectorXd& scm_values) const;
  /// The SCM variables an agent can read off the raw observation `obs` alone, by name: its sensor
  /// readings, inverted where a reading measures a function of one variable (e.g. a visibility
  /// reading gives the fog density). It uses nothing but `obs` and the env's fixed parameters —
  /// the same code runs on a robot — so it gives the same answer on an env that was never reset.
  /// The decision-time screen completes the rest from the SCM (scm::complete_assignment).
  /// Empty for envs without an SCM.
  virtual std::map<std::string, double> read_observation(const Eigen::VectorXd& /*obs*/) const { return {}; }
  /// The env designer's reference controller for the current state (the action mechanism of
  /// the ground-truth SCM), or nullopt when the env has none.
  virtual std::optional<Eigen::VectorXd> reference_action() const { return std::nullopt; }

  /// A hash of the full simulator state (determinism tests).
  virtual std::uint64_t state_hash() const = 0;
  /// An independent copy in the same state.
  virtual std::unique_ptr<Env> clone() const = 0;
};

/// The actions (one per row, one column per dimension) as the env executes them: each continuous
/// dimension clipped to its declared bounds; discrete actions unchanged.
Eigen::MatrixXd clip_actions(const EnvSpec& spec, Eigen::MatrixXd actions);
/// clip_actions in place (the training loop's buffer, without an allocation).
void clip_actions_in_place(const EnvSpec& spec, Eigen::MatrixXd& actions);

/// Does nothing when `spec` declares `condition`; otherwise throws InputError naming
/// /env/condition and listing the declared conditions. Env adapters call it in set_condition.
void require_condition(const EnvSpec& spec, const std::string& condition);

/// Builds an env from its JSON options (the config's /env/options object, may be empty).
/// A factory reports a bad option as InputError("", "/key", "what was expected"); make_env
/// re-throws it with the config file and the full pointer (/env/options/key).
using EnvFactory = std::function<std::unique_ptr<Env>(const nlohmann::json& options)>;

/// A factory's readers of its options, so that every env checks them alike. Each throws
/// InputError("", "/key", expected) when `options[key]` is not what it should be.
/// The string option `key`, or `fallback` when absent.
std::string string_option(const nlohmann::json& options, const std::string& key, const std::string& fallback,
                          const std::string& expected);
/// The finite number option `key` in [lo, hi], or std::nullopt when absent.
std::optional<double> number_option(const nlohmann::json& options, const std::string& key, double lo, double hi,
                                    const std::string& expected);

/// Registers a factory under `name`; envs call this from a static registrar in their family.
bool register_env(const std::string& name, EnvFactory factory, std::string description);
/// Throws InputError(file, pointer, "a registered env name (got ...; one of: ...)") unless `name` is registered.
void require_registered_env(const std::string& name, const std::string& file, const std::string& pointer);

/// Creates a registered env; throws InputError(file, pointer, "one of: ...") for an unknown name.
std::unique_ptr<Env> make_env(const std::string& name, const nlohmann::json& options = {},
                              const std::string& file = "<command line>",
                              const std::string& pointer = "/env/name");
/// Registered names with their one-line descriptions, sorted by name.
std::vector<std::pair<std::string, std::string>> registered_envs();

}  // namespace cpo::rl
