/// Root-cause ranking on a hand-built SCM (explain/root_cause.hpp): two causes that are each fully
/// necessary tie in Φ and are ordered by how abnormal their values are; a failure mode's
/// precondition (FailureMode::given) is never ranked. The tiers' own checks are in
/// tests/envs/*/root_cause_test.cpp.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "explain/root_cause.hpp"
#include "scm/scm.hpp"

namespace cpo::explain {
namespace {

/// fail = 1[load − capacity + 100·held − 100 − act > 0]: with the object held and no action, a
/// load above the capacity fails. `load` comes first in SCM order, so an order by position alone
/// would name it. `capacity` is `capacity_value` exactly (no noise).
scm::Scm model(double capacity_value) {
  nlohmann::json spec = nlohmann::json::parse(R"({"name": "rc",
    "variables": [{"name": "load"}, {"name": "capacity"}, {"name": "held", "kind": "binary"},
                  {"name": "act", "role": "action"}, {"name": "fail", "kind": "binary", "role": "cost"}],
    "edges": [["load", "fail"], ["capacity", "fail"], ["held", "fail"], ["act", "fail"]],
    "mechanisms": {
      "load": {"type": "linear", "intercept": 10.0, "noise": {"type": "gaussian", "sd": 3.0}},
      "capacity": {"type": "linear", "intercept": 0.0, "noise": {"type": "none"}},
      "held": {"type": "threshold", "intercept": 0.3, "threshold": 1.0, "noise": {"type": "uniform", "lo": 0, "hi": 1}},
      "act": {"type": "linear", "intercept": 0.0, "noise": {"type": "none"}},
      "fail": {"type": "threshold", "coef": {"load": 1.0, "capacity": -1.0, "held": 100.0, "act": -1.0},
               "intercept": -100.0, "threshold": 0.0, "noise": {"type": "none"}}}})");
  spec["mechanisms"]["capacity"]["intercept"] = capacity_value;
  return scm::load_scm(spec, "<root cause test>");
}

rl::EnvSpec spec_with(std::vector<std::string> given) {
  rl::EnvSpec spec;
  spec.name = "rc";
  spec.action = {{"act", -1.0, 1.0, "act"}};
  spec.failure_modes = {{"fail", "fail", std::move(given)}};
  spec.conditions = {"nominal"};
  return spec;
}

/// One decision: load 15 (nominal 10, sd 3), capacity 12 (nominal 20, constant), held, no action.
std::vector<RecordedDecision> failed_decision() {
  Eigen::VectorXd values(5);
  values << 15.0, 12.0, 1.0, 0.0, 1.0;
  return {{values, Eigen::VectorXd::Zero(1)}};
}

TEST(RootCause, TiedNecessaryCausesAreRankedByAbnormality) {
  const RootCauseAnalyzer analyzer(model(12.0), model(20.0), spec_with({"held"}));
  Rng rng(1);
  const FailureAnalysis analysis = analyzer.analyze(failed_decision(), 0, 0, rng);
  ASSERT_TRUE(analysis.attributed) << analysis.sentence;
  ASSERT_EQ(analysis.causes.size(), 2u);
  // Each alone at its nominal value prevents the failure: PN = 1, Φ = 1/2 each.
  for (const CauseEstimate& cause : analysis.causes) {
    EXPECT_DOUBLE_EQ(cause.necessity, 1.0) << cause.variable;
    EXPECT_DOUBLE_EQ(cause.phi, 0.5) << cause.variable;
  }
  // The capacity never varies in the nominal model: 12 against 20 is infinitely abnormal; the
  // load is 5 / sd ≈ 1.7 sd above its mean.
  EXPECT_EQ(analysis.causes[0].variable, "capacity");
  EXPECT_TRUE(std::isinf(analysis.causes[0].deviation));
  EXPECT_EQ(analysis.causes[1].variable, "load");
  EXPECT_NEAR(analysis.causes[1].deviation, 5.0 / 3.0, 0.15);
  EXPECT_NE(analysis.sentence.find("attributed to capacity"), std::string::npos) << analysis.sentence;
  // The record writes an infinite deviation as null.
  const json record = failure_analysis_to_json(analysis);
  EXPECT_TRUE(record.at("causes").at(0).at("deviation").is_null());
  EXPECT_NEAR(record.at("causes").at(1).at("deviation").get<double>(), 5.0 / 3.0, 0.15);
}

TEST(RootCause, APreconditionOfTheFailureModeIsNotACandidate) {
  const RootCauseAnalyzer with_given(model(12.0), model(20.0), spec_with({"held"}));
  const RootCauseAnalyzer without(model(12.0), model(20.0), spec_with({}));
  const rl::EnvSpec given = spec_with({"held"}), none = spec_with({});
  const std::vector<std::string> kept = with_given.candidates(given.failure_modes[0]);
  EXPECT_EQ(kept, (std::vector<std::string>{"load", "capacity"}));
  const std::vector<std::string> all = without.candidates(none.failure_modes[0]);
  EXPECT_EQ(all, (std::vector<std::string>{"load", "capacity", "held"}));
  // Unheld, nothing fails: without the declaration the precondition ties with the causes.
  Rng rng(1);
  const FailureAnalysis analysis = without.analyze(failed_decision(), 0, 0, rng);
  ASSERT_EQ(analysis.causes.size(), 3u);
  EXPECT_TRUE(std::any_of(analysis.causes.begin(), analysis.causes.end(), [](const CauseEstimate& c) {
    return c.variable == "held" && c.necessity == 1.0;
  }));
}

}  // namespace
}  // namespace cpo::explain
