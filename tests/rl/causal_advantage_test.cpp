#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <functional>
#include <memory>
#include <numbers>

#include "metrics_rows.hpp"
#include "core/error.hpp"
#include "nn/layers.hpp"
#include "rl/causal_advantage.hpp"
#include "rl/ppo.hpp"

namespace cpo::rl {
namespace {

using testing::expect_same_rows;
using testing::without_timing;

/// A one-step-context env whose SCM is R = A × C: the context C is drawn at every step, the
/// best action is sign(C). Observation [C]; the reference controller is A = C.
class ProductWorld final : public Env {
 public:
  ProductWorld() {
    spec_.name = "product_world";
    spec_.observation = {{"c", -2.0, 2.0, "C"}};
    spec_.action = {{"a", -1.0, 1.0, "A"}};
    spec_.max_episode_steps = 16;
    spec_.conditions = {"default"};
  }
  static nlohmann::json scm() {
    return {{"name", "product"},
            {"variables",
             {{{"name", "C"}, {"kind", "continuous"}, {"role", "observed"}, {"bounds", {-2.0, 2.0}}},
              {{"name", "A"}, {"kind", "continuous"}, {"role", "action"}, {"bounds", {-1.0, 1.0}}},
              {{"name", "R"}, {"kind", "continuous"}, {"role", "reward"}}}},
            {"edges", json::array({json::array({"C", "A"}), json::array({"C", "R"}), json::array({"A", "R"})})},
            {"mechanisms",
             {{"C", {{"type", "linear"}, {"intercept", 0.0}, {"noise", {{"type", "uniform"}, {"lo", -2.0}, {"hi", 2.0}}}}},
              {"A", {{"type", "linear"}, {"coef", {{"C", 1.0}}}, {"intercept", 0.0}}},
              {"R", {{"type", "product"}, {"factors", {"A", "C"}}}}}}};
  }
  const EnvSpec& spec() const override { return spec_; }
  Eigen::VectorXd reset(std::uint64_t seed) override {
    rng_ = Rng(seed);
    steps_ = 0;
    draw();
    return Eigen::VectorXd::Constant(1, c_);
  }
  Step step(const Eigen::VectorXd& action) override {
    Step result;
    result.reward = std::clamp(action(0), -1.0, 1.0) * c_;
    ++steps_;
    draw();
    result.truncated = steps_ >= static_cast<std::uint64_t>(spec_.max_episode_steps);
    result.obs = Eigen::VectorXd::Constant(1, c_);
    return result;
  }
  void set_condition(const std::string& condition) override { require_condition(spec_, condition); }
  const std::string& condition() const override { return spec_.conditions.front(); }
  std::optional<nlohmann::json> ground_truth_scm() const override { return scm(); }
  Eigen::VectorXd scm_values() const override {
    Eigen::VectorXd v(3);
    v << c_, std::clamp(c_, -1.0, 1.0), std::clamp(c_, -1.0, 1.0) * c_;
    return v;
  }
  std::uint64_t state_hash() const override { return splitmix64(std::bit_cast<std::uint64_t>(c_) + steps_); }
  std::unique_ptr<Env> clone() const override { return std::make_unique<ProductWorld>(*this); }

