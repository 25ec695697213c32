#include "explain/attribution.hpp"

#include <algorithm>
#include <chrono>
#include <limits>
#include <stdexcept>
#include <cmath>
#include <set>

#include "core/error.hpp"
#include "core/json.hpp"

namespace cpo::explain {

namespace {

constexpr const char* kFormat = "cpo-attribution";
constexpr int kVersion = 1;
/// How far a stored column's L1 norm may be from 1 (the values are printed with 17 digits, so
/// this only admits hand-written files rounded to a few digits).
constexpr double kNormTolerance = 1e-3;

std::vector<std::string> read_names(const nlohmann::json& document, const std::string& key, const std::string& file) {
  const std::string pointer = "/" + key;
  if (!document.contains(key) || !document[key].is_array() || document[key].empty())
    throw InputError(file, pointer, "a non-empty array of names");
  std::vector<std::string> names;
  std::set<std::string> seen;
  for (std::size_t k = 0; k < document[key].size(); ++k) {
    const nlohmann::json& name = document[key][k];
    if (!name.is_string()) throw InputError(file, json_pointer_join(pointer, k), "a name (string)");
    if (!seen.insert(name.get<std::string>()).second)
      throw InputError(file, json_pointer_join(pointer, k), "a name not listed before");
    names.push_back(name.get<std::string>());
  }
  return names;
}

/// Index of each name of `wanted` in `names`; InputError(file, pointer) naming what differs.
std::vector<Eigen::Index> match_names(const std::vector<std::string>& names, const std::vector<std::string>& wanted,
                                      const std::string& file, const std::string& pointer) {
  std::vector<Eigen::Index> index;
  for (const std::string& name : wanted) {
    const auto found = std::find(names.begin(), names.end(), name);
    if (found == names.end()) throw InputError(file, pointer, "an entry '" + name + "' (the truth matrix has it)");
    index.push_back(found - names.begin());
  }
  for (const std::string& name : names) {
    if (std::find(wanted.begin(), wanted.end(), name) == wanted.end())
      throw InputError(file, pointer, "only names of the truth matrix ('" + name + "' is not one)");
  }
  return index;
}

}  // namespace

void normalize_columns(Eigen::MatrixXd& matrix) {
  for (Eigen::Index j = 0; j < matrix.cols(); ++j) {
    const double norm = matrix.col(j).cwiseAbs().sum();
    if (norm > 0.0) matrix.col(j) /= norm;
  }
}

AttributionMatrix attribution_matrix(const Eigen::MatrixXd& effects, const CausalExplainer& explainer,
                                     const ExplainPolicy& policy, long states, std::string source) {
  AttributionMatrix matrix{explainer.observed_variables(), policy.outputs, effects, states, std::move(source)};
  normalize_columns(matrix.values);
  return matrix;
}

nlohmann::json attribution_to_json(const AttributionMatrix& matrix) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index i = 0; i < matrix.values.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index j = 0; j < matrix.values.cols(); ++j) row.push_back(matrix.values(i, j));
    rows.push_back(std::move(row));
  }
  return {{"format", kFormat}, {"version", kVersion}, {"source", matrix.source}, {"states", matrix.states},
          {"variables", matrix.variables}, {"outputs", matrix.outputs}, {"values", rows}};
}

