/// NOTEARS-MLP (Zheng, Dan, Aragam, Ravikumar & Xing 2020, "Learning sparse nonparametric DAGs")
/// on the nn engine's tape, solved by the augmented-Lagrangian driver NOTEARS-linear uses.
#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/rng.hpp"
#include "nn/tape.hpp"
#include "scm/learn.hpp"
#include "scm/learn_detail.hpp"

namespace cpo::scm {

namespace {

/// The networks of all d variables side by side. Hidden unit k of variable j is row j·m + k of
/// the first layer W1 (d·m x d, input i in column i); layer l > 0 is locally connected: a
/// (d·m_l) x m_{l+1} weight applied per variable (nn::block_matmul) and a 1 x (d·m_{l+1}) bias.
/// The flat vector the solver sees is [W1⁺, W1⁻, b1, weight_1, bias_1, ...], column-major.
class MlpModel {
 public:
  MlpModel(Eigen::Index d, const std::vector<int>& hidden) : d_(d) {
    widths_.assign(hidden.begin(), hidden.end());
    widths_.push_back(1);
    const Eigen::Index m = widths_.front();
    w1_ = {"w1", Eigen::MatrixXd::Zero(d * m, d), {}};
    b1_ = {"b1", Eigen::MatrixXd::Zero(1, d * m), {}};
    for (std::size_t l = 0; l + 1 < widths_.size(); ++l) {
      std::string weight = "w", bias = "b";  // built in place: "w" + to_string trips GCC 12's -Wrestrict
      weight += std::to_string(l + 2);
      bias += std::to_string(l + 2);
      layers_.push_back({weight, Eigen::MatrixXd::Zero(d * widths_[l], widths_[l + 1]), {}});
      biases_.push_back({bias, Eigen::MatrixXd::Zero(1, d * widths_[l + 1]), {}});
    }
    size_ = 2 * w1_.value.size() + b1_.value.size();
    for (std::size_t l = 0; l < layers_.size(); ++l) size_ += layers_[l].value.size() + biases_[l].value.size();
  }

  Eigen::Index size() const { return size_; }
  Eigen::Index first_layer_size() const { return w1_.value.size(); }
  Eigen::Index hidden_units() const { return widths_.front(); }

  /// The reference's (PyTorch's) initialization: uniform on ±1/√fan_in; W1⁺ and W1⁻ are drawn
  /// so and then projected on their bounds (≥ 0) by the solver.
  Eigen::VectorXd initial(Rng& rng) const {
    Eigen::VectorXd x(size_);
    Eigen::Index at = 0;
    const auto fill = [&](Eigen::Index count, double fan_in) {
      const double bound = 1.0 / std::sqrt(fan_in);
      for (Eigen::Index k = 0; k < count; ++k) x(at++) = rng.uniform(-bound, bound);
    };
    const auto d = static_cast<double>(d_);
    fill(2 * w1_.value.size() + b1_.value.size(), d);
    for (std::size_t l = 0; l < layers_.size(); ++l)
      fill(layers_[l].value.size() + biases_[l].value.size(), static_cast<double>(widths_[l]));
    return x;
  }

  /// Copies x into the parameters (W1 = W1⁺ − W1⁻).
  void load(const Eigen::VectorXd& x) {
    const Eigen::Index p = w1_.value.size();
    w1_.value = Eigen::Map<const Eigen::MatrixXd>(x.data(), w1_.value.rows(), w1_.value.cols()) -
                Eigen::Map<const Eigen::MatrixXd>(x.data() + p, w1_.value.rows(), w1_.value.cols());
    Eigen::Index at = 2 * p;
    const auto take = [&](nn::Parameter& param) {
      param.value = Eigen::Map<const Eigen::MatrixXd>(x.data() + at, param.value.rows(), param.value.cols());
      at += param.value.size();
    };
    take(b1_);
    for (std::size_t l = 0; l < layers_.size(); ++l) {
      take(layers_[l]);
      take(biases_[l]);
    }
  }

