#include <gtest/gtest.h>

#include "scm/graph.hpp"

namespace cpo::scm {
namespace {

/// A graph-only SCM; names listed in `latent` get role latent.
Scm graph(const std::vector<std::string>& names, const std::vector<Edge>& edges,
          const std::set<std::string>& latent = {}) {
  Scm scm;
  for (const std::string& name : names)
    scm.variables.push_back({name, VariableKind::continuous, latent.count(name) ? VariableRole::latent : VariableRole::observed, {}, ""});
  scm.edges = edges;
  validate_scm(scm);
  return scm;
}

TEST(DSeparation, Chain) {
  const Scm scm = graph({"A", "B", "C"}, {{"A", "B"}, {"B", "C"}});
  EXPECT_FALSE(d_separated(scm, {"A"}, {"C"}, {}));
  EXPECT_TRUE(d_separated(scm, {"A"}, {"C"}, {"B"}));
}

TEST(DSeparation, Fork) {
  const Scm scm = graph({"A", "B", "C"}, {{"B", "A"}, {"B", "C"}});
  EXPECT_FALSE(d_separated(scm, {"A"}, {"C"}, {}));
  EXPECT_TRUE(d_separated(scm, {"A"}, {"C"}, {"B"}));
}

TEST(DSeparation, ColliderAndItsDescendant) {
  const Scm scm = graph({"A", "B", "C", "D"}, {{"A", "B"}, {"C", "B"}, {"B", "D"}});
  EXPECT_TRUE(d_separated(scm, {"A"}, {"C"}, {}));
  EXPECT_FALSE(d_separated(scm, {"A"}, {"C"}, {"B"}));
  EXPECT_FALSE(d_separated(scm, {"A"}, {"C"}, {"D"}));
  EXPECT_FALSE(d_separated(scm, {"D"}, {"C"}, {}));  // C -> B -> D is a chain
}

TEST(DSeparation, MBias) {
  const Scm scm = graph({"U1", "U2", "T", "M", "Y"}, {{"U1", "T"}, {"U1", "M"}, {"U2", "M"}, {"U2", "Y"}});
  EXPECT_TRUE(d_separated(scm, {"T"}, {"Y"}, {}));
  EXPECT_FALSE(d_separated(scm, {"T"}, {"Y"}, {"M"}));
  EXPECT_TRUE(d_separated(scm, {"T"}, {"Y"}, {"M", "U1"}));
  EXPECT_TRUE(d_separated(scm, {"U1"}, {"U2"}, {}));
}

TEST(Adjustment, SingleConfounder) {
  const Scm scm = graph({"Z", "T", "Y"}, {{"Z", "T"}, {"Z", "Y"}, {"T", "Y"}});
  EXPECT_EQ(adjustment_set(scm, "T", "Y"), (std::vector<std::string>{"Z"}));
  EXPECT_FALSE(is_backdoor_set(scm, "T", "Y", {}));
}

TEST(Adjustment, MBiasNeedsNoAdjustmentAndMIsWrong) {
  const Scm scm = graph({"U1", "U2", "T", "M", "Y"},
                        {{"U1", "T"}, {"U1", "M"}, {"U2", "M"}, {"U2", "Y"}, {"T", "Y"}}, {"U1", "U2"});
  EXPECT_EQ(adjustment_set(scm, "T", "Y"), std::vector<std::string>{});
  EXPECT_FALSE(is_backdoor_set(scm, "T", "Y", {"M"}));
}

TEST(Adjustment, PearlsFigureGivesAMinimalSet) {
  // Pearl (2009) Fig. 3.4: Z1 -> Z3 <- Z2, Z1 -> X, Z3 -> X, Z3 -> Y, Z2 -> Y, X -> W -> Y.
  const Scm scm = graph({"Z1", "Z2", "Z3", "X", "W", "Y"},
                        {{"Z1", "Z3"}, {"Z2", "Z3"}, {"Z1", "X"}, {"Z3", "X"}, {"Z3", "Y"}, {"Z2", "Y"},
                         {"X", "W"}, {"W", "Y"}});
  EXPECT_EQ(adjustment_set(scm, "X", "Y"), (std::vector<std::string>{"Z2", "Z3"}));
  EXPECT_TRUE(is_backdoor_set(scm, "X", "Y", {"Z1", "Z3"}));
  EXPECT_TRUE(is_backdoor_set(scm, "X", "Y", {"Z1", "Z2", "Z3"}));
  EXPECT_FALSE(is_backdoor_set(scm, "X", "Y", {"Z3"}));
  EXPECT_FALSE(is_backdoor_set(scm, "X", "Y", {"Z1", "Z3", "W"}));  // W descends from X
}

TEST(Adjustment, LatentConfounderIsNotIdentifiable) {
  const Scm scm = graph({"U", "T", "M", "Y"}, {{"U", "T"}, {"U", "Y"}, {"T", "M"}, {"M", "Y"}}, {"U"});
  EXPECT_EQ(adjustment_set(scm, "T", "Y"), std::nullopt);
}

TEST(Adjustment, ButterflyHasNoValidBackdoorSet) {
  // M confounds T and Y but is also a collider between latent U1 and U2: adjusting for M opens
  // T <- U1 -> M <- U2 -> Y, not adjusting leaves T <- M -> Y open.
  const Scm scm = graph({"U1", "U2", "M", "T", "Y"},
                        {{"U1", "M"}, {"U2", "M"}, {"U1", "T"}, {"U2", "Y"}, {"M", "T"}, {"M", "Y"}, {"T", "Y"}},
                        {"U1", "U2"});
  EXPECT_EQ(adjustment_set(scm, "T", "Y"), std::nullopt);
  EXPECT_FALSE(is_backdoor_set(scm, "T", "Y", {"M"}));
  EXPECT_FALSE(is_backdoor_set(scm, "T", "Y", {}));
  EXPECT_TRUE(is_backdoor_set(scm, "T", "Y", {"M", "U1"}));  // would work if U1 were measured
}

TEST(Graph, CycleIsNamed) {
  EXPECT_EQ(find_cycle({"A", "B", "C"}, {{"A", "B"}, {"B", "C"}, {"C", "B"}}),
            (std::vector<std::string>{"B", "C", "B"}));
  EXPECT_TRUE(find_cycle({"A", "B"}, {{"A", "B"}}).empty());
}

TEST(Graph, StructuralHammingDistanceCountsAdditionsRemovalsAndReversalsOnce) {
  const std::vector<Edge> truth = {{"A", "B"}, {"B", "C"}, {"A", "C"}, {"C", "D"}};
  EXPECT_EQ(structural_hamming_distance(truth, truth), 0);
  EXPECT_EQ(structural_hamming_distance(truth, {{"B", "A"}, {"B", "C"}, {"A", "C"}, {"C", "D"}}), 1);  // reversed
  EXPECT_EQ(structural_hamming_distance(truth, {{"A", "B"}, {"B", "C"}, {"C", "D"}}), 1);              // removed
  EXPECT_EQ(structural_hamming_distance(truth, {{"A", "B"}, {"B", "C"}, {"A", "C"}, {"C", "D"}, {"B", "D"}}),
            1);                                                                                        // added
  // One of each, in either direction; a variable dropped from one graph takes its edges along.
  const std::vector<Edge> wrong = {{"B", "A"}, {"A", "C"}, {"C", "D"}, {"A", "D"}};
  EXPECT_EQ(structural_hamming_distance(truth, wrong), 3);
  EXPECT_EQ(structural_hamming_distance(wrong, truth), 3);
  EXPECT_EQ(structural_hamming_distance(truth, {{"A", "B"}}), 3);
  EXPECT_EQ(structural_hamming_distance({}, {}), 0);
}

}  // namespace
}  // namespace cpo::scm
