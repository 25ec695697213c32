#pragma once
/// Seeded random streams. One base seed gives independent, reproducible streams
/// (one per env, per worker, per purpose) via `Rng::stream(seed, id)`.
#include <array>
#include <cstdint>
#include <limits>

namespace cpo {

/// The base seed of every app and option struct when none is given (--seed N, cpo-train's
/// /train/seed): one value, so that the same command without --seed draws the same streams in
/// every app.
inline constexpr std::uint64_t kDefaultSeed = 1;

/// xoshiro256** generator with splitmix64 seeding; plain data, trivially copyable, so its
/// state can be checkpointed and restored bit-exactly (resume).
class Rng {
 public:
  using result_type = std::uint64_t;

  /// A generator seeded from `seed` (stream 0).
  explicit Rng(std::uint64_t seed = 0) { reseed(seed, 0); }

  /// The stream `stream_id` of base seed `seed`: streams of one seed do not overlap in practice.
  static Rng stream(std::uint64_t seed, std::uint64_t stream_id) {
    Rng rng;
    rng.reseed(seed, stream_id);
    return rng;
  }

  void reseed(std::uint64_t seed, std::uint64_t stream_id);

  static constexpr result_type min() { return 0; }
  static constexpr result_type max() { return std::numeric_limits<result_type>::max(); }

  /// A raw 64-bit draw.
  result_type operator()();
  /// Uniform in [0, 1) with 53 random bits.
  double uniform();
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [0, n), unbiased; n > 0.
  std::uint64_t below(std::uint64_t n);
  /// Standard normal (Box-Muller; the spare draw is part of the state).
  double normal();
  double normal(double mean, double sd) { return mean + sd * normal(); }
  /// True with probability p.
  bool bernoulli(double p) { return uniform() < p; }

  /// The full state, for checkpoints.
  struct State {
    std::array<std::uint64_t, 4> s;
    double spare;
    bool has_spare;
  };
  State state() const { return {s_, spare_, has_spare_}; }
  void set_state(const State& state) {
    s_ = state.s;
    spare_ = state.spare;
    has_spare_ = state.has_spare;
  }

 private:
  std::array<std::uint64_t, 4> s_{};
  double spare_ = 0.0;
  bool has_spare_ = false;
};

/// splitmix64: a well-mixed 64-bit hash, used for seeding and for hashing states.
std::uint64_t splitmix64(std::uint64_t x);

}  // namespace cpo