  /// ½/n ‖X − f(X)‖² + ½λ2 Σ‖weights‖² + λ1 Σ penalty∘(W1⁺ + W1⁻) at x, its gradient in x.
  double score(const Eigen::VectorXd& x, const Eigen::MatrixXd& data, const Eigen::MatrixXd& l1, double lambda2,
               Eigen::VectorXd& gradient) {
    load(x);
    for (nn::Parameter* param : parameters()) param->grad.setZero(param->value.rows(), param->value.cols());
    tape_.clear();
    const nn::Var input = tape_.constant(data);
    nn::Var z = nn::linear(input, tape_.parameter(w1_), tape_.parameter(b1_));
    for (std::size_t l = 0; l < layers_.size(); ++l)
      z = nn::add_bias(nn::block_matmul(nn::sigmoid(z), tape_.parameter(layers_[l]), d_), tape_.parameter(biases_[l]));
    const double n = static_cast<double>(data.rows());
    const nn::Var loss = nn::sum(nn::square(z - input)) * (0.5 / n);
    tape_.backward(loss);
    double value = loss.item();
    const Eigen::Index p = w1_.value.size();
    const Eigen::Map<const Eigen::VectorXd> w1_flat(w1_.value.data(), p);
    const Eigen::Map<const Eigen::VectorXd> l1_flat(l1.data(), p);
    value += 0.5 * lambda2 * w1_.value.squaredNorm() + l1_flat.dot(x.head(p) + x.segment(p, p));
    const Eigen::VectorXd smooth = Eigen::Map<const Eigen::VectorXd>(w1_.grad.data(), p) + lambda2 * w1_flat;
    gradient.resize(size_);
    gradient.head(p) = smooth + l1_flat;
    gradient.segment(p, p) = -smooth + l1_flat;
    Eigen::Index at = 2 * p;
    const auto put = [&](const nn::Parameter& param, bool weight) {
      Eigen::Map<Eigen::VectorXd> out(gradient.data() + at, param.value.size());
      out = Eigen::Map<const Eigen::VectorXd>(param.grad.data(), param.grad.size());
      if (weight) {
        out += lambda2 * Eigen::Map<const Eigen::VectorXd>(param.value.data(), param.value.size());
        value += 0.5 * lambda2 * param.value.squaredNorm();
      }
      at += param.value.size();
    };
    put(b1_, false);
    for (std::size_t l = 0; l < layers_.size(); ++l) {
      put(layers_[l], true);
      put(biases_[l], false);
    }
    return value;
  }

  /// A(i, j) = Σ_k W1(j·m + k, i)²: the squared L2 norm of input i's weights in variable j's
  /// first layer, at x.
  Eigen::MatrixXd squared_norms(const Eigen::VectorXd& x) {
    load_first_layer(x);
    const Eigen::Index m = hidden_units();
    Eigen::MatrixXd a(d_, d_);
    for (Eigen::Index j = 0; j < d_; ++j) a.col(j) = w1_.value.middleRows(j * m, m).colwise().squaredNorm().transpose();
    return a;
  }

  /// h(A) at x and (when non-null) its gradient in x (nonzero only on W1±).
  double acyclicity(const Eigen::VectorXd& x, const Eigen::MatrixXd& required, Eigen::VectorXd* gradient) {
    const Eigen::MatrixXd a = squared_norms(x);
    if (gradient == nullptr) return trace_exp_acyclicity(a, nullptr, required);
    Eigen::MatrixXd g_a;
    const double h = trace_exp_acyclicity(a, &g_a, required);
    const Eigen::Index m = hidden_units(), p = w1_.value.size();
    Eigen::MatrixXd g_w1(w1_.value.rows(), w1_.value.cols());
    for (Eigen::Index j = 0; j < d_; ++j)
      g_w1.middleRows(j * m, m) = 2.0 * (w1_.value.middleRows(j * m, m).array().rowwise() * g_a.col(j).transpose().array()).matrix();
    gradient->setZero(size_);
    gradient->head(p) = Eigen::Map<const Eigen::VectorXd>(g_w1.data(), p);
    gradient->segment(p, p) = -gradient->head(p);
    return h;
  }