AttributionMatrix attribution_from_json(const nlohmann::json& document, const std::string& file) {
  if (!document.is_object()) throw InputError(file, "", "an attribution matrix object (docs/cfs.md)");
  if (document.contains("format") && document["format"] != kFormat)
    throw InputError(file, "/format", std::string("\"") + kFormat + "\"");
  if (document.contains("version") && document["version"] != kVersion)
    throw InputError(file, "/version", "version " + std::to_string(kVersion));
  AttributionMatrix matrix;
  matrix.variables = read_names(document, "variables", file);
  matrix.outputs = read_names(document, "outputs", file);
  const auto rows = static_cast<Eigen::Index>(matrix.variables.size());
  const auto cols = static_cast<Eigen::Index>(matrix.outputs.size());
  if (!document.contains("values") || !document["values"].is_array() ||
      document["values"].size() != matrix.variables.size())
    throw InputError(file, "/values", "an array of " + std::to_string(rows) + " rows (one per variable)");
  matrix.values.resize(rows, cols);
  for (Eigen::Index i = 0; i < rows; ++i) {
    const std::string row_pointer = json_pointer_join("/values", static_cast<std::size_t>(i));
    const nlohmann::json& row = document["values"][static_cast<std::size_t>(i)];
    if (!row.is_array() || row.size() != matrix.outputs.size())
      throw InputError(file, row_pointer, "an array of " + std::to_string(cols) + " numbers (one per output)");
    for (Eigen::Index j = 0; j < cols; ++j) {
      const nlohmann::json& entry = row[static_cast<std::size_t>(j)];
      if (!entry.is_number() || !std::isfinite(entry.get<double>()) || entry.get<double>() < 0.0)
        throw InputError(file, json_pointer_join(row_pointer, static_cast<std::size_t>(j)),
                         "a finite non-negative number");
      matrix.values(i, j) = entry.get<double>();
    }
  }
  for (Eigen::Index j = 0; j < cols; ++j) {
    const double norm = matrix.values.col(j).sum();
    if (norm != 0.0 && std::abs(norm - 1.0) > kNormTolerance)
      throw InputError(file, "/values", "column '" + matrix.outputs[static_cast<std::size_t>(j)] +
                                            "' with L1 norm 1 or 0 (it sums to " + format_number(norm) + ")");
  }
  if (document.contains("states")) {
    if (!document["states"].is_number_integer() || document["states"].get<long>() < 0)
      throw InputError(file, "/states", "a non-negative integer");
    matrix.states = document["states"].get<long>();
  }
  if (document.contains("source")) {
    if (!document["source"].is_string()) throw InputError(file, "/source", "a string");
    matrix.source = document["source"].get<std::string>();
  }
  return matrix;
}

AttributionMatrix load_attribution_file(const std::filesystem::path& path) {
  return attribution_from_json(read_json_file(path), path.string());
}

CfsResult causal_fidelity(const AttributionMatrix& policy, const AttributionMatrix& truth, const std::string& policy_file,
                          const std::string& truth_file) {
  const std::vector<Eigen::Index> rows = match_names(policy.variables, truth.variables, policy_file, "/variables");
  const std::vector<Eigen::Index> cols = match_names(policy.outputs, truth.outputs, policy_file, "/outputs");
  CfsResult result;
  result.truth_norm = truth.values.norm();
  if (result.truth_norm == 0.0)
    throw InputError(truth_file, "/values", "a truth matrix with at least one non-zero entry (CFS divides by its norm)");
  Eigen::MatrixXd aligned(truth.values.rows(), truth.values.cols());
  for (Eigen::Index i = 0; i < aligned.rows(); ++i)
    for (Eigen::Index j = 0; j < aligned.cols(); ++j)
      aligned(i, j) = policy.values(rows[static_cast<std::size_t>(i)], cols[static_cast<std::size_t>(j)]);
  const Eigen::MatrixXd difference = aligned - truth.values;
  result.distance = difference.norm();
  result.cfs = 1.0 - result.distance / result.truth_norm;
  for (Eigen::Index i = 0; i < aligned.rows(); ++i) {
    VariableContribution c;
    c.variable = truth.variables[static_cast<std::size_t>(i)];
    c.row_distance = difference.row(i).norm();
    c.cfs_loss = result.distance > 0.0 ? difference.row(i).squaredNorm() / (result.distance * result.truth_norm) : 0.0;
    c.policy_mass = aligned.row(i).sum();
    c.truth_mass = truth.values.row(i).sum();
    result.contributions.push_back(c);
  }
  return result;
}

