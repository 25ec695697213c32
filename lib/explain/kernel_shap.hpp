#pragma once
/// Post-hoc explainers of a policy's decision at one observation, for the PPO+SHAP and PPO+LIME
/// baselines (docs/cfs.md "Post-hoc baselines"): KernelSHAP (Lundberg & Lee 2017, as the `shap`
/// package's KernelExplainer computes it) and tabular LIME (Ribeiro et al. 2016, as `lime`'s
/// LimeTabularExplainer with quartile discretization). Both see the policy as a black box on
/// observations; their players are the observed SCM variables the observation's features measure
/// (the 32 LiDAR rays are one player, lidar_clearance), so that their attributions have the rows
/// of the causal explainer's and go through the same CFS.
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/rng.hpp"
#include "rl/env.hpp"

namespace cpo::explain {

/// The black box: a batch of observations (B x obs) -> B x outputs.
using ObservationFunction = std::function<Eigen::MatrixXd(const Eigen::MatrixXd& obs)>;

/// Who plays: each player is a set of observation columns that are kept or replaced together.
struct Players {
  std::vector<std::string> names;                  ///< the SCM variable each player measures
  std::vector<std::vector<Eigen::Index>> columns;  ///< per player: its observation columns
};

/// The players of `spec`'s observation: one per SCM variable its features measure (in first-seen
/// feature order), or with `per_feature` one per feature (named by the variable it measures, so
/// several players may share a name). Features that measure no variable are never perturbed.
Players observation_players(const rl::EnvSpec& spec, bool per_feature = false);

/// A weighted summary of observations standing in for "absent" players.
struct Background {
  Eigen::MatrixXd rows;     ///< k x obs
  Eigen::VectorXd weights;  ///< k, summing to 1
};

/// The k-means summary of `data` (n x obs): Lloyd's algorithm from a k-means++ start (seeded by
/// `seed`, so deterministic), centres weighted by their cluster sizes; `data` itself (uniform
/// weights) when n ≤ k. std::invalid_argument when data is empty or k < 1.
Background kmeans_background(const Eigen::MatrixXd& data, int k, std::uint64_t seed, int iterations = 100);

struct KernelShapOptions {
  /// Coalitions evaluated, 0 = shap's default 2M + 2048; capped at 2^M − 2 (every coalition
  /// of 1..M−1 players: the values are then exact Shapley values).
  long nsamples = 0;
};

/// One KernelSHAP explanation.
struct ShapValues {
  Eigen::MatrixXd phi;       ///< players x outputs; each column sums to fx − expected (efficiency)
  Eigen::VectorXd fx;        ///< f(x), per output
  Eigen::VectorXd expected;  ///< E_bg[f], per output
  long coalitions = 0;       ///< distinct coalitions evaluated (besides the empty and full ones)
  long sampled = 0;          ///< of them, drawn at random (0: enumerated sizes only)
  bool exact = false;        ///< every coalition was enumerated
};

/// The coalitions one KernelSHAP explanation evaluates, with their kernel weights.
struct CoalitionPlan {
  Eigen::MatrixXd masks;    ///< coalitions x players, 0/1 (never the empty or the full coalition)
  Eigen::VectorXd weights;  ///< per coalition; they sum to 1
  long sampled = 0;         ///< coalitions drawn at random (the rest are enumerated sizes)
  bool exact = false;       ///< every coalition of 1..M−1 players is in the plan
};

/// shap's scheme for M players and a budget of `nsamples` coalitions (0: 2M + 2048; capped at
/// 2^M − 2): coalition sizes are enumerated in full from the smallest, each paired with its
/// complement's size, while the budget covers them at the Shapley kernel weights
/// (M − 1) / (s (M − s)); the rest of the budget samples the remaining sizes with those weights
/// (a drawn coalition with its complement; a drawn duplicate adds weight), and the sampled
/// weights are scaled to the kernel mass of the sizes not enumerated. M ≥ 2.
CoalitionPlan plan_coalitions(int players, long nsamples, Rng& rng);

/// KernelSHAP: absent players take their columns from each background row and f(z) is the
/// weighted mean over the rows; players whose columns equal every background row's are dropped
/// (φ = 0, as shap does). The weighted least squares is solved with the efficiency constraint
/// Σφ = f(x) − E_bg[f] eliminated exactly; no L1 feature selection (shap's `l1_reg` default
/// would zero all but 10 players).
class KernelShap {
 public:
  KernelShap(Players players, Background background, KernelShapOptions options = {});

  ShapValues explain(const ObservationFunction& f, const Eigen::VectorXd& x, Rng& rng) const;

  const Players& players() const { return players_; }
  const Background& background() const { return background_; }

 private:
  Players players_;
  Background background_;
  KernelShapOptions options_;
};

}  // namespace cpo::explain
