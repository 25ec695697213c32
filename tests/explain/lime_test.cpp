// Tabular LIME: coefficients of linear models, what the discretized surrogate measures, determinism.
#include "explain/lime.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace cpo::explain {
namespace {

Players three_players() {
  Players players;
  players.names = {"a", "b", "c"};
  players.columns = {{0}, {1}, {2}};
  return players;
}

Eigen::MatrixXd training_data(Eigen::Index rows, std::uint64_t seed) {
  Rng rng(seed);
  Eigen::MatrixXd data(rows, 3);
  for (Eigen::Index r = 0; r < rows; ++r) {
    data(r, 0) = rng.normal(1.0, 2.0);
    data(r, 1) = rng.uniform(-1.0, 3.0);
    data(r, 2) = rng.normal(-2.0, 0.5);
  }
  return data;
}

TEST(Lime, RecoversTheCoefficientsOfALinearModel) {
  // Continuous mode regresses f on standardized columns: the coefficient of column j is w_j·sd_j.
  const Eigen::Vector3d w(0.5, -2.0, 3.0);
  const ObservationFunction f = [&](const Eigen::MatrixXd& x) { return ((x * w).array() + 1.0).matrix(); };
  const Eigen::MatrixXd training = training_data(2000, 1);
  LimeOptions options;
  options.discretize = false;
  const LimeTabular lime(three_players(), training, options);
  Rng rng(4);
  const LimeValues values = lime.explain(f, Eigen::Vector3d(0.3, 1.0, -2.2), rng);
  for (int j = 0; j < 3; ++j) {
    const Eigen::VectorXd column = training.col(j);
    const double sd = std::sqrt((column.array() - column.mean()).square().mean());
    // Ridge's α = 1 against ~5000 weighted samples shrinks by well under 1%.
    EXPECT_NEAR(values.coefficients(j, 0) / sd, w(j), 0.01 * std::abs(w(j))) << j;
  }
}

TEST(Lime, DiscretizedSurrogateRanksLinearEffectsAndIgnoresADummy) {
  // f = 3·a − b; c is a dummy. A player's discretized coefficient is the mean change of f when
  // it leaves the instance's quartile: |3·Δa| vs |Δb| vs 0.
  const ObservationFunction f = [](const Eigen::MatrixXd& x) { return (3.0 * x.col(0) - x.col(1)).eval(); };
  const Eigen::MatrixXd training = training_data(2000, 2);
  const LimeTabular lime(three_players(), training);
  Rng rng(5);
  const Eigen::Vector3d x(6.0, 2.9, -2.0);  // a in its top quartile, b in its top quartile
  const LimeValues values = lime.explain(f, x, rng);
  EXPECT_GT(values.coefficients(0, 0), 0.0);  // leaving a's bin lowers f: being in it raises f
  EXPECT_LT(values.coefficients(1, 0), 0.0);  // being in b's top bin lowers f
  EXPECT_GT(std::abs(values.coefficients(0, 0)), 3.0 * std::abs(values.coefficients(1, 0)));
  EXPECT_LT(std::abs(values.coefficients(2, 0)), 0.05 * std::abs(values.coefficients(0, 0)));
  EXPECT_EQ(values.fx(0), 3.0 * 6.0 - 2.9);
}

TEST(Lime, IsDeterministicGivenTheSeed) {
  const ObservationFunction f = [](const Eigen::MatrixXd& x) { return x.col(0).array().tanh().matrix(); };
  const LimeTabular lime(three_players(), training_data(500, 3));
  Rng a(11), b(11), c(12);
  const Eigen::Vector3d x(0.5, 0.5, -2.0);
  EXPECT_EQ(lime.explain(f, x, a).coefficients, lime.explain(f, x, b).coefficients);
  EXPECT_NE(lime.explain(f, x, a).coefficients, lime.explain(f, x, c).coefficients);
}

TEST(Lime, GroupedPlayersMoveTogether) {
  // One player of two columns that f sums, one dummy column.
  Players players;
  players.names = {"fan", "other"};
  players.columns = {{0, 1}, {2}};
  const ObservationFunction f = [](const Eigen::MatrixXd& x) { return (x.col(0) + x.col(1)).eval(); };
  const LimeTabular lime(players, training_data(1000, 6));
  Rng rng(7);
  const LimeValues values = lime.explain(f, Eigen::Vector3d(5.0, 2.8, -2.0), rng);
  EXPECT_GT(std::abs(values.coefficients(0, 0)), 20.0 * std::abs(values.coefficients(1, 0)));
}

}  // namespace
}  // namespace cpo::explain
