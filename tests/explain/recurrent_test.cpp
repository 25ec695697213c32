#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <tuple>

#include "crossing_world.hpp"
#include "explain/attribution.hpp"
#include "explain/explainer.hpp"

namespace cpo::explain {
namespace {

using testing::CrossingWorld;
using testing::crossing_state;

/// A 2-layer GRU policy for `spec` whose action head has gain 1 (not 0.01), so that its action
/// moves visibly with the observation and the recurrent state.
rl::ActorCritic gru_policy(const rl::EnvSpec& spec) {
  rl::PolicyDef def;
  def.kind = rl::PolicyKind::gru;
  def.hidden = {};
  def.gru_layers = 2;
  def.gru_units = 6;
  def.init_log_std = -1.0;
  Rng rng(7);
  rl::ActorCritic policy(def, spec, rng);
  for (nn::Parameter* p : policy.parameters())
    if (p->name == "actor/l0/weight") p->value *= 100.0;
  return policy;
}

/// Frozen statistics of the crossing world's observation [fog, ped_x, ped_vy, detected].
rl::ObservationNormalizer crossing_normalizer() {
  rl::ObservationNormalizer normalizer(4, true);
  normalizer.stats.mean << 0.5, 25.0, 0.0, 0.5;
  normalizer.stats.var << 0.1, 200.0, 1.3, 0.25;
  return normalizer;
}

/// The state h_{t-1} an agent holds after acting in 4 steps of an episode.
std::vector<Eigen::MatrixXd> history_state(rl::ActorCritic& policy, const rl::ObservationNormalizer& normalizer) {
  CrossingWorld env;
  std::vector<Eigen::MatrixXd> hidden = policy.initial_hidden(1);
  Eigen::VectorXd obs = env.reset(3);
  rl::PolicyOutput out;
  for (int t = 0; t < 4; ++t) {
    policy.act(normalizer.normalize(obs.transpose()), hidden, Eigen::MatrixXd::Constant(1, 1, t == 0 ? 1.0 : 0.0),
               nullptr, out);
    obs = env.step(*env.reference_action()).obs;
  }
  return hidden;
}

/// The policy's clipped mean action on one observation, one step from (a copy of) `hidden`.
double mean_action(rl::ActorCritic& policy, const rl::ObservationNormalizer& normalizer, const Eigen::VectorXd& obs,
                   std::vector<Eigen::MatrixXd> hidden) {
  rl::PolicyOutput out;
  policy.act(normalizer.normalize(obs.transpose()), hidden, Eigen::MatrixXd::Zero(1, 1), nullptr, out);
  return std::clamp(out.actions(0, 0), -1.0, 1.0);
}

int row_of(const CausalExplainer& explainer, const std::string& name) {
  const auto& names = explainer.observed_variables();
  return static_cast<int>(std::find(names.begin(), names.end(), name) - names.begin());
}

TEST(RecurrentExplainer, EffectsAreMeasuredFromTheHeldHiddenState) {
  CrossingWorld env;
  rl::ActorCritic policy = gru_policy(env.spec());
  const rl::ObservationNormalizer normalizer = crossing_normalizer();
  const std::vector<Eigen::MatrixXd> hidden = history_state(policy, normalizer);
  ASSERT_EQ(hidden.size(), 2u);
  ASSERT_GT(hidden[0].norm(), 0.1);
  const std::vector<Eigen::MatrixXd> zero = policy.initial_hidden(1);

  CausalExplainer explainer(ground_truth_scm(env), env.spec());
  const ExplainPolicy view = actor_critic_policy(policy, normalizer, env.spec(), &hidden);
  const Eigen::VectorXd values = crossing_state(0.2, 30.0, 1.0);  // detected: the observation shows ped_vy
  Rng rng(1);
  const Eigen::MatrixXd effects = explainer.effects(env, values, view, rng);

  // do(ped_vy = 1 + 0.4) changes only the observed ped_vy; do(fog = 0.3) only the fog reading
  // (visibility 46.5 m still detects the pedestrian at 30 m).
  const Eigen::VectorXd obs = env.observe(values);
  for (const auto& [name, variable, stepped] : {std::tuple{"ped_vy", testing::ped_vy, 1.4}, std::tuple{"fog", testing::fog, 0.3}}) {
    Eigen::VectorXd intervened = values;
    intervened(variable) = stepped;
    if (variable == testing::fog) intervened(testing::visibility) = 60.0 - 45.0 * stepped;
    const Eigen::VectorXd changed = env.observe(intervened);
    const double held = std::abs(mean_action(policy, normalizer, changed, hidden) - mean_action(policy, normalizer, obs, hidden));
    const double fresh = std::abs(mean_action(policy, normalizer, changed, zero) - mean_action(policy, normalizer, obs, zero));
    EXPECT_NEAR(effects(row_of(explainer, name), 0), held, 1e-12) << name;
    EXPECT_GT(std::abs(held - fresh), 1e-6) << name << ": the recurrent state should matter";
  }

  const std::vector<Eigen::MatrixXd> before = hidden;
  const Explanation e = explainer.explain(env, values, view, rng);
  EXPECT_NEAR(e.action(0), mean_action(policy, normalizer, obs, hidden), 1e-12);
  EXPECT_NEAR(e.beta.col(0).sum(), 1.0, 1e-12);
  for (std::size_t layer = 0; layer < hidden.size(); ++layer) EXPECT_TRUE(hidden[layer] == before[layer]);
}

TEST(RecurrentExplainer, AVariableTheGruDoesNotReadHasNoEffect) {
  CrossingWorld env;
  rl::ActorCritic policy = gru_policy(env.spec());
  for (nn::Parameter* p : policy.parameters())
    if (p->name == "trunk/l0/weight_ih") p->value.col(2).setZero();  // the observed ped_vy
  const rl::ObservationNormalizer normalizer = crossing_normalizer();
  const std::vector<Eigen::MatrixXd> hidden = history_state(policy, normalizer);
  CausalExplainer explainer(ground_truth_scm(env), env.spec());
  Rng rng(1);
  const Explanation e =
      explainer.explain(env, crossing_state(0.2, 30.0, 1.0), actor_critic_policy(policy, normalizer, env.spec(), &hidden), rng);
  EXPECT_LT(e.effects[static_cast<std::size_t>(row_of(explainer, "ped_vy"))].change(0), 1e-15);
  EXPECT_GT(e.effects[static_cast<std::size_t>(row_of(explainer, "ped_x"))].change(0), 1e-4);
  EXPECT_NEAR(e.beta.col(0).sum(), 1.0, 1e-12);
}

TEST(RecurrentExplainer, DiscreteProbabilitiesComeFromTheHeldState) {
  CrossingWorld env;
  rl::EnvSpec spec = env.spec();
  spec.action_kind = rl::ActionKind::discrete;
  spec.action = {{"brake", 0.0, 2.0, ""}};
  spec.action_count = 3;
  rl::ActorCritic policy = gru_policy(spec);
  const rl::ObservationNormalizer normalizer = crossing_normalizer();
  const std::vector<Eigen::MatrixXd> hidden = history_state(policy, normalizer);
  const ExplainPolicy view = actor_critic_policy(policy, normalizer, spec, &hidden);
  ASSERT_TRUE(view.discrete);

  Eigen::MatrixXd obs(2, 4);
  obs.row(0) = env.observe(crossing_state(0.2, 30.0, 1.0)).transpose();
  obs.row(1) = env.observe(crossing_state(0.9, 40.0, -1.5)).transpose();
  const Eigen::MatrixXd probabilities = view.evaluate(obs, Eigen::MatrixXd());
  ASSERT_EQ(probabilities.cols(), 3);
  for (Eigen::Index r = 0; r < obs.rows(); ++r) {
    EXPECT_NEAR(probabilities.row(r).sum(), 1.0, 1e-12);
    rl::PolicyOutput mode;
    std::vector<Eigen::MatrixXd> state = hidden;
    policy.act(normalizer.normalize(obs.row(r)), state, Eigen::MatrixXd::Zero(1, 1), nullptr, mode);
    const auto chosen = static_cast<Eigen::Index>(mode.actions(0, 0));
    EXPECT_NEAR(probabilities(r, chosen), std::exp(mode.log_probs(0, 0)), 1e-12);
    EXPECT_EQ(probabilities.row(r).maxCoeff(), probabilities(r, chosen));
  }
}

TEST(RecurrentExplainer, NeedsTheActingAgentsHiddenState) {
  CrossingWorld env;
  rl::ActorCritic policy = gru_policy(env.spec());
  const rl::ObservationNormalizer normalizer = crossing_normalizer();
  EXPECT_THROW(actor_critic_policy(policy, normalizer, env.spec()), std::invalid_argument);
}

/// A GRU agent as eval::PolicyAgent is one: the mode from its carried state, reset per episode.
class GruAgent final : public Agent {
 public:
  GruAgent(rl::ActorCritic& policy, const rl::ObservationNormalizer& normalizer)
      : policy_(policy), normalizer_(normalizer) {}
  void begin_episode() override {
    hidden = policy_.initial_hidden(1);
    ++episodes;
  }
  Eigen::VectorXd act(const Eigen::VectorXd& obs, const rl::Env&) override {
    rl::PolicyOutput out;
    policy_.act(normalizer_.normalize(obs.transpose()), hidden, Eigen::MatrixXd::Zero(1, 1), nullptr, out);
    return out.actions.row(0).transpose();
  }
  std::vector<Eigen::MatrixXd> hidden;
  int episodes = 0;

 private:
  rl::ActorCritic& policy_;
  const rl::ObservationNormalizer& normalizer_;
};

TEST(RecurrentExplainer, MeasureCfsStartsEveryEpisodeFromAFreshState) {
  CrossingWorld env;
  rl::ActorCritic policy = gru_policy(env.spec());
  const rl::ObservationNormalizer normalizer = crossing_normalizer();
  GruAgent agent(policy, normalizer);
  CfsRunOptions options;
  options.episodes = 3;
  const CfsReport report =
      measure_cfs(env, actor_critic_policy(policy, normalizer, env.spec(), &agent.hidden), agent, options, "causal:gru");
  EXPECT_EQ(agent.episodes, 3);
  EXPECT_GT(report.states, 6);
  EXPECT_TRUE(std::isfinite(report.cfs.cfs));
  EXPECT_NEAR(report.policy.values.col(0).sum(), 1.0, 1e-12);
}

}  // namespace
}  // namespace cpo::explain
