#include <gtest/gtest.h>

#include <cmath>

#include "nn/optim.hpp"
#include "rl/ppo_loss.hpp"

namespace cpo::rl {
namespace {

// A hand-built minibatch of 3 samples where the "policy" is its outputs themselves (the new
// log-probs and values are parameters), so the expected loss and gradient follow directly from
// the PPO formulas (clip 0.2, ent 0.01, vf 0.5, value clipping on, advantages normalized):
//   sample 0: A > 0, ratio e^0.2 = 1.2214 > 1.2 -> clipped, no policy gradient;
//   sample 1: A < 0, ratio e^-0.2 = 0.8187 inside [0.8, 1.2] -> gradient −Â·ratio/3;
//   sample 2: ratio 1 -> gradient −Â/3.
struct Minibatch {
  nn::Parameter log_probs{"log_probs", Matrix(3, 1), Matrix::Zero(3, 1)};
  nn::Parameter values{"values", Matrix(3, 1), Matrix::Zero(3, 1)};
  MinibatchTargets targets;
  Matrix entropy = Matrix(3, 1);

  Minibatch() {
    log_probs.value << -0.5, -1.2, -0.1;
    values.value << 1.1, -0.15, 1.05;
    entropy << 0.6, 0.7, 0.8;
    targets.old_log_probs = Matrix(3, 1);
    targets.old_log_probs << -0.7, -1.0, -0.1;
    targets.advantages = Matrix(3, 1);
    targets.advantages << 1.0, -2.0, 0.5;
    targets.returns = Matrix(3, 1);
    targets.returns << 1.0, 0.0, 2.0;
    targets.old_values = Matrix(3, 1);
    targets.old_values << 0.8, 0.3, 1.0;
  }

  PpoLoss record(nn::Tape& tape, const PpoConfig& config) {
    PolicyEvaluation evaluation{tape.parameter(log_probs), tape.constant(entropy), tape.parameter(values)};
    return ppo_loss(tape, evaluation, targets, config);
  }
};

TEST(PpoLoss, MatchesHandComputedValuesAndGradient) {
  Minibatch batch;
  nn::Tape tape;
  const PpoConfig config;  // CleanRL defaults: clip 0.2, ent 0.01, vf 0.5, clip_vloss, norm_adv
  const PpoLoss loss = batch.record(tape, config);
  EXPECT_NEAR(loss.policy_loss, -0.11731247771691027, 1e-12);
  EXPECT_NEAR(loss.value_loss, 0.15583333333333332, 1e-12);
  EXPECT_NEAR(loss.entropy, 0.7, 1e-12);
  EXPECT_NEAR(loss.loss.item(), -0.046395811050243596, 1e-12);
  EXPECT_NEAR(loss.approx_kl, 0.013377837079383928, 1e-12);
  EXPECT_NEAR(loss.old_approx_kl, 0.0, 1e-12);
  EXPECT_NEAR(loss.clipfrac, 1.0 / 3.0, 1e-12);

  tape.backward(loss.loss);
  // Normalized advantages: (A − mean) / (sd_{n−1} + 1e-8) = 0.72587, −1.14065, 0.41478.
  EXPECT_NEAR(batch.log_probs.grad(0, 0), 0.0, 1e-12);
  EXPECT_NEAR(batch.log_probs.grad(1, 0), 1.1406468571066937 * std::exp(-0.2) / 3.0, 1e-9);
  EXPECT_NEAR(batch.log_probs.grad(2, 0), -0.41478067531152496 / 3.0, 1e-9);
  // Value: 0.5·vf·∂max((v−R)², (v_clip−R)²)/∂v / 3; sample 1's clipped branch is saturated.
  EXPECT_NEAR(batch.values.grad(0, 0), 0.5 * 0.5 * 2.0 * 0.1 / 3.0, 1e-12);
  EXPECT_NEAR(batch.values.grad(1, 0), 0.5 * 0.5 * 2.0 * -0.15 / 3.0, 1e-12);
  EXPECT_NEAR(batch.values.grad(2, 0), 0.5 * 0.5 * 2.0 * (1.05 - 2.0) / 3.0, 1e-12);
}

TEST(PpoLoss, GradientMatchesFiniteDifferences) {
  PpoConfig config;
  config.clip_vloss = false;
  config.ent_coef = 0.0;
  Minibatch batch;
  batch.log_probs.value << -0.65, -1.1, -0.05;  // all ratios inside the clip range
  nn::Tape tape;
  const PpoLoss loss = batch.record(tape, config);
  tape.backward(loss.loss);
  for (nn::Parameter* p : {&batch.log_probs, &batch.values}) {
    for (int i = 0; i < 3; ++i) {
      const double saved = p->value(i, 0), h = 1e-6;
      nn::Tape probe;
      p->value(i, 0) = saved + h;
      const double up = batch.record(probe, config).loss.item();
      probe.clear();
      p->value(i, 0) = saved - h;
      const double down = batch.record(probe, config).loss.item();
      p->value(i, 0) = saved;
      EXPECT_NEAR(p->grad(i, 0), (up - down) / (2 * h), 1e-7) << p->name << " " << i;
    }
  }
}

TEST(PpoLoss, WithoutNormalizationOrClippingIsTheVanillaObjective) {
  PpoConfig config;
  config.norm_adv = false;
  config.clip_vloss = false;
  config.clip_coef = 10.0;  // never clips
  config.ent_coef = 0.5;
  Minibatch batch;
  nn::Tape tape;
  const PpoLoss loss = batch.record(tape, config);
  const double r0 = std::exp(0.2), r1 = std::exp(-0.2);
  const double pg = -(1.0 * r0 + -2.0 * r1 + 0.5 * 1.0) / 3.0;
  const double v = 0.5 * (0.01 + 0.0225 + 0.9025) / 3.0;
  EXPECT_NEAR(loss.policy_loss, pg, 1e-12);
  EXPECT_NEAR(loss.value_loss, v, 1e-12);
  EXPECT_NEAR(loss.loss.item(), pg - 0.5 * 0.7 + 0.5 * v, 1e-12);
  EXPECT_DOUBLE_EQ(loss.clipfrac, 0.0);
}

}  // namespace
}  // namespace cpo::rl

