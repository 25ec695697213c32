#pragma once
/// Structural mechanisms of an SCM (DESIGN.md §3): how one variable is computed from its parents
/// and its exogenous noise, evaluated over a batch of rows as one Eigen expression.
/// Environments register their C++ mechanisms here by name (`custom` mechanisms in a spec).
#include <Eigen/Core>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "core/rng.hpp"
#include "nn/layers.hpp"

namespace cpo::scm {

/// A batch of one variable's parents: rows = samples, columns = parents in the mechanism's
/// parent order (Mechanism::parents).
using ParentBatch = Eigen::MatrixXd;

/// A custom mechanism: the noise-free value of the variable for every row of `parents`
/// (an N x 1 vector), given the mechanism's JSON `params` object. The engine adds the noise.
/// Must be deterministic; may throw cpo::InputError naming a bad parameter.
using CustomMechanismFn =
    std::function<Eigen::VectorXd(const ParentBatch& parents, const nlohmann::json& params)>;

/// Registers `fn` under `name` for specs that say {"type": "custom", "function": name}.
/// Returns true so that it can initialize a static registrar; throws std::logic_error when the
/// name is already taken.
bool register_custom_mechanism(const std::string& name, CustomMechanismFn fn,
                               std::string description);
/// The function registered under `name`, or nullptr.
const CustomMechanismFn* find_custom_mechanism(const std::string& name);
/// Registered names with their one-line descriptions, sorted by name.
std::vector<std::pair<std::string, std::string>> registered_custom_mechanisms();

enum class NoiseType { none, gaussian, uniform };

/// Exogenous noise of one variable, in the variable's units.
struct Noise {
  NoiseType type = NoiseType::none;
  double sd = 0.0;  ///< gaussian: standard deviation (mean 0)
  double lo = 0.0;  ///< uniform: lower end
  double hi = 0.0;  ///< uniform: upper end
};

/// Draws `n` noise values.
Eigen::VectorXd sample_noise(const Noise& noise, Eigen::Index n, Rng& rng);
/// Mean of the noise distribution.
double noise_mean(const Noise& noise);
/// Variance of the noise distribution.
double noise_variance(const Noise& noise);

enum class MechanismType { linear, product, threshold, mlp, custom };

/// A variable's mechanism. The value for a row is
///   linear:    coef · pa + intercept + offset + noise
///   product:   scale × Π factors + offset + noise
///   threshold: 1[coef · pa + intercept + noise > threshold] + offset   (binary variables)
///   mlp:       MLP(pa) + offset + noise       (hidden layers use `activation`, output linear)
///   custom:    fn(pa, params) + offset + noise
/// `offset` is 0 unless a shift intervention do(X := f(pa) + δ) set it to δ.
struct Mechanism {
  MechanismType type = MechanismType::linear;
  std::vector<std::string> parents;  ///< column order of the ParentBatch
  Eigen::VectorXd coef;              ///< linear, threshold: one coefficient per parent
  double intercept = 0.0;            ///< linear, threshold
  double threshold = 0.0;            ///< threshold
  std::vector<std::string> factors;  ///< product: parents multiplied (a parent may repeat)
  double scale = 1.0;                ///< product
  std::vector<int> hidden;           ///< mlp: hidden layer widths (the architecture fit uses)
  nn::Activation activation = nn::Activation::tanh;  ///< mlp: after every hidden layer
  nn::MLP network;                   ///< mlp: parents -> 1 output; no layers until fit
  std::string function;              ///< custom: registered name
  nlohmann::json params = nlohmann::json::object();  ///< custom: passed to the function
  double offset = 0.0;
  Noise noise;
};

/// Noise-free value of the mechanism for every row (without the threshold's indicator: for a
/// threshold mechanism this is the score coef · pa + intercept). One Eigen expression per batch.
Eigen::VectorXd mechanism_signal(const Mechanism& mechanism, const ParentBatch& parents);
/// The variable's values given its parents and one noise draw per row.
Eigen::VectorXd apply_mechanism(const Mechanism& mechanism, const ParentBatch& parents,
                                const Eigen::VectorXd& noise);
/// Whether the noise can be recovered from a value and its parents (abduction): true for the
/// additive-noise types (all but threshold).
bool is_additive_noise(const Mechanism& mechanism);
/// Whether the mechanism can be evaluated: an mlp needs weights, a custom needs a registered fn.
bool is_evaluable(const Mechanism& mechanism);

/// Parses one mechanism object of a spec. `parents` are the variable's parents from the spec's
/// edges (in edge order); `file` and `pointer` (e.g. "/mechanisms/Y") locate errors, which are
/// cpo::InputError. Checks that the mechanism's arity matches the parents.
Mechanism parse_mechanism(const nlohmann::json& spec, const std::vector<std::string>& parents,
                          const std::string& file, const std::string& pointer);
/// The JSON object parse_mechanism reads back to an identical Mechanism.
nlohmann::json mechanism_to_json(const Mechanism& mechanism);

std::string to_string(MechanismType type);
std::string to_string(NoiseType type);

}  // namespace cpo::scm
