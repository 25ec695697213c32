#pragma once
/// A structural causal model: variables, a DAG, and optional mechanisms (DESIGN.md §3 spec).
/// Loading validates everything a user can get wrong and names the place (cpo::InputError).
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "scm/mechanism.hpp"

namespace cpo::scm {

enum class VariableKind { continuous, binary, categorical };
enum class VariableRole { observed, latent, action, reward, cost };

struct Variable {
  std::string name;
  VariableKind kind = VariableKind::continuous;
  VariableRole role = VariableRole::observed;
  std::optional<std::pair<double, double>> bounds;  ///< [lo, hi] in `units`, when declared
  std::string units;                                ///< "" when not declared
};

using Edge = std::pair<std::string, std::string>;  ///< from -> to

/// The model. Invariants after load_scm / validate_scm: names unique, edges between declared
/// variables without duplicates or cycles, every mechanism's parents = the variable's parents.
struct Scm {
  std::string name;
  std::vector<Variable> variables;                ///< the order of every table's columns
  std::vector<Edge> edges;                        ///< in spec order
  std::map<std::string, Mechanism> mechanisms;    ///< keyed by variable; may be partial
};

/// Parses and validates a spec; `file` is used in error messages.
Scm load_scm(const nlohmann::json& spec, const std::string& file = "<scm>");
/// Reads and parses a JSON file (InputError on bad JSON, with line/column).
Scm load_scm_file(const std::filesystem::path& path);
/// The spec that load_scm reads back to the same Scm.
nlohmann::json scm_to_json(const Scm& scm);
/// Writes scm_to_json atomically, pretty-printed.
void save_scm_file(const Scm& scm, const std::filesystem::path& path);
/// Re-checks the invariants of an Scm built in code (InputError with JSON pointers).
void validate_scm(const Scm& scm, const std::string& file = "<scm>");

/// Index of a variable in scm.variables, or -1.
int variable_index(const Scm& scm, const std::string& name);
/// Index of a variable; InputError(file, "--" + what, "a variable of the SCM ...") when unknown.
int require_variable(const Scm& scm, const std::string& name, const std::string& file,
                     const std::string& location);
/// Parents of a variable in edge order.
std::vector<std::string> parents_of(const Scm& scm, const std::string& name);
/// Children of a variable in edge order.
std::vector<std::string> children_of(const Scm& scm, const std::string& name);
/// Variable indices in a topological order (parents first; ties in variable order).
std::vector<int> topological_order(const Scm& scm);
/// The same for the graph `edges` over `variables` (e.g. a mutilated graph).
std::vector<int> topological_order(const std::vector<Variable>& variables, const std::vector<Edge>& edges);
/// A directed cycle as a list of names (first repeated at the end), or empty when acyclic.
std::vector<std::string> find_cycle(const std::vector<std::string>& names, const std::vector<Edge>& edges);
/// Names of all variables with `role`, in variable order.
std::vector<std::string> variables_with_role(const Scm& scm, VariableRole role);
/// The variables with `role` (e.g. the action a CPO run needs), in variable order; InputError
/// at /variables when there is none.
std::vector<std::string> require_role(const Scm& scm, VariableRole role, const std::string& file = "<scm>");
/// InputError unless every variable has an evaluable mechanism (what sampling needs).
void require_mechanisms(const Scm& scm, const std::string& file = "<scm>");

std::string to_string(VariableKind kind);
std::string to_string(VariableRole role);
bool is_discrete(VariableKind kind);

}  // namespace cpo::scm
