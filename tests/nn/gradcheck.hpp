#pragma once
// Finite-difference gradient checking shared by the nn tests.
//
// Central differences with step h have truncation error ~h²·|f'''|/6 (≈1e-10 for h = 1e-5 and
// the O(1) functions used here) and rounding error ~ε·|f|/h (≈1e-11 with ε = 2.2e-16), so an
// exact backward pass agrees to ~1e-9 relative. A tolerance of 1e-6 leaves three orders of
// magnitude of margin while any real mistake (a missing term, a transposed factor) is off by O(1).
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "core/rng.hpp"
#include "nn/tape.hpp"

namespace cpo::nn::testing {

inline constexpr double kGradTolerance = 1e-6;

/// A rows x cols matrix with entries uniform in [lo, hi).
inline Matrix random_matrix(Index rows, Index cols, Rng& rng, double lo = -1.0, double hi = 1.0) {
  Matrix m(rows, cols);
  for (Index k = 0; k < m.size(); ++k) m.data()[k] = rng.uniform(lo, hi);
  return m;
}

inline Parameter make_param(std::string name, Matrix value) {
  Matrix grad = Matrix::Zero(value.rows(), value.cols());
  return {std::move(name), std::move(value), std::move(grad)};
}

/// Σ c ⊙ x with fixed random weights c, so every entry of x (and its position) matters.
inline Var weighted_sum(Tape& tape, Var x, std::uint64_t seed = 99) {
  Rng rng(seed);
  return sum(mul(x, tape.constant(random_matrix(x.rows(), x.cols(), rng, 0.5, 1.5))));
}

/// The largest relative error between backward()'s gradients of `loss` and central differences,
/// over every entry of every parameter. Fails the test if all gradients are zero (a vacuous check).
inline double gradient_error(const std::vector<Parameter*>& params, const std::function<Var(Tape&)>& loss,
                             double h = 1e-5) {
  Tape tape;
  for (Parameter* p : params) p->grad.setZero(p->value.rows(), p->value.cols());
  tape.backward(loss(tape));
  double largest_grad = 0.0;
  double worst = 0.0;
  for (Parameter* p : params) {
    const Matrix analytic = p->grad;
    largest_grad = std::max(largest_grad, analytic.cwiseAbs().maxCoeff());
    for (Index k = 0; k < p->value.size(); ++k) {
      double& entry = p->value.data()[k];
      const double original = entry;
      entry = original + h;
      tape.clear();
      const double up = loss(tape).item();
      entry = original - h;
      tape.clear();
      const double down = loss(tape).item();
      entry = original;
      const double numeric = (up - down) / (2.0 * h);
      const double a = analytic.data()[k];
      const double error = std::abs(a - numeric) / std::max({1.0, std::abs(a), std::abs(numeric)});
      if (error > worst) worst = error;
      if (error > kGradTolerance) ADD_FAILURE() << p->name << "[" << k << "]: backward " << a << ", numeric " << numeric;
    }
  }
  EXPECT_GT(largest_grad, 0.0) << "all gradients are zero: the check would pass vacuously";
  return worst;
}

}  // namespace cpo::nn::testing