 private:
  void draw() { c_ = rng_.uniform(-2.0, 2.0); }
  EnvSpec spec_;
  Rng rng_;
  double c_ = 0.0;
  std::uint64_t steps_ = 0;
};

void register_product_world() {
  static const bool registered = register_env(
      "product_world", [](const nlohmann::json&) { return std::make_unique<ProductWorld>(); }, "test: R = A x C");
  (void)registered;
}

/// A 2-step, 2-env rollout with contexts `c` and actions `a` (row t·N + i).
RolloutBuffer product_rollout(const std::vector<double>& c, const std::vector<double>& a) {
  RolloutBuffer rollout;
  rollout.allocate(2, 2, 1, 1, 3, {});
  for (Eigen::Index r = 0; r < 4; ++r) {
    rollout.scm_values(r, 0) = c[static_cast<std::size_t>(r)];
    rollout.actions(r, 0) = a[static_cast<std::size_t>(r)];
  }
  for (Eigen::Index t = 0; t < 2; ++t)
    for (Eigen::Index i = 0; i < 2; ++i) rollout.advantages(t, i) = 0.1 * static_cast<double>(rollout.row(t, i)) - 0.2;
  return rollout;
}

TEST(CausalAdvantage, PhiOnAProductScmMatchesAHandComputation) {
  ProductWorld env;
  CausalAdvantageConfig config;
  config.lambda = 0.5;
  config.observational = ObservationalEstimator::kernel;
  CausalAdvantage correction(config, env);
  EXPECT_EQ(correction.context_variables(), std::vector<std::string>{"C"});

  const std::vector<double> c = {1.0, -1.0, 2.0, 0.5};
  const std::vector<double> a = {0.5, 0.5, -0.5, 1.5};  // the last is executed clipped to 1
  RolloutBuffer rollout = product_rollout(c, a);
  const CausalTerms terms = correction.causal_terms(rollout);
  const std::vector<double> executed = {0.5, 0.5, -0.5, 1.0};
  // E[R | do(A = a), C = c] = a·c exactly (no noise).
  for (int r = 0; r < 4; ++r) EXPECT_NEAR(terms.interventional(r), executed[r] * c[r], 1e-12);

  // Nadaraya–Watson with Silverman's bandwidth h = σ (4 / (3 n))^(1/5), σ the population sd.
  const double mean = (0.5 + 0.5 - 0.5 + 1.0) / 4.0;
  double var = 0.0;
  for (double x : executed) var += (x - mean) * (x - mean) / 4.0;
  const double h = std::sqrt(var) * std::pow(4.0 / (3.0 * 4.0), 0.2);
  EXPECT_NEAR(silverman_bandwidth(Eigen::Map<const Eigen::MatrixXd>(executed.data(), 4, 1))(0), h, 1e-12);
  for (int t = 0; t < 4; ++t) {
    double numerator = 0.0, denominator = 0.0;
    for (int s = 0; s < 4; ++s) {
      const double w = std::exp(-0.5 * std::pow((executed[t] - executed[s]) / h, 2));
      numerator += w * executed[s] * c[s];
      denominator += w;
    }
    EXPECT_NEAR(terms.observational(t), numerator / denominator, 1e-12);
    EXPECT_NEAR(terms.phi(t), executed[t] * c[t] - numerator / denominator, 1e-12);
  }

  // A += λ (Φ − mean) / (sd + 1e-8), the returns untouched.
  const Eigen::MatrixXd before = rollout.advantages, returns = rollout.returns;
  ProductWorld prototype;
  std::vector<std::unique_ptr<Env>> envs;
  envs.push_back(prototype.clone());
  VectorEnv vector_env(std::move(envs), 1, nullptr);
  MetricsRow metrics;
  CausalAdvantage fresh(config, env);
  fresh.correct_advantages(rollout, vector_env, metrics);
  const double phi_mean = terms.phi.mean();
  const double phi_sd = std::sqrt((terms.phi.array() - phi_mean).square().mean());
  for (Eigen::Index t = 0; t < 2; ++t) {
    for (Eigen::Index i = 0; i < 2; ++i) {
      const double expected = before(t, i) + 0.5 * (terms.phi(rollout.row(t, i)) - phi_mean) / (phi_sd + 1e-8);
      EXPECT_NEAR(rollout.advantages(t, i), expected, 1e-12);
    }
  }
  EXPECT_TRUE(rollout.returns == returns);
  ASSERT_EQ(metrics.size(), 5u);
  EXPECT_EQ(metrics[0].first, "causal/phi_mean");
  EXPECT_NEAR(metrics[0].second, phi_mean, 1e-12);
  EXPECT_EQ(metrics[1].first, "causal/phi_sd");
  EXPECT_NEAR(metrics[1].second, phi_sd, 1e-12);
}

TEST(CausalAdvantage, RewardPhiScaleKeepsPhiInTheRewardsUnits) {
  // /cpo/phi_scale = reward: A += λ Φ s, s = ‖scaled rewards‖ / ‖raw rewards‖ of the batch.
  ProductWorld env;
  CausalAdvantageConfig config;
  config.lambda = 0.5;
  config.observational = ObservationalEstimator::kernel;
  config.phi_scale = PhiScale::reward;
  const std::vector<double> c = {1.0, -1.0, 2.0, 0.5};
  const std::vector<double> a = {0.5, 0.5, -0.5, 1.5};
  RolloutBuffer rollout = product_rollout(c, a);
  for (Eigen::Index t = 0; t < 2; ++t) {
    for (Eigen::Index i = 0; i < 2; ++i) {
      rollout.raw_rewards(t, i) = 1.0 + static_cast<double>(rollout.row(t, i));
      rollout.rewards(t, i) = 0.25 * rollout.raw_rewards(t, i);  // a reward scaler dividing by 4
    }
  }
  const CausalTerms terms = CausalAdvantage(config, env).causal_terms(rollout);
  const Eigen::MatrixXd before = rollout.advantages;
  ProductWorld prototype;
  std::vector<std::unique_ptr<Env>> envs;
  envs.push_back(prototype.clone());
  VectorEnv vector_env(std::move(envs), 1, nullptr);
  MetricsRow metrics;
  CausalAdvantage(config, env).correct_advantages(rollout, vector_env, metrics);
  for (Eigen::Index t = 0; t < 2; ++t) {
    for (Eigen::Index i = 0; i < 2; ++i)
      EXPECT_NEAR(rollout.advantages(t, i), before(t, i) + 0.5 * 0.25 * terms.phi(rollout.row(t, i)), 1e-12);
  }
  ASSERT_EQ(metrics.size(), 6u);
  EXPECT_EQ(metrics[2].first, "causal/reward_scale");
  EXPECT_NEAR(metrics[2].second, 0.25, 1e-12);

  // Without reward scaling (raw = scaled rewards), Φ is added in the reward's own units.
  RolloutBuffer unscaled = product_rollout(c, a);
  unscaled.raw_rewards = unscaled.rewards = Eigen::MatrixXd::Constant(2, 2, 3.0);
  const Eigen::MatrixXd unscaled_before = unscaled.advantages;
  MetricsRow unscaled_metrics;
  CausalAdvantage(config, env).correct_advantages(unscaled, vector_env, unscaled_metrics);
  for (Eigen::Index t = 0; t < 2; ++t) {
    for (Eigen::Index i = 0; i < 2; ++i)
      EXPECT_NEAR(unscaled.advantages(t, i), unscaled_before(t, i) + 0.5 * terms.phi(unscaled.row(t, i)), 1e-12);
  }
}

/// `spec` written to a file of the test's temp dir, as the source expert:FILE.
std::string expert_source(const nlohmann::json& spec, const std::string& name) {
  const std::string path = ::testing::TempDir() + "/" + name + ".json";
  write_json_atomic(path, spec);
  return "expert:" + path;
}

TEST(CausalAdvantage, ExpertScmVariablesAreReadFromTheEnvByName) {
  ProductWorld env;
  CausalAdvantageConfig config;
  config.lambda = 0.5;
  config.observational = ObservationalEstimator::kernel;
  const std::vector<double> c = {1.0, -1.0, 2.0, 0.5}, a = {0.5, 0.5, -0.5, 1.0};
  const CausalTerms truth = CausalAdvantage(config, env).causal_terms(product_rollout(c, a));

  // The same SCM with its variables in another order reads C from the env's first column still.
  nlohmann::json reordered = ProductWorld::scm();
  std::reverse(reordered["variables"].begin(), reordered["variables"].end());
  config.scm = expert_source(reordered, "reordered");
  const CausalTerms same = CausalAdvantage(config, env).causal_terms(product_rollout(c, a));
  EXPECT_EQ(same.interventional, truth.interventional);

  // An SCM that leaves C out (as an omitted confounder is left out) has no context to read.
  nlohmann::json without_c = {
      {"name", "without_c"},
      {"variables", {ProductWorld::scm()["variables"][1], ProductWorld::scm()["variables"][2]}},
      {"edges", json::array({json::array({"A", "R"})})},
      {"mechanisms", {{"R", {{"type", "linear"}, {"coef", {{"A", 2.0}}}, {"intercept", 0.0}}}}}};
  config.scm = expert_source(without_c, "without_c");
  CausalAdvantage omitted(config, env);
  EXPECT_TRUE(omitted.context_variables().empty());
  const CausalTerms terms = omitted.causal_terms(product_rollout(c, a));
  for (int r = 0; r < 4; ++r) EXPECT_NEAR(terms.interventional(r), 2.0 * a[static_cast<std::size_t>(r)], 1e-12);

  // A context variable the env does not report cannot be read.
  nlohmann::json invented = ProductWorld::scm();
  invented["variables"].push_back({{"name", "U"}, {"kind", "continuous"}, {"role", "latent"}});
  invented["edges"].push_back(json::array({"U", "C"}));
  invented["mechanisms"]["C"]["coef"] = {{"U", 1.0}};
  config.scm = expert_source(invented, "invented");
  try {
    CausalAdvantage correction(config, env, "cfg.json");
    FAIL() << "expected an InputError";
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "/cpo/scm");
    EXPECT_NE(std::string(error.what()).find("'U'"), std::string::npos) << error.what();
  }
}

TEST(CausalAdvantage, CheckCpoScmNeedsTheRewardCausedByTheAction) {
  ProductWorld env;
  EXPECT_NO_THROW(check_cpo_scm(scm::load_scm(ProductWorld::scm()), env.spec(), false, "f.json", "/cpo"));
  nlohmann::json cut = ProductWorld::scm();
  cut["edges"] = json::array({json::array({"C", "A"}), json::array({"C", "R"})});
  cut["mechanisms"]["R"] = {{"type", "linear"}, {"coef", {{"C", 1.0}}}, {"intercept", 0.0}};
  try {
    check_cpo_scm(scm::load_scm(cut), env.spec(), false, "f.json", "/cpo");
    FAIL() << "expected an InputError";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), "f.json");
    EXPECT_EQ(error.location(), "/cpo/scm");
    EXPECT_NE(std::string(error.what()).find("caused by the action"), std::string::npos) << error.what();
  }
}

