#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>

#include "core/error.hpp"
#include "nn/optim.hpp"
#include "scm/differentiable.hpp"
#include "scm/fit.hpp"
#include "scm/simulate.hpp"

namespace cpo::scm {
namespace {

Scm linear_gaussian() {
  return load_scm(nlohmann::json::parse(R"({"name": "lg",
    "variables": [{"name": "Z"}, {"name": "T"}, {"name": "Y"}, {"name": "B", "kind": "binary"}],
    "edges": [["Z", "T"], ["Z", "Y"], ["T", "Y"], ["Z", "B"]],
    "mechanisms": {
      "Z": {"type": "linear", "intercept": 0.5, "noise": {"type": "gaussian", "sd": 1.0}},
      "T": {"type": "linear", "coef": {"Z": 0.8}, "intercept": -0.3, "noise": {"type": "gaussian", "sd": 0.5}},
      "Y": {"type": "linear", "coef": {"T": 2.0, "Z": 1.5}, "intercept": 1.0, "noise": {"type": "gaussian", "sd": 0.3}},
      "B": {"type": "threshold", "coef": {"Z": 0.1}, "intercept": 0.4, "threshold": 1.0,
            "noise": {"type": "uniform", "lo": 0, "hi": 1}}}})"));
}

Scm graph_of(const Scm& scm) {
  Scm graph = scm;
  graph.mechanisms.clear();
  return graph;
}

TEST(Fit, LeastSquaresRecoversLinearCoefficients) {
  Rng rng(1);
  const Scm truth = linear_gaussian();
  const Table data = sample(truth, 20000, rng);
  const FitResult fitted = fit(graph_of(truth), data, {}, "d.csv");
  const Mechanism& y = fitted.scm.mechanisms.at("Y");
  EXPECT_EQ(y.type, MechanismType::linear);
  EXPECT_NEAR(y.coef(0), 1.5, 0.02);  // parents in edge order: Z, T
  EXPECT_NEAR(y.coef(1), 2.0, 0.02);
  EXPECT_NEAR(y.intercept, 1.0, 0.02);
  EXPECT_NEAR(y.noise.sd, 0.3, 0.01);
  EXPECT_NEAR(fitted.scm.mechanisms.at("T").coef(0), 0.8, 0.02);
  EXPECT_NEAR(fitted.scm.mechanisms.at("Z").intercept, 0.5, 0.03);
  // The binary variable gets the linear probability model as a threshold mechanism.
  const Mechanism& b = fitted.scm.mechanisms.at("B");
  EXPECT_EQ(b.type, MechanismType::threshold);
  EXPECT_NEAR(b.coef(0), 0.1, 0.02);
  EXPECT_NEAR(b.intercept, 0.4, 0.02);
  ASSERT_EQ(fitted.summary.size(), 4u);
  EXPECT_GT(fitted.summary[2].r_squared, 0.99);
  // The fitted model simulates the same interventional answer.
  Rng again(2);
  const Table intervened = simulate(fitted.scm, 20000, {set_value("T", 1.0)}, again);
  EXPECT_NEAR(intervened.values.col(2).mean(), 2.0 + 1.5 * 0.5 + 1.0, 0.03);
}

TEST(Fit, LeastSquaresIsOrdinaryOnFullRankData) {
  // Against the normal equations (well conditioned here): the same fit to rounding.
  Rng rng(3);
  Eigen::MatrixXd x(500, 3);
  Eigen::VectorXd y(500);
  for (Eigen::Index r = 0; r < x.rows(); ++r) {
    for (Eigen::Index c = 0; c < x.cols(); ++c) x(r, c) = rng.normal() * (c + 1.0) + 10.0 * c;
    y(r) = 0.7 * x(r, 0) - 2.0 * x(r, 1) + 0.01 * x(r, 2) + 4.0 + 0.1 * rng.normal();
  }
  Eigen::MatrixXd design(x.rows(), 4);
  design << x, Eigen::VectorXd::Ones(x.rows());
  const Eigen::VectorXd normal = (design.transpose() * design).ldlt().solve(design.transpose() * y);
  const Eigen::VectorXd beta = least_squares(x, y);
  ASSERT_EQ(beta.size(), 4);
  for (Eigen::Index k = 0; k < 4; ++k) EXPECT_NEAR(beta(k), normal(k), 1e-9 * (1.0 + std::abs(normal(k)))) << k;
}

TEST(Fit, LeastSquaresGivesAConstantColumnNoCoefficient) {
  // The defect this pins: an action saturated at its bound (1 up to rounding noise) beside the
  // intercept made the solve return ±8.6e8 for both, so do(accel = 0) predicted 1e8.
  Rng rng(4);
  Eigen::MatrixXd x(400, 2);
  Eigen::VectorXd y(400);
  for (Eigen::Index r = 0; r < x.rows(); ++r) {
    x(r, 0) = 1.0 + (r % 3 == 0 ? 2.220446049250313e-16 : 0.0);  // "constant" accel
    x(r, 1) = rng.normal();
    y(r) = 3.0 * x(r, 1) + 0.5 + 0.01 * rng.normal();
  }
  const Eigen::VectorXd beta = least_squares(x, y);
  EXPECT_EQ(beta(0), 0.0);
  EXPECT_NEAR(beta(1), 3.0, 0.01);
  EXPECT_NEAR(beta(2), y.mean() - beta(1) * x.col(1).mean(), 1e-12);
  // An exactly zero column too, and no column at all: the intercept is the mean.
  x.col(0).setZero();
  EXPECT_EQ(least_squares(x, y)(0), 0.0);
  const Eigen::VectorXd intercept = least_squares(Eigen::MatrixXd(400, 0), y);
  ASSERT_EQ(intercept.size(), 1);
  EXPECT_NEAR(intercept(0), y.mean(), 1e-12);
}

TEST(Fit, LeastSquaresSplitsCollinearColumnsByMinimumNorm) {
  // Two copies of one cause (a deterministic function of another variable, e.g. visibility of
  // fog): the minimum-norm answer shares the effect instead of ±huge cancelling coefficients.
  Rng rng(5);
  Eigen::MatrixXd x(300, 2);
  Eigen::VectorXd y(300);
  for (Eigen::Index r = 0; r < x.rows(); ++r) {
    x(r, 0) = rng.normal();
    x(r, 1) = 60.0 - 45.0 * x(r, 0);
    y(r) = 2.0 * x(r, 0) + 1.0;
  }
  const Eigen::VectorXd beta = least_squares(x, y);
  EXPECT_LT(beta.head(2).cwiseAbs().maxCoeff(), 10.0);
  // Any split reproduces the data; the minimum-norm one in standardized units is an equal split.
  const Eigen::VectorXd fitted = (x * beta.head(2)).array() + beta(2);
  EXPECT_LT((fitted - y).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_NEAR(beta(0) * std::sqrt((x.col(0).array() - x.col(0).mean()).square().mean()),
              -beta(1) * std::sqrt((x.col(1).array() - x.col(1).mean()).square().mean()), 1e-9);
}

TEST(Fit, MissingColumnsAreNamed) {
  Rng rng(1);
  const Table data = sample(linear_gaussian(), 100, rng);
  Table without_z{{"T", "Y", "B"}, Eigen::MatrixXd(100, 3)};
  without_z.values << data.values.col(1), data.values.col(2), data.values.col(3);
  try {
    fit(graph_of(linear_gaussian()), without_z, {}, "d.csv");
    FAIL() << "fit without Z";
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "line 1");
    EXPECT_NE(error.expected().find("\"Z\""), std::string::npos);
  }
}

TEST(Fit, MlpByAdamLearnsANonlinearMechanism) {
  const Scm truth = load_scm(nlohmann::json::parse(R"({"name": "square",
    "variables": [{"name": "X"}, {"name": "Y"}], "edges": [["X", "Y"]],
    "mechanisms": {"X": {"type": "linear", "noise": {"type": "uniform", "lo": -2, "hi": 2}},
                   "Y": {"type": "product", "factors": ["X", "X"], "noise": {"type": "gaussian", "sd": 0.1}}}})"));
  Rng rng(3);
  const Table data = sample(truth, 4000, rng);
  Scm graph = graph_of(truth);
  graph.mechanisms["Y"] = parse_mechanism({{"type", "mlp"}, {"hidden", {16, 16}}}, {"X"}, "g", "/mechanisms/Y");
  FitOptions options;
  options.mlp_epochs = 60;
  options.seed = 7;
  const FitResult fitted = fit(graph, data, options, "d.csv");
  const Mechanism& y = fitted.scm.mechanisms.at("Y");
  ASSERT_EQ(y.type, MechanismType::mlp);
  EXPECT_LT(y.noise.sd, 0.25);  // a line would leave sd √Var(X²) ≈ 1.19
  ParentBatch x(3, 1);
  x << -1.5, 0.0, 1.0;
  const Eigen::VectorXd predicted = mechanism_signal(y, x);
  EXPECT_NEAR(predicted(0), 2.25, 0.3);
  EXPECT_NEAR(predicted(1), 0.0, 0.3);
  EXPECT_NEAR(predicted(2), 1.0, 0.3);
  // The fitted weights survive a save/load cycle.
  const Scm reloaded = load_scm(scm_to_json(fitted.scm));
  EXPECT_EQ(mechanism_signal(reloaded.mechanisms.at("Y"), x), predicted);
  // Same seed, same network.
  EXPECT_EQ(scm_to_json(fit(graph, data, options, "d.csv").scm), scm_to_json(fitted.scm));
}

TEST(Differentiable, GradientsFlowIntoLinearParameters) {
  Mechanism mechanism = linear_gaussian().mechanisms.at("Y");
  TrainableMechanism trainable = make_trainable(mechanism, "y");
  nn::Matrix x(3, 2), y(3, 1);
  x << 1.0, 2.0, -1.0, 0.5, 0.0, 3.0;
  y << 1.0, -2.0, 0.5;
  nn::Tape tape;
  const std::vector<nn::Parameter*> params = trainable.parameters();
  nn::zero_grad(params);
  const nn::Var error = trainable.forward(tape, tape.constant(x)) - tape.constant(y);
  tape.backward(nn::mean(nn::square(error)));
  // d/dβ mean((xβ + c - y)²) = 2/N xᵀ r, d/dc = 2/N Σ r.
  const Eigen::VectorXd residual = x * mechanism.coef + Eigen::VectorXd::Constant(3, mechanism.intercept) - y;
  const Eigen::VectorXd expected = 2.0 / 3.0 * x.transpose() * residual;
  EXPECT_NEAR(trainable.coef.grad(0, 0), expected(0), 1e-12);
  EXPECT_NEAR(trainable.coef.grad(1, 0), expected(1), 1e-12);
  EXPECT_NEAR(trainable.intercept.grad(0, 0), 2.0 / 3.0 * residual.sum(), 1e-12);
  EXPECT_NEAR(error.value()(1, 0), residual(1), 1e-12);
}

TEST(Differentiable, MlpForwardOnTheTapeMatchesInference) {
  const Mechanism mlp = parse_mechanism(nlohmann::json::parse(R"({"type": "mlp",
      "layers": [{"weight": [[0.5, -1.0], [0.25, 0.75]], "bias": [0.1, -0.2]}, {"weight": [[1.0, 2.0]], "bias": [0.3]}]})"),
      {"A", "B"}, "m", "/mechanisms/M");
  TrainableMechanism trainable = make_trainable(mlp, "m");
  nn::Matrix x(2, 2);
  x << 1.0, 2.0, -0.5, 0.25;
  nn::Tape tape;
  const nn::Var out = trainable.forward(tape, tape.constant(x));
  EXPECT_LT((out.value().col(0) - mechanism_signal(mlp, x)).norm(), 1e-12);
  const std::vector<nn::Parameter*> params = trainable.parameters();
  nn::zero_grad(params);
  tape.backward(nn::sum(out));
  // d sum / d (output bias) = number of rows.
  EXPECT_DOUBLE_EQ(trainable.parameters().back()->grad(0, 0), 2.0);
  Mechanism custom;
  custom.type = MechanismType::custom;
  EXPECT_THROW(make_trainable(custom, "c"), std::invalid_argument);
}

}  // namespace
}  // namespace cpo::scm
