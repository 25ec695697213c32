// Structure learning (lib/scm/learn): the bounded quasi-Newton solver, NOTEARS's smooth terms
// (gradient checks), recovery of random linear-Gaussian DAGs, determinism, background knowledge
// and the bad input learn_scm refuses.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <numeric>

#include "../core/input_error.hpp"
#include "core/error.hpp"
#include "core/rng.hpp"
#include "scm/graph.hpp"
#include "scm/learn.hpp"
#include "scm/simulate.hpp"
#include "learn_data.hpp"

namespace cpo::scm {
namespace {

using test::input_error_of;
using namespace test_data;

Eigen::MatrixXd random_matrix(Rng& rng, Eigen::Index rows, Eigen::Index cols, double scale) {
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index j = 0; j < cols; ++j)
    for (Eigen::Index i = 0; i < rows; ++i) m(i, j) = scale * rng.normal();
  return m;
}

/// Central differences of f at w, entry by entry.
Eigen::MatrixXd numeric_gradient(const std::function<double(const Eigen::MatrixXd&)>& f, const Eigen::MatrixXd& w) {
  Eigen::MatrixXd gradient(w.rows(), w.cols());
  const double step = 1e-6;
  for (Eigen::Index j = 0; j < w.cols(); ++j)
    for (Eigen::Index i = 0; i < w.rows(); ++i) {
      Eigen::MatrixXd up = w, down = w;
      up(i, j) += step;
      down(i, j) -= step;
      gradient(i, j) = (f(up) - f(down)) / (2.0 * step);
    }
  return gradient;
}

TEST(Notears, AcyclicityGradientMatchesFiniteDifferences) {
  Rng rng(1);
  const Eigen::MatrixXd w = random_matrix(rng, 6, 6, 0.4);
  Eigen::MatrixXd required = Eigen::MatrixXd::Zero(6, 6);
  required(0, 3) = required(3, 5) = 1.0;
  for (const Eigen::MatrixXd& r : {Eigen::MatrixXd(), required}) {
    Eigen::MatrixXd analytic;
    notears_acyclicity(w, &analytic, r);
    const Eigen::MatrixXd numeric = numeric_gradient([&](const Eigen::MatrixXd& m) { return notears_acyclicity(m, nullptr, r); }, w);
    EXPECT_LT((analytic - numeric).cwiseAbs().maxCoeff(), 1e-6 * (1.0 + analytic.cwiseAbs().maxCoeff()));
  }
  // h is 0 exactly on DAGs (a strictly upper-triangular W) and positive with a cycle.
  Eigen::MatrixXd dag = Eigen::MatrixXd::Zero(4, 4);
  dag(0, 1) = 1.5;
  dag(1, 3) = -0.7;
  dag(0, 2) = 2.0;
  EXPECT_NEAR(notears_acyclicity(dag, nullptr), 0.0, 1e-12);
  Eigen::MatrixXd cyclic = dag;
  cyclic(3, 0) = 0.5;
  EXPECT_GT(notears_acyclicity(cyclic, nullptr), 0.1);
  // A required edge closes the cycle at full strength even when W's own edge is weak.
  Eigen::MatrixXd back = Eigen::MatrixXd::Zero(4, 4);
  back(3, 0) = 1.0;
  EXPECT_GT(notears_acyclicity(dag, nullptr, back), 0.1);
}

TEST(Notears, LossAndGradientMatchTheDirectFormula) {
  Rng rng(2);
  const Eigen::MatrixXd x = random_matrix(rng, 50, 5, 1.0);
  const Eigen::MatrixXd covariance = x.transpose() * x / 50.0;
  const Eigen::MatrixXd w = random_matrix(rng, 5, 5, 0.3);
  Eigen::MatrixXd analytic;
  const double loss = notears_loss(covariance, w, &analytic);
  EXPECT_NEAR(loss, 0.5 / 50.0 * (x - x * w).squaredNorm(), 1e-10);
  const Eigen::MatrixXd numeric = numeric_gradient([&](const Eigen::MatrixXd& m) { return notears_loss(covariance, m, nullptr); }, w);
  EXPECT_LT((analytic - numeric).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((analytic - (-1.0 / 50.0) * x.transpose() * (x - x * w)).cwiseAbs().maxCoeff(), 1e-10);
}

TEST(BoundedLbfgs, SolvesABoxConstrainedQuadraticAndRosenbrock) {
  // min ½ (x − c)ᵀ A (x − c) over x >= 0 with a diagonal A: x* = max(c, 0).
  const Eigen::VectorXd c = (Eigen::VectorXd(5) << 1.0, -2.0, 0.5, -0.1, 3.0).finished();
  const Eigen::VectorXd a = (Eigen::VectorXd(5) << 1.0, 10.0, 100.0, 2.0, 0.5).finished();
  const auto quadratic = [&](const Eigen::VectorXd& x, Eigen::VectorXd& g) {
    g = a.cwiseProduct(x - c);
    return 0.5 * (x - c).cwiseProduct(a).dot(x - c);
  };
  const Eigen::VectorXd inf = Eigen::VectorXd::Constant(5, std::numeric_limits<double>::infinity());
  const BoundedLbfgsResult boxed = minimize_bounded(quadratic, Eigen::VectorXd::Ones(5), Eigen::VectorXd::Zero(5), inf);
  EXPECT_TRUE(boxed.converged);
  EXPECT_LT((boxed.x - c.cwiseMax(0.0)).cwiseAbs().maxCoeff(), 1e-5);
  EXPECT_TRUE((boxed.x.array() >= 0.0).all());
  // A fixed variable (lower == upper) stays put.
  Eigen::VectorXd upper = inf;
  upper(0) = 0.25;
  Eigen::VectorXd lower = Eigen::VectorXd::Zero(5);
  lower(0) = 0.25;
  EXPECT_DOUBLE_EQ(minimize_bounded(quadratic, Eigen::VectorXd::Ones(5), lower, upper).x(0), 0.25);
  // Rosenbrock, unconstrained: the curvature memory must do the work.
  const auto rosenbrock = [](const Eigen::VectorXd& x, Eigen::VectorXd& g) {
    g.resize(2);
    g(0) = -400.0 * x(0) * (x(1) - x(0) * x(0)) - 2.0 * (1.0 - x(0));
    g(1) = 200.0 * (x(1) - x(0) * x(0));
    return 100.0 * std::pow(x(1) - x(0) * x(0), 2) + std::pow(1.0 - x(0), 2);
  };
  const Eigen::VectorXd free = Eigen::VectorXd::Constant(2, std::numeric_limits<double>::infinity());
  BoundedLbfgsOptions tight;
  tight.ftol = 1e-15;
  const BoundedLbfgsResult valley =
      minimize_bounded(rosenbrock, (Eigen::VectorXd(2) << -1.2, 1.0).finished(), -free, free, tight);
  EXPECT_LT((valley.x - Eigen::Vector2d(1.0, 1.0)).norm(), 1e-4) << valley.x.transpose();
  EXPECT_LT(valley.iterations, 200);
}

// NOTEARS's headline setting: ER2 (2d edges), d = 20, n = 1,000, Gaussian noise of equal
// variance, λ1 = 0.1, threshold 0.3. Seeds 1-3 measured when this was written: SHD 2, 4, 2 of 40
// true edges, TPR 0.95, 0.90, 0.975, FDR 0.026, 0.027, 0.025 (docs/scm-format.md); every seed is
// held to the goal (SHD <= 10% of the true edges) and seed 1 to its own figures.
TEST(Notears, RecoversRandomLinearGaussianDags) {
  for (const std::uint64_t seed : {1, 2, 3}) {
    Rng rng(seed);
    const Eigen::MatrixXd truth = random_er_dag(rng, 20, 40);
    const Eigen::MatrixXd x = simulate_linear_sem(rng, truth, 1000);
    const NotearsResult learned = notears_linear(x, NotearsOptions{});
    const GraphAccuracy accuracy = graph_accuracy(edges_of(truth), edges_of(learned.weights));
    std::cout << "seed " << seed << ": SHD " << accuracy.shd << " of " << accuracy.true_edges << " edges, TPR "
              << accuracy.tpr << ", FDR " << accuracy.fdr << ", h " << learned.h << ", outer "
              << learned.outer_iterations << ", inner " << learned.inner_iterations << "\n";
    EXPECT_TRUE(acyclic(learned.weights)) << "seed " << seed;
    EXPECT_LE(accuracy.shd, 4) << "seed " << seed << ": goal SHD <= 10% of the 40 true edges";
    if (seed == 1) {
      EXPECT_LE(accuracy.shd, 2);
      EXPECT_GE(accuracy.tpr, 0.95);
      EXPECT_LE(accuracy.fdr, 0.03);
    }
  }
}

TEST(Notears, IsDeterministicAndHonoursForbiddenAndRequiredEdges) {
  Rng rng(7);
  const Eigen::MatrixXd truth = random_er_dag(rng, 8, 12);
  const Eigen::MatrixXd x = simulate_linear_sem(rng, truth, 500);
  const NotearsResult first = notears_linear(x, NotearsOptions{}), second = notears_linear(x, NotearsOptions{});
  EXPECT_EQ(first.raw, second.raw);  // bit for bit
  EXPECT_EQ(first.weights, second.weights);
  // Forbid a true edge, and require an edge the truth does not have (in a direction the
  // truth's order allows, so it need not close a cycle).
  std::pair<int, int> true_edge{-1, -1}, absent{-1, -1};
  for (Eigen::Index j = 0; j < 8; ++j)
    for (Eigen::Index i = 0; i < 8; ++i) {
      if (truth(i, j) != 0.0 && true_edge.first < 0) true_edge = {static_cast<int>(i), static_cast<int>(j)};
      if (i != j && truth(i, j) == 0.0 && truth(j, i) == 0.0 && absent.first < 0) absent = {static_cast<int>(i), static_cast<int>(j)};
    }
  EdgeConstraints constraints;
  constraints.forbidden = {true_edge};
  constraints.required = {absent};
  const NotearsResult constrained = notears_linear(x, NotearsOptions{}, constraints);
  EXPECT_EQ(constrained.raw(true_edge.first, true_edge.second), 0.0);
  EXPECT_EQ(constrained.weights(true_edge.first, true_edge.second), 0.0);
  EXPECT_NE(constrained.weights(absent.first, absent.second), 0.0);
  EXPECT_TRUE(acyclic(constrained.weights));
}

TEST(Notears, TraceExpAcyclicityGradientMatchesFiniteDifferences) {
  Rng rng(5);
  const Eigen::MatrixXd a = random_matrix(rng, 5, 5, 0.5).cwiseAbs();
  Eigen::MatrixXd required = Eigen::MatrixXd::Zero(5, 5);
  required(1, 4) = 1.0;
  for (const Eigen::MatrixXd& r : {Eigen::MatrixXd(), required}) {
    Eigen::MatrixXd analytic;
    trace_exp_acyclicity(a, &analytic, r);
    const Eigen::MatrixXd numeric =
        numeric_gradient([&](const Eigen::MatrixXd& m) { return trace_exp_acyclicity(m, nullptr, r); }, a);
    EXPECT_LT((analytic - numeric).cwiseAbs().maxCoeff(), 1e-6 * (1.0 + analytic.cwiseAbs().maxCoeff()));
  }
  // notears_acyclicity(W) is this h at A = W∘W.
  const Eigen::MatrixXd w = random_matrix(rng, 5, 5, 0.5);
  EXPECT_DOUBLE_EQ(notears_acyclicity(w, nullptr), trace_exp_acyclicity(w.cwiseProduct(w), nullptr));
}

// NOTEARS-MLP on NOTEARS's nonlinear "mlp" SEM (sigmoid networks of 100 hidden units with
// weights ±[0.5, 2] on the parents, N(0, 1) noise): d = 10, an ER graph of 10 edges, n = 1,000,
// hidden [10], λ1 = λ2 = 0.01, threshold 0.3 (the reference's example settings); the setting
// and seed of bench_scm_learn's d:10/k:1/seed:1 row. Measured when this was written: SHD 2 of
// 10 (2 missing), TPR 0.8, FDR 0, 12 outer iterations, ~2 s of CPU; NOTEARS-linear on the same
// data: SHD 6, TPR 0.4. Held to SHD <= 3, TPR >= 0.7, FDR <= 0.15 and to beating the linear SHD.
TEST(NotearsMlp, RecoversANonlinearSemBetterThanTheLinearMethod) {
  Rng rng(1);
  const Eigen::MatrixXd truth = random_er_dag(rng, 10, 10);
  const Eigen::MatrixXd x = simulate_mlp_sem(rng, truth, 1000);
  NotearsMlpOptions options;
  options.seed = 1;
  const NotearsResult learned = notears_mlp(x, options);
  const GraphAccuracy accuracy = graph_accuracy(edges_of(truth), edges_of(learned.weights));
  const GraphAccuracy linear = graph_accuracy(edges_of(truth), edges_of(notears_linear(x, NotearsOptions{}).weights));
  std::cout << "notears-mlp: SHD " << accuracy.shd << " of " << accuracy.true_edges << " edges, TPR " << accuracy.tpr
            << ", FDR " << accuracy.fdr << ", h " << learned.h << ", outer " << learned.outer_iterations << ", inner "
            << learned.inner_iterations << "; notears (linear): SHD " << linear.shd << ", TPR " << linear.tpr
            << ", FDR " << linear.fdr << "\n";
  EXPECT_TRUE(acyclic(learned.weights));
  EXPECT_LE(learned.h, 1e-8);
  EXPECT_LE(accuracy.shd, 3);
  EXPECT_GE(accuracy.tpr, 0.7);
  EXPECT_LE(accuracy.fdr, 0.15);
  EXPECT_LT(accuracy.shd, linear.shd);
  // raw holds the first layer's L2 norms: nonnegative, zero on the diagonal.
  EXPECT_GE(learned.raw.minCoeff(), 0.0);
  EXPECT_EQ(learned.raw.diagonal().cwiseAbs().maxCoeff(), 0.0);
}

TEST(NotearsMlp, IsDeterministicAndHonoursForbiddenAndRequiredEdges) {
  Rng rng(12);
  const Eigen::MatrixXd truth = random_er_dag(rng, 5, 5);
  const Eigen::MatrixXd x = simulate_mlp_sem(rng, truth, 300);
  NotearsMlpOptions options;
  options.notears.max_outer = 6;  // enough to make the point, cheap
  const NotearsResult first = notears_mlp(x, options), second = notears_mlp(x, options);
  EXPECT_EQ(first.raw, second.raw);  // bit for bit
  EXPECT_EQ(first.weights, second.weights);
  NotearsMlpOptions reseeded = options;
  reseeded.seed = 2;
  EXPECT_NE(notears_mlp(x, reseeded).raw, first.raw);  // the seed is the networks' initialization
  std::pair<int, int> true_edge{-1, -1}, absent{-1, -1};
  for (Eigen::Index j = 0; j < 5; ++j)
    for (Eigen::Index i = 0; i < 5; ++i) {
      if (truth(i, j) != 0.0 && true_edge.first < 0) true_edge = {static_cast<int>(i), static_cast<int>(j)};
      if (i != j && truth(i, j) == 0.0 && truth(j, i) == 0.0 && absent.first < 0) absent = {static_cast<int>(i), static_cast<int>(j)};
    }
  ASSERT_GE(true_edge.first, 0);
  ASSERT_GE(absent.first, 0);
  EdgeConstraints constraints;
  constraints.forbidden = {true_edge};
  constraints.required = {absent};
  const NotearsResult constrained = notears_mlp(x, options, constraints);
  EXPECT_EQ(constrained.raw(true_edge.first, true_edge.second), 0.0);  // held at 0 by its bounds
  EXPECT_EQ(constrained.weights(true_edge.first, true_edge.second), 0.0);
  EXPECT_NE(constrained.weights(absent.first, absent.second), 0.0);
  EXPECT_TRUE(acyclic(constrained.weights));
  EXPECT_THROW(notears_mlp(x, options, {{{0, 0}}, {}}), std::invalid_argument);
  NotearsMlpOptions no_hidden = options;
  no_hidden.hidden.clear();
  EXPECT_THROW(notears_mlp(x, no_hidden), std::invalid_argument);
}

Table table_of(const Eigen::MatrixXd& x) {
  Table table;
  for (Eigen::Index j = 0; j < x.cols(); ++j) table.columns.push_back(xname(j));
  table.values = x;
  return table;
}

TEST(LearnScm, WritesAValidSpecWithTheTemplatesRolesAndFittedMechanisms) {
  Rng rng(3);
  const Eigen::MatrixXd truth = random_er_dag(rng, 6, 8);
  const Table data = table_of(simulate_linear_sem(rng, truth, 400));
  Scm roles;
  roles.name = "template";
  roles.variables = {{"x0", VariableKind::continuous, VariableRole::action, std::make_pair(-1.0, 1.0), "1"},
                     {"x5", VariableKind::continuous, VariableRole::reward, {}, ""},
                     {"u", VariableKind::continuous, VariableRole::latent, {}, ""}};
  LearnOptions options;
  options.forbid = {"*->x0", "x5->*"};
  const LearnResult learned = learn_scm(data, roles, options, "data.csv");
  EXPECT_EQ(learned.scm.name, "template (learned)");
  EXPECT_EQ(learned.scm.variables[0].role, VariableRole::action);
  EXPECT_EQ(learned.scm.variables[0].bounds, std::make_pair(-1.0, 1.0));
  EXPECT_EQ(learned.scm.variables[5].role, VariableRole::reward);
  EXPECT_EQ(learned.scm.variables[1].role, VariableRole::observed);
  EXPECT_EQ(learned.not_in_template, (std::vector<std::string>{"x1", "x2", "x3", "x4"}));
  EXPECT_EQ(learned.template_only, std::vector<std::string>{"u"});
  for (const auto& [from, to] : learned.scm.edges) {
    EXPECT_NE(to, "x0");
    EXPECT_NE(from, "x5");
  }
  validate_scm(learned.scm);
  require_mechanisms(learned.scm);  // simulable: every variable got a fitted mechanism
  EXPECT_EQ(learned.fit.size(), 6u);
}

TEST(LearnScm, NotearsMlpWritesASpecWithFittedMlpMechanisms) {
  Rng rng(13);
  const Eigen::MatrixXd truth = random_er_dag(rng, 4, 4);
  const Table data = table_of(simulate_mlp_sem(rng, truth, 300));
  LearnOptions options;
  options.method = LearnMethod::notears_mlp;
  options.mlp.notears.max_outer = 8;
  options.fit.mlp_epochs = 20;
  options.forbid = {"*->x0"};
  const LearnResult learned = learn_scm(data, std::nullopt, options, "data.csv");
  validate_scm(learned.scm);
  require_mechanisms(learned.scm);
  ASSERT_FALSE(learned.scm.edges.empty());
  for (const auto& [from, to] : learned.scm.edges) EXPECT_NE(to, "x0");
  for (const Variable& variable : learned.scm.variables) {
    const Mechanism& mechanism = learned.scm.mechanisms.at(variable.name);
    EXPECT_EQ(mechanism.type, parents_of(learned.scm, variable.name).empty() ? MechanismType::linear : MechanismType::mlp)
        << variable.name;
    if (mechanism.type == MechanismType::mlp) {
      EXPECT_EQ(mechanism.hidden, std::vector<int>{10});
    }
  }
  // Linear mechanisms on the same graph when asked (what /cpo/scm = discovered refits).
  options.mlp_mechanisms = false;
  const LearnResult linear = learn_scm(data, std::nullopt, options, "data.csv");
  EXPECT_EQ(linear.scm.edges, learned.scm.edges);
  for (const auto& [name, mechanism] : linear.scm.mechanisms) EXPECT_EQ(mechanism.type, MechanismType::linear) << name;
  EXPECT_EQ(learn_method_from_name("notears-mlp"), LearnMethod::notears_mlp);
  EXPECT_EQ(learn_method_from_name("notears"), LearnMethod::notears);
  EXPECT_FALSE(learn_method_from_name("pc"));
  EXPECT_EQ(to_string(LearnMethod::notears_mlp), "notears-mlp");
}

TEST(LearnScm, RefusesBadInputNamingTheOptionOrFile) {
  Rng rng(4);
  const Table data = table_of(simulate_linear_sem(rng, random_er_dag(rng, 4, 3), 50));
  const LearnOptions plain;
  LearnOptions cycle = plain;
  cycle.require = {"x0->x1", "x1->x2", "x2->x0"};
  const InputError cyclic = input_error_of([&] { learn_scm(data, std::nullopt, cycle, "d.csv"); });
  EXPECT_EQ(cyclic.location(), "--require");
  EXPECT_NE(cyclic.expected().find("x0 -> x1 -> x2 -> x0"), std::string::npos) << cyclic.expected();
  LearnOptions unknown = plain;
  unknown.forbid = {"x0->speed"};
  const InputError bad_name = input_error_of([&] { learn_scm(data, std::nullopt, unknown, "d.csv"); });
  EXPECT_EQ(bad_name.location(), "--forbid");
  EXPECT_NE(bad_name.expected().find("\"speed\""), std::string::npos) << bad_name.expected();
  LearnOptions malformed = plain;
  malformed.forbid = {"x0-x1"};
  EXPECT_EQ(input_error_of([&] { learn_scm(data, std::nullopt, malformed, "d.csv"); }).location(), "--forbid");
  LearnOptions both = plain;
  both.forbid = {"x0->x1"};
  both.require = {"x0->x1"};
  EXPECT_EQ(input_error_of([&] { learn_scm(data, std::nullopt, both, "d.csv"); }).location(), "--require");

  Table constant = data;
  constant.values.col(2).setConstant(1.5);
  const InputError flat = input_error_of([&] { learn_scm(constant, std::nullopt, plain, "d.csv"); });
  EXPECT_EQ(flat.file(), "d.csv");
  EXPECT_EQ(flat.location(), "column x2");
  LearnOptions lenient = plain;
  lenient.strict = false;  // what /cpo/scm = discovered does: the constant column stays, without edges
  const LearnResult kept = learn_scm(constant, std::nullopt, lenient, "d.csv");
  EXPECT_EQ(kept.constant, std::vector<std::string>{"x2"});
  for (const auto& [from, to] : kept.scm.edges) {
    EXPECT_NE(from, "x2");
    EXPECT_NE(to, "x2");
  }

  Table few = data;
  few.values.conservativeResize(3, Eigen::NoChange);
  const InputError rows = input_error_of([&] { learn_scm(few, std::nullopt, plain, "d.csv"); });
  EXPECT_EQ(rows.file(), "d.csv");
  EXPECT_EQ(rows.location(), "line 2");
}

TEST(GraphAccuracy, CountsLikeNotearsCountAccuracy) {
  const std::vector<Edge> truth = {{"a", "b"}, {"b", "c"}, {"c", "d"}};
  const GraphAccuracy accuracy = graph_accuracy(truth, {{"a", "b"}, {"c", "b"}, {"a", "d"}});
  EXPECT_EQ(accuracy.shd, 3);  // one reversed, one extra, one missing
  EXPECT_EQ(accuracy.reversed, 1);
  EXPECT_EQ(accuracy.extra, 1);
  EXPECT_EQ(accuracy.missing, 1);
  EXPECT_DOUBLE_EQ(accuracy.tpr, 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(accuracy.fdr, 2.0 / 3.0);
}

}  // namespace
}  // namespace cpo::scm
