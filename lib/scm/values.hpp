#pragma once
/// One value per variable of a tier's SCM, indexed by the tier's enum `Var` (0 .. N-1): what a
/// tier's simulator, its mechanisms and its Env adapter (scm_values(), observe()) share.
#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <stdexcept>
#include <string>

namespace cpo::scm {

template <typename Var, int N>
class VarValues {
 public:
  static constexpr int kSize = N;

  double& operator[](Var var) { return values_[static_cast<std::size_t>(var)]; }
  double operator[](Var var) const { return values_[static_cast<std::size_t>(var)]; }
  /// The N values in Var order.
  double* data() { return values_.data(); }
  const double* data() const { return values_.data(); }

  /// As Env::scm_values() returns them.
  Eigen::VectorXd vector() const { return Eigen::Map<const Eigen::VectorXd>(values_.data(), N); }
  /// Env::observe()'s argument; std::invalid_argument naming `env` unless it has N values.
  static VarValues from_vector(const Eigen::VectorXd& values, const char* env) {
    if (values.size() != N)
      throw std::invalid_argument(std::string(env) + ": observe() takes " + std::to_string(N) + " SCM values, got " +
                                  std::to_string(values.size()));
    VarValues result;
    for (int k = 0; k < N; ++k) result.values_[static_cast<std::size_t>(k)] = values(k);
    return result;
  }

 private:
  std::array<double, N> values_{};
};

}  // namespace cpo::scm