TEST(CausalAdvantage, KernelRegressionOfDiscreteActionsAveragesTheSameAction) {
  const Eigen::MatrixXd actions = (Eigen::MatrixXd(4, 1) << 0, 1, 0, 1).finished();
  const Eigen::VectorXd outcomes = (Eigen::VectorXd(4) << 1.0, 2.0, 3.0, 6.0).finished();
  const Eigen::VectorXd estimate = kernel_regression(actions, outcomes, Eigen::VectorXd::Ones(1), true);
  EXPECT_EQ(estimate, (Eigen::VectorXd(4) << 2.0, 4.0, 2.0, 4.0).finished());
}

TEST(CausalAdvantage, BadSourcesAreInputErrors) {
  ProductWorld env;
  CausalAdvantageConfig config;
  config.scm = "oracle";
  try {
    CausalAdvantage correction(config, env, "cfg.json");
    FAIL() << "expected an InputError";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), "cfg.json");
    EXPECT_EQ(error.location(), "/cpo/scm");
  }
  config.scm = "ground_truth";
  config.k_samples = 0;
  EXPECT_THROW(CausalAdvantage(config, env), InputError);
  EXPECT_THROW(parse_observational("mean", "cfg.json", "/cpo/observational"), InputError);
}

TEST(CausalAdvantage, CpoSectionDeclaresDefaultsAndValidates) {
  register_product_world();  // /env/name must be a registered env
  ConfigSchema schema;
  declare_ppo_experiment(schema);
  declare_cpo_section(schema);
  const json user = {{"env", {{"name", "product_world"}}}, {"train", {{"seed", 7}}},
                     {"cpo", {{"lambda", 0.2}, {"observational", "policy"}, {"scm", "learned"}}}};
  const CausalAdvantageConfig config = parse_cpo_section(schema.resolve(user, "c.json"), "c.json");
  EXPECT_EQ(config.lambda, 0.2);
  EXPECT_EQ(config.k_samples, 8);
  EXPECT_EQ(config.observational, ObservationalEstimator::policy);
  EXPECT_EQ(config.scm, "learned");
  EXPECT_EQ(config.seed, 7u);
  // A PPO config read with the CPO schema stays PPO.
  const json ppo_user = {{"env", {{"name", "product_world"}}}};
  EXPECT_EQ(parse_cpo_section(ppo_experiment_schema().resolve(ppo_user, "p.json"), "p.json").lambda, 0.0);
  const ExperimentConfig experiment =
      parse_experiment(ppo_experiment_schema().resolve(user, "c.json"), "c.json");
  EXPECT_EQ(CausalAdvantage::from_experiment(experiment)->context_variables(), std::vector<std::string>{"C"});
  json bad = user;
  bad["cpo"]["lambda"] = -1.0;
  try {
    schema.resolve(bad, "c.json");
    FAIL() << "expected an InputError";
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "/cpo/lambda");
  }
}

