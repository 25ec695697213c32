#include "scm/estimate.hpp"

#include <cmath>
#include <map>

#include "core/error.hpp"
#include "scm/fit.hpp"
#include "scm/graph.hpp"

namespace cpo::scm {

namespace {

constexpr double kSameValue = 1e-9;  // discrete values are read from CSV text: compare loosely

/// Rows whose treatment equals `value`.
std::vector<Eigen::Index> rows_with(const Eigen::VectorXd& treatment, double value) {
  std::vector<Eigen::Index> rows;
  for (Eigen::Index r = 0; r < treatment.size(); ++r)
    if (std::abs(treatment(r) - value) <= kSameValue) rows.push_back(r);
  return rows;
}

/// Σ_z P(z) E[Y | T = t, Z = z], or NaN when some stratum has no row with T = t.
double stratified(const Eigen::VectorXd& t, const Eigen::VectorXd& y, const Eigen::MatrixXd& z, double value) {
  struct Stratum {
    Eigen::Index rows = 0, treated = 0;
    double treated_sum = 0.0;
  };
  std::map<std::vector<double>, Stratum> strata;
  for (Eigen::Index r = 0; r < y.size(); ++r) {
    std::vector<double> key;
    for (Eigen::Index c = 0; c < z.cols(); ++c) key.push_back(z(r, c));
    Stratum& stratum = strata[key];
    ++stratum.rows;
    if (std::abs(t(r) - value) <= kSameValue) {
      ++stratum.treated;
      stratum.treated_sum += y(r);
    }
  }
  double total = 0.0;
  for (const auto& [key, stratum] : strata) {
    if (stratum.treated == 0) return std::nan("");
    total += static_cast<double>(stratum.rows) / static_cast<double>(y.size()) *
             (stratum.treated_sum / static_cast<double>(stratum.treated));
  }
  return total;
}

/// Least squares of Y on [T, Z, T·Z, 1], predictions at T = t averaged over all rows.
double regression_adjusted(const Eigen::VectorXd& t, const Eigen::VectorXd& y, const Eigen::MatrixXd& z, double value) {
  auto design = [&](const Eigen::VectorXd& treatment) {
    Eigen::MatrixXd x(y.size(), 1 + 2 * z.cols());
    x.col(0) = treatment;
    x.middleCols(1, z.cols()) = z;
    x.rightCols(z.cols()) = z.array().colwise() * treatment.array();
    return x;
  };
  const Eigen::VectorXd beta = least_squares(design(t), y);
  const Eigen::MatrixXd at_value = design(Eigen::VectorXd::Constant(y.size(), value));
  return (at_value * beta.head(at_value.cols())).mean() + beta(at_value.cols());
}

}  // namespace

AdjustedEstimate backdoor_estimate(const Scm& graph, const Table& data, const std::string& treatment, double value,
                                   const std::string& outcome, const std::string& scm_file,
                                   const std::string& data_file) {
  const int t_index = require_variable(graph, treatment, scm_file, "--treatment");
  require_variable(graph, outcome, scm_file, "--outcome");
  const std::optional<std::vector<std::string>> set = adjustment_set(graph, treatment, outcome);
  if (!set)
    throw InputError(scm_file, "--treatment",
                     "a treatment whose effect on \"" + outcome +
                         "\" is identifiable by back-door adjustment (no set of non-latent variables blocks every "
                         "back-door path from \"" + treatment + "\")");
  std::vector<std::string> required = *set;
  required.push_back(treatment);
  required.push_back(outcome);
  for (const std::string& name : required)
    if (data.column(name) < 0) throw InputError(data_file, "line 1", "a column named \"" + name + "\"");

  const Eigen::VectorXd t = data.values.col(data.column(treatment));
  const Eigen::VectorXd y = data.values.col(data.column(outcome));
  Eigen::MatrixXd z(data.values.rows(), static_cast<Eigen::Index>(set->size()));
  bool all_discrete = is_discrete(graph.variables[static_cast<std::size_t>(t_index)].kind);
  for (std::size_t i = 0; i < set->size(); ++i) {
    z.col(static_cast<Eigen::Index>(i)) = data.values.col(data.column((*set)[i]));
    all_discrete = all_discrete && is_discrete(graph.variables[static_cast<std::size_t>(variable_index(graph, (*set)[i]))].kind);
  }

  AdjustedEstimate result;
  result.adjustment_set = *set;
  const bool discrete_treatment = is_discrete(graph.variables[static_cast<std::size_t>(t_index)].kind);
  if (discrete_treatment) {
    const std::vector<Eigen::Index> treated = rows_with(t, value);
    if (treated.empty())
      throw InputError(data_file, "column \"" + treatment + "\"", "rows with " + treatment + " = " + std::to_string(value));
    double sum = 0.0;
    for (const Eigen::Index r : treated) sum += y(r);
    result.naive = sum / static_cast<double>(treated.size());
  } else {
    const Eigen::VectorXd line = least_squares(t, y);
    result.naive = line(0) * value + line(1);
  }
  result.estimate = all_discrete ? stratified(t, y, z, value) : std::nan("");
  result.method = "stratification";
  if (std::isnan(result.estimate)) {
    result.estimate = regression_adjusted(t, y, z, value);
    result.method = "regression";
  }
  return result;
}

}  // namespace cpo::scm
