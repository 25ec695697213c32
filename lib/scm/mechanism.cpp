#include "scm/mechanism.hpp"

#include <algorithm>
#include <map>
#include <set>
#include <stdexcept>

#include "core/error.hpp"

namespace cpo::scm {

namespace {

struct CustomEntry {
  CustomMechanismFn fn;
  std::string description;
};

std::map<std::string, CustomEntry>& custom_registry() {
  static std::map<std::string, CustomEntry> registry;
  return registry;
}

}  // namespace

bool register_custom_mechanism(const std::string& name, CustomMechanismFn fn,
                               std::string description) {
  auto [it, inserted] = custom_registry().emplace(name, CustomEntry{std::move(fn), std::move(description)});
  if (!inserted) throw std::logic_error("custom mechanism '" + name + "' is registered twice");
  return true;
}

const CustomMechanismFn* find_custom_mechanism(const std::string& name) {
  const auto it = custom_registry().find(name);
  return it == custom_registry().end() ? nullptr : &it->second.fn;
}

std::vector<std::pair<std::string, std::string>> registered_custom_mechanisms() {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& [name, entry] : custom_registry()) out.emplace_back(name, entry.description);
  return out;
}

Eigen::VectorXd sample_noise(const Noise& noise, Eigen::Index n, Rng& rng) {
  Eigen::VectorXd out(n);
  switch (noise.type) {
    case NoiseType::none:
      out.setZero();
      break;
    case NoiseType::gaussian:
      for (Eigen::Index i = 0; i < n; ++i) out(i) = noise.sd * rng.normal();
      break;
    case NoiseType::uniform:
      for (Eigen::Index i = 0; i < n; ++i) out(i) = rng.uniform(noise.lo, noise.hi);
      break;
  }
  return out;
}

double noise_mean(const Noise& noise) {
  return noise.type == NoiseType::uniform ? 0.5 * (noise.lo + noise.hi) : 0.0;
}

double noise_variance(const Noise& noise) {
  switch (noise.type) {
    case NoiseType::gaussian:
      return noise.sd * noise.sd;
    case NoiseType::uniform:
      return (noise.hi - noise.lo) * (noise.hi - noise.lo) / 12.0;
    case NoiseType::none:
      break;
  }
  return 0.0;
}

namespace {

Eigen::Index parent_column(const Mechanism& mechanism, const std::string& name) {
  const auto it = std::find(mechanism.parents.begin(), mechanism.parents.end(), name);
  return static_cast<Eigen::Index>(it - mechanism.parents.begin());
}

}  // namespace

Eigen::VectorXd mechanism_signal(const Mechanism& mechanism, const ParentBatch& parents) {
  const Eigen::Index n = parents.rows();
  switch (mechanism.type) {
    case MechanismType::linear:
    case MechanismType::threshold:
      if (mechanism.parents.empty()) return Eigen::VectorXd::Constant(n, mechanism.intercept);
      return (parents * mechanism.coef).array() + mechanism.intercept;
    case MechanismType::product: {
      Eigen::VectorXd value = Eigen::VectorXd::Constant(n, mechanism.scale);
      for (const std::string& factor : mechanism.factors)
        value.array() *= parents.col(parent_column(mechanism, factor)).array();
      return value;
    }
    case MechanismType::mlp:
      if (mechanism.network.layers.empty())
        throw std::logic_error("mlp mechanism evaluated before it was fit (no weights)");
      {
        nn::Workspace workspace;
        return mechanism.network.infer(parents, workspace).col(0);
      }
    case MechanismType::custom: {
      const CustomMechanismFn* fn = find_custom_mechanism(mechanism.function);
      if (fn == nullptr)
        throw std::logic_error("custom mechanism '" + mechanism.function + "' is not registered");
      Eigen::VectorXd value = (*fn)(parents, mechanism.params);
      if (value.size() != n)
        throw std::logic_error("custom mechanism '" + mechanism.function + "' returned " +
                               std::to_string(value.size()) + " values for " + std::to_string(n) +
                               " rows");
      return value;
    }
  }
  return Eigen::VectorXd::Zero(n);
}

