#pragma once
/// Learning an SCM's mechanisms for a given graph from a data table.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/rng.hpp"
#include "scm/scm.hpp"
#include "scm/table.hpp"

namespace cpo::scm {

/// How mechanisms are fit. The type of each variable's mechanism is the one the spec declares;
/// undeclared ones are `threshold` for binary variables and `linear` otherwise.
struct FitOptions {
  std::vector<int> mlp_hidden = {32, 32};  ///< mlp widths when the spec gives no "hidden"
  int mlp_epochs = 200;                    ///< passes over the data for each mlp
  int mlp_batch_size = 256;                ///< rows per Adam step
  double mlp_learning_rate = 3e-3;         ///< Adam step size
  std::uint64_t seed = kDefaultSeed;       ///< mlp initialization and minibatch order
};

/// What fitting found for one variable.
struct FitSummary {
  std::string variable;
  std::string type;           ///< mechanism type fit
  double residual_sd = 0.0;   ///< standard deviation of the residuals (variable's units)
  double r_squared = 0.0;     ///< share of the variance explained
};

struct FitResult {
  Scm scm;                          ///< the graph with the fitted mechanisms
  std::vector<FitSummary> summary;  ///< one entry per fitted variable, in variable order
};

/// Fits a mechanism for every variable that has a column in `data` together with all of its
/// parents: linear (and the score of threshold) by least squares, product by its least-squares
/// scale, mlp by Adam on the squared error; the noise becomes gaussian with the residual sd
/// (threshold: uniform on [0, 1] around the least-squares linear probability model, so that
/// P(X = 1 | pa) = the fitted score). A custom mechanism keeps its function; only its noise is
/// fit. Variables without data keep the spec's mechanism; one without a mechanism and without
/// data for it or its parents is InputError(data_file, "line 1", "a column ...").
/// `data` must be aligned to the SCM (align_to_scm).
FitResult fit(const Scm& graph, const Table& data, const FitOptions& options, const std::string& data_file);

/// A column of x whose standard deviation is at most this share of its mean's magnitude (or 0)
/// is constant to least_squares.
inline constexpr double kConstantColumnTolerance = 1e-9;
/// least_squares' rank threshold on the standardized design (Eigen's CompleteOrthogonalDecomposition:
/// a pivot below this share of the largest one counts as 0).
inline constexpr double kRankTolerance = 1e-8;

/// Least-squares fit of y on [x, 1]: coefficients (x.cols()) followed by the intercept. The
/// minimum-norm solution on the centred, standardized columns (numpy.linalg.lstsq's answer with
/// rcond = kRankTolerance): a constant column gets coefficient 0 and exactly collinear columns
/// share their effect, instead of the huge, cancelling coefficients an ill-conditioned solve
/// gives (which an intervention off the data's manifold turns into 1e8-sized outcomes). On
/// full-rank data it is ordinary least squares.
Eigen::VectorXd least_squares(const Eigen::MatrixXd& x, const Eigen::VectorXd& y);

}  // namespace cpo::scm