 private:
  void load_first_layer(const Eigen::VectorXd& x) {
    const Eigen::Index p = w1_.value.size();
    w1_.value = Eigen::Map<const Eigen::MatrixXd>(x.data(), w1_.value.rows(), w1_.value.cols()) -
                Eigen::Map<const Eigen::MatrixXd>(x.data() + p, w1_.value.rows(), w1_.value.cols());
  }
  std::vector<nn::Parameter*> parameters() {
    std::vector<nn::Parameter*> out{&w1_, &b1_};
    for (std::size_t l = 0; l < layers_.size(); ++l) {
      out.push_back(&layers_[l]);
      out.push_back(&biases_[l]);
    }
    return out;
  }

  Eigen::Index d_;
  std::vector<Eigen::Index> widths_;  // m_1, ..., 1
  nn::Parameter w1_, b1_;
  std::vector<nn::Parameter> layers_, biases_;
  Eigen::Index size_ = 0;
  nn::Tape tape_;
};

}  // namespace

NotearsResult notears_mlp(const Eigen::MatrixXd& data, const NotearsMlpOptions& options,
                          const EdgeConstraints& constraints) {
  if (options.hidden.empty())
    throw std::invalid_argument("notears_mlp: at least one hidden layer");
  for (const int width : options.hidden)
    if (width < 1) throw std::invalid_argument("notears_mlp: hidden widths must be >= 1");
  const Eigen::MatrixXd x = detail::preprocess(data, options.notears, "notears_mlp");
  const Eigen::Index d = x.cols();
  const detail::ConstraintMasks masks = detail::constraint_masks(d, constraints, "notears_mlp");
  MlpModel model(d, options.hidden);
  const Eigen::Index m = model.hidden_units(), p = model.first_layer_size();
  // W1±(j·m + k, i) ∈ [0, ∞); fixed at 0 for i == j (a variable does not predict itself) and for
  // forbidden i -> j. The L1 weight is λ1 except on required edges (unpenalized, as linear).
  Eigen::VectorXd lower = Eigen::VectorXd::Constant(model.size(), -std::numeric_limits<double>::infinity());
  Eigen::VectorXd upper = Eigen::VectorXd::Constant(model.size(), std::numeric_limits<double>::infinity());
  lower.head(2 * p).setZero();
  Eigen::MatrixXd l1 = Eigen::MatrixXd::Constant(d * m, d, options.notears.lambda1);
  for (Eigen::Index i = 0; i < d; ++i)
    for (Eigen::Index j = 0; j < d; ++j)
      for (Eigen::Index k = 0; k < m; ++k) {
        const Eigen::Index flat = (j * m + k) + i * (d * m);  // column-major W1(j·m + k, i)
        if (i == j || masks.forbidden(i, j) != 0.0) upper(flat) = upper(p + flat) = 0.0;
        if (masks.required(i, j) != 0.0) l1(j * m + k, i) = 0.0;
      }
  Rng rng(options.seed);
  const Eigen::VectorXd x0 = model.initial(rng);
  const auto score = [&](const Eigen::VectorXd& w, Eigen::VectorXd& gradient) {
    return model.score(w, x, l1, options.lambda2, gradient);
  };
  const auto acyclicity = [&](const Eigen::VectorXd& w, Eigen::VectorXd* gradient) {
    return model.acyclicity(w, masks.required, gradient);
  };
  const AugmentedLagrangianResult solved = augmented_lagrangian(score, acyclicity, x0, lower, upper, options.notears);
  NotearsResult result;
  result.raw = model.squared_norms(solved.x).cwiseSqrt();
  result.h = solved.h;
  result.rho = solved.rho;
  result.outer_iterations = solved.outer_iterations;
  result.inner_iterations = solved.inner_iterations;
  detail::finish_graph(result, masks.required, options.notears.threshold);
  return result;
}

}  // namespace cpo::scm