Eigen::VectorXd apply_mechanism(const Mechanism& mechanism, const ParentBatch& parents,
                                const Eigen::VectorXd& noise) {
  Eigen::VectorXd signal = mechanism_signal(mechanism, parents);
  if (mechanism.type == MechanismType::threshold)
    return ((signal + noise).array() > mechanism.threshold).cast<double>() + mechanism.offset;
  return (signal + noise).array() + mechanism.offset;
}

bool is_additive_noise(const Mechanism& mechanism) {
  return mechanism.type != MechanismType::threshold;
}

bool is_evaluable(const Mechanism& mechanism) {
  if (mechanism.type == MechanismType::mlp) return !mechanism.network.layers.empty();
  if (mechanism.type == MechanismType::custom) return find_custom_mechanism(mechanism.function) != nullptr;
  return true;
}

std::string to_string(MechanismType type) {
  switch (type) {
    case MechanismType::linear: return "linear";
    case MechanismType::product: return "product";
    case MechanismType::threshold: return "threshold";
    case MechanismType::mlp: return "mlp";
    case MechanismType::custom: return "custom";
  }
  return "linear";
}

std::string to_string(NoiseType type) {
  switch (type) {
    case NoiseType::none: return "none";
    case NoiseType::gaussian: return "gaussian";
    case NoiseType::uniform: return "uniform";
  }
  return "none";
}

// ---------------------------------------------------------------------------------------------
// JSON

namespace {

using nlohmann::json;

/// Reads spec/key as a finite number, or throws InputError at pointer/key.
double number_at(const json& object, const std::string& key, const std::string& file,
                 const std::string& pointer) {
  const json& value = object.at(key);
  if (!value.is_number()) throw InputError(file, pointer + "/" + key, "a number");
  return value.get<double>();
}

double optional_number(const json& object, const std::string& key, double fallback,
                       const std::string& file, const std::string& pointer) {
  return object.contains(key) ? number_at(object, key, file, pointer) : fallback;
}

void check_keys(const json& object, const std::set<std::string>& allowed, const std::string& file,
                const std::string& pointer) {
  for (const auto& [key, value] : object.items()) {
    if (allowed.count(key) == 0) {
      std::string list;
      for (const std::string& name : allowed) list += (list.empty() ? "" : ", ") + name;
      throw InputError(file, pointer + "/" + key, "one of the keys " + list);
    }
  }
}

Noise parse_noise(const json& spec, const std::string& file, const std::string& pointer) {
  if (!spec.is_object()) throw InputError(file, pointer, "a noise object {\"type\": ...}");
  if (!spec.contains("type") || !spec["type"].is_string())
    throw InputError(file, pointer + "/type", "\"gaussian\", \"uniform\" or \"none\"");
  const std::string type = spec["type"];
  Noise noise;
  if (type == "none") {
    check_keys(spec, {"type"}, file, pointer);
  } else if (type == "gaussian") {
    check_keys(spec, {"type", "sd"}, file, pointer);
    if (!spec.contains("sd")) throw InputError(file, pointer + "/sd", "a standard deviation >= 0");
    noise.type = NoiseType::gaussian;
    noise.sd = number_at(spec, "sd", file, pointer);
    if (noise.sd < 0) throw InputError(file, pointer + "/sd", "a standard deviation >= 0");
  } else if (type == "uniform") {
    check_keys(spec, {"type", "lo", "hi"}, file, pointer);
    if (!spec.contains("lo") || !spec.contains("hi"))
      throw InputError(file, pointer, "\"lo\" and \"hi\" for uniform noise");
    noise.type = NoiseType::uniform;
    noise.lo = number_at(spec, "lo", file, pointer);
    noise.hi = number_at(spec, "hi", file, pointer);
    if (noise.hi < noise.lo) throw InputError(file, pointer + "/hi", "hi >= lo");
  } else {
    throw InputError(file, pointer + "/type", "\"gaussian\", \"uniform\" or \"none\"");
  }
  return noise;
}

json noise_to_json(const Noise& noise) {
  switch (noise.type) {
    case NoiseType::gaussian: return {{"type", "gaussian"}, {"sd", noise.sd}};
    case NoiseType::uniform: return {{"type", "uniform"}, {"lo", noise.lo}, {"hi", noise.hi}};
    case NoiseType::none: break;
  }
  return {{"type", "none"}};
}

/// coef: {parent: β} must name every parent exactly once and nothing else.
Eigen::VectorXd parse_coefficients(const json& spec, const std::vector<std::string>& parents,
                                   const std::string& file, const std::string& pointer) {
  Eigen::VectorXd coef = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(parents.size()));
  if (!spec.contains("coef")) {
    if (parents.empty()) return coef;
    throw InputError(file, pointer + "/coef", "a coefficient for each parent (" +
                                                  std::to_string(parents.size()) + " parents)");
  }
  const json& object = spec["coef"];
  if (!object.is_object()) throw InputError(file, pointer + "/coef", "an object {parent: coefficient}");
  for (const auto& [name, value] : object.items()) {
    const auto it = std::find(parents.begin(), parents.end(), name);
    if (it == parents.end())
      throw InputError(file, pointer + "/coef/" + name,
                       "a parent of this variable (no edge [\"" + name + "\", ...] leads here)");
    if (!value.is_number()) throw InputError(file, pointer + "/coef/" + name, "a number");
    coef(it - parents.begin()) = value.get<double>();
  }
  for (const std::string& parent : parents)
    if (!object.contains(parent))
      throw InputError(file, pointer + "/coef", "a coefficient for parent \"" + parent + "\"");
  return coef;
}

