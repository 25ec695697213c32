#include <gtest/gtest.h>

#include <cmath>

#include "core/error.hpp"
#include "crossing_world.hpp"
#include "explain/attribution.hpp"
#include "explain/explainer.hpp"
#include "scm/scm.hpp"

namespace cpo::explain {
namespace {

using testing::CrossingWorld;
using testing::crossing_state;

int row_of(const CausalExplainer& explainer, const std::string& name) {
  const auto& names = explainer.observed_variables();
  return static_cast<int>(std::find(names.begin(), names.end(), name) - names.begin());
}

/// A policy that brakes on the observed lateral speed: accel = -0.5 obs_ped_vy, σ = 0.5.
ExplainPolicy braking_policy() {
  ExplainPolicy policy = observation_policy(
      [](const Eigen::VectorXd& obs) { return Eigen::VectorXd::Constant(1, -0.5 * obs(2)); }, {"accel"});
  policy.action_sd = Eigen::VectorXd::Constant(1, 0.5);
  return policy;
}

ExplainPolicy fog_only_policy() {
  return observation_policy([](const Eigen::VectorXd& obs) { return Eigen::VectorXd::Constant(1, -obs(0)); },
                            {"accel"});
}

/// Acts with the env's reference controller.
class ReferenceActor final : public Agent {
 public:
  Eigen::VectorXd act(const Eigen::VectorXd&, const rl::Env& env) override { return *env.reference_action(); }
};

TEST(ExplainerSentence, NamesAnAccelerationWithoutCausesAsSuch) {
  CrossingWorld env;
  CausalExplainer explainer(ground_truth_scm(env), env.spec(), default_explainer_options(env.spec()));
  Rng rng(1);
  const ExplainPolicy constant = observation_policy([](const Eigen::VectorXd&) { return Eigen::VectorXd::Constant(1, 0.14); },
                                                    {"accel"});
  const Explanation e = explainer.explain(env, crossing_state(0.2, 30.0, 1.0), constant, rng);
  EXPECT_EQ(e.sentence, "accelerating (accel +0.14): no observed variable changes it");
}

TEST(ExplainerSentence, TheCounterfactualIsTheSmallestChangeThatChangesTheDecision) {
  CrossingWorld env;
  CausalExplainer explainer(ground_truth_scm(env), env.spec(), default_explainer_options(env.spec()));
  Rng rng(1);
  // accel = -0.5 ped_vy at ped_vy = 0.08: -0.04, inside the ±0.05 dead band: holding speed. The
  // ped_vy step is 0.4 m/s; one step down (-0.32) gives +0.16, accelerating (the nearer side
  // first on a tie); hiding the pedestrian (detected = 0) gives 0, still holding speed.
  const Explanation e = explainer.explain(env, crossing_state(0.3, 20.0, 0.08), braking_policy(), rng);
  ASSERT_FALSE(e.top_causes.empty());
  EXPECT_EQ(e.top_causes[0].first, "ped_vy");
  EXPECT_EQ(e.decisions, std::vector<std::string>{"holding speed"});
  const Counterfactual& cf = e.counterfactual;
  EXPECT_TRUE(cf.changes_decision);
  EXPECT_EQ(cf.variable, "ped_vy");
  EXPECT_NEAR(cf.counterfactual, 0.08 - 0.4, 1e-12);
  EXPECT_EQ(cf.decision, "accelerating");
  EXPECT_NEAR(cf.output_after, 0.16, 1e-12);
  EXPECT_NE(e.sentence.find("holding speed (accel -0.04); holding speed driven by ped_vy"), std::string::npos) << e.sentence;
  EXPECT_NE(e.sentence.find("if ped_vy were -0.32 instead of 0.08, it would be accelerating (accel -0.04 → +0.16"),
            std::string::npos)
      << e.sentence;
}

TEST(ExplainerSentence, SaysWhenNoSingleCauseChangesTheDecision) {
  CrossingWorld env;
  CausalExplainer explainer(ground_truth_scm(env), env.spec(), default_explainer_options(env.spec()));
  Rng rng(1);
  // Hard braking that the pedestrian's speed modulates but never lifts: accel = -5 - ped_vy.
  const ExplainPolicy hard = observation_policy(
      [](const Eigen::VectorXd& obs) { return Eigen::VectorXd::Constant(1, -5.0 - obs(2)); }, {"accel"});
  const Explanation e = explainer.explain(env, crossing_state(0.3, 20.0, 1.0), hard, rng);
  ASSERT_FALSE(e.top_causes.empty());
  EXPECT_FALSE(e.counterfactual.changes_decision);
  EXPECT_EQ(e.decisions, std::vector<std::string>{"braking"});
  EXPECT_NE(e.sentence.find("; no single cause changes it"), std::string::npos) << e.sentence;
  EXPECT_EQ(e.sentence.find("would"), std::string::npos) << "no counterfactual that changes nothing: " << e.sentence;
}

TEST(Explainer, ReferenceEffectsAreTheControllerSlopesTimesTheSteps) {
  CrossingWorld env;
  const scm::Scm scm = ground_truth_scm(env);
  CausalExplainer explainer(scm, env.spec());
  Rng rng(1);
  const Eigen::MatrixXd effects =
      explainer.effects(env, crossing_state(0.2, 30.0, 1.0), scm_controller_policy(scm, env.spec()), rng);
  // Steps are 10% of the bounds: ped_x 5 m, ped_vy 0.4 m/s; accel = 0.01 ped_x - 0.3 ped_vy - 0.2.
  EXPECT_NEAR(effects(row_of(explainer, "ped_x"), 0), 0.05, 1e-12);
  EXPECT_NEAR(effects(row_of(explainer, "ped_vy"), 0), 0.12, 1e-12);
  EXPECT_EQ(effects(row_of(explainer, "fog"), 0), 0.0);
  EXPECT_EQ(effects(row_of(explainer, "detected"), 0), 0.0);
}

TEST(Explainer, BetaColumnsSumToOneAndRankTheCauses) {
  CrossingWorld env;
  const scm::Scm scm = ground_truth_scm(env);
  CausalExplainer explainer(scm, env.spec());
  Rng rng(1);
  const Explanation e = explainer.explain(env, crossing_state(0.2, 30.0, 1.0), scm_controller_policy(scm, env.spec()), rng);
  EXPECT_NEAR(e.beta.col(0).sum(), 1.0, 1e-12);
  ASSERT_EQ(e.top_causes.size(), 2u);  // fog and detected have β = 0 and are not named
  EXPECT_EQ(e.top_causes[0].first, "ped_vy");
  EXPECT_NEAR(e.top_causes[0].second, 0.12 / 0.17, 1e-12);
  EXPECT_EQ(e.top_causes[1].first, "ped_x");
  EXPECT_NEAR(e.top_causes[1].second, 0.05 / 0.17, 1e-12);
  EXPECT_NEAR(e.action(0), -0.2, 1e-12);
}

TEST(Explainer, CounterfactualOfTheTopCauseMovesTheRightWay) {
  CrossingWorld env;
  CausalExplainer explainer(ground_truth_scm(env), env.spec(), default_explainer_options(env.spec()));
  Rng rng(1);
  // Detected pedestrian crossing at 1.5 m/s: accel = -0.75, P(accel < 0) = Φ(0.75 / 0.5).
  // Flipping `detected` hides the pedestrian (Δ = 0.75); a 0.4 m/s step of ped_vy gives 0.2.
  const Explanation e = explainer.explain(env, crossing_state(0.3, 20.0, 1.5), braking_policy(), rng);
  ASSERT_EQ(e.top_causes.size(), 2u);
  EXPECT_EQ(e.top_causes[0].first, "detected");
  EXPECT_NEAR(e.top_causes[0].second, 0.75 / 0.95, 1e-12);
  EXPECT_EQ(e.top_causes[1].first, "ped_vy");
  EXPECT_NEAR(e.top_causes[1].second, 0.2 / 0.95, 1e-12);
  const double before = 0.5 * std::erfc(-1.5 / std::sqrt(2.0));
  const Counterfactual& cf = e.counterfactual;
  EXPECT_EQ(cf.variable, "detected");
  EXPECT_EQ(cf.counterfactual, 0.0);  // neutral value of a binary variable: absent
  EXPECT_EQ(cf.quantity, "braking probability");
  EXPECT_NEAR(cf.before, before, 1e-12);
  EXPECT_NEAR(cf.after, 0.5, 1e-12);  // an unseen pedestrian: accel 0
  EXPECT_EQ(cf.noise_samples, 1);     // no noisy descendant: exact
  EXPECT_TRUE(cf.changes_decision);
  EXPECT_EQ(cf.decision, "holding speed");
  EXPECT_EQ(e.decisions, std::vector<std::string>{"braking"});
  EXPECT_EQ(e.sentence,
            "braking (accel -0.75); braking driven by detected (β=0.79), ped_vy (β=0.21); counterfactual: if "
            "detected were 0 instead of 1, it would be holding speed (accel -0.75 → +0.00; braking probability "
            "93% → 50%)");
  const nlohmann::json j = explanation_to_json(e);
  EXPECT_EQ(j["counterfactual"]["variable"], "detected");
  EXPECT_EQ(j["top_causes"][1]["variable"], "ped_vy");
  EXPECT_EQ(j["effects"].size(), explainer.observed_variables().size());
  EXPECT_EQ(j["sentence"], e.sentence);

  // The pedestrian standing still: braking falls to 50%; crossing faster: it rises.
  const Counterfactual still = explainer.counterfactual(env, crossing_state(0.3, 20.0, 1.5), braking_policy(), "ped_vy",
                                                        0.0, 0, rng);
  EXPECT_NEAR(still.before, before, 1e-12);
  EXPECT_NEAR(still.after, 0.5, 1e-12);
  const Counterfactual faster = explainer.counterfactual(env, crossing_state(0.3, 20.0, 1.5), braking_policy(),
                                                         "ped_vy", 2.0, 0, rng);
  EXPECT_NEAR(faster.after, 0.5 * std::erfc(-2.0 / std::sqrt(2.0)), 1e-12);
  EXPECT_GT(faster.after, faster.before);
  EXPECT_THROW(explainer.counterfactual(env, crossing_state(0.3, 20.0, 1.5), braking_policy(), "visibility", 0.0, 0, rng),
               InputError);  // latent: not an explained cause
}

TEST(Explainer, InterventionsPropagateThroughLatentDescendants) {
  CrossingWorld env;
  CausalExplainer explainer(ground_truth_scm(env), env.spec());
  Rng rng(1);
  // Visibility 60 - 45·0.4 = 42 m > 40 m: detected. Fog + 0.1 makes it 37.5 m: the pedestrian
  // disappears from the observation, so a policy that reads only the pedestrian reacts to fog.
  const Eigen::MatrixXd effects = explainer.effects(env, crossing_state(0.4, 40.0, 1.5), braking_policy(), rng);
  EXPECT_NEAR(effects(row_of(explainer, "fog"), 0), 0.75, 1e-12);
  // Far from the visibility edge fog changes nothing.
  const Eigen::MatrixXd near = explainer.effects(env, crossing_state(0.4, 10.0, 1.5), braking_policy(), rng);
  EXPECT_EQ(near(row_of(explainer, "fog"), 0), 0.0);
}

TEST(Explainer, NoisyThresholdDescendantsGiveAnIntervalOverKDraws) {
  CrossingWorld env(/*detection_sd=*/4.0);
  ExplainerOptions options;
  options.noise_samples = 64;
  CausalExplainer explainer(ground_truth_scm(env), env.spec(), options);
  const ExplainPolicy detector = observation_policy(
      [](const Eigen::VectorXd& obs) { return Eigen::VectorXd::Constant(1, -obs(3)); }, {"accel"});
  Rng rng(3);
  // ped_x 41 m, visibility 42 m: detected. Fog 0.5 makes the visibility 37.5 m; the detection
  // noise (sd 4 m, restricted to draws that reproduce "detected" at the state) leaves it
  // detected for some draws only: an interval strictly inside [-1, 0].
  const Counterfactual cf = explainer.counterfactual(env, crossing_state(0.4, 41.0, 0.0), detector, "fog", 0.5, 0, rng);
  EXPECT_EQ(cf.noise_samples, 64);
  EXPECT_EQ(cf.before, -1.0);
  EXPECT_GT(cf.after, -1.0);
  EXPECT_LT(cf.after, 0.0);
  EXPECT_EQ(cf.after_lo, -1.0);
  EXPECT_EQ(cf.after_hi, 0.0);
  // The abducted noise keeps the factual world: do(fog = its value) changes nothing.
  const Counterfactual same = explainer.counterfactual(env, crossing_state(0.4, 41.0, 0.0), detector, "fog", 0.4, 0, rng);
  EXPECT_EQ(same.after, -1.0);
  EXPECT_EQ(same.after_lo, -1.0);
}

TEST(Explainer, ScmControllerMatchesTheEnvsReferenceAction) {
  CrossingWorld env;
  const scm::Scm scm = ground_truth_scm(env);
  const ExplainPolicy reference = scm_controller_policy(scm, env.spec());
  env.reset(7);
  for (int t = 0; t < 10; ++t) {
    const Eigen::VectorXd values = env.scm_values();
    const Eigen::MatrixXd out = reference.evaluate(Eigen::MatrixXd(), values.transpose());
    EXPECT_NEAR(out(0, 0), (*env.reference_action())(0), 1e-12);
    env.step(*env.reference_action());
  }
}

TEST(Cfs, ReferenceControllerScoresOne) {
  CrossingWorld env;
  const ExplainPolicy reference = scm_controller_policy(ground_truth_scm(env), env.spec());
  ReferenceActor act_reference;
  const CfsReport report = measure_cfs(env, reference, act_reference, CfsRunOptions{}, "causal:reference");
  EXPECT_GT(report.states, 10);
  EXPECT_NEAR(report.cfs.cfs, 1.0, 1e-12);
  EXPECT_NEAR(report.policy.values.col(0).sum(), 1.0, 1e-12);
}

TEST(Cfs, FogOnlyPolicyScoresLowAndAPedestrianReaderHigh) {
  CrossingWorld env;
  const ExplainPolicy fog = fog_only_policy();
  ReferenceActor act_reference;
  const CfsReport fog_report = measure_cfs(env, fog, act_reference, CfsRunOptions{}, "causal:fog");
  EXPECT_LT(fog_report.cfs.cfs, 0.1);
  // Its whole distance comes from attributing everything to fog and nothing to the pedestrian.
  double loss = 0.0;
  for (const VariableContribution& c : fog_report.cfs.contributions) loss += c.cfs_loss;
  EXPECT_NEAR(loss, 1.0 - fog_report.cfs.cfs, 1e-12);
  EXPECT_NEAR(fog_report.policy.values(0, 0), 1.0, 1e-12);

  // The reference's formula on the observed pedestrian: right except where fog hides it.
  const ExplainPolicy reader = observation_policy(
      [](const Eigen::VectorXd& obs) {
        return Eigen::VectorXd::Constant(1, std::clamp(0.01 * obs(1) - 0.3 * obs(2) - 0.2, -1.0, 1.0));
      },
      {"accel"});
  const CfsReport reader_report = measure_cfs(env, reader, act_reference, CfsRunOptions{}, "causal:reader");
  EXPECT_GT(reader_report.cfs.cfs, fog_report.cfs.cfs + 0.3);
  EXPECT_LT(reader_report.cfs.cfs, 1.0);
  // What it gets wrong: its decisions hinge on the detection flag, the reference's do not.
  const auto worst = std::max_element(reader_report.cfs.contributions.begin(), reader_report.cfs.contributions.end(),
                                      [](const auto& a, const auto& b) { return a.cfs_loss < b.cfs_loss; });
  EXPECT_EQ(worst->variable, "detected");
  EXPECT_NEAR(worst->truth_mass, 0.0, 1e-12);  // exact in real arithmetic; vector reductions leave ~1e-17
}

TEST(Cfs, HandComputedScoreAndContributions) {
  AttributionMatrix truth{{"a", "b"}, {"u", "v"}, (Eigen::MatrixXd(2, 2) << 0.5, 1.0, 0.5, 0.0).finished(), 1, "t"};
  // Same content with rows and columns in another order.
  AttributionMatrix policy{{"b", "a"}, {"v", "u"}, (Eigen::MatrixXd(2, 2) << 0.0, 0.0, 1.0, 1.0).finished(), 1, "p"};
  const CfsResult result = causal_fidelity(policy, truth);
  EXPECT_NEAR(result.distance, std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(result.truth_norm, std::sqrt(1.5), 1e-12);
  EXPECT_NEAR(result.cfs, 1.0 - std::sqrt(0.5 / 1.5), 1e-12);
  ASSERT_EQ(result.contributions.size(), 2u);
  EXPECT_EQ(result.contributions[0].variable, "a");
  EXPECT_NEAR(result.contributions[0].cfs_loss, 0.25 / (std::sqrt(0.5) * std::sqrt(1.5)), 1e-12);
  EXPECT_NEAR(result.contributions[0].cfs_loss + result.contributions[1].cfs_loss, 1.0 - result.cfs, 1e-12);
  EXPECT_NEAR(causal_fidelity(truth, truth).cfs, 1.0, 0.0);
}

TEST(Cfs, MismatchedNamesAndZeroTruthAreInputErrors) {
  AttributionMatrix truth{{"a", "b"}, {"u"}, (Eigen::MatrixXd(2, 1) << 0.5, 0.5).finished(), 1, "t"};
  AttributionMatrix other{{"a", "c"}, {"u"}, (Eigen::MatrixXd(2, 1) << 0.5, 0.5).finished(), 1, "p"};
  try {
    causal_fidelity(other, truth, "p.json", "t.json");
    FAIL() << "expected an InputError";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), "p.json");
    EXPECT_EQ(error.location(), "/variables");
  }
  AttributionMatrix zero = truth;
  zero.values.setZero();
  EXPECT_THROW(causal_fidelity(truth, zero), InputError);
}

TEST(AttributionJson, RoundTripsAndRejectsBadFiles) {
  AttributionMatrix m{{"a", "b"}, {"u", "v"}, (Eigen::MatrixXd(2, 2) << 0.25, 0.0, 0.75, 0.0).finished(), 12, "causal:x"};
  const AttributionMatrix back = attribution_from_json(attribution_to_json(m), "m.json");
  EXPECT_EQ(back.variables, m.variables);
  EXPECT_EQ(back.outputs, m.outputs);
  EXPECT_EQ(back.values, m.values);
  EXPECT_EQ(back.states, 12);
  EXPECT_EQ(back.source, "causal:x");

  const auto expect_error = [](nlohmann::json document, const std::string& location) {
    try {
      attribution_from_json(document, "bad.json");
      FAIL() << "expected an InputError at " << location;
    } catch (const InputError& error) {
      EXPECT_EQ(error.file(), "bad.json");
      EXPECT_EQ(error.location(), location);
    }
  };
  nlohmann::json j = attribution_to_json(m);
  j["values"][1][0] = -0.75;
  expect_error(j, "/values/1/0");
  j = attribution_to_json(m);
  j["values"][1][0] = 0.5;  // column u sums to 0.75
  expect_error(j, "/values");
  j = attribution_to_json(m);
  j["values"][0] = {0.25};
  expect_error(j, "/values/0");
  j = attribution_to_json(m);
  j["variables"] = {"a", "a"};
  expect_error(j, "/variables/1");
  j = attribution_to_json(m);
  j.erase("outputs");
  expect_error(j, "/outputs");
}

TEST(AttributionMatrix, AllZeroColumnsStayZero) {
  Eigen::MatrixXd m = (Eigen::MatrixXd(2, 2) << 1.0, 0.0, 3.0, 0.0).finished();
  normalize_columns(m);
  EXPECT_DOUBLE_EQ(m(0, 0), 0.25);
  EXPECT_DOUBLE_EQ(m(1, 0), 0.75);
  EXPECT_EQ(m(0, 1), 0.0);
  EXPECT_EQ(m(1, 1), 0.0);
}

}  // namespace
}  // namespace cpo::explain
