#pragma once
/// cpo-sensitivity: how CPO degrades when its SCM is wrong (the paper's Table 5 and Figure 2).
///
/// For every SCM error and seed, the env's ground-truth SCM (in the config's condition) is
/// perturbed with scm::perturb, written into the run as scm.json, and CPO trains with
/// /cpo/scm = expert:<that file> and everything else from the config; the run is then evaluated
/// (eval::evaluate_run: deterministic episodes, CFS always against the env's ground-truth SCM of
/// the condition evaluated, never against the perturbed SCM) in every condition asked for.
/// The errors (rows):
///   none                 the true SCM (the baseline of the failure rate increase)
///   edges[:F]            a fraction F (default 0.3) of the edges each reversed, removed or added
///   omit_confounder[:F]  latent common causes dropped and marginalized into their children:
///                        one (the default) or a fraction F of them
///   functional_form[:F]  a fraction F (default 1: all) of the linear mechanisms made binary
/// A zero fraction is the true SCM, so edges:0 is the row none. A perturbation CPO cannot use
/// (rl::check_cpo_scm: an action variable per action feature, a reward caused by the action, a
/// mechanism between them) or that scm::perturb cannot make is redrawn with the next
/// perturbation seed; the redraws are counted.
///
/// Layout of OUT:
///   experiment.json           what every run shares (the config, steps, episodes): a continued
///                             experiment must match it
///   runs/<error>/seed-<s>/    a run directory (rl::start_training) plus scm.json (its SCM),
///                             perturbation.json (what changed, the perturbation seed, the
///                             redraws, SHD, back-door identification) and eval-<condition>.json
///   table5.md, table5.csv, table5.json, figure2.csv, figure2.png
/// The same call on the same OUT continues a killed experiment: finished runs are reused, a run
/// killed in training resumes from its last checkpoint (rl::resume_training), missing
/// evaluations are made. Errors, seeds and conditions may change between calls (each run is
/// keyed by its error and seed); the config, steps and episodes may not.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/app.hpp"
#include "core/json.hpp"
#include "eval/comparison.hpp"
#include "rl/env.hpp"
#include "scm/perturb.hpp"

namespace cpo::eval {

/// One SCM error: a perturbation kind and its fraction, or none (the true SCM).
struct ScmError {
  std::optional<scm::PerturbKind> kind;  ///< nullopt: none
  /// The fraction of the kind (edges: of the edges; functional_form: of the linear mechanisms;
  /// omit_confounder: of the latent common causes, nullopt meaning exactly one).
  std::optional<double> magnitude;

  /// "none", "edges:0.3", "omit_confounder", "omit_confounder:0.5", "functional_form",
  /// "functional_form:0.5": the canonical text, which parse_scm_error reads back.
  std::string label() const;
  /// The run directory name: the label with ':' as '-'.
  std::string directory() const;
  /// What the magnitude means, for the tables ("30% of the edges", "1 latent common cause").
  std::string description() const;
  bool operator==(const ScmError&) const = default;
};

/// The default rows: none, edges:0.3, omit_confounder, functional_form.
std::vector<ScmError> default_scm_errors();

/// Parses "none", "edges[:F]", "omit_confounder[:F]" or "functional_form[:F]" with F in [0, 1]
/// ((0, 1] for omit_confounder); InputError(option, text, ...) otherwise.
ScmError parse_scm_error(const std::string& text, const std::string& option = "--errors");

/// The rows of an experiment: `errors`, then edges:F for each of `magnitudes` (InputError
/// ("--magnitudes", ...) outside [0, 1]), duplicates dropped, none first (added when missing:
/// it is the baseline).
std::vector<ScmError> experiment_rows(const std::vector<ScmError>& errors, const std::vector<double>& magnitudes);

/// The back-door identification of one action's effect on the reward.
struct ActionIdentification {
  std::string action;
  /// A minimal back-door set in the perturbed graph (scm::adjustment_set); nullopt: the effect is
  /// not identifiable by back-door adjustment there.
  std::optional<std::vector<std::string>> adjustment_set;
  bool valid_in_truth = false;  ///< that set is a back-door set in the true graph too
};

/// The SCM one run trains with, and how it differs from the true one (perturbation.json).
struct ScmPerturbation {
  ScmError error;
  scm::PerturbResult result;        ///< the SCM and what changed (the true SCM for none)
  double magnitude = 0.0;           ///< the fraction given to scm::perturb
  std::uint64_t perturb_seed = 0;   ///< the seed of the accepted draw
  int redraws = 0;                  ///< draws rejected before it
  std::vector<std::string> rejected;  ///< why (the first few)
  int shd = 0;                      ///< structural Hamming distance to the true graph
  std::vector<ActionIdentification> identification;  ///< per action variable, in SCM order

