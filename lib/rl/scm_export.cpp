#include "rl/scm_export.hpp"

#include <memory>
#include <optional>

#include "core/error.hpp"
#include "rl/env.hpp"
#include "scm/scm.hpp"

namespace cpo::rl {

scm::QueryResult export_ground_truth(const ExportQuery& query) {
  const std::string command_line = "<command line>";
  std::unique_ptr<Env> env = make_env(query.env, json::object(), command_line, "--env");
  if (!query.condition.empty()) env->set_condition(query.condition);
  env->reset(query.seed);  // a condition takes effect at reset; the SCM is that of an episode of it
  const std::optional<json> spec = env->ground_truth_scm();
  if (!spec)
    throw InputError(command_line, "--env", "an environment with a ground-truth SCM (\"" + query.env + "\" has none)");
  const scm::Scm scm = scm::load_scm(*spec, query.env + " ground truth");
  if (query.out.empty()) return {scm::scm_to_json(scm), std::nullopt};
  scm::save_scm_file(scm, query.out);
  return {{{"env", query.env}, {"condition", env->condition()}, {"out", query.out}},
          "wrote the ground-truth SCM of " + query.env + " (" + env->condition() + ") to " + query.out + "\n"};
}

}  // namespace cpo::rl