namespace cpo::rl {
namespace {

// The float32 training pass (networks outside the tape) gives the float64 tape's PPO gradient
// within float precision, for both action kinds, and a fixed result per input.
class PrecisionTest : public ::testing::TestWithParam<ActionKind> {};

TEST_P(PrecisionTest, Float32GradientMatchesTheFloat64Tape) {
  EnvSpec spec;
  spec.name = "test";
  for (int i = 0; i < 5; ++i) spec.observation.push_back({"o" + std::to_string(i), -1.0, 1.0, ""});
  spec.action_kind = GetParam();
  spec.action = {{"a0", -1.0, 1.0, ""}, {"a1", -1.0, 1.0, ""}};
  if (GetParam() == ActionKind::discrete) {
    spec.action = {{"a", 0.0, 3.0, ""}};
    spec.action_count = 4;
  }
  PolicyDef def;
  def.hidden = {32, 32};
  def.init_log_std = -0.3;
  Rng rng_obs(11);
  const Eigen::Index m = 48;
  Matrix obs(m, 5), actions(m, static_cast<Eigen::Index>(spec.action.size()));
  for (Eigen::Index k = 0; k < obs.size(); ++k) obs.data()[k] = rng_obs.normal();
  for (Eigen::Index k = 0; k < actions.size(); ++k)
    actions.data()[k] = GetParam() == ActionKind::discrete ? static_cast<double>(rng_obs.below(4)) : rng_obs.normal();
  MinibatchTargets targets;
  targets.old_log_probs = Matrix::Constant(m, 1, GetParam() == ActionKind::discrete ? -1.4 : -2.0);
  targets.advantages = Matrix::Random(m, 1);
  targets.returns = Matrix::Random(m, 1);
  targets.old_values = Matrix::Random(m, 1) * 0.1;
  PpoConfig config;

  auto gradients = [&](Precision precision) {
    def.precision = precision;
    Rng init(21);
    ActorCritic policy(def, spec, init);
    std::vector<nn::Parameter*> params = policy.parameters();
    nn::zero_grad(params);
    nn::Tape tape;
    const PpoLoss loss = ppo_loss(tape, policy.evaluate(tape, obs, actions), targets, config);
    tape.backward(loss.loss);
    policy.finish_backward();
    std::vector<Matrix> grads;
    for (nn::Parameter* p : params) grads.push_back(p->grad);
    grads.push_back(Matrix::Constant(1, 1, loss.loss.item()));
    return grads;
  };
  const std::vector<Matrix> reference = gradients(Precision::float64);
  const std::vector<Matrix> fast = gradients(Precision::float32);
  ASSERT_EQ(fast.size(), reference.size());
  for (std::size_t k = 0; k < fast.size(); ++k) {
    EXPECT_LT((fast[k] - reference[k]).norm(), 1e-4 * reference[k].norm() + 1e-9) << "parameter " << k;
  }
  const std::vector<Matrix> again = gradients(Precision::float32);
  for (std::size_t k = 0; k < fast.size(); ++k) EXPECT_EQ(fast[k], again[k]) << "parameter " << k;
}

INSTANTIATE_TEST_SUITE_P(ActionKinds, PrecisionTest, ::testing::Values(ActionKind::discrete, ActionKind::continuous));

}  // namespace
}  // namespace cpo::rl
