#include "rl/env.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <stdexcept>

#include "core/error.hpp"
#include "core/json.hpp"

namespace cpo::rl {

namespace {
struct RegisteredEnv {
  EnvFactory factory;
  std::string description;
};

// A function-local static: registrars in other translation units run during static
// initialization, in an unspecified order, so the map must exist before the first of them.
std::map<std::string, RegisteredEnv>& registry() {
  static std::map<std::string, RegisteredEnv> envs;
  return envs;
}

std::mutex& registry_mutex() {
  static std::mutex mutex;
  return mutex;
}
}  // namespace

Eigen::VectorXd Env::observe(const Eigen::VectorXd& /*scm_values*/) const {
  throw std::logic_error("env '" + spec().name + "' has no SCM: observe() is not available");
}

std::string string_option(const nlohmann::json& options, const std::string& key, const std::string& fallback,
                          const std::string& expected) {
  const auto found = options.find(key);
  if (found == options.end()) return fallback;
  if (!found->is_string()) throw InputError("", "/" + key, expected);
  return found->get<std::string>();
}

std::optional<double> number_option(const nlohmann::json& options, const std::string& key, double lo, double hi,
                                    const std::string& expected) {
  const auto found = options.find(key);
  if (found == options.end()) return std::nullopt;
  const double value = found->is_number() ? found->get<double>() : std::nan("");
  if (!std::isfinite(value) || value < lo || value > hi) throw InputError("", "/" + key, expected);
  return value;
}

bool register_env(const std::string& name, EnvFactory factory, std::string description) {
  std::lock_guard lock(registry_mutex());
  const bool inserted =
      registry().emplace(name, RegisteredEnv{std::move(factory), std::move(description)}).second;
  if (!inserted) throw std::logic_error("env '" + name + "' is registered twice");
  return inserted;
}

void require_registered_env(const std::string& name, const std::string& file, const std::string& pointer) {
  std::lock_guard lock(registry_mutex());
  if (registry().contains(name)) return;
  std::string known;
  for (const auto& [known_name, entry] : registry()) known += (known.empty() ? "" : ", ") + known_name;
  throw InputError(file, pointer,
                   "a registered env name (got '" + name + "'; one of: " + (known.empty() ? "none registered" : known) +
                       ")");
}

std::unique_ptr<Env> make_env(const std::string& name, const nlohmann::json& options,
                              const std::string& file, const std::string& pointer) {
  require_registered_env(name, file, pointer);
  EnvFactory factory;
  {
    std::lock_guard lock(registry_mutex());
    factory = registry().at(name).factory;
  }
  const std::string options_pointer = pointer.substr(0, pointer.rfind('/')) + "/options";
  if (!options.is_null() && !options.is_object()) {
    throw InputError(file, options_pointer, "an object of env options");
  }
  try {
    return factory(options.is_null() ? nlohmann::json::object() : options);
  } catch (const UnknownKeyError& error) {
    // The factory validates its options object as a document of its own ("the top level").
    throw UnknownKeyError(file, options_pointer + error.location(), error.key(), error.allowed(),
                          "an option of env '" + name + "'");
  } catch (const InputError& error) {
    throw InputError(file, options_pointer + error.location(), error.expected());
  }
}

void clip_actions_in_place(const EnvSpec& spec, Eigen::MatrixXd& actions) {
  if (spec.action_kind != ActionKind::continuous) return;
  for (Eigen::Index j = 0; j < actions.cols(); ++j) {
    const Feature& bounds = spec.action[static_cast<std::size_t>(j)];
    actions.col(j) = actions.col(j).cwiseMax(bounds.low).cwiseMin(bounds.high);
  }
}

Eigen::MatrixXd clip_actions(const EnvSpec& spec, Eigen::MatrixXd actions) {
  clip_actions_in_place(spec, actions);
  return actions;
}

void require_condition(const EnvSpec& spec, const std::string& condition) {
  if (std::find(spec.conditions.begin(), spec.conditions.end(), condition) != spec.conditions.end()) {
    return;
  }
  std::string known;
  for (const auto& name : spec.conditions) known += (known.empty() ? "" : ", ") + name;
  throw InputError("<command line>", "/env/condition",
                   "a condition of env '" + spec.name + "' (got '" + condition + "'; one of: " + known + ")");
}

std::vector<std::pair<std::string, std::string>> registered_envs() {
  std::lock_guard lock(registry_mutex());
  std::vector<std::pair<std::string, std::string>> envs;
  for (const auto& [name, entry] : registry()) envs.emplace_back(name, entry.description);
  return envs;
}

}  // namespace cpo::rl
