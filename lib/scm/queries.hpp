#pragma once
/// The queries of cpo-scm (docs/scm-format.md "Operations"), one function per subcommand: each
/// takes its options as given on the command line (spec and data files, "X=x,Y=y" assignments,
/// comma-separated names), runs the query, writes the files it is asked to, and returns its
/// JSON document and its report in words. Bad values are InputError("<command line>", "--flag",
/// ...) naming the flag; bad files name the file. (`export`, which needs an env, is
/// rl::export_ground_truth.)
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/json.hpp"
#include "core/rng.hpp"
#include "scm/fit.hpp"

namespace cpo::scm {

/// What a query found.
struct QueryResult {
  json document;  ///< printed with --json
  /// The report in words (ending with a newline), printed without --json; nullopt when the
  /// document is the output either way.
  std::optional<std::string> text;
};

/// validate: checks the spec (and that it has the roles of `require`, comma-separated) and
/// summarizes it: {"valid", "name", "variables", "edges", "mechanisms", "simulable"}.
struct ValidateQuery {
  std::string scm;      ///< spec file (--scm)
  std::string require;  ///< roles the spec must contain, e.g. "action,reward" (--require)
};
QueryResult validate_query(const ValidateQuery& query);

/// sample: `rows` rows by ancestral sampling into the CSV file `out`: {"rows", "out", "seed", "means"}.
struct SampleQuery {
  std::string scm;
  long long rows = 1000;  ///< --n
  std::string out;
  std::uint64_t seed = kDefaultSeed;
};
QueryResult sample_query(const SampleQuery& query);

/// do: E[outcome | do(set, shift)] by simulation, or from `data` by back-door adjustment (one
/// hard intervention): {"outcome", "set", "estimate", "method", and "standard_error" and
/// "samples" (simulation) or "naive" and "adjustment_set" (data)}.
struct DoQuery {
  std::string scm;
  std::vector<std::string> set;    ///< hard interventions "X=x[,Y=y]" (--set, repeatable)
  std::vector<std::string> shift;  ///< shift interventions "X=δ" (--shift; simulation only)
  std::string data;                ///< CSV table: estimate by back-door adjustment instead of simulating
  std::string outcome;
  long long samples = 100000;      ///< simulated rows
  std::uint64_t seed = kDefaultSeed;
};
QueryResult do_query(const DoQuery& query);

/// counterfactual: E[outcome had `set` held | evidence] by abduction-action-prediction:
/// {"outcome", "estimate", "sd", "method"}.
struct CounterfactualQuery {
  std::string scm;
  std::vector<std::string> evidence;  ///< observed values "X=x[,Y=y]" (--evidence, repeatable)
  std::vector<std::string> set;       ///< counterfactual interventions "T=t[,..]"
  std::string outcome;
  int samples = 10000;                ///< noise draws for the variables the evidence leaves free
  std::uint64_t seed = kDefaultSeed;
};
QueryResult counterfactual_query(const CounterfactualQuery& query);

/// adjust: a minimal back-door adjustment set: {"treatment", "outcome", "identifiable", "adjustment_set"}.
struct AdjustQuery {
  std::string scm;
  std::string treatment;
  std::string outcome;
};
QueryResult adjust_query(const AdjustQuery& query);

/// dsep: whether X and Y are d-separated given Z (each comma-separated names): {"d_separated"}.
struct DsepQuery {
  std::string scm;
  std::string x, y;
  std::string given;  ///< "" = the empty set
};
QueryResult dsep_query(const DsepQuery& query);

/// fit: the graph's mechanisms fit from the CSV table `data`, written to `out`:
/// {"out", "rows", "fitted": [{"variable", "type", "residual_sd", "r_squared"}, ...]}.
struct FitQuery {
  std::string scm;  ///< the graph (--scm or --graph)
  std::string data;
  std::string out;
  FitOptions fit;   ///< epochs, learning rate, seed
};
QueryResult fit_query(const FitQuery& query);

/// learn: a graph learned from the CSV table `data` by NOTEARS or NOTEARS-MLP (scm/learn.hpp),
/// its mechanisms fit, written to `out` as a spec: {"out", "method", "rows", "variables",
/// "edges", "lambda1", "threshold", "standardize", "h", "rho", "outer_iterations",
/// "inner_iterations", "broken_cycles", "not_in_template", "template_only", notears-mlp also
/// "hidden" and "lambda2", "accuracy" (with `truth`: {"shd", "tpr", "fdr", "true_edges",
/// "predicted_edges", "reversed", "extra", "missing"})}.
struct LearnQuery {
  std::string data;
  std::string method = "notears";    ///< notears | notears-mlp
  std::optional<double> lambda1;     ///< default: 0.1 for notears, 0.01 for notears-mlp (the reference's)
  double threshold = 0.3;
  bool standardize = false;          ///< scale columns to unit variance (the reference only centres)
  std::vector<int> hidden;           ///< notears-mlp: hidden widths (default [10])
  std::optional<double> lambda2;     ///< notears-mlp: L2 weight (default 0.01)
  std::vector<std::string> forbid;   ///< "FROM->TO" (repeatable; "*" = every column)
  std::vector<std::string> require;  ///< "FROM->TO" (repeatable)
  std::string roles;                 ///< template spec whose variables lend kind/role/bounds/units
  std::string truth;                 ///< a spec whose graph the result is scored against ("" = none)
  std::string out;
  std::uint64_t seed = kDefaultSeed;  ///< notears-mlp's initialization; the mechanisms' fit
};
QueryResult learn_query(const LearnQuery& query);

/// perturb: a misspecified copy of the spec written to `out`: {"kind", "magnitude", "seed",
/// "out", "reversed", "removed", "added", "omitted", "thresholded"}.
struct PerturbQuery {
  std::string scm;
  std::string kind;  ///< edges | omit_confounder | functional_form
  double magnitude = 0.0;
  std::string out;
  std::uint64_t seed = kDefaultSeed;
};
QueryResult perturb_query(const PerturbQuery& query);

}  // namespace cpo::scm
