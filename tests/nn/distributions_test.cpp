// Categorical and DiagGaussian: values against closed forms, gradients against finite differences,
// and the no-grad acting helpers against the tape versions and sampling statistics.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "gradcheck.hpp"
#include "nn/distributions.hpp"

namespace cpo::nn {
namespace {

using testing::gradient_error;
using testing::kGradTolerance;
using testing::make_param;
using testing::random_matrix;
using testing::weighted_sum;

Matrix column(std::initializer_list<double> values) {
  Matrix m(static_cast<Index>(values.size()), 1);
  Index i = 0;
  for (const double v : values) m(i++, 0) = v;
  return m;
}

TEST(Categorical, LogProbAndEntropyMatchClosedForms) {
  Matrix logits(2, 3);
  logits << 1.0, 2.0, 3.0,  //
      0.0, 0.0, 0.0;
  Tape tape;
  const Categorical dist(tape.constant(logits));
  const Matrix lp = dist.log_prob(column({2, 1})).value();
  const double norm = std::log(std::exp(1.0) + std::exp(2.0) + std::exp(3.0));
  EXPECT_NEAR(lp(0, 0), 3.0 - norm, 1e-14);
  EXPECT_NEAR(lp(1, 0), -std::log(3.0), 1e-14);
  const Matrix entropy = dist.entropy().value();
  EXPECT_NEAR(entropy(1, 0), std::log(3.0), 1e-14);  // uniform over 3 classes
  double expected = 0.0;
  for (const double l : {1.0, 2.0, 3.0}) expected -= std::exp(l - norm) * (l - norm);
  EXPECT_NEAR(entropy(0, 0), expected, 1e-14);
  EXPECT_TRUE(categorical_log_prob(logits, column({2, 1})).isApprox(lp, 1e-14));
}

TEST(Categorical, GradientsMatchFiniteDifferences) {
  Rng rng(1);
  Parameter logits = make_param("logits", random_matrix(4, 3, rng, -2.0, 2.0));
  const Matrix actions = column({0, 2, 1, 2});
  EXPECT_LT(gradient_error({&logits}, [&](Tape& t) { return weighted_sum(t, Categorical(t.parameter(logits)).log_prob(actions)); }),
            kGradTolerance);
  EXPECT_LT(gradient_error({&logits}, [&](Tape& t) { return weighted_sum(t, Categorical(t.parameter(logits)).entropy()); }),
            kGradTolerance);
}

TEST(Categorical, ModeSampleAndValidation) {
  Matrix logits(2, 3);
  logits << 0.1, 2.0, -1.0,  //
      3.0, 3.0, 0.0;
  EXPECT_EQ(categorical_mode(logits), column({1, 0}));  // first class wins a tie
  const Matrix probs = softmax(logits);
  EXPECT_NEAR(probs.row(0).sum(), 1.0, 1e-15);

  Rng rng(2);
  const int draws = 20000;
  Matrix counts = Matrix::Zero(2, 3);
  for (int k = 0; k < draws; ++k) {
    const Matrix a = categorical_sample(logits, rng);
    for (Index i = 0; i < 2; ++i) counts(i, static_cast<Index>(a(i, 0))) += 1.0;
  }
  // Binomial standard error is at most 0.5/√20000 ≈ 0.0035; 0.015 is over 4 of them.
  EXPECT_LT((counts / draws - probs).cwiseAbs().maxCoeff(), 0.015);

  Tape tape;
  const Categorical dist(tape.constant(logits));
  EXPECT_THROW(dist.log_prob(column({3, 0})), std::invalid_argument);
  EXPECT_THROW(dist.log_prob(column({0.5, 0})), std::invalid_argument);
  EXPECT_THROW(dist.log_prob(column({0})), std::invalid_argument);
}

TEST(DiagGaussian, LogProbAndEntropyMatchClosedForms) {
  Matrix mean(2, 2);
  mean << 0.0, 1.0,  //
      -1.0, 2.0;
  Matrix log_std(1, 2);
  log_std << std::log(0.5), std::log(2.0);
  Matrix actions(2, 2);
  actions << 0.5, 0.0,  //
      -1.0, 3.0;
  Tape tape;
  const DiagGaussian dist(tape.constant(mean), tape.constant(log_std));
  const Matrix lp = dist.log_prob(actions).value();
  auto normal_log_pdf = [](double x, double mu, double sd) {
    return -0.5 * std::pow((x - mu) / sd, 2) - std::log(sd) - 0.5 * std::log(2.0 * std::numbers::pi);
  };
  EXPECT_NEAR(lp(0, 0), normal_log_pdf(0.5, 0.0, 0.5) + normal_log_pdf(0.0, 1.0, 2.0), 1e-14);
  EXPECT_NEAR(lp(1, 0), normal_log_pdf(-1.0, -1.0, 0.5) + normal_log_pdf(3.0, 2.0, 2.0), 1e-14);
  const double entropy = 0.5 * std::log(2.0 * std::numbers::pi * std::numbers::e * 0.25) +
                         0.5 * std::log(2.0 * std::numbers::pi * std::numbers::e * 4.0);
  const Matrix h = dist.entropy().value();
  ASSERT_EQ(h.rows(), 2);
  EXPECT_NEAR(h(0, 0), entropy, 1e-14);
  EXPECT_NEAR(h(1, 0), entropy, 1e-14);
  EXPECT_TRUE(gaussian_log_prob(mean, log_std, actions).isApprox(lp, 1e-14));
}

TEST(DiagGaussian, GradientsMatchFiniteDifferences) {
  Rng rng(3);
  Parameter mean = make_param("mean", random_matrix(5, 2, rng));
  Parameter log_std = make_param("log_std", random_matrix(1, 2, rng, -1.0, 0.5));
  const Matrix actions = random_matrix(5, 2, rng, -2.0, 2.0);
  EXPECT_LT(gradient_error({&mean, &log_std},
                           [&](Tape& t) { return weighted_sum(t, DiagGaussian(t.parameter(mean), t.parameter(log_std)).log_prob(actions)); }),
            kGradTolerance);
  EXPECT_LT(gradient_error({&log_std},
                           [&](Tape& t) { return weighted_sum(t, DiagGaussian(t.parameter(mean), t.parameter(log_std)).entropy()); }),
            kGradTolerance);
}

TEST(DiagGaussian, SamplesHaveTheRequestedMeanAndSpread) {
  Matrix mean(1, 2);
  mean << 1.0, -3.0;
  Matrix log_std(1, 2);
  log_std << std::log(0.2), std::log(1.5);
  Rng rng(4);
  const int draws = 20000;
  Eigen::RowVector2d sum = Eigen::RowVector2d::Zero(), sum_sq = Eigen::RowVector2d::Zero();
  for (int k = 0; k < draws; ++k) {
    const Matrix a = gaussian_sample(mean, log_std, rng);
    sum += a.row(0);
    sum_sq += a.row(0).cwiseAbs2();
  }
  const Eigen::RowVector2d m = sum / draws;
  const Eigen::RowVector2d sd = (sum_sq / draws - m.cwiseAbs2()).cwiseSqrt();
  // Standard errors: sd/√n ≈ 0.011 for the wider one; sd of sd ≈ sd/√(2n) ≈ 0.0075.
  EXPECT_NEAR(m(0), 1.0, 0.01);
  EXPECT_NEAR(m(1), -3.0, 0.05);
  EXPECT_NEAR(sd(0), 0.2, 0.01);
  EXPECT_NEAR(sd(1), 1.5, 0.04);
  Tape tape;
  EXPECT_THROW(DiagGaussian(tape.constant(mean), tape.constant(Matrix::Zero(2, 2))), std::invalid_argument);
}

}  // namespace
}  // namespace cpo::nn
