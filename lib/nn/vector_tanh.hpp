#pragma once
/// A SIMD tanh for double arrays. Eigen 3.4 vectorizes tanh for float only; for double it calls
/// libm once per element, which perf put at ~47% of a CartPole PPO run (__tanh + __expm1). This
/// functor computes tanh(x) = 1 - 2 / (exp(2x) + 1) with Eigen's vectorized exp. Its scalar path
/// runs the same packet code on one lane, so a value never depends on its position in an array
/// (the inference path and the tape agree bit for bit). Absolute error <= 4e-16 over [-25, 25]
/// (near 0 the error is absolute, not relative: cancellation in 1 - 2/(e+1)).
#include <Eigen/Core>

namespace cpo::nn {

struct VectorTanh {
  template <typename Packet>
  Packet packetOp(const Packet& x) const {
    using namespace Eigen::internal;
    const Packet limit = pset1<Packet>(20.0);  // |x| > 20 is ±1 in double; keeps exp finite
    const Packet clamped = pmax(pmin(x, limit), pnegate(limit));
    const Packet one = pset1<Packet>(1.0);
    const Packet e = pexp(padd(clamped, clamped));
    return psub(one, pdiv(pset1<Packet>(2.0), padd(e, one)));
  }
  double operator()(double x) const {
    using Packet = Eigen::internal::packet_traits<double>::type;
    return Eigen::internal::pfirst(packetOp(Eigen::internal::pset1<Packet>(x)));
  }
};

/// Elementwise tanh of a double array expression, vectorized.
template <typename Derived>
auto vector_tanh(const Eigen::ArrayBase<Derived>& x) {
  return x.unaryExpr(VectorTanh{});
}

}  // namespace cpo::nn

namespace Eigen::internal {
template <>
struct functor_traits<cpo::nn::VectorTanh> {
  enum { Cost = 10 * NumTraits<double>::MulCost, PacketAccess = packet_traits<double>::HasExp };
};
}  // namespace Eigen::internal
