#include <gtest/gtest.h>

#include <filesystem>

#include "core/error.hpp"
#include "scm/estimate.hpp"
#include "scm/simulate.hpp"

namespace cpo::scm {
namespace {

const std::filesystem::path kConfigs = std::filesystem::path(CPO_TEST_DATA_DIR) / ".." / ".." / "configs" / "scm";

TEST(Configs, ExampleSpecsLoadAndRoundTrip) {
  for (const char* name : {"example.json", "simpson.json", "m_bias.json"}) {
    SCOPED_TRACE(name);
    const Scm scm = load_scm_file(kConfigs / name);
    EXPECT_EQ(scm_to_json(load_scm(scm_to_json(scm))), scm_to_json(scm));
  }
}

// Severity confounds treatment and recovery: the sicker are treated more often and recover less,
// so treatment looks harmful in the data although it helps by +0.3.
TEST(BackdoorEstimate, RecoversTheTrueEffectInSimpsonsParadox) {
  const Scm scm = load_scm_file(kConfigs / "simpson.json");
  Rng rng(42);
  const Table data = sample(scm, 20000, rng);
  const AdjustedEstimate treated = backdoor_estimate(scm, data, "treatment", 1.0, "recovery", "s.json", "d.csv");
  const AdjustedEstimate untreated = backdoor_estimate(scm, data, "treatment", 0.0, "recovery", "s.json", "d.csv");
  EXPECT_EQ(treated.adjustment_set, std::vector<std::string>{"severity"});
  EXPECT_EQ(treated.method, "stratification");
  // E[Y | do(T = 1)] = 0.3 + 0.5 - 0.5, E[Y | do(T = 0)] = 0.5 - 0.5; sd of each mean < 0.01.
  EXPECT_NEAR(treated.estimate, 0.3, 0.03);
  EXPECT_NEAR(untreated.estimate, 0.0, 0.03);
  // Naive: E[Y | T = 1] = 0.8 - P(severe | T = 1) = 0.0, E[Y | T = 0] = 0.5 - 0.2 = 0.3.
  EXPECT_NEAR(treated.naive, 0.0, 0.03);
  EXPECT_NEAR(untreated.naive, 0.3, 0.03);
  EXPECT_GT(treated.estimate - untreated.estimate, 0.25);
  EXPECT_LT(treated.naive - untreated.naive, -0.25);
}

TEST(BackdoorEstimate, RegressionAdjustmentForContinuousVariables) {
  const Scm scm = load_scm(nlohmann::json::parse(R"({"name": "lg",
    "variables": [{"name": "Z"}, {"name": "T"}, {"name": "Y"}],
    "edges": [["Z", "T"], ["Z", "Y"], ["T", "Y"]],
    "mechanisms": {
      "Z": {"type": "linear", "noise": {"type": "gaussian", "sd": 1.0}},
      "T": {"type": "linear", "coef": {"Z": 0.8}, "noise": {"type": "gaussian", "sd": 0.5}},
      "Y": {"type": "linear", "coef": {"T": 2.0, "Z": 1.5}, "intercept": 1.0, "noise": {"type": "gaussian", "sd": 0.3}}}})"));
  Rng rng(3);
  const AdjustedEstimate result = backdoor_estimate(scm, sample(scm, 20000, rng), "T", 1.0, "Y", "s", "d");
  EXPECT_EQ(result.method, "regression");
  EXPECT_NEAR(result.estimate, 3.0, 0.03);
  // Naive slope Cov(Y, T) / Var(T) = 2 + 1.5·0.8 / 0.89.
  EXPECT_NEAR(result.naive, 1.0 + 2.0 + 1.2 / 0.89, 0.05);
}

TEST(BackdoorEstimate, NotIdentifiableIsAnInputError) {
  const Scm scm = load_scm_file(kConfigs / "m_bias.json");
  Scm confounded = scm;
  confounded.mechanisms.clear();
  confounded.edges.push_back({"U1", "Y"});  // a latent common cause of T and Y: no back-door set
  validate_scm(confounded);
  Table data{{"M", "T", "Y"}, Eigen::MatrixXd::Random(10, 3)};
  try {
    backdoor_estimate(confounded, data, "T", 1.0, "Y", "m.json", "d.csv");
    FAIL() << "identified";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), "m.json");
    EXPECT_EQ(error.location(), "--treatment");
    EXPECT_NE(error.expected().find("back-door"), std::string::npos);
  }
}

TEST(BackdoorEstimate, MBiasAdjustsForNothing) {
  const Scm scm = load_scm_file(kConfigs / "m_bias.json");
  Rng rng(5);
  Table data = sample(scm, 20000, rng);
  const AdjustedEstimate result = backdoor_estimate(scm, data, "T", 1.0, "Y", "m", "d");
  EXPECT_TRUE(result.adjustment_set.empty());
  EXPECT_NEAR(result.estimate, 1.0, 0.05);  // E[Y | do(T = 1)] = 1: T and Y share no cause
}

}  // namespace
}  // namespace cpo::scm