TEST(CausalAdvantage, LearnedScmIsFitOnTheRollout) {
  ProductWorld env;
  CausalAdvantageConfig config;
  config.scm = "learned";
  config.observational = ObservationalEstimator::kernel;  // no policy needed to test the fit
  CausalAdvantage correction(config, env);
  EXPECT_TRUE(correction.scm().mechanisms.empty());
  RolloutBuffer rollout = product_rollout({1.0, -1.0, 2.0, 0.5}, {0.5, 0.5, -0.5, 1.0});
  for (Eigen::Index r = 0; r < 4; ++r) {
    rollout.scm_values(r, 1) = std::clamp(rollout.scm_values(r, 0), -1.0, 1.0);
    rollout.scm_values(r, 2) = rollout.scm_values(r, 1) * rollout.scm_values(r, 0);
  }
  const CausalTerms terms = correction.causal_terms(rollout);
  EXPECT_EQ(correction.scm().mechanisms.count("R"), 1u);  // fit (linear: the undeclared default)
  EXPECT_EQ(terms.interventional.size(), 4);
  EXPECT_TRUE(terms.phi.allFinite());
}

ExperimentConfig product_config() {
  register_product_world();
  json user = {{"env", {{"name", "product_world"}}},
               {"train", {{"total_steps", 3 * 2 * 32}, {"num_envs", 2}, {"seed", 3}}},
               {"ppo", {{"num_steps", 32}, {"num_minibatches", 2}, {"update_epochs", 2}, {"learning_rate", 3e-3}}},
               {"policy", {{"hidden", {8}}}}};
  return parse_experiment(ppo_experiment_schema().resolve(user, "test.json"), "test.json");
}