nlohmann::json cfs_to_json(const CfsResult& result) {
  nlohmann::json contributions = nlohmann::json::array();
  for (const VariableContribution& c : result.contributions) {
    contributions.push_back({{"variable", c.variable}, {"row_distance", c.row_distance}, {"cfs_loss", c.cfs_loss},
                             {"policy_mass", c.policy_mass}, {"truth_mass", c.truth_mass}});
  }
  return {{"cfs", result.cfs}, {"distance", result.distance}, {"truth_norm", result.truth_norm},
          {"contributions", contributions}};
}

scm::Scm ground_truth_scm(const rl::Env& env) {
  const std::optional<nlohmann::json> spec = env.ground_truth_scm();
  if (!spec) throw InputError("<env " + env.spec().name + ">", "/env/name", "an env with a ground-truth SCM (CFS needs one)");
  return scm::load_scm(*spec, "<ground truth of " + env.spec().name + ">");
}

nlohmann::json cfs_document_fields(const CfsReport& report) {
  nlohmann::json fields = {{"cfs", nullptr}, {"cfs_states", report.states}};
  if (std::isfinite(report.cfs.cfs)) {
    fields["cfs"] = report.cfs.cfs;
  } else {
    fields["cfs_undefined"] = "the reference controller's causal effects are zero at all " +
                              std::to_string(report.states) + " states measured (CFS divides by their norm)";
  }
  return fields;
}

CfsReport measure_cfs(rl::Env& env, const ExplainPolicy& policy, Agent& agent, const CfsRunOptions& options,
                      const std::string& source, const PostHocExplainer* post_hoc) {
  const auto start = std::chrono::steady_clock::now();
  CausalExplainer explainer(ground_truth_scm(env), env.spec(), options.explainer);
  const ExplainPolicy reference = scm_controller_policy(explainer.scm(), env.spec());
  if (post_hoc != nullptr && post_hoc->observed_variables() != explainer.observed_variables()) {
    throw std::invalid_argument("measure_cfs: the post-hoc explainer's rows are not the env's observed variables");
  }
  Rng noise = Rng::stream(options.seed, 0x63f5);
  const auto variables = static_cast<Eigen::Index>(explainer.observed_variables().size());
  Eigen::MatrixXd policy_sum = Eigen::MatrixXd::Zero(variables, static_cast<Eigen::Index>(policy.outputs.size()));
  Eigen::MatrixXd truth_sum = Eigen::MatrixXd::Zero(variables, static_cast<Eigen::Index>(reference.outputs.size()));
  CfsReport report;
  double returns = 0.0;
  for (int episode = 0; episode < options.episodes; ++episode) {
    Eigen::VectorXd obs = env.reset(options.seed + static_cast<std::uint64_t>(episode));
    agent.begin_episode();
    for (int t = 0;; ++t) {
      if (t % options.state_stride == 0) {
        const Eigen::VectorXd values = env.scm_values();
        policy_sum += post_hoc != nullptr ? post_hoc->attribution(policy, obs, noise)
                                          : explainer.effects(env, values, policy, noise);
        truth_sum += explainer.effects(env, values, reference, noise);
        ++report.states;
      }
      const rl::Step step = env.step(agent.act(obs, env));
      returns += step.reward;
      obs = step.obs;
      if (step.terminated || step.truncated) break;
    }
  }
  report.policy = attribution_matrix(policy_sum, explainer, policy, report.states, source);
  report.truth = attribution_matrix(truth_sum, explainer, reference, report.states, "causal:reference");
  if (report.truth.values.norm() == 0.0) {
    // No visited state moved the reference controller's action (a short episode, or the
    // reference saturated throughout): CFS, which divides by E_SCM's norm, is undefined here.
    report.cfs.truth_norm = 0.0;
    report.cfs.distance = report.cfs.cfs = std::numeric_limits<double>::quiet_NaN();
  } else {
    report.cfs = causal_fidelity(report.policy, report.truth);
  }
  report.mean_return = options.episodes > 0 ? returns / options.episodes : 0.0;
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

}  // namespace cpo::explain
