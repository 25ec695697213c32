#include <gtest/gtest.h>

#include <cmath>

#include "core/error.hpp"
#include "scm/simulate.hpp"

namespace cpo::scm {
namespace {

/// Z ~ N(0, 1); T = 0.8 Z + N(0, 0.5²); Y = 2 T + 1.5 Z + 1 + N(0, 0.3²).
Scm linear_gaussian() {
  return load_scm(nlohmann::json::parse(R"({"name": "lg",
    "variables": [{"name": "Z"}, {"name": "T", "role": "action"}, {"name": "Y", "role": "reward"}],
    "edges": [["Z", "T"], ["Z", "Y"], ["T", "Y"]],
    "mechanisms": {
      "Z": {"type": "linear", "noise": {"type": "gaussian", "sd": 1.0}},
      "T": {"type": "linear", "coef": {"Z": 0.8}, "noise": {"type": "gaussian", "sd": 0.5}},
      "Y": {"type": "linear", "coef": {"T": 2.0, "Z": 1.5}, "intercept": 1.0, "noise": {"type": "gaussian", "sd": 0.3}}}})"));
}

/// Z ~ U(0, 1); T = Z + N(0, 0.1²); Y = T·Z + N(0, 0.1²); B = 1[Y + N(0, 0.1²) > 0.3].
Scm nonlinear() {
  return load_scm(nlohmann::json::parse(R"({"name": "nl",
    "variables": [{"name": "Z"}, {"name": "T"}, {"name": "Y"}, {"name": "B", "kind": "binary"}],
    "edges": [["Z", "T"], ["Z", "Y"], ["T", "Y"], ["Y", "B"]],
    "mechanisms": {
      "Z": {"type": "linear", "noise": {"type": "uniform", "lo": 0, "hi": 1}},
      "T": {"type": "linear", "coef": {"Z": 1.0}, "noise": {"type": "gaussian", "sd": 0.1}},
      "Y": {"type": "product", "factors": ["T", "Z"], "noise": {"type": "gaussian", "sd": 0.1}},
      "B": {"type": "threshold", "coef": {"Y": 1.0}, "threshold": 0.3, "noise": {"type": "gaussian", "sd": 0.1}}}})"));
}

double column_mean(const Table& table, const std::string& name) { return table.values.col(table.column(name)).mean(); }

TEST(CompleteAssignment, KnownValuesStayAndTheRestTakeTheirMechanismsAtTheNoiseMean) {
  const Scm lg = linear_gaussian();
  // Z known: T = 0.8 Z, Y = 2 T + 1.5 Z + 1 (noise at its mean 0).
  const Eigen::VectorXd values = complete_assignment(lg, {{"Z", 2.0}});
  EXPECT_DOUBLE_EQ(values(0), 2.0);
  EXPECT_DOUBLE_EQ(values(1), 1.6);
  EXPECT_DOUBLE_EQ(values(2), 2.0 * 1.6 + 1.5 * 2.0 + 1.0);
  // A known child does not move its parents (no abduction): Z at its prior mean 0.
  const Eigen::VectorXd from_t = complete_assignment(lg, {{"T", 1.0}});
  EXPECT_DOUBLE_EQ(from_t(0), 0.0);
  EXPECT_DOUBLE_EQ(from_t(2), 2.0 + 1.0);
  // Uniform noise at its mean: Z ~ U(0, 1) -> 0.5; threshold B at the mean of its noise.
  const Eigen::VectorXd nl = complete_assignment(nonlinear(), {});
  EXPECT_DOUBLE_EQ(nl(0), 0.5);
  EXPECT_DOUBLE_EQ(nl(2), 0.25);
  EXPECT_DOUBLE_EQ(nl(3), 0.0);
  EXPECT_THROW(complete_assignment(lg, {{"W", 1.0}}), std::invalid_argument);
}

TEST(Simulate, SamplesAreReproducibleFromTheSeed) {
  const Scm scm = nonlinear();
  Rng a(7), b(7), c(8);
  const Table first = sample(scm, 500, a);
  EXPECT_EQ(first.values, sample(scm, 500, b).values);
  EXPECT_NE(first.values, sample(scm, 500, c).values);
  EXPECT_EQ(first.columns, (std::vector<std::string>{"Z", "T", "Y", "B"}));
}

TEST(Simulate, ObservationalMomentsMatchTheModel) {
  Rng rng(1);
  const Table data = sample(linear_gaussian(), 200000, rng);
  const double n = static_cast<double>(data.values.rows());
  // Var(Y) = (2·0.8 + 1.5)² + 4·0.25 + 0.09 = 10.7; E[Y] = 1.
  EXPECT_NEAR(column_mean(data, "Y"), 1.0, 4 * std::sqrt(10.7 / n));
  const Eigen::VectorXd y = data.values.col(2);
  EXPECT_NEAR((y.array() - y.mean()).square().mean(), 10.7, 0.1);
}

TEST(Simulate, HardInterventionMatchesTheClosedForm) {
  Rng rng(2);
  const Scm scm = linear_gaussian();
  const Table data = simulate(scm, 200000, {set_value("T", 1.5)}, rng);
  // E[Y | do(T = t)] = 2t + 1 (the confounder keeps its mean 0); Var = 1.5² + 0.3².
  EXPECT_NEAR(column_mean(data, "Y"), 4.0, 4 * std::sqrt(2.34 / 200000.0));
  EXPECT_TRUE((data.values.col(1).array() == 1.5).all());
}

TEST(Simulate, ShiftInterventionMovesTheMechanism) {
  Rng rng(3);
  const Table data = simulate(linear_gaussian(), 200000, {shift_value("T", 0.5)}, rng);
  EXPECT_NEAR(column_mean(data, "T"), 0.5, 0.01);
  EXPECT_NEAR(column_mean(data, "Y"), 2.0, 4 * std::sqrt(10.7 / 200000.0));
}

TEST(Simulate, MutilatedModelIsTheSameIntervention) {
  const Scm scm = nonlinear();
  const std::vector<Intervention> interventions = {set_value("T", 0.7), shift_value("Y", -0.2)};
  const Scm mutilated = do_intervention(scm, interventions);
  EXPECT_TRUE(parents_of(mutilated, "T").empty());
  EXPECT_EQ(parents_of(mutilated, "Y").size(), 2u);
  EXPECT_DOUBLE_EQ(mutilated.mechanisms.at("Y").offset, -0.2);
  Rng a(11), b(11);
  EXPECT_EQ(sample(mutilated, 1000, a).values, simulate(scm, 1000, interventions, b).values);
  // The mutilated model is a valid spec that round-trips.
  EXPECT_EQ(scm_to_json(load_scm(scm_to_json(mutilated))), scm_to_json(mutilated));
}

TEST(Simulate, PerRowInterventions) {
  Rng rng(4);
  Eigen::VectorXd values(4);
  values << -1.0, 0.0, 1.0, 2.0;
  const Table data = simulate(linear_gaussian(), 4, {{"T", InterventionKind::hard, values}}, rng);
  EXPECT_EQ(data.values.col(1), values);
  EXPECT_THROW(simulate(linear_gaussian(), 5, {{"T", InterventionKind::hard, values}}, rng), std::invalid_argument);
}

TEST(Simulate, ThresholdSamplesTheRightProbability) {
  // P(B = 1) = P(T·Z + ε_Y + ε_B > 0.3); checked against a direct Monte Carlo of that formula.
  Rng rng(5), direct(6);
  const double share = column_mean(sample(nonlinear(), 100000, rng), "B");
  int ones = 0;
  for (int i = 0; i < 100000; ++i) {
    const double z = direct.uniform(), t = z + 0.1 * direct.normal();
    ones += (t * z + 0.1 * direct.normal() + 0.1 * direct.normal() > 0.3) ? 1 : 0;
  }
  EXPECT_NEAR(share, ones / 100000.0, 0.01);
}

TEST(ExpectedOutcome, AveragesNoiseForEveryContextRow) {
  const Scm scm = linear_gaussian();
  Table context{{"Z"}, Eigen::MatrixXd(3, 1)};
  context.values << -1.0, 0.0, 2.0;
  Eigen::VectorXd actions(3);
  actions << 0.5, -0.5, 1.0;
  Rng rng(9);
  const Eigen::VectorXd expected =
      expected_outcome(scm, context, {{"T", InterventionKind::hard, actions}}, "Y", 4000, rng);
  ASSERT_EQ(expected.size(), 3);
  for (int i = 0; i < 3; ++i)  // E[Y | do(T = a), Z = z] = 2a + 1.5z + 1; sd of the mean 0.3/√4000
    EXPECT_NEAR(expected(i), 2 * actions(i) + 1.5 * context.values(i, 0) + 1.0, 0.025) << i;
}

TEST(Counterfactual, FullEvidenceLinearGaussian) {
  Rng rng(1);
  const std::map<std::string, double> evidence = {{"Z", 0.4}, {"T", 1.0}, {"Y", 3.7}};
  const CounterfactualResult result = counterfactual(linear_gaussian(), evidence, {set_value("T", -0.5)}, "Y", 16, rng);
  // Y' = y + 2 (t' - t): the abducted noise of Y is kept.
  EXPECT_NEAR(result.estimate, 3.7 + 2.0 * (-1.5), 1e-9);
  EXPECT_NEAR(result.sd, 0.0, 1e-6);
  EXPECT_EQ(result.method, "gaussian_conditioning");
}

TEST(Counterfactual, PartialEvidenceLinearGaussian) {
  Rng rng(1);
  const double y = 4.0, t_new = 0.25;
  const CounterfactualResult result = counterfactual(linear_gaussian(), {{"Y", y}}, {set_value("T", t_new)}, "Y", 16, rng);
  // Y' = 2t' + 1 + (1.5 Z + U_Y); Cov(1.5 Z + U_Y, Y) = 1.5·3.1 + 0.09 = 4.74, Var(Y) = 10.7.
  EXPECT_NEAR(result.estimate, 2 * t_new + 1 + 4.74 / 10.7 * (y - 1.0), 1e-9);
  EXPECT_NEAR(result.sd, std::sqrt(2.34 - 4.74 * 4.74 / 10.7), 1e-9);
}

TEST(Counterfactual, AbductionOnANonlinearModel) {
  Rng rng(2);
  const double z = 0.6, t = 0.5, y = 0.42;
  const CounterfactualResult full =
      counterfactual(nonlinear(), {{"Z", z}, {"T", t}, {"Y", y}}, {set_value("T", 0.9)}, "Y", 64, rng);
  EXPECT_NEAR(full.estimate, 0.9 * z + (y - t * z), 1e-12);  // noise of Y recovered exactly
  EXPECT_NEAR(full.sd, 0.0, 1e-12);
  EXPECT_EQ(full.method, "abduction");
  const CounterfactualResult partial = counterfactual(nonlinear(), {{"Z", z}}, {set_value("T", 0.9)}, "Y", 20000, rng);
  EXPECT_NEAR(partial.estimate, 0.9 * z, 0.005);
  EXPECT_NEAR(partial.sd, 0.1, 0.005);
}

TEST(Counterfactual, RefusesWhatCannotBeAbducted) {
  Rng rng(3);
  EXPECT_THROW(counterfactual(nonlinear(), {{"T", 0.5}, {"Y", 0.3}}, {set_value("T", 0.9)}, "Y", 8, rng), InputError);
  try {
    counterfactual(nonlinear(), {{"Z", 0.5}, {"T", 0.5}, {"Y", 0.3}, {"B", 1.0}}, {set_value("T", 0.9)}, "B", 8, rng);
    FAIL() << "threshold noise cannot be abducted";
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "--evidence");
    EXPECT_NE(error.expected().find("\"B\""), std::string::npos);
  }
  // Evidence on the threshold variable is fine when it is not recomputed (here: intervened on).
  const CounterfactualResult kept =
      counterfactual(nonlinear(), {{"Z", 0.5}, {"T", 0.5}, {"Y", 0.3}, {"B", 1.0}}, {set_value("B", 0.0)}, "Y", 8, rng);
  EXPECT_DOUBLE_EQ(kept.estimate, 0.3);
}

}  // namespace
}  // namespace cpo::scm