/// Reads "layers": [{"weight": out x in rows, "bias": out}] into an nn::MLP whose parameters
/// are named "<name>/l<k>/weight" and "<name>/l<k>/bias".
nn::MLP parse_layers(const json& spec, std::size_t inputs, nn::Activation activation, const std::string& name,
                     const std::string& file, const std::string& pointer) {
  if (!spec.is_array() || spec.empty())
    throw InputError(file, pointer, "a non-empty array of {\"weight\", \"bias\"} layers");
  nn::MLP network;
  network.activation = activation;
  Eigen::Index expected_in = static_cast<Eigen::Index>(inputs);
  for (std::size_t l = 0; l < spec.size(); ++l) {
    const std::string at = pointer + "/" + std::to_string(l);
    const json& layer = spec[l];
    if (!layer.is_object() || !layer.contains("weight") || !layer.contains("bias"))
      throw InputError(file, at, "a layer {\"weight\": [[...]], \"bias\": [...]}");
    const json& weight = layer["weight"];
    const json& bias = layer["bias"];
    if (!weight.is_array() || weight.empty() || !bias.is_array() || bias.size() != weight.size())
      throw InputError(file, at, "a weight with one row per bias entry");
    const auto outputs = static_cast<Eigen::Index>(weight.size());
    nn::Linear linear;
    const std::string prefix = name + "/l" + std::to_string(l);
    linear.weight = {prefix + "/weight", nn::Matrix(outputs, expected_in), nn::Matrix::Zero(outputs, expected_in)};
    linear.bias = {prefix + "/bias", nn::Matrix(1, outputs), nn::Matrix::Zero(1, outputs)};
    for (std::size_t r = 0; r < weight.size(); ++r) {
      const json& row = weight[r];
      if (!row.is_array() || static_cast<Eigen::Index>(row.size()) != expected_in)
        throw InputError(file, at + "/weight/" + std::to_string(r),
                         "a row of " + std::to_string(expected_in) + " numbers (the layer's inputs)");
      for (std::size_t c = 0; c < row.size(); ++c) {
        if (!row[c].is_number())
          throw InputError(file, at + "/weight/" + std::to_string(r) + "/" + std::to_string(c), "a number");
        linear.weight.value(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = row[c].get<double>();
      }
      if (!bias[r].is_number()) throw InputError(file, at + "/bias/" + std::to_string(r), "a number");
      linear.bias.value(0, static_cast<Eigen::Index>(r)) = bias[r].get<double>();
    }
    expected_in = outputs;
    network.layers.push_back(std::move(linear));
  }
  if (network.layers.back().weight.value.rows() != 1)
    throw InputError(file, pointer + "/" + std::to_string(spec.size() - 1),
                     "a last layer with one output (the variable's value)");
  return network;
}

json layers_to_json(const nn::MLP& network) {
  json out = json::array();
  for (const nn::Linear& layer : network.layers) {
    json weight = json::array();
    for (Eigen::Index r = 0; r < layer.weight.value.rows(); ++r) {
      json row = json::array();
      for (Eigen::Index c = 0; c < layer.weight.value.cols(); ++c) row.push_back(layer.weight.value(r, c));
      weight.push_back(std::move(row));
    }
    json bias = json::array();
    for (Eigen::Index c = 0; c < layer.bias.value.cols(); ++c) bias.push_back(layer.bias.value(0, c));
    out.push_back({{"weight", std::move(weight)}, {"bias", std::move(bias)}});
  }
  return out;
}

/// The optional "parents" key fixes the column order (mlp, custom); it must be a permutation of
/// the graph's parents.
std::vector<std::string> parse_parent_order(const json& spec, const std::vector<std::string>& parents,
                                            const std::string& file, const std::string& pointer) {
  if (!spec.contains("parents")) return parents;
  const json& list = spec["parents"];
  std::vector<std::string> order;
  if (list.is_array())
    for (const json& name : list)
      if (name.is_string()) order.push_back(name.get<std::string>());
  std::vector<std::string> sorted_order = order, sorted_parents = parents;
  std::sort(sorted_order.begin(), sorted_order.end());
  std::sort(sorted_parents.begin(), sorted_parents.end());
  if (!list.is_array() || order.size() != list.size() || sorted_order != sorted_parents) {
    std::string names;
    for (const std::string& parent : parents) names += (names.empty() ? "" : ", ") + parent;
    throw InputError(file, pointer + "/parents",
                     "the variable's parents from the edges, each once, in any order: [" + names + "]");
  }
  return order;
}

}  // namespace