TEST(CausalAdvantage, LambdaZeroIsPpoBitForBit) {
  const ExperimentConfig config = product_config();
  ProductWorld env;
  CausalAdvantageConfig zero;
  zero.lambda = 0.0;
  PpoTrainer ppo(config, nullptr);
  PpoTrainer cpo_zero(config, nullptr, std::make_shared<CausalAdvantage>(zero, env));
  CausalAdvantageConfig half;
  half.lambda = 0.5;
  PpoTrainer cpo(config, nullptr, std::make_shared<CausalAdvantage>(half, env));
  bool differs = false;
  while (!ppo.finished()) {
    const MetricsRow a = without_timing(ppo.iterate());
    const MetricsRow b = without_timing(cpo_zero.iterate());
    const MetricsRow c = without_timing(cpo.iterate());
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t k = 0; k < a.size(); ++k) {
      EXPECT_EQ(a[k].first, b[k].first);
      if (!std::isnan(a[k].second)) {
        EXPECT_EQ(a[k].second, b[k].second) << a[k].first;  // bit-identical
      }
    }
    EXPECT_TRUE(std::any_of(c.begin(), c.end(), [](const auto& e) { return e.first == "causal/phi_sd"; }));
    for (const auto& [key, value] : c) {
      const auto same = std::find_if(a.begin(), a.end(), [&](const auto& e) { return e.first == key; });
      if (same != a.end() && !std::isnan(value) && same->second != value) differs = true;
    }
  }
  const Matrix& plain = ppo.rollout().advantages;
  const Matrix& zero_lambda = cpo_zero.rollout().advantages;
  ASSERT_EQ(plain.rows(), zero_lambda.rows());
  ASSERT_EQ(plain.cols(), zero_lambda.cols());
  EXPECT_TRUE(plain == zero_lambda);
  EXPECT_TRUE(differs) << "λ = 0.5 should change the training";
}

