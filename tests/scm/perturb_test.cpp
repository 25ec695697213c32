#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "core/error.hpp"
#include "scm/graph.hpp"
#include "scm/perturb.hpp"
#include "scm/simulate.hpp"

namespace cpo::scm {
namespace {

/// 10 variables, 20 edges i -> i+1, i -> i+2, i -> i+3 (acyclic), linear mechanisms with β = 0.5.
Scm dense_linear() {
  Scm scm;
  scm.name = "dense";
  auto name = [](int i) { return "V" + std::to_string(i); };
  for (int i = 0; i < 10; ++i) scm.variables.push_back({name(i), VariableKind::continuous, VariableRole::observed, {}, ""});
  for (int i = 0; i < 9; ++i) scm.edges.push_back({name(i), name(i + 1)});
  for (int i = 0; i < 8; ++i) scm.edges.push_back({name(i), name(i + 2)});
  for (int i = 0; i < 3; ++i) scm.edges.push_back({name(i), name(i + 3)});
  for (const Variable& variable : scm.variables) {
    Mechanism mechanism;
    mechanism.parents = parents_of(scm, variable.name);
    mechanism.coef = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(mechanism.parents.size()), 0.5);
    mechanism.noise = {NoiseType::gaussian, 1.0, 0.0, 0.0};
    scm.mechanisms[variable.name] = mechanism;
  }
  validate_scm(scm);
  return scm;
}

/// Classifies the difference between two edge sets as reversals, removals and additions.
std::size_t changed_edges(const std::vector<Edge>& before, const std::vector<Edge>& after) {
  const std::set<Edge> a(before.begin(), before.end()), b(after.begin(), after.end());
  std::size_t changes = 0;
  for (const Edge& edge : a)
    if (b.count(edge) == 0) ++changes;  // reversed or removed
  for (const Edge& edge : b)
    if (a.count(edge) == 0 && a.count({edge.second, edge.first}) == 0) ++changes;  // added
  return changes;
}

TEST(PerturbEdges, ChangesExactlyTheRequestedFractionAndStaysAcyclic) {
  const Scm scm = dense_linear();
  const std::size_t edges = scm.edges.size();
  for (const double magnitude : {0.0, 0.1, 0.3, 0.5, 1.0})
    for (std::uint64_t seed = 0; seed < 5; ++seed) {
      SCOPED_TRACE("magnitude " + std::to_string(magnitude) + " seed " + std::to_string(seed));
      const PerturbResult result = perturb(scm, PerturbKind::edges, magnitude, seed);
      const auto expected = static_cast<std::size_t>(std::lround(magnitude * static_cast<double>(edges)));
      EXPECT_EQ(result.reversed.size() + result.removed.size() + result.added.size(), expected);
      EXPECT_EQ(changed_edges(scm.edges, result.scm.edges), expected);
      EXPECT_EQ(structural_hamming_distance(scm.edges, result.scm.edges), static_cast<int>(expected));
      EXPECT_NO_THROW(validate_scm(result.scm));  // acyclic, mechanisms match the new parents
      Rng rng(seed);
      EXPECT_NO_THROW(sample(result.scm, 10, rng));
    }
}

TEST(PerturbEdges, SeedMakesItReproducible) {
  const Scm scm = dense_linear();
  EXPECT_EQ(scm_to_json(perturb(scm, PerturbKind::edges, 0.4, 9).scm), scm_to_json(perturb(scm, PerturbKind::edges, 0.4, 9).scm));
  EXPECT_NE(scm_to_json(perturb(scm, PerturbKind::edges, 0.4, 9).scm), scm_to_json(perturb(scm, PerturbKind::edges, 0.4, 10).scm));
}

TEST(PerturbEdges, ReversedEdgesKeepTheirCoefficient) {
  const Scm scm = dense_linear();
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    const PerturbResult result = perturb(scm, PerturbKind::edges, 0.5, seed);
    for (const auto& [from, to] : result.reversed) {
      const Mechanism& now = result.scm.mechanisms.at(from);  // to -> from now
      const auto at = std::find(now.parents.begin(), now.parents.end(), to) - now.parents.begin();
      EXPECT_DOUBLE_EQ(now.coef(at), 0.5);
    }
  }
}

