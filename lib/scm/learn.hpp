#pragma once
/// Structure learning: the graph of an SCM from a data table (`cpo-scm learn`, `/cpo/scm =
/// discovered`). NOTEARS for linear SEMs (Zheng, Aragam, Ravikumar & Xing 2018): min over W of
/// 1/(2n)‖X − XW‖² + λ1‖W‖₁ subject to h(W) = tr(e^{W∘W}) − d = 0, by the augmented Lagrangian
/// with W = W⁺ − W⁻ (W± ≥ 0) and a bounded quasi-Newton inner solver; background knowledge as
/// forbidden edges (bounds fixed at 0) and required edges (kept, unpenalized, in h). The
/// mechanisms of the learned graph are then fit by scm::fit. NOTEARS-MLP (Zheng, Dan, Aragam,
/// Ravikumar & Xing 2020; learn_mlp.cpp): one MLP per variable on the nn engine, the L2 norms of
/// the first layer's weights per input as the adjacency, the same h on them, the same driver.
/// docs/scm-format.md "Learning a graph".
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "scm/fit.hpp"
#include "scm/scm.hpp"
#include "scm/table.hpp"

namespace cpo::scm {

/// A box-constrained quasi-Newton minimizer in the style of L-BFGS-B (Byrd, Lu, Nocedal & Zhu
/// 1995): limited-memory BFGS directions on the variables not held at a bound, a projected
/// backtracking (Armijo) line search, and scipy's stopping rules (projected-gradient max-norm,
/// relative reduction of f).
struct BoundedLbfgsOptions {
  int memory = 10;                      ///< (s, y) pairs kept (scipy's maxcor)
  int max_iterations = 15000;           ///< scipy's maxiter
  double pgtol = 1e-5;                  ///< stop when max |projected gradient| <= pgtol
  double ftol = 2.220446049250313e-09;  ///< stop when (f_k − f_k+1) / max(|f_k|, |f_k+1|, 1) <= ftol
};
struct BoundedLbfgsResult {
  Eigen::VectorXd x;
  double f = 0.0;
  int iterations = 0;
  int evaluations = 0;
  bool converged = false;  ///< a stopping rule held (not max_iterations or a failed line search)
};
/// f(x, gradient) returns the value and writes the gradient. `lower`/`upper` may be ±infinity;
/// lower == upper fixes a variable. x0 is projected onto the box first.
BoundedLbfgsResult minimize_bounded(const std::function<double(const Eigen::VectorXd&, Eigen::VectorXd&)>& f,
                                    const Eigen::VectorXd& x0, const Eigen::VectorXd& lower,
                                    const Eigen::VectorXd& upper, const BoundedLbfgsOptions& options = {});

/// h(W) = tr(exp(W∘W + R)) − d and (when `gradient` is non-null) its gradient 2·exp(W∘W + R)ᵀ∘W.
/// R (0/1, or empty for none) is the adjacency of the required edges: they take part in
/// acyclicity at full strength whatever their weight. h = 0 iff W's graph with R is acyclic.
double notears_acyclicity(const Eigen::MatrixXd& w, Eigen::MatrixXd* gradient, const Eigen::MatrixXd& required = {});
/// h on a nonnegative matrix directly: tr(exp(A + R)) − d and (when `gradient` is non-null)
/// d h / d A = exp(A + R)ᵀ. notears_acyclicity(W) is this at A = W∘W.
double trace_exp_acyclicity(const Eigen::MatrixXd& a, Eigen::MatrixXd* gradient, const Eigen::MatrixXd& required = {});
/// The least-squares loss 1/(2n)‖X − XW‖²_F computed from S = XᵀX/n as ½ tr((I−W)ᵀ S (I−W)),
/// and its gradient −S(I − W).
double notears_loss(const Eigen::MatrixXd& covariance, const Eigen::MatrixXd& w, Eigen::MatrixXd* gradient);

struct NotearsOptions {
  double lambda1 = 0.1;     ///< L1 weight (the reference implementation's example value)
  double threshold = 0.3;   ///< edges with |W_ij| below this are dropped (required edges never)
  int max_outer = 100;      ///< dual ascent steps
  double h_tol = 1e-8;      ///< stop when h(W) <= h_tol
  double rho_max = 1e16;    ///< stop when the penalty reaches this
  /// The reference centres each column only; true also scales it to unit variance (the
  /// threshold then applies to standardized weights).
  bool standardize = false;
  BoundedLbfgsOptions inner;
};

/// NOTEARS-MLP's own settings beside the shared ones. Defaults are the reference's example
/// (notears/nonlinear.py): hidden [10], λ1 = λ2 = 0.01.
struct NotearsMlpOptions {
  static NotearsOptions mlp_defaults() {
    NotearsOptions options;
    options.lambda1 = 0.01;
    return options;
  }
  NotearsOptions notears = mlp_defaults();  ///< λ1 (0.01) on the first layer, threshold (on its L2 norms), driver
  std::vector<int> hidden = {10};  ///< hidden widths of each variable's network (sigmoid after each)
  double lambda2 = 0.01;           ///< ½λ2 · squared L2 norm of every weight (not the biases)
  std::uint64_t seed = 1;          ///< the networks' initialization
};

/// Background knowledge over the d columns, as (from, to) column indices.
struct EdgeConstraints {
  std::vector<std::pair<int, int>> forbidden;
  std::vector<std::pair<int, int>> required;  ///< must be acyclic (the caller checks and names it)
};

struct NotearsResult {
  Eigen::MatrixXd weights;  ///< W(i, j) = weight of i -> j (notears-mlp: its first-layer L2 norm) after thresholding: an acyclic graph
  Eigen::MatrixXd raw;      ///< the solution before thresholding
  double h = 0.0;           ///< h(raw)
  double rho = 0.0;         ///< the final penalty
  int outer_iterations = 0;
  int inner_iterations = 0;  ///< quasi-Newton iterations over all subproblems
  /// Edges that survived the threshold but closed a cycle (h is only ~0, not 0): the weakest
  /// non-required edge of each cycle is dropped until the graph is acyclic.
  std::vector<std::pair<int, int>> broken;
};

/// NOTEARS-linear on the rows x d matrix `data` (columns are centred, and scaled when asked).
/// Deterministic. std::invalid_argument for fewer than 2 rows or bad constraint indices.
NotearsResult notears_linear(const Eigen::MatrixXd& data, const NotearsOptions& options,
                             const EdgeConstraints& constraints = {});

/// NOTEARS-MLP on the rows x d matrix `data` (preprocessed as notears_linear does). Variable j
/// is predicted by x·W1_jᵀ + b1_j → sigmoid → (per-variable linear layers, sigmoid between) → 1
/// output; W1 = W1⁺ − W1⁻ with W1± ≥ 0 (the column of x_j itself and forbidden inputs fixed
/// at 0). Minimizes 1/(2n)‖X − f(X)‖² + ½λ2 Σ‖weights‖² + λ1 Σ(W1⁺ + W1⁻) subject to
/// h(A) = tr(e^A) − d = 0 with A(i, j) = Σ_k W1_j(k, i)², by the same augmented Lagrangian and
/// inner solver as notears_linear. `weights`/`raw` hold √A(i, j) (the L2 norm over the hidden
/// units of the input i of variable j's network), thresholded and made acyclic as the linear
/// method does. Deterministic for a given options.seed.
NotearsResult notears_mlp(const Eigen::MatrixXd& data, const NotearsMlpOptions& options,
                          const EdgeConstraints& constraints = {});

/// The augmented-Lagrangian driver both methods share (the reference's dual ascent): minimize
/// score(x) + ½ρh(x)² + αh(x) over the box [lower, upper] by minimize_bounded from the previous
/// solution, ρ ×10 until h falls below a quarter of its last value, then α += ρh; stop at
/// h ≤ h_tol, ρ ≥ rho_max or max_outer steps. `score` and `acyclicity` return their value and
/// write their gradient in x (acyclicity's only when the pointer is non-null).
struct AugmentedLagrangianResult {
  Eigen::VectorXd x;
  double h = 0.0;
  double rho = 0.0;
  int outer_iterations = 0;
  int inner_iterations = 0;
};
AugmentedLagrangianResult augmented_lagrangian(
    const std::function<double(const Eigen::VectorXd&, Eigen::VectorXd&)>& score,
    const std::function<double(const Eigen::VectorXd&, Eigen::VectorXd*)>& acyclicity, const Eigen::VectorXd& x0,
    const Eigen::VectorXd& lower, const Eigen::VectorXd& upper, const NotearsOptions& options);

/// How an estimated graph compares with the truth, as NOTEARS's count_accuracy counts: SHD =
/// extra + missing adjacencies + reversed edges (structural_hamming_distance), TPR = correctly
/// oriented edges / true edges, FDR = (reversed + extra) / predicted edges.
struct GraphAccuracy {
  int shd = 0;
  double tpr = 0.0;
  double fdr = 0.0;
  int true_edges = 0;
  int predicted_edges = 0;
  int reversed = 0;
  int extra = 0;    ///< predicted adjacencies absent from the truth
  int missing = 0;  ///< true adjacencies not predicted
};
GraphAccuracy graph_accuracy(const std::vector<Edge>& truth, const std::vector<Edge>& estimate);

enum class LearnMethod { notears, notears_mlp };
/// "notears" | "notears-mlp"; nullopt for anything else (callers name the flag or JSON path).
std::optional<LearnMethod> learn_method_from_name(const std::string& name);
std::string to_string(LearnMethod method);

/// What `cpo-scm learn` asks for.
struct LearnOptions {
  LearnMethod method = LearnMethod::notears;
  NotearsOptions notears;  ///< the linear method's settings
  NotearsMlpOptions mlp;   ///< notears-mlp's (its own λ1, threshold and driver settings)
  /// notears-mlp: declare an mlp mechanism (hidden = mlp.hidden, tanh) for every continuous
  /// variable with parents, so scm::fit fits nonlinear mechanisms; false fits linear ones.
  bool mlp_mechanisms = true;
  /// "FROM->TO" with FROM and TO columns of the data or "*" (every column), e.g. "*->district"
  /// (nothing causes district). A forbidden edge's weight is held at 0.
  std::vector<std::string> forbid;
  std::vector<std::string> require;  ///< "FROM->TO" (no wildcards); must not form a cycle
  FitOptions fit;
  /// false (what /cpo/scm = discovered uses): a constant column is kept without edges instead of
  /// being refused.
  bool strict = true;
};

struct LearnResult {
  Scm scm;                 ///< the learned graph with fitted mechanisms and the template's roles
  NotearsResult notears;
  std::vector<std::string> constant;           ///< constant columns kept without edges (strict = false)
  std::vector<std::string> not_in_template;    ///< columns the role template does not declare (observed)
  std::vector<std::string> template_only;      ///< template variables without a column (left out)
  std::vector<FitSummary> fit;
};

/// Learns the graph over the columns of `data` (in their order) by options.method and fits its
/// mechanisms.
/// `roles`: a template spec whose variables lend kind, role, bounds and units to the columns of
/// the same name. Bad input is InputError: fewer rows than columns or a constant column
/// (`data_file`, "line 2" / "column NAME"), an unknown name, a bad "FROM->TO", an edge both
/// forbidden and required, or a cycle among the required edges ("<command line>", "--forbid" /
/// "--require").
LearnResult learn_scm(const Table& data, const std::optional<Scm>& roles, const LearnOptions& options,
                      const std::string& data_file);

}  // namespace cpo::scm
