#pragma once
/// Deliberate misspecifications of an SCM, for studying how CPO degrades with a wrong model.
#include <cstdint>
#include <string>
#include <vector>

#include "scm/scm.hpp"

namespace cpo::scm {

enum class PerturbKind {
  edges,            ///< round(magnitude × |E|) edges each reversed, removed, or added (acyclic)
  omit_confounder,  ///< latent common causes dropped and marginalized into their children
  functional_form,  ///< linear mechanisms replaced by binary thresholds
};

/// "edges" | "omit_confounder" | "functional_form"; InputError(file, location, ...) otherwise.
PerturbKind parse_perturb_kind(const std::string& name, const std::string& file, const std::string& location);
std::string to_string(PerturbKind kind);

/// The perturbed model and exactly what changed.
struct PerturbResult {
  Scm scm;
  std::vector<Edge> reversed;             ///< original orientation of each reversed edge
  std::vector<Edge> removed;
  std::vector<Edge> added;
  std::vector<std::string> omitted;       ///< confounders dropped (omit_confounder)
  std::vector<std::string> thresholded;   ///< variables made binary (functional_form)
};

/// The latent variables with two or more children, in spec order: what omit_confounder drops.
std::vector<std::string> latent_common_causes(const Scm& scm);

/// Perturbs `scm`; deterministic in `seed`. `magnitude` in [0, 1] is the fraction of edges
/// changed (edges), of latent common causes dropped (omit_confounder, at least one) or of linear
/// mechanisms with parents replaced (functional_form). Mechanisms follow the change:
///   edges: linear/threshold coefficients of removed parents are dropped; a reversed edge keeps
///     its coefficient; an added parent gets ± the mean |coefficient| of the SCM; products gain
///     or lose factors; mlp and custom mechanisms whose parents change become linear.
///   omit_confounder: children's linear terms in the confounder U become intercept β·E[U] and
///     extra gaussian noise of variance β²·Var(U) (the exact marginal when the rest is Gaussian);
///     products and mlps take U at its mean. Moments of U come from 20000 samples.
///   functional_form: X = β·pa + c + ε becomes X = 1[β·pa + c + ε > E[β·pa + c]] (binary).
/// InputError(file, "--magnitude" | "/variables" | "/mechanisms/...") when the request cannot be
/// met (magnitude out of range, no latent common cause, no linear mechanism, missing mechanisms).
PerturbResult perturb(const Scm& scm, PerturbKind kind, double magnitude, std::uint64_t seed,
                      const std::string& file = "<scm>");

}  // namespace cpo::scm
