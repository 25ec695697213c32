#pragma once
/// cpo-scm export: an env's ground-truth SCM as a spec (the one cpo-scm query that needs an env;
/// the others are scm/queries.hpp).
#include <cstdint>
#include <string>

#include "core/rng.hpp"
#include "scm/queries.hpp"

namespace cpo::rl {

struct ExportQuery {
  std::string env;        ///< a registered env name
  std::string condition;  ///< "" = the env's default
  std::string out;        ///< spec file to write; "" = the spec is the result
  std::uint64_t seed = kDefaultSeed;  ///< the episode whose SCM it is (a condition takes effect at reset)
};

/// The ground-truth SCM of `query.env` in `query.condition`: without `out`, its spec is the
/// document (printed with or without --json); with `out`, written there, and the document is
/// {"env", "condition", "out"}. InputError("<command line>", "--env", ...) for an unknown env
/// or one without a ground-truth SCM.
scm::QueryResult export_ground_truth(const ExportQuery& query);

}  // namespace cpo::rl
