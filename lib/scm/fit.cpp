#include "scm/fit.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numeric>

#include "core/error.hpp"
#include "core/rng.hpp"
#include "nn/optim.hpp"
#include "scm/differentiable.hpp"

namespace cpo::scm {

Eigen::VectorXd least_squares(const Eigen::MatrixXd& x, const Eigen::VectorXd& y) {
  const Eigen::Index n = x.rows(), p = x.cols();
  Eigen::VectorXd beta = Eigen::VectorXd::Zero(p + 1);
  if (n == 0) return beta;
  // Centre and scale every column; one whose spread is rounding noise next to its level (an
  // action saturated at its bound, 1 ± 1e-16) carries no information and gets no coefficient.
  const Eigen::RowVectorXd mean = x.colwise().mean();
  Eigen::MatrixXd z = x.rowwise() - mean;
  Eigen::RowVectorXd scale = (z.colwise().squaredNorm() / static_cast<double>(n)).cwiseSqrt();
  for (Eigen::Index j = 0; j < p; ++j) {
    const bool constant = !(scale(j) > kConstantColumnTolerance * std::abs(mean(j)));
    scale(j) = constant ? 0.0 : scale(j);
    z.col(j) = constant ? Eigen::VectorXd::Zero(n) : Eigen::VectorXd(z.col(j) / scale(j));
  }
  const double y_mean = y.mean();
  if (p > 0) {
    Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> solver;
    solver.setThreshold(kRankTolerance);
    solver.compute(z);
    const Eigen::VectorXd standardized = solver.solve((y.array() - y_mean).matrix());
    for (Eigen::Index j = 0; j < p; ++j) beta(j) = scale(j) > 0.0 ? standardized(j) / scale(j) : 0.0;
  }
  beta(p) = y_mean - mean.dot(beta.head(p));
  return beta;
}

namespace {

double variance(const Eigen::VectorXd& v) {
  if (v.size() < 2) return 0.0;
  return (v.array() - v.mean()).square().sum() / static_cast<double>(v.size() - 1);
}

/// Adam on the mean squared error of the network's output, minibatches in a seeded order.
void train_mlp(Mechanism& mechanism, const std::string& name, const Eigen::MatrixXd& x, const Eigen::VectorXd& y,
               const FitOptions& options, Rng& rng) {
  nn::MLPDef def;
  def.input = x.cols();
  const std::vector<int>& hidden = mechanism.hidden.empty() ? options.mlp_hidden : mechanism.hidden;
  def.hidden.assign(hidden.begin(), hidden.end());
  def.output = 1;
  def.activation = mechanism.activation;
  mechanism.hidden = hidden;
  mechanism.network = nn::MLP(name, def, rng);
  TrainableMechanism trainable = make_trainable(mechanism, name);
  const std::vector<nn::Parameter*> params = trainable.parameters();
  nn::Adam adam({.lr = options.mlp_learning_rate}, params);
  nn::Tape tape;
  const Eigen::Index n = x.rows();
  const Eigen::Index batch = std::min<Eigen::Index>(options.mlp_batch_size, n);
  std::vector<Eigen::Index> order(static_cast<std::size_t>(n));
  std::iota(order.begin(), order.end(), 0);
  Eigen::MatrixXd xb(batch, x.cols());
  Eigen::MatrixXd yb(batch, 1);
  for (int epoch = 0; epoch < options.mlp_epochs; ++epoch) {
    for (Eigen::Index i = n - 1; i > 0; --i)
      std::swap(order[static_cast<std::size_t>(i)], order[rng.below(static_cast<std::uint64_t>(i + 1))]);
    for (Eigen::Index start = 0; start + batch <= n; start += batch) {
      for (Eigen::Index r = 0; r < batch; ++r) {
        xb.row(r) = x.row(order[static_cast<std::size_t>(start + r)]);
        yb(r, 0) = y(order[static_cast<std::size_t>(start + r)]);
      }
      tape.clear();
      nn::zero_grad(params);
      const nn::Var error = trainable.forward(tape, tape.constant(xb)) - tape.constant(yb);
      tape.backward(nn::mean(nn::square(error)));
      adam.step(params);
    }
  }
  mechanism = trainable.trained();
}

}  // namespace

FitResult fit(const Scm& graph, const Table& data, const FitOptions& options, const std::string& data_file) {
  if (data.values.rows() < 2) throw InputError(data_file, "line 2", "at least two data rows to fit from");
  FitResult result{graph, {}};
  Rng rng(options.seed);
  for (const Variable& variable : graph.variables) {
    const std::vector<std::string> parents = parents_of(graph, variable.name);
    const auto declared = graph.mechanisms.find(variable.name);
    std::string missing;
    if (data.column(variable.name) < 0) missing = variable.name;
    for (const std::string& parent : parents)
      if (missing.empty() && data.column(parent) < 0) missing = parent;
    if (!missing.empty()) {
      if (declared != graph.mechanisms.end()) continue;
      throw InputError(data_file, "line 1",
                       "a column named \"" + missing + "\" to fit the mechanism of \"" + variable.name +
                           "\" (or a mechanism for it in the spec)");
    }
    Mechanism mechanism;
    if (declared != graph.mechanisms.end()) {
      mechanism = declared->second;
    } else {
      mechanism.type = variable.kind == VariableKind::binary ? MechanismType::threshold : MechanismType::linear;
      mechanism.parents = parents;
    }
    mechanism.offset = 0.0;
    const Eigen::VectorXd y = data.values.col(data.column(variable.name));
    ParentBatch x(data.values.rows(), static_cast<Eigen::Index>(mechanism.parents.size()));
    for (std::size_t p = 0; p < mechanism.parents.size(); ++p)
      x.col(static_cast<Eigen::Index>(p)) = data.values.col(data.column(mechanism.parents[p]));

    switch (mechanism.type) {
      case MechanismType::linear:
      case MechanismType::threshold: {
        const Eigen::VectorXd beta = least_squares(x, y);
        mechanism.coef = beta.head(x.cols());
        mechanism.intercept = beta(x.cols());
        break;
      }
      case MechanismType::product: {
        mechanism.scale = 1.0;
        const Eigen::VectorXd unit = mechanism_signal(mechanism, x);
        const double norm = unit.squaredNorm();
        mechanism.scale = norm > 0.0 ? unit.dot(y) / norm : 0.0;
        break;
      }
      case MechanismType::mlp:
        train_mlp(mechanism, "mechanisms/" + variable.name, x, y, options, rng);
        break;
      case MechanismType::custom:
        break;
    }
    const Eigen::VectorXd residual = y - mechanism_signal(mechanism, x);
    const double total = variance(y);
    const double unexplained = variance(residual);
    if (mechanism.type == MechanismType::threshold) {
      // The linear probability model: 1[score + u > 1] with u ~ U(0, 1) is 1 with probability score.
      mechanism.threshold = 1.0;
      mechanism.noise = {NoiseType::uniform, 0.0, 0.0, 1.0};
    } else {
      mechanism.noise = {NoiseType::gaussian, std::sqrt(unexplained), 0.0, 0.0};
    }
    result.scm.mechanisms[variable.name] = mechanism;
    result.summary.push_back({variable.name, to_string(mechanism.type), std::sqrt(unexplained),
                              total > 0.0 ? 1.0 - unexplained / total : 0.0});
  }
  return result;
}

}  // namespace cpo::scm
