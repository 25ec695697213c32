#pragma once
/// Interventional effects estimated from observational data by back-door adjustment.
#include <string>
#include <vector>

#include "scm/scm.hpp"
#include "scm/table.hpp"

namespace cpo::scm {

/// E[Y | do(T = t)] from data, beside the naive E[Y | T = t] (their difference is the bias that
/// confounding causes).
struct AdjustedEstimate {
  double estimate = 0.0;                  ///< back-door adjusted E[Y | do(T = t)]
  double naive = 0.0;                     ///< E[Y | T = t] in the data
  std::vector<std::string> adjustment_set;
  std::string method;                     ///< "stratification" or "regression"
};

/// Estimates E[outcome | do(treatment = value)] from `data` (aligned to `graph`) with the minimal
/// back-door set of adjustment_set(). Discrete treatment and adjustment variables: stratification,
/// Σ_z P(z) E[Y | T = t, z] (each stratum must contain rows with T = t, otherwise regression is
/// used). Otherwise: regression adjustment, least squares of Y on [1, T, Z, T·Z] averaged over
/// the data with T = t. The naive estimate is the mean of Y over rows with T = t (discrete T) or
/// the least-squares line of Y on T at t (continuous T).
/// InputError(scm_file, "--treatment", ...) when the effect is not identifiable by back-door
/// adjustment; InputError(data_file, ...) for missing columns or no rows with T = t.
AdjustedEstimate backdoor_estimate(const Scm& graph, const Table& data, const std::string& treatment, double value,
                                   const std::string& outcome, const std::string& scm_file,
                                   const std::string& data_file);

}  // namespace cpo::scm