Mechanism parse_mechanism(const json& spec, const std::vector<std::string>& parents,
                          const std::string& file, const std::string& pointer) {
  if (!spec.is_object()) throw InputError(file, pointer, "a mechanism object {\"type\": ...}");
  if (!spec.contains("type") || !spec["type"].is_string())
    throw InputError(file, pointer + "/type", "one of linear, product, threshold, binary, mlp, custom");
  const std::string type = spec["type"];
  Mechanism mechanism;
  mechanism.parents = parse_parent_order(spec, parents, file, pointer);
  mechanism.offset = optional_number(spec, "offset", 0.0, file, pointer);
  if (spec.contains("noise")) mechanism.noise = parse_noise(spec["noise"], file, pointer + "/noise");
  const std::set<std::string> common = {"type", "noise", "offset", "parents"};
  auto allowed = [&](std::initializer_list<std::string> extra) {
    std::set<std::string> keys = common;
    keys.insert(extra.begin(), extra.end());
    return keys;
  };

  if (type == "linear") {
    check_keys(spec, allowed({"coef", "intercept"}), file, pointer);
    mechanism.type = MechanismType::linear;
    mechanism.coef = parse_coefficients(spec, mechanism.parents, file, pointer);
    mechanism.intercept = optional_number(spec, "intercept", 0.0, file, pointer);
  } else if (type == "threshold" || type == "binary") {
    check_keys(spec, allowed({"coef", "intercept", "threshold"}), file, pointer);
    mechanism.type = MechanismType::threshold;
    mechanism.coef = parse_coefficients(spec, mechanism.parents, file, pointer);
    mechanism.intercept = optional_number(spec, "intercept", 0.0, file, pointer);
    mechanism.threshold = optional_number(spec, "threshold", 0.0, file, pointer);
  } else if (type == "product") {
    check_keys(spec, allowed({"factors", "scale"}), file, pointer);
    mechanism.type = MechanismType::product;
    mechanism.scale = optional_number(spec, "scale", 1.0, file, pointer);
    if (!spec.contains("factors") || !spec["factors"].is_array() || spec["factors"].empty())
      throw InputError(file, pointer + "/factors", "a non-empty array of parent names");
    for (std::size_t i = 0; i < spec["factors"].size(); ++i) {
      const json& factor = spec["factors"][i];
      const std::string at = pointer + "/factors/" + std::to_string(i);
      if (!factor.is_string()) throw InputError(file, at, "a parent name");
      const std::string name = factor;
      if (std::find(parents.begin(), parents.end(), name) == parents.end())
        throw InputError(file, at, "a parent of this variable (no edge [\"" + name + "\", ...] leads here)");
      mechanism.factors.push_back(name);
    }
    for (const std::string& parent : parents)
      if (std::find(mechanism.factors.begin(), mechanism.factors.end(), parent) == mechanism.factors.end())
        throw InputError(file, pointer + "/factors", "every parent as a factor (\"" + parent + "\" is missing)");
  } else if (type == "mlp") {
    check_keys(spec, allowed({"hidden", "activation", "layers"}), file, pointer);
    mechanism.type = MechanismType::mlp;
    if (parents.empty())
      throw InputError(file, pointer + "/type", "a variable with parents for an mlp (a root's mlp is a constant: use linear)");
    if (spec.contains("hidden")) {
      const json& hidden = spec["hidden"];
      if (!hidden.is_array()) throw InputError(file, pointer + "/hidden", "an array of layer widths");
      for (std::size_t i = 0; i < hidden.size(); ++i) {
        if (!hidden[i].is_number_integer() || hidden[i].get<int>() < 1)
          throw InputError(file, pointer + "/hidden/" + std::to_string(i), "a positive integer width");
        mechanism.hidden.push_back(hidden[i].get<int>());
      }
    }
    if (spec.contains("activation")) {
      const auto activation = spec["activation"].is_string()
                                  ? nn::activation_from_name(spec["activation"].get<std::string>())
                                  : std::nullopt;
      if (!activation) throw InputError(file, pointer + "/activation", "\"tanh\" or \"relu\"");
      mechanism.activation = *activation;
    }
    if (spec.contains("layers")) {
      mechanism.network = parse_layers(spec["layers"], mechanism.parents.size(), mechanism.activation,
                                       pointer.substr(1), file, pointer + "/layers");
      std::vector<int> widths;
      for (std::size_t l = 0; l + 1 < mechanism.network.layers.size(); ++l)
        widths.push_back(static_cast<int>(mechanism.network.layers[l].weight.value.rows()));
      if (spec.contains("hidden") && widths != mechanism.hidden)
        throw InputError(file, pointer + "/hidden", "the hidden widths of the given layers");
      mechanism.hidden = widths;
    }
  } else if (type == "custom") {
    check_keys(spec, allowed({"function", "params"}), file, pointer);
    mechanism.type = MechanismType::custom;
    if (!spec.contains("function") || !spec["function"].is_string())
      throw InputError(file, pointer + "/function", "the name of a registered custom mechanism");
    mechanism.function = spec["function"];
    if (find_custom_mechanism(mechanism.function) == nullptr) {
      std::string names;
      for (const auto& [name, description] : registered_custom_mechanisms())
        names += (names.empty() ? "" : ", ") + name;
      throw InputError(file, pointer + "/function",
                       "a registered custom mechanism (known: " + (names.empty() ? "none" : names) + ")");
    }
    if (spec.contains("params")) {
      if (!spec["params"].is_object()) throw InputError(file, pointer + "/params", "an object");
      mechanism.params = spec["params"];
    }
  } else {
    throw InputError(file, pointer + "/type", "one of linear, product, threshold, binary, mlp, custom");
  }
  return mechanism;
}