  /// Every action's effect on the reward is identifiable by back-door adjustment.
  bool identified() const;
  /// "7 reversed, 6 removed, 7 added", "omitted district", "3 of 25 made binary", "—".
  std::string changes() const;
};

/// At most this many draws per run before the error is refused.
inline constexpr int kMaxPerturbationDraws = 64;

/// The perturbation seed of draw `draw` (0-based) of run seed `seed`: seed + draw · 2^32, so the
/// first draw is `cpo-scm perturb --seed <seed>` and redraws never meet another run's seeds.
std::uint64_t perturbation_seed(std::uint64_t seed, int draw);

/// Draws the SCM of `error` for run `seed` from `truth` (the env's ground truth, on an env with
/// `spec`): perturbation seeds perturbation_seed(seed, 0), (seed, 1), ... until scm::perturb
/// succeeds and rl::check_cpo_scm accepts the result. InputError("--errors", label, ...) when
/// kMaxPerturbationDraws draws fail, or omit_confounder has no latent common cause to drop.
ScmPerturbation draw_perturbation(const scm::Scm& truth, const rl::EnvSpec& spec, const ScmError& error,
                                  std::uint64_t seed);

/// perturbation.json: {"error", "kind", "magnitude", "perturb_seed", "redraws", "rejected",
/// "shd", "identified", "identification": [{"action", "adjustment_set" (null: none),
/// "valid_in_truth"}], "reversed", "removed", "added", "omitted", "thresholded"}.
json perturbation_to_json(const ScmPerturbation& perturbation);

/// One run of the experiment with its evaluation documents (one per condition).
struct SensitivityRun {
  ScmPerturbation perturbation;
  std::uint64_t seed = 0;
  std::string dir;
  std::vector<EvalDocument> evaluations;
};

/// What the experiment is.
struct SensitivityDesign {
  std::string env;
  std::string config_file;
  std::string condition;                ///< the config's (training) condition
  std::vector<std::string> conditions;  ///< evaluated, the training condition first
  std::vector<ScmError> errors;         ///< the rows, none first
  std::vector<std::uint64_t> seeds;
  std::int64_t steps = 0;               ///< per run
  int episodes = 0;                     ///< per evaluation
};

/// One (error, condition) cell of the table. Failure rate = 1 − success rate (collisions and
/// timeouts); its increase = mean failure rate / the none row's − 1 in the same condition
/// (undefined for none, or when none never fails).
struct SensitivityCell {
  std::string condition;
  Summary returns, cfs, failure_rate, return_kept;
  double failure_rate_increase = kUndefinedStatistic;
  WelchResult return_vs_none, cfs_vs_none, failure_rate_vs_none;  ///< error − none (NaN for none)
};

struct SensitivityRow {
  ScmError error;
  std::vector<SensitivityCell> cells;  ///< per design condition
  std::vector<double> shd_values;      ///< per run
  Summary shd;
  int runs = 0;
  int identified_runs = 0;             ///< runs whose every action effect is identifiable
  /// Per action: runs in which its effect is identifiable, and in which the set is valid in the
  /// true graph as well.
  std::vector<std::pair<std::string, int>> identified_per_action, valid_in_truth_per_action;
  int redraws = 0;                     ///< over the row's runs
};

struct SensitivityTable {
  SensitivityDesign design;
  std::vector<SensitivityRow> rows;
  std::vector<SensitivityRun> runs;
  json paper;  ///< the paper's numbers (configs/paper/table5.json), or null
};

/// The metric keys configs/paper/table5.json may give: return, cfs, failure_rate,
/// failure_rate_increase (fractions, 2.06 for the paper's 206%).
const std::vector<std::string>& paper_table5_metrics();

/// The table of `runs` (each the run of one design error and seed, with one document per design
/// condition); the statistics are eval::compare's (methods = error labels, baseline none).
/// InputError naming the run when a run's error is not a design row or a condition is missing.
SensitivityTable tabulate(const SensitivityDesign& design, std::vector<SensitivityRun> runs, json paper = nullptr);

/// table5.json: {"env", "config", "condition", "conditions", "seeds", "steps", "episodes",
/// "rows": [{"error", "kind", "magnitude", "description", "n", "shd": {summary}, "identified",
/// "identified_per_action", "valid_in_truth_per_action", "redraws", "conditions": {condition:
/// {"return", "cfs", "failure_rate", "return_kept": {"n", "mean", "sd", "ci95"},
/// "failure_rate_increase", "vs_none": {metric: {"difference", "ci95", "t", "df", "p"}}}}}],
/// "runs": [{"error", "seed", "dir", "perturbation": perturbation_to_json}], "paper"}.
json sensitivity_to_json(const SensitivityTable& table);
/// table5.md: the training condition's table with the paper's rows beside ours (labelled), the
/// shift conditions, the tests against none, and one line per run.
std::string sensitivity_markdown(const SensitivityTable& table);
/// table5.csv, one row per (source, error, condition): source,error,kind,magnitude,condition,n,
/// then mean,sd,ci95_lo,ci95_hi of return, cfs and failure_rate, failure_rate_increase,
/// failure_rate_p, shd_mean, shd_sd, identified_runs, redraws (the paper's rows: what it gives).
std::string sensitivity_csv(const SensitivityTable& table);
/// figure2.csv: one row per edge-error magnitude (none is 0) in increasing order: magnitude,n,
/// then per condition <c>:return_mean,<c>:return_ci95_lo,<c>:return_ci95_hi, the same of cfs
/// and failure_rate.
std::string figure2_csv(const SensitivityTable& table);

struct SensitivityOptions {
  std::vector<ScmError> errors = default_scm_errors();
  std::vector<double> magnitudes;        ///< edge fractions for Figure 2 (each adds edges:F)
  std::vector<std::uint64_t> seed_list;  ///< the seeds; empty: `seeds` from /train/seed on
  int seeds = 0;                         ///< 0: 5 (quick: 2)
  std::vector<std::string> conditions;   ///< empty: every condition the env declares
  std::int64_t steps = 0;                ///< per run; 0: /train/total_steps (quick: one rollout)
  int episodes = 0;                      ///< per evaluation; 0: /eval/episodes (quick: 4)
  bool quick = false;                    ///< the test suite's smoke run
  int jobs = 1;                          ///< runs trained at once (results do not depend on it)
  int threads = 1;                       ///< threads of each run
  std::filesystem::path paper;           ///< paper numbers (empty: none)
  bool paper_required = false;           ///< InputError when `paper` is missing (else: skipped)
};

/// What one call did, besides the table.
struct SensitivityResult {
  SensitivityTable table;
  int trained = 0, resumed = 0, reused = 0;  ///< runs of this call
  double seconds = 0.0;                      ///< wall time of this call
  std::filesystem::path out;
  bool figure_drawn = false;
};

/// table5.json: sensitivity_to_json plus "out", "files" {"table_md", "table_csv", "figure_csv",
/// "figure_png" (null when not drawn)} and "call" {"trained", "resumed", "reused", "seconds"}:
/// what this call did.
json sensitivity_result_to_json(const SensitivityResult& result);

/// The config of cpo-sensitivity: `common`'s --config, --set and --seed (as /train/seed),
/// resolved with the experiment schema. InputError(file, "/cpo", ...) when neither the file nor
/// a --set gives a /cpo section.
json load_sensitivity_config(const CommonOptions& common);

/// Runs (or continues) the experiment of `resolved` (read from `file`) into `out` and writes
/// table5.md/.csv/.json and figure2.csv/.png there. InputError(file, "/env/name", ...) for an env
/// without a ground-truth SCM, (file, "/cpo/lambda", ...) for λ = 0, ("--conditions", ...) for a
/// condition the env does not have, ("--steps", ...) for fewer steps than one rollout,
/// (out/experiment.json, pointer, ...) when out holds another experiment.
SensitivityResult run_sensitivity(const json& resolved, const std::string& file, const std::filesystem::path& out,
                                  const SensitivityOptions& options);

}  // namespace cpo::eval