Scm confounded() {
  return load_scm(nlohmann::json::parse(R"({"name": "c",
    "variables": [{"name": "U", "role": "latent"}, {"name": "X"}, {"name": "Y"}],
    "edges": [["U", "X"], ["U", "Y"], ["X", "Y"]],
    "mechanisms": {
      "U": {"type": "linear", "intercept": 1.0, "noise": {"type": "gaussian", "sd": 1.0}},
      "X": {"type": "linear", "coef": {"U": 0.5}, "noise": {"type": "gaussian", "sd": 1.0}},
      "Y": {"type": "linear", "coef": {"U": 2.0, "X": 1.0}, "noise": {"type": "gaussian", "sd": 0.5}}}})"));
}

TEST(OmitConfounder, MarginalizesTheLatentCause) {
  const PerturbResult result = perturb(confounded(), PerturbKind::omit_confounder, 1.0, 3);
  EXPECT_EQ(result.omitted, std::vector<std::string>{"U"});
  EXPECT_EQ(variable_index(result.scm, "U"), -1);
  EXPECT_EQ(result.scm.edges, (std::vector<Edge>{{"X", "Y"}}));
  const Mechanism& x = result.scm.mechanisms.at("X");
  EXPECT_NEAR(x.intercept, 0.5, 0.05);                 // β·E[U]
  EXPECT_NEAR(x.noise.sd, std::sqrt(1.25), 0.03);      // √(1 + β²·Var U)
  const Mechanism& y = result.scm.mechanisms.at("Y");
  EXPECT_NEAR(y.intercept, 2.0, 0.1);
  EXPECT_NEAR(y.noise.sd, std::sqrt(4.25), 0.06);
  EXPECT_DOUBLE_EQ(y.coef(0), 1.0);
  EXPECT_NO_THROW(validate_scm(result.scm));
}

TEST(OmitConfounder, DropsLatentCommonCausesOnly) {
  EXPECT_EQ(latent_common_causes(confounded()), std::vector<std::string>{"U"});
  EXPECT_TRUE(latent_common_causes(dense_linear()).empty());  // observed causes are not omitted
}

TEST(OmitConfounder, NeedsALatentCommonCause) {
  try {
    perturb(dense_linear(), PerturbKind::omit_confounder, 1.0, 0, "dense.json");
    FAIL() << "no confounder";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), "dense.json");
    EXPECT_EQ(error.location(), "/variables");
  }
}

TEST(FunctionalForm, LinearBecomesThreshold) {
  const PerturbResult result = perturb(confounded(), PerturbKind::functional_form, 1.0, 4);
  EXPECT_EQ(result.thresholded.size(), 2u);  // X and Y (U has no parents)
  const Mechanism& x = result.scm.mechanisms.at("X");
  EXPECT_EQ(x.type, MechanismType::threshold);
  EXPECT_NEAR(x.threshold, 0.5, 0.03);  // E[0.5 U]
  EXPECT_EQ(result.scm.variables[1].kind, VariableKind::binary);
  Rng rng(1);
  const Table data = sample(result.scm, 20000, rng);
  EXPECT_TRUE(((data.values.col(1).array() == 0.0) || (data.values.col(1).array() == 1.0)).all());
  EXPECT_NEAR(data.values.col(1).mean(), 0.5, 0.02);  // a symmetric score split at its mean
  const PerturbResult half = perturb(confounded(), PerturbKind::functional_form, 0.5, 4);
  EXPECT_EQ(half.thresholded.size(), 1u);
}

TEST(Perturb, MagnitudeOutOfRangeIsAnInputError) {
  EXPECT_THROW(perturb(dense_linear(), PerturbKind::edges, 1.5, 0), InputError);
  EXPECT_THROW(parse_perturb_kind("rewire", "<command line>", "--kind"), InputError);
}

}  // namespace
}  // namespace cpo::scm