json mechanism_to_json(const Mechanism& mechanism) {
  json out = {{"type", to_string(mechanism.type)}};
  auto coefficients = [&] {
    json coef = json::object();
    for (std::size_t i = 0; i < mechanism.parents.size(); ++i)
      coef[mechanism.parents[i]] = mechanism.coef(static_cast<Eigen::Index>(i));
    return coef;
  };
  switch (mechanism.type) {
    case MechanismType::linear:
      out["coef"] = coefficients();
      out["intercept"] = mechanism.intercept;
      break;
    case MechanismType::threshold:
      out["coef"] = coefficients();
      out["intercept"] = mechanism.intercept;
      out["threshold"] = mechanism.threshold;
      break;
    case MechanismType::product:
      out["factors"] = mechanism.factors;
      out["scale"] = mechanism.scale;
      break;
    case MechanismType::mlp:
      out["parents"] = mechanism.parents;
      out["hidden"] = mechanism.hidden;
      out["activation"] = std::string(nn::activation_name(mechanism.activation));
      if (!mechanism.network.layers.empty()) out["layers"] = layers_to_json(mechanism.network);
      break;
    case MechanismType::custom:
      out["parents"] = mechanism.parents;
      out["function"] = mechanism.function;
      out["params"] = mechanism.params;
      break;
  }
  if (mechanism.offset != 0.0) out["offset"] = mechanism.offset;
  out["noise"] = noise_to_json(mechanism.noise);
  return out;
}

}  // namespace cpo::scm