TEST(CausalAdvantage, PolicyEstimatorAveragesTheScmOverPolicyActions) {
  const ExperimentConfig config = product_config();
  PpoTrainer trainer(config, nullptr);
  ProductWorld env;
  CausalAdvantageConfig cpo;
  cpo.observational = ObservationalEstimator::policy;
  cpo.policy_samples = 4000;
  CausalAdvantage correction(cpo, env);
  EXPECT_THROW(correction.causal_terms(product_rollout({1.0, 0.0, 2.0, -1.0}, {0.5, 0.5, -0.5, 1.0})), std::logic_error);
  correction.bind_policy(trainer.policy());

  RolloutBuffer rollout = product_rollout({1.0, 0.0, 2.0, -1.0}, {0.5, 0.5, -0.5, 1.0});
  for (Eigen::Index r = 0; r < 4; ++r) rollout.obs(r, 0) = rollout.scm_values(r, 0);  // norm_obs is off
  const CausalTerms terms = correction.causal_terms(rollout);
  EXPECT_EQ(terms.observational(1), 0.0);  // C = 0: R = A·0 for every sampled action

  // E_{a ~ π(·|s)}[clip(a)·c] = c·E[clip(a)], with π = N(mean(s), σ) of the untrained policy.
  double sigma = 0.0;
  for (nn::Parameter* p : trainer.policy().parameters())
    if (p->name == "actor/log_std") sigma = std::exp(p->value(0, 0));
  ASSERT_GT(sigma, 0.0);
  PolicyOutput mean;
  std::vector<Eigen::MatrixXd> hidden;
  trainer.policy().act(rollout.obs, hidden, Eigen::MatrixXd::Zero(4, 1), nullptr, mean);
  Rng rng(11);
  for (int r : {0, 2, 3}) {
    double clipped = 0.0;
    constexpr int kDraws = 200000;
    for (int k = 0; k < kDraws; ++k) clipped += std::clamp(rng.normal(mean.actions(r, 0), sigma), -1.0, 1.0);
    const double c = rollout.scm_values(r, 0);
    EXPECT_NEAR(terms.observational(r), c * clipped / kDraws, 0.03 * std::abs(c)) << "row " << r;
  }
}

/// A CPO config on ProductWorld whose correction uses the `policy` estimator.
ExperimentConfig policy_estimator_config(const std::string& policy_type) {
  register_product_world();
  json user = {{"env", {{"name", "product_world"}}},
               {"train", {{"total_steps", 3 * 2 * 32}, {"num_envs", 2}, {"seed", 3}}},
               {"ppo", {{"num_steps", 32}, {"num_minibatches", 2}, {"update_epochs", 2}, {"learning_rate", 3e-3},
                        {"norm_obs", true}}},
               {"policy", {{"type", policy_type}, {"hidden", {8}}, {"gru_units", 8}, {"seq_len", 8}, {"init_log_std", -1.0}}},
               {"cpo", {{"lambda", 0.5}, {"observational", "policy"}}}};
  return parse_experiment(ppo_experiment_schema().resolve(user, "test.json"), "test.json");
}

