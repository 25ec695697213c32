// KernelSHAP against exact Shapley values (enumeration), closed forms and the Shapley axioms.
#include "explain/kernel_shap.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

namespace cpo::explain {
namespace {

/// A random tanh MLP with `inputs` inputs and `outputs` outputs (one hidden layer of 16).
struct RandomMlp {
  Eigen::MatrixXd w1, w2;
  Eigen::RowVectorXd b1, b2;
  RandomMlp(Eigen::Index inputs, Eigen::Index outputs, std::uint64_t seed) {
    Rng rng(seed);
    auto draw = [&](Eigen::Index r, Eigen::Index c) {
      Eigen::MatrixXd m(r, c);
      for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = rng.normal();
      return m;
    };
    w1 = draw(inputs, 16);
    w2 = draw(16, outputs);
    b1 = draw(1, 16);
    b2 = draw(1, outputs);
  }
  Eigen::MatrixXd operator()(const Eigen::MatrixXd& x) const {
    return (((x * w1).rowwise() + b1).array().tanh().matrix() * w2).rowwise() + b2;
  }
};

Players singletons(int m) {
  Players players;
  for (int p = 0; p < m; ++p) {
    std::string name = "v";  // built piecewise: GCC 12 misreports -Wrestrict on "v" + std::to_string(p)
    name += std::to_string(p);
    players.names.push_back(name);
    players.columns.push_back({p});
  }
  return players;
}

Background random_background(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed) {
  Rng rng(seed);
  Background bg;
  bg.rows.resize(rows, cols);
  for (Eigen::Index i = 0; i < bg.rows.size(); ++i) bg.rows.data()[i] = rng.normal();
  bg.weights.resize(rows);
  for (Eigen::Index r = 0; r < rows; ++r) bg.weights(r) = 1.0 + rng.uniform();
  bg.weights /= bg.weights.sum();
  return bg;
}

/// The exact Shapley values of v(S) = Σ_b w_b f(x_S, bg_b,¬S) by enumerating every coalition.
Eigen::MatrixXd exact_shapley(const ObservationFunction& f, const Players& players, const Background& bg,
                              const Eigen::VectorXd& x) {
  const int m = static_cast<int>(players.names.size());
  auto value = [&](unsigned mask) {
    Eigen::MatrixXd rows = bg.rows;
    for (int p = 0; p < m; ++p)
      if (mask & (1u << p))
        for (const Eigen::Index c : players.columns[static_cast<std::size_t>(p)]) rows.col(c).setConstant(x(c));
    return ((f(rows).array().colwise() * bg.weights.array()).colwise().sum()).matrix().transpose().eval();
  };
  std::vector<Eigen::VectorXd> v(1u << m);
  for (unsigned mask = 0; mask < (1u << m); ++mask) v[mask] = value(mask);
  std::vector<double> factorial(static_cast<std::size_t>(m + 1), 1.0);
  for (int i = 1; i <= m; ++i) factorial[static_cast<std::size_t>(i)] = factorial[static_cast<std::size_t>(i - 1)] * i;
  Eigen::MatrixXd phi = Eigen::MatrixXd::Zero(m, v[0].size());
  for (int p = 0; p < m; ++p) {
    for (unsigned mask = 0; mask < (1u << m); ++mask) {
      if (mask & (1u << p)) continue;
      const int s = __builtin_popcount(mask);
      const double w = factorial[static_cast<std::size_t>(s)] * factorial[static_cast<std::size_t>(m - s - 1)] /
                       factorial[static_cast<std::size_t>(m)];
      phi.row(p) += w * (v[mask | (1u << p)] - v[mask]).transpose();
    }
  }
  return phi;
}

TEST(KernelShap, EqualsExactShapleyValuesWhenEveryCoalitionIsEnumerated) {
  for (const int m : {2, 3, 5, 8}) {
    const RandomMlp mlp(m, 2, 11 + m);
    const ObservationFunction f = [&](const Eigen::MatrixXd& x) { return mlp(x); };
    const Background bg = random_background(7, m, 3 + m);
    const KernelShap shap(singletons(m), bg);
    Rng rng(5);
    const Eigen::VectorXd x = random_background(1, m, 99 + m).rows.row(0).transpose();
    const ShapValues values = shap.explain(f, x, rng);
    EXPECT_TRUE(values.exact) << m;
    EXPECT_EQ(values.sampled, 0);
    EXPECT_EQ(values.coalitions, (1L << m) - 2);
    const Eigen::MatrixXd exact = exact_shapley(f, singletons(m), bg, x);
    EXPECT_LT((values.phi - exact).cwiseAbs().maxCoeff(), 1e-9) << "M = " << m;
  }
}

TEST(KernelShap, SampledCoalitionsApproachTheExactValues) {
  // 12 players: 4094 coalitions, more than the default budget 2M + 2048 = 2072, so the largest
  // sizes are sampled.
  const int m = 12;
  const RandomMlp mlp(m, 1, 21);
  const ObservationFunction f = [&](const Eigen::MatrixXd& x) { return mlp(x); };
  const Background bg = random_background(5, m, 8);
  const KernelShap shap(singletons(m), bg);
  Rng rng(17);
  const Eigen::VectorXd x = random_background(1, m, 123).rows.row(0).transpose();
  const ShapValues values = shap.explain(f, x, rng);
  EXPECT_FALSE(values.exact);
  EXPECT_GT(values.sampled, 0);
  EXPECT_LE(values.coalitions, 2L * m + 2048);
  const Eigen::MatrixXd exact = exact_shapley(f, singletons(m), bg, x);
  // Stated tolerance of the sampled estimate: within 3% of the largest |φ| (measured 1.9% here;
  // the plan is seeded, so the figure is reproducible).
  const double error = (values.phi - exact).cwiseAbs().maxCoeff();
  std::printf("sampled KernelSHAP, M = 12: max |φ − φ_exact| = %.2e, max |φ| = %.3f\n", error, exact.cwiseAbs().maxCoeff());
  EXPECT_LT(error, 0.03 * exact.cwiseAbs().maxCoeff());
  EXPECT_NEAR(values.phi.sum(), (values.fx - values.expected).sum(), 1e-9);  // efficiency still exact
}

TEST(KernelShap, LinearModelWithIndependentBackgroundHasTheClosedForm) {
  const int m = 6;
  const Eigen::VectorXd w = (Eigen::VectorXd(m) << 0.5, -2.0, 1.5, 0.0, 3.0, -0.25).finished();
  const ObservationFunction f = [&](const Eigen::MatrixXd& x) { return (x * w).array() + 0.7; };
  const Background bg = random_background(9, m, 4);
  const KernelShap shap(singletons(m), bg);
  Rng rng(1);
  const Eigen::VectorXd x = (Eigen::VectorXd(m) << 1.0, 2.0, -1.0, 4.0, 0.5, 3.0).finished();
  const ShapValues values = shap.explain(f, x, rng);
  const Eigen::VectorXd mean = bg.rows.transpose() * bg.weights;
  for (int i = 0; i < m; ++i) EXPECT_NEAR(values.phi(i, 0), w(i) * (x(i) - mean(i)), 1e-10) << i;
}

TEST(KernelShap, SatisfiesEfficiencySymmetryAndDummy) {
  // f = tanh(x0 + x1) · x3: players 0 and 1 are symmetric, player 2 is a dummy.
  const ObservationFunction f = [](const Eigen::MatrixXd& x) {
    return ((x.col(0) + x.col(1)).array().tanh() * x.col(3).array()).matrix();
  };
  Background bg = random_background(6, 4, 2);
  bg.rows.col(1) = bg.rows.col(0);  // a background symmetric in 0 and 1
  const KernelShap shap(singletons(4), bg);
  Rng rng(3);
  const Eigen::VectorXd x = (Eigen::VectorXd(4) << 0.8, 0.8, 5.0, -1.2).finished();
  const ShapValues values = shap.explain(f, x, rng);
  EXPECT_NEAR(values.phi.col(0).sum(), values.fx(0) - values.expected(0), 1e-12);
  EXPECT_NEAR(values.phi(0, 0), values.phi(1, 0), 1e-12);
  EXPECT_NEAR(values.phi(2, 0), 0.0, 1e-12);
  EXPECT_GT(std::abs(values.phi(3, 0)), 1e-3);
}

TEST(KernelShap, GroupedColumnsPlayTogether) {
  // Two players: columns {0, 1, 2} (a ray fan) and {3}. f depends on the sum of the fan only.
  Players players;
  players.names = {"fan", "speed"};
  players.columns = {{0, 1, 2}, {3}};
  const ObservationFunction f = [](const Eigen::MatrixXd& x) { return x.leftCols(3).rowwise().sum().eval(); };
  const Background bg = random_background(4, 4, 6);
  const KernelShap shap(players, bg);
  Rng rng(2);
  const Eigen::VectorXd x = (Eigen::VectorXd(4) << 1.0, 2.0, 3.0, 9.0).finished();
  const ShapValues values = shap.explain(f, x, rng);
  const double mean_fan = (bg.rows.leftCols(3).rowwise().sum().transpose() * bg.weights)(0);
  EXPECT_NEAR(values.phi(0, 0), 6.0 - mean_fan, 1e-10);
  EXPECT_NEAR(values.phi(1, 0), 0.0, 1e-12);
}

TEST(KernelShap, PlayersEqualToTheBackgroundGetZero) {
  const ObservationFunction f = [](const Eigen::MatrixXd& x) { return (x.col(0).array() * x.col(1).array()).matrix(); };
  Background bg = random_background(3, 3, 9);
  bg.rows.col(2).setConstant(4.0);
  const KernelShap shap(singletons(3), bg);
  Rng rng(4);
  const Eigen::VectorXd x = (Eigen::VectorXd(3) << 1.0, -2.0, 4.0).finished();
  const ShapValues values = shap.explain(f, x, rng);
  EXPECT_EQ(values.phi(2, 0), 0.0);
  EXPECT_NEAR(values.phi.col(0).sum(), values.fx(0) - values.expected(0), 1e-12);
}

TEST(CoalitionPlan, FollowsTheBudgetAndTheKernelWeights) {
  Rng rng(1);
  // M = 4: 14 coalitions; a budget of 8 enumerates size 1 and its complements (8) and samples none.
  const CoalitionPlan small = plan_coalitions(4, 8, rng);
  EXPECT_EQ(small.masks.rows(), 8);
  EXPECT_FALSE(small.exact);
  EXPECT_NEAR(small.weights.sum(), 1.0, 1e-12);
  const CoalitionPlan all = plan_coalitions(4, 0, rng);
  EXPECT_TRUE(all.exact);
  EXPECT_EQ(all.masks.rows(), 14);
  // Kernel weight per coalition ∝ (M − 1) / (C(M, s) s (M − s)): size 1 (and 3) vs size 2.
  double w1 = 0.0, w2 = 0.0;
  for (Eigen::Index r = 0; r < all.masks.rows(); ++r) {
    const double s = all.masks.row(r).sum();
    (s == 2.0 ? w2 : w1) = all.weights(r);
  }
  EXPECT_NEAR(w1 / w2, (3.0 / (4.0 * 1 * 3)) / (3.0 / (6.0 * 2 * 2)), 1e-12);
  EXPECT_NEAR(all.weights.sum(), 1.0, 1e-12);
  // Deterministic given the seed.
  Rng a(9), b(9);
  const CoalitionPlan pa = plan_coalitions(12, 100, a), pb = plan_coalitions(12, 100, b);
  EXPECT_EQ(pa.masks, pb.masks);
  EXPECT_EQ(pa.weights, pb.weights);
  EXPECT_EQ(pa.masks.rows(), 100);
}

TEST(KmeansBackground, SummarizesClustersWithTheirSizes) {
  Rng rng(3);
  Eigen::MatrixXd data(90, 2);
  for (Eigen::Index r = 0; r < 90; ++r) {
    const double centre = r < 60 ? 0.0 : 10.0;  // 60 rows near 0, 30 near 10
    data(r, 0) = centre + 0.1 * rng.normal();
    data(r, 1) = centre + 0.1 * rng.normal();
  }
  const Background bg = kmeans_background(data, 2, 7);
  ASSERT_EQ(bg.rows.rows(), 2);
  EXPECT_NEAR(bg.weights.sum(), 1.0, 1e-12);
  const Eigen::Index big = bg.weights(0) > bg.weights(1) ? 0 : 1;
  EXPECT_NEAR(bg.weights(big), 60.0 / 90.0, 1e-12);
  EXPECT_NEAR(bg.rows(big, 0), 0.0, 0.1);
  EXPECT_NEAR(bg.rows(1 - big, 0), 10.0, 0.1);
  const Background again = kmeans_background(data, 2, 7);
  EXPECT_EQ(again.rows, bg.rows);
  const Background tiny = kmeans_background(data.topRows(3), 10, 7);
  EXPECT_EQ(tiny.rows, data.topRows(3));
}

TEST(ObservationPlayers, GroupsFeaturesByTheVariableTheyMeasure) {
  rl::EnvSpec spec;
  spec.observation = {{"ray0", 0, 1, "lidar"}, {"speed", 0, 1, "ego_speed"}, {"ray1", 0, 1, "lidar"}, {"bias", 0, 1, ""}};
  const Players grouped = observation_players(spec);
  ASSERT_EQ(grouped.names, (std::vector<std::string>{"lidar", "ego_speed"}));
  EXPECT_EQ(grouped.columns[0], (std::vector<Eigen::Index>{0, 2}));
  const Players single = observation_players(spec, true);
  EXPECT_EQ(single.names, (std::vector<std::string>{"lidar", "ego_speed", "lidar"}));
}

}  // namespace
}  // namespace cpo::explain
