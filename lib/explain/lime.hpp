#pragma once
/// Tabular LIME (Ribeiro, Singh & Guestrin 2016), as the `lime` package's LimeTabularExplainer
/// computes it, on the players of kernel_shap.hpp (docs/cfs.md "Post-hoc baselines").
#include <Eigen/Core>
#include <vector>

#include "core/rng.hpp"
#include "explain/kernel_shap.hpp"

namespace cpo::explain {

struct LimeOptions {
  int samples = 5000;          ///< perturbation samples, the instance included
  double kernel_width = 0.0;   ///< 0: 0.75·√(interpretable features), lime's default
  double ridge_alpha = 1.0;    ///< the weighted ridge's α (sklearn Ridge, with intercept)
  /// Quartile discretization (lime's default): a player's interpretable feature is 1 when its
  /// columns fall in the instance's quartile bins. Off: every column is its own standardized
  /// feature, sampled from N(training mean, training sd) (lime's discretize_continuous=False),
  /// and a player's coefficient is the L1 sum of its columns'.
  bool discretize = true;
};

/// One LIME explanation: the local surrogate's coefficients per player and output.
struct LimeValues {
  Eigen::MatrixXd coefficients;  ///< players x outputs (on the standardized interpretable features)
  Eigen::VectorXd intercept;     ///< per output
  Eigen::VectorXd fx;            ///< f(x), per output
};

/// LimeTabularExplainer with lime's defaults. From the training data (the background states):
/// per column the quartile boundaries, each bin's mean, sd and bounds, and its frequency. A
/// sample draws every player's bins jointly from one training row (for a single-column player
/// exactly lime's draw from the bin frequencies), then every column's value from the bin's
/// normal truncated to the bin's bounds; the instance is sample 0. Distances are Euclidean on
/// the interpretable features standardized by their training spread (a player of several columns:
/// the RMS of its columns' spreads), the kernel √exp(−d²/w²), and a weighted ridge (α, with
/// intercept) fits f on all players (no feature selection).
class LimeTabular {
 public:
  LimeTabular(Players players, const Eigen::MatrixXd& training, LimeOptions options = {});

  LimeValues explain(const ObservationFunction& f, const Eigen::VectorXd& x, Rng& rng) const;

  const Players& players() const { return players_; }

 private:
  /// A column's quartile discretization from the training data.
  struct ColumnBins {
    std::vector<double> boundaries;     // ascending, distinct
    std::vector<double> mean, sd, low, high;  // per bin
    int bin(double value) const;
  };
  double sample_in_bin(const ColumnBins& bins, int bin, Rng& rng) const;

  Players players_;
  LimeOptions options_;
  Eigen::MatrixXd training_bins_;       // training rows x columns: each value's bin (discretize)
  std::vector<ColumnBins> bins_;        // per observation column
  Eigen::VectorXd player_scale_;        // per player: spread of its interpretable feature
  Eigen::RowVectorXd column_mean_, column_sd_;  // per column (continuous mode)
};

}  // namespace cpo::explain