/// E[clip(X, -1, 1)] for X ~ N(mu, sigma).
double clipped_gaussian_mean(double mu, double sigma) {
  const auto cdf = [](double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); };
  const auto pdf = [](double z) { return std::exp(-0.5 * z * z) / std::sqrt(2.0 * std::numbers::pi); };
  const double a = (-1.0 - mu) / sigma, b = (1.0 - mu) / sigma;
  return -cdf(a) + (1.0 - cdf(b)) + mu * (cdf(b) - cdf(a)) + sigma * (pdf(a) - pdf(b));
}

/// Runs the policy estimator inside the trainer (between GAE and the update, with the policy the
/// trainer binds) and compares it with c_t·E[clip(a)], a ~ N(μ_t, σ): the exact value for R = A·C,
/// with μ_t replayed step by step through each env's stored observations from its first stored
/// recurrent state, i.e. independently of the stored per-step states the estimator reads.
class ReplayedPolicyEstimator final : public AdvantageCorrection {
 public:
  explicit ReplayedPolicyEstimator(std::shared_ptr<CausalAdvantage> estimator) : estimator_(std::move(estimator)) {}
  void bind_policy(ActorCritic& policy) override {
    policy_ = &policy;
    estimator_->bind_policy(policy);
  }
  void correct_advantages(RolloutBuffer& rollout, VectorEnv&, MetricsRow&) override {
    const CausalTerms terms = estimator_->causal_terms(rollout);
    double sigma = 0.0;
    for (nn::Parameter* p : policy_->parameters())
      if (p->name == "actor/log_std") sigma = std::exp(p->value(0, 0));
    for (Eigen::Index i = 0; i < rollout.num_envs; ++i) {
      std::vector<Eigen::MatrixXd> hidden;
      for (const Eigen::MatrixXd& layer : rollout.hidden) hidden.push_back(layer.row(rollout.row(0, i)));
      for (Eigen::Index t = 0; t < rollout.num_steps; ++t) {
        const Eigen::Index r = rollout.row(t, i);
        PolicyOutput mode;
        policy_->act(rollout.obs.row(r), hidden, Eigen::MatrixXd::Constant(1, 1, rollout.episode_starts(t, i)), nullptr,
                     mode);
        const double c = rollout.scm_values(r, 0);
        worst = std::max(worst, std::abs(terms.observational(r) - c * clipped_gaussian_mean(mode.actions(0, 0), sigma)));
      }
    }
    ++corrections;
  }
  double worst = 0.0;  ///< largest |estimate − exact| over the rows of every rollout
  int corrections = 0;

 private:
  std::shared_ptr<CausalAdvantage> estimator_;
  ActorCritic* policy_ = nullptr;
};

class PolicyEstimatorInTrainer : public ::testing::TestWithParam<const char*> {};

TEST_P(PolicyEstimatorInTrainer, LogsTheCausalTermAndIsDeterministic) {
  const ExperimentConfig config = policy_estimator_config(GetParam());
  PpoTrainer a(config, nullptr, CausalAdvantage::from_experiment(config));
  PpoTrainer b(config, nullptr, CausalAdvantage::from_experiment(config));
  ASSERT_EQ(a.policy().recurrent(), std::string(GetParam()) == "gru");
  while (!a.finished()) {
    const MetricsRow first = without_timing(a.iterate());
    const MetricsRow second = without_timing(b.iterate());
    ASSERT_EQ(first.size(), second.size());
    for (std::size_t k = 0; k < first.size(); ++k) {
      EXPECT_EQ(first[k].first, second[k].first);
      if (!std::isnan(first[k].second)) {
        EXPECT_EQ(first[k].second, second[k].second) << first[k].first;  // bit-identical
      }
    }
    for (const char* key : {"causal/phi_mean", "causal/phi_sd", "causal/interventional_mean", "causal/observational_mean"}) {
      const auto found = std::find_if(first.begin(), first.end(), [&](const auto& e) { return e.first == key; });
      ASSERT_NE(found, first.end()) << key;
      EXPECT_TRUE(std::isfinite(found->second)) << key;
    }
  }
}

