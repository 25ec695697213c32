#pragma once
/// What the two NOTEARS methods (learn.cpp, learn_mlp.cpp) share beside the public driver:
/// the data's preprocessing, the constraint masks and the thresholding. Internal to lib/scm.
#include <Eigen/Core>

#include "scm/learn.hpp"

namespace cpo::scm::detail {

/// Columns centred (and scaled to unit variance when options.standardize); `method` names the
/// caller in the std::invalid_argument for fewer than 2 rows.
Eigen::MatrixXd preprocess(const Eigen::MatrixXd& data, const NotearsOptions& options, const char* method);

/// 0/1 d x d adjacencies: (i, j) = 1 when i -> j is forbidden / required.
struct ConstraintMasks {
  Eigen::MatrixXd forbidden;
  Eigen::MatrixXd required;
};
/// std::invalid_argument for an index outside [0, d) or a self-loop.
ConstraintMasks constraint_masks(Eigen::Index d, const EdgeConstraints& constraints, const char* method);

/// result.raw -> result.weights: entries below `threshold` dropped (required edges never; they
/// stay as a tiny nonzero marker), then the weakest non-required edge of each remaining cycle
/// dropped (listed in result.broken) until the graph is acyclic.
void finish_graph(NotearsResult& result, const Eigen::MatrixXd& required, double threshold);

}  // namespace cpo::scm::detail