TEST_P(PolicyEstimatorInTrainer, SamplesThePolicyAtTheStatesItActedIn) {
  ExperimentConfig config = policy_estimator_config(GetParam());
  CausalAdvantageConfig cpo = parse_cpo_section(config.resolved, config.file);
  cpo.policy_samples = 4000;
  ProductWorld env;
  const auto check = std::make_shared<ReplayedPolicyEstimator>(std::make_shared<CausalAdvantage>(cpo, env));
  PpoTrainer trainer(config, nullptr, check);
  // A head of gain 1 (not 0.01) and σ = e^-1, so that E[clip(a)] depends on μ_t, hence on the
  // observation and the recurrent state.
  for (nn::Parameter* p : trainer.policy().parameters())
    if (p->name == "actor/l1/weight") p->value *= 100.0;
  while (!trainer.finished()) trainer.iterate();
  EXPECT_EQ(check->corrections, 3);
  // 4000 draws of clip(a)·c with |c| <= 2 and sd(clip(a)) <= σ: a standard error below 0.012.
  EXPECT_LT(check->worst, 0.06);
}

INSTANTIATE_TEST_SUITE_P(Policies, PolicyEstimatorInTrainer, ::testing::Values("mlp", "gru"));

/// Mean undiscounted return of `episodes` episodes of ProductWorld under `act`.
double mean_return(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& act, int episodes) {
  ProductWorld env;
  double total = 0.0;
  for (int e = 0; e < episodes; ++e) {
    Eigen::VectorXd obs = env.reset(1000 + static_cast<std::uint64_t>(e));
    for (;;) {
      const Step step = env.step(act(obs));
      total += step.reward;
      obs = step.obs;
      if (step.terminated || step.truncated) break;
    }
  }
  return total / episodes;
}

TEST(CausalAdvantage, AShortCpoTrainingBeatsRandom) {
  register_product_world();
  json user = {{"env", {{"name", "product_world"}}},
               {"train", {{"total_steps", 40 * 2 * 32}, {"num_envs", 2}, {"seed", 4}}},
               {"ppo", {{"num_steps", 32}, {"num_minibatches", 2}, {"update_epochs", 4}, {"learning_rate", 1e-2}}},
               {"policy", {{"hidden", {8}}}}};
  const ExperimentConfig config = parse_experiment(ppo_experiment_schema().resolve(user, "test.json"), "test.json");
  ProductWorld env;
  CausalAdvantageConfig cpo;
  cpo.lambda = 0.5;
  PpoTrainer trainer(config, nullptr, std::make_shared<CausalAdvantage>(cpo, env));
  while (!trainer.finished()) trainer.iterate();

  ActorCritic& policy = trainer.policy();
  const ObservationNormalizer& normalizer = trainer.obs_normalizer();
  const double trained = mean_return(
      [&](const Eigen::VectorXd& obs) {
        PolicyOutput out;
        std::vector<Eigen::MatrixXd> hidden;
        policy.act(normalizer.normalize(obs.transpose()), hidden, Eigen::MatrixXd::Zero(1, 1), nullptr, out);
        return Eigen::VectorXd(out.actions.row(0).transpose());
      },
      20);
  Rng rng(9);
  const double random = mean_return([&](const Eigen::VectorXd&) { return Eigen::VectorXd::Constant(1, rng.uniform(-1.0, 1.0)); }, 20);
  // Random: about 0 per episode; the optimum sign(C) earns E|C| = 1 per step, 16 per episode.
  EXPECT_GT(trained, 1.0);
  EXPECT_GT(trained, random + 1.0);
}

}  // namespace
}  // namespace cpo::rl
