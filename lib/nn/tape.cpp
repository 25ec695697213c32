#include "nn/tape.hpp"

#include "nn/vector_tanh.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace cpo::nn {

namespace {
std::string shape(const Matrix& m) { return std::to_string(m.rows()) + "x" + std::to_string(m.cols()); }

// Shape errors are programming errors of the caller, not user input.
void require(bool ok, const char* op, const std::string& what) {
  if (!ok) throw std::invalid_argument(std::string("cpo::nn::") + op + ": " + what);
}
void require_same_shape(const Matrix& a, const Matrix& b, const char* op) {
  require(a.rows() == b.rows() && a.cols() == b.cols(), op,
          "operands must have the same shape, got " + shape(a) + " and " + shape(b));
}
}  // namespace

const Matrix& Var::value() const {
  const auto& n = tape->node(index);
  return n.param ? n.param->value : n.value;
}

double Var::item() const {
  const Matrix& v = value();
  require(v.size() == 1, "Var::item", "the value must be 1x1, got " + shape(v));
  return v(0, 0);
}

Tape::Node& Tape::push(Op op, bool requires_grad) {
  if (size_ == nodes_.size()) nodes_.emplace_back();
  Node& n = nodes_[size_++];
  n.op = op;
  n.param = nullptr;
  n.a = n.b = n.c = -1;
  n.requires_grad = requires_grad;
  n.grad_ready = false;
  return n;
}

void Tape::clear() { size_ = 0; }

Var Tape::constant(const Eigen::Ref<const Matrix>& value) {
  Node& n = push(Op::constant, false);
  n.value = value;
  return {this, static_cast<std::int32_t>(size_ - 1)};
}

Var Tape::parameter(Parameter& p) {
  Node& n = push(Op::parameter, true);
  n.param = &p;
  if (p.grad.rows() != p.value.rows() || p.grad.cols() != p.value.cols())
    p.grad.setZero(p.value.rows(), p.value.cols());
  return {this, static_cast<std::int32_t>(size_ - 1)};
}

/// Recording and back-propagation of every Op; a friend of Tape.
struct TapeOps {
  using Node = Tape::Node;

  static Tape& tape_of(Var a, Var b) {
    require(a.tape != nullptr && a.tape == b.tape, "op", "operands must be recorded on the same tape");
    return *a.tape;
  }

  /// Appends a node for `op` with parents a (and b); the caller fills in its value.
  static Node& record(Tape& tape, Op op, Var a, Var b = {}) {
    const bool requires_grad = tape.node(a.index).requires_grad || (b.tape && tape.node(b.index).requires_grad);
    Node& n = tape.push(op, requires_grad);
    n.a = a.index;
    n.b = b.tape ? b.index : -1;
    return n;
  }
  /// Makes `extra` the third parent of `n` (ops with three inputs).
  static void add_parent(Tape& tape, Node& n, Var extra) {
    n.c = extra.index;
    n.requires_grad = n.requires_grad || tape.node(extra.index).requires_grad;
  }
  static Var last(Tape& tape) { return {&tape, static_cast<std::int32_t>(tape.size_ - 1)}; }

  static const Matrix& value(const Tape& tape, std::int32_t index) {
    const Node& n = tape.node(index);
    return n.param ? n.param->value : n.value;
  }

  /// Adds `expr` into the gradient of node `index`. The first contribution in a backward pass
  /// is assigned rather than added, so gradients need no zero fill.
  template <class Expr>
  static void accumulate(Tape& tape, std::int32_t index, const Expr& expr) {
    Node& p = tape.node(index);
    if (!p.requires_grad) return;
    if (p.param) {
      p.param->grad.noalias() += expr;
    } else if (p.grad_ready) {
      p.grad.noalias() += expr;
    } else {
      p.grad.noalias() = expr;
      p.grad_ready = true;
    }
  }

  /// The gradient of node `index` as a full matrix (zeroed on first use), for ops that add
  /// into part of it; nullptr when no gradient is needed.
  static Matrix* dense_grad(Tape& tape, std::int32_t index) {
    Node& p = tape.node(index);
    if (!p.requires_grad) return nullptr;
    if (p.param) return &p.param->grad;
    if (!p.grad_ready) {
      p.grad.setZero(p.value.rows(), p.value.cols());
      p.grad_ready = true;
    }
    return &p.grad;
  }

  static void backward_node(Tape& tape, Node& n) {
    const Matrix& g = n.grad;
    const Matrix& y = n.value;
    const auto ga = g.array();
    switch (n.op) {
      case Op::constant:
      case Op::parameter:
        return;
      case Op::matmul: {
        const Matrix& a = value(tape, n.a);
        const Matrix& b = value(tape, n.b);
        accumulate(tape, n.a, g * b.transpose());
        accumulate(tape, n.b, a.transpose() * g);
        return;
      }
      case Op::transpose:
        accumulate(tape, n.a, g.transpose());
        return;
      case Op::linear: {
        const Matrix& x = value(tape, n.a);
        const Matrix& w = value(tape, n.b);
        accumulate(tape, n.a, g * w);
        accumulate(tape, n.b, g.transpose() * x);
        accumulate(tape, n.c, g.colwise().sum());
        return;
      }
      case Op::add_bias:
        accumulate(tape, n.a, g);
        accumulate(tape, n.b, g.colwise().sum());
        return;
      case Op::add:
        accumulate(tape, n.a, g);
        accumulate(tape, n.b, g);
        return;
      case Op::sub:
        accumulate(tape, n.a, g);
        accumulate(tape, n.b, -g);
        return;
      case Op::mul:
        accumulate(tape, n.a, (ga * value(tape, n.b).array()).matrix());
        accumulate(tape, n.b, (ga * value(tape, n.a).array()).matrix());
        return;
      case Op::div: {
        const auto b = value(tape, n.b).array();
        accumulate(tape, n.a, (ga / b).matrix());
        accumulate(tape, n.b, (-ga * y.array() / b).matrix());
        return;
      }
      case Op::scale:
        accumulate(tape, n.a, n.s0 * g);
        return;
      case Op::add_scalar:
        accumulate(tape, n.a, g);
        return;
      case Op::neg:
        accumulate(tape, n.a, -g);
        return;
      case Op::tanh:
        accumulate(tape, n.a, (ga * (1.0 - y.array().square())).matrix());
        return;
      case Op::sigmoid:
        accumulate(tape, n.a, (ga * y.array() * (1.0 - y.array())).matrix());
        return;
      case Op::relu:
        accumulate(tape, n.a, (value(tape, n.a).array() > 0.0).select(ga, 0.0).matrix());
        return;
      case Op::exp:
        accumulate(tape, n.a, (ga * y.array()).matrix());
        return;
      case Op::log:
        accumulate(tape, n.a, (ga / value(tape, n.a).array()).matrix());
        return;
      case Op::softplus:  // d/dx log(1 + e^x) = σ(x)
        accumulate(tape, n.a, (ga / (1.0 + (-value(tape, n.a).array()).exp())).matrix());
        return;
      case Op::square:
        accumulate(tape, n.a, (2.0 * ga * value(tape, n.a).array()).matrix());
        return;
      case Op::sqrt:
        accumulate(tape, n.a, (ga / (2.0 * y.array())).matrix());
        return;
      case Op::sum:
      case Op::mean: {
        const Matrix& a = value(tape, n.a);
        const double scale = n.op == Op::sum ? 1.0 : 1.0 / static_cast<double>(a.size());
        accumulate(tape, n.a, Matrix::Constant(a.rows(), a.cols(), scale * g(0, 0)));
        return;
      }
      case Op::rowwise_sum:
      case Op::rowwise_mean: {
        const Index cols = value(tape, n.a).cols();
        const double scale = n.op == Op::rowwise_sum ? 1.0 : 1.0 / static_cast<double>(cols);
        accumulate(tape, n.a, (scale * g).replicate(1, cols));
        return;
      }
      case Op::colwise_sum:
      case Op::colwise_mean: {
        const Index rows = value(tape, n.a).rows();
        const double scale = n.op == Op::colwise_sum ? 1.0 : 1.0 / static_cast<double>(rows);
        accumulate(tape, n.a, (scale * g).replicate(rows, 1));
        return;
      }
      case Op::concat_cols: {
        const Index left = value(tape, n.a).cols();
        accumulate(tape, n.a, g.leftCols(left));
        accumulate(tape, n.b, g.rightCols(g.cols() - left));
        return;
      }
      case Op::concat_rows: {
        const Index top = value(tape, n.a).rows();
        accumulate(tape, n.a, g.topRows(top));
        accumulate(tape, n.b, g.bottomRows(g.rows() - top));
        return;
      }
      case Op::slice_cols:
        if (Matrix* da = dense_grad(tape, n.a)) da->middleCols(n.i0, n.i1) += g;
        return;
      case Op::slice_rows:
        if (Matrix* da = dense_grad(tape, n.a)) da->middleRows(n.i0, n.i1) += g;
        return;
      case Op::log_softmax: {  // d/dx_j = g_j - softmax_j Σ_k g_k
        // exp into its own array first: inside the broadcast product Eigen would evaluate it
        // one scalar libm call at a time (the Replicate has no packet access).
        n.cache = g.rowwise().sum();
        const Matrix softmax = y.array().exp().matrix();
        accumulate(tape, n.a, (ga - softmax.array().colwise() * n.cache.col(0).array()).matrix());
        return;
      }
      case Op::gather:
        if (Matrix* da = dense_grad(tape, n.a)) {
          for (Index i = 0; i < g.rows(); ++i) (*da)(i, n.indices[static_cast<std::size_t>(i)]) += g(i, 0);
        }
        return;
      case Op::minimum:
      case Op::maximum: {
        const auto a = value(tape, n.a).array();
        const auto b = value(tape, n.b).array();
        if (n.op == Op::minimum) {
          accumulate(tape, n.a, (a <= b).select(ga, 0.0).matrix());
          accumulate(tape, n.b, (a <= b).select(0.0, ga).matrix());
        } else {
          accumulate(tape, n.a, (a >= b).select(ga, 0.0).matrix());
          accumulate(tape, n.b, (a >= b).select(0.0, ga).matrix());
        }
        return;
      }
      case Op::clamp: {
        const auto a = value(tape, n.a).array();
        accumulate(tape, n.a, (a >= n.s0 && a <= n.s1).select(ga, 0.0).matrix());
        return;
      }
      case Op::broadcast_rows:
        accumulate(tape, n.a, g.colwise().sum());
        return;
      case Op::block_matmul: {
        const Matrix& x = value(tape, n.a);
        const Matrix& w = value(tape, n.b);
        const Index in = n.i0, out = n.i1, groups = w.rows() / in;
        Matrix* dx = dense_grad(tape, n.a);
        Matrix* dw = dense_grad(tape, n.b);
        for (Index k = 0; k < groups; ++k) {
          const auto gk = g.middleCols(k * out, out);
          if (dx) dx->middleCols(k * in, in).noalias() += gk * w.middleRows(k * in, in).transpose();
          if (dw) dw->middleRows(k * in, in).noalias() += x.middleCols(k * in, in).transpose() * gk;
        }
        return;
      }
    }
  }

  static void backward(Tape& tape, Var loss) {
    require(loss.tape == &tape, "Tape::backward", "the loss was recorded on another tape");
    const Matrix& value = loss.value();
    require(value.size() == 1, "Tape::backward", "the loss must be 1x1, got " + shape(value));
    for (std::int32_t i = 0; i <= loss.index; ++i) tape.node(i).grad_ready = false;
    Node& root = tape.node(loss.index);
    if (!root.requires_grad) return;
    if (root.param) {
      root.param->grad(0, 0) += 1.0;
      return;
    }
    root.grad.setOnes(1, 1);
    root.grad_ready = true;
    for (std::int32_t i = loss.index; i >= 0; --i) {
      Node& n = tape.node(i);
      if (n.requires_grad && n.grad_ready) backward_node(tape, n);
    }
  }
};

void Tape::backward(Var loss) { TapeOps::backward(*this, loss); }

using Node = TapeOps::Node;

namespace {
template <class Compute>
Var unary(Op op, Var a, Compute compute) {
  Tape& tape = *a.tape;
  Node& n = TapeOps::record(tape, op, a);
  compute(n, a.value());
  return TapeOps::last(tape);
}

template <class Compute>
Var binary(Op op, Var a, Var b, Compute compute) {
  Tape& tape = TapeOps::tape_of(a, b);
  Node& n = TapeOps::record(tape, op, a, b);
  compute(n, a.value(), b.value());
  return TapeOps::last(tape);
}

template <class Compute>
Var elementwise(Op op, Var a, Var b, const char* name, Compute compute) {
  require_same_shape(a.value(), b.value(), name);
  return binary(op, a, b, compute);
}
}  // namespace

Var matmul(Var a, Var b) {
  require(a.cols() == b.rows(), "matmul", "inner sizes differ: " + shape(a.value()) + " times " + shape(b.value()));
  return binary(Op::matmul, a, b, [](Node& n, const Matrix& x, const Matrix& y) { n.value.noalias() = x * y; });
}

Var transpose(Var a) {
  return unary(Op::transpose, a, [](Node& n, const Matrix& x) { n.value = x.transpose(); });
}

Var linear(Var x, Var weight, Var bias) {
  Tape& tape = TapeOps::tape_of(x, weight);
  TapeOps::tape_of(x, bias);
  const Matrix& xv = x.value();
  const Matrix& w = weight.value();
  const Matrix& b = bias.value();
  require(xv.cols() == w.cols(), "linear", "input " + shape(xv) + " does not fit weight " + shape(w));
  require(b.rows() == 1 && b.cols() == w.rows(), "linear", "bias " + shape(b) + " must be 1x" + std::to_string(w.rows()));
  Node& n = TapeOps::record(tape, Op::linear, x, weight);
  TapeOps::add_parent(tape, n, bias);
  n.value.noalias() = xv * w.transpose();
  n.value.rowwise() += b.row(0);
  return TapeOps::last(tape);
}

Var add_bias(Var x, Var bias) {
  require(bias.rows() == 1 && bias.cols() == x.cols(), "add_bias",
          "bias " + shape(bias.value()) + " must be 1x" + std::to_string(x.cols()));
  return binary(Op::add_bias, x, bias, [](Node& n, const Matrix& v, const Matrix& b) { n.value = v.rowwise() + b.row(0); });
}

Var add(Var a, Var b) {
  return elementwise(Op::add, a, b, "add", [](Node& n, const Matrix& x, const Matrix& y) { n.value = x + y; });
}
Var sub(Var a, Var b) {
  return elementwise(Op::sub, a, b, "sub", [](Node& n, const Matrix& x, const Matrix& y) { n.value = x - y; });
}
Var mul(Var a, Var b) {
  return elementwise(Op::mul, a, b, "mul", [](Node& n, const Matrix& x, const Matrix& y) { n.value = x.cwiseProduct(y); });
}
Var div(Var a, Var b) {
  return elementwise(Op::div, a, b, "div", [](Node& n, const Matrix& x, const Matrix& y) { n.value = x.cwiseQuotient(y); });
}
Var minimum(Var a, Var b) {
  return elementwise(Op::minimum, a, b, "minimum", [](Node& n, const Matrix& x, const Matrix& y) { n.value = x.cwiseMin(y); });
}
Var maximum(Var a, Var b) {
  return elementwise(Op::maximum, a, b, "maximum", [](Node& n, const Matrix& x, const Matrix& y) { n.value = x.cwiseMax(y); });
}

Var scale(Var a, double s) {
  return unary(Op::scale, a, [s](Node& n, const Matrix& x) {
    n.s0 = s;
    n.value = s * x;
  });
}
Var add_scalar(Var a, double s) {
  return unary(Op::add_scalar, a, [s](Node& n, const Matrix& x) { n.value = (x.array() + s).matrix(); });
}
Var neg(Var a) {
  return unary(Op::neg, a, [](Node& n, const Matrix& x) { n.value = -x; });
}
Var tanh(Var a) {
  return unary(Op::tanh, a, [](Node& n, const Matrix& x) { n.value = vector_tanh(x.array()).matrix(); });
}
Var sigmoid(Var a) {
  return unary(Op::sigmoid, a, [](Node& n, const Matrix& x) { n.value = (1.0 / (1.0 + (-x.array()).exp())).matrix(); });
}
Var relu(Var a) {
  return unary(Op::relu, a, [](Node& n, const Matrix& x) { n.value = x.cwiseMax(0.0); });
}
Var exp(Var a) {
  return unary(Op::exp, a, [](Node& n, const Matrix& x) { n.value = x.array().exp().matrix(); });
}
Var log(Var a) {
  return unary(Op::log, a, [](Node& n, const Matrix& x) { n.value = x.array().log().matrix(); });
}
Var softplus(Var a) {
  // max(x, 0) + log1p(e^-|x|) never overflows.
  return unary(Op::softplus, a, [](Node& n, const Matrix& x) {
    n.value = (x.array().max(0.0) + (-x.array().abs()).exp().log1p()).matrix();
  });
}
Var square(Var a) {
  return unary(Op::square, a, [](Node& n, const Matrix& x) { n.value = x.array().square().matrix(); });
}
Var sqrt(Var a) {
  return unary(Op::sqrt, a, [](Node& n, const Matrix& x) { n.value = x.array().sqrt().matrix(); });
}
Var sum(Var a) {
  return unary(Op::sum, a, [](Node& n, const Matrix& x) { n.value.setConstant(1, 1, x.sum()); });
}
Var mean(Var a) {
  require(a.value().size() > 0, "mean", "empty operand");
  return unary(Op::mean, a, [](Node& n, const Matrix& x) { n.value.setConstant(1, 1, x.mean()); });
}
Var rowwise_sum(Var a) {
  return unary(Op::rowwise_sum, a, [](Node& n, const Matrix& x) { n.value = x.rowwise().sum(); });
}
Var colwise_sum(Var a) {
  return unary(Op::colwise_sum, a, [](Node& n, const Matrix& x) { n.value = x.colwise().sum(); });
}
Var rowwise_mean(Var a) {
  require(a.cols() > 0, "rowwise_mean", "operand has no columns");
  return unary(Op::rowwise_mean, a, [](Node& n, const Matrix& x) { n.value = x.rowwise().mean(); });
}
Var colwise_mean(Var a) {
  require(a.rows() > 0, "colwise_mean", "operand has no rows");
  return unary(Op::colwise_mean, a, [](Node& n, const Matrix& x) { n.value = x.colwise().mean(); });
}

Var concat_cols(Var a, Var b) {
  require(a.rows() == b.rows(), "concat_cols", "row counts differ: " + shape(a.value()) + " and " + shape(b.value()));
  return binary(Op::concat_cols, a, b, [](Node& n, const Matrix& x, const Matrix& y) {
    n.value.resize(x.rows(), x.cols() + y.cols());
    n.value << x, y;
  });
}
Var concat_rows(Var a, Var b) {
  require(a.cols() == b.cols(), "concat_rows", "column counts differ: " + shape(a.value()) + " and " + shape(b.value()));
  return binary(Op::concat_rows, a, b, [](Node& n, const Matrix& x, const Matrix& y) {
    n.value.resize(x.rows() + y.rows(), x.cols());
    n.value << x, y;
  });
}

Var slice_cols(Var a, Index start, Index count) {
  require(start >= 0 && count >= 0 && start + count <= a.cols(), "slice_cols",
          "columns " + std::to_string(start) + "+" + std::to_string(count) + " outside " + shape(a.value()));
  return unary(Op::slice_cols, a, [start, count](Node& n, const Matrix& x) {
    n.i0 = start;
    n.i1 = count;
    n.value = x.middleCols(start, count);
  });
}
Var slice_rows(Var a, Index start, Index count) {
  require(start >= 0 && count >= 0 && start + count <= a.rows(), "slice_rows",
          "rows " + std::to_string(start) + "+" + std::to_string(count) + " outside " + shape(a.value()));
  return unary(Op::slice_rows, a, [start, count](Node& n, const Matrix& x) {
    n.i0 = start;
    n.i1 = count;
    n.value = x.middleRows(start, count);
  });
}

Var log_softmax(Var a) {
  require(a.cols() > 0, "log_softmax", "operand has no columns");
  return unary(Op::log_softmax, a, [](Node& n, const Matrix& x) {
    n.cache = x.rowwise().maxCoeff();  // shift by the row maximum so exp cannot overflow
    n.value = x.colwise() - n.cache.col(0);
    n.cache = n.value.array().exp().rowwise().sum().log().matrix();
    n.value.colwise() -= n.cache.col(0);
  });
}

Var gather(Var a, std::span<const Index> column) {
  const Index rows = a.rows();
  const Index cols = a.cols();
  require(static_cast<Index>(column.size()) == rows, "gather",
          std::to_string(column.size()) + " indices for " + std::to_string(rows) + " rows");
  for (const Index c : column)
    require(c >= 0 && c < cols, "gather", "column " + std::to_string(c) + " outside " + shape(a.value()));
  return unary(Op::gather, a, [column](Node& n, const Matrix& x) {
    n.indices.assign(column.begin(), column.end());
    n.value.resize(x.rows(), 1);
    for (Index i = 0; i < x.rows(); ++i) n.value(i, 0) = x(i, column[static_cast<std::size_t>(i)]);
  });
}

Var clamp(Var a, double lo, double hi) {
  require(lo <= hi, "clamp", "lower bound above upper bound");
  return unary(Op::clamp, a, [lo, hi](Node& n, const Matrix& x) {
    n.s0 = lo;
    n.s1 = hi;
    n.value = x.cwiseMax(lo).cwiseMin(hi);
  });
}

Var broadcast_rows(Var row, Index rows) {
  require(row.rows() == 1 && rows >= 0, "broadcast_rows", "operand must be one row, got " + shape(row.value()));
  return unary(Op::broadcast_rows, row, [rows](Node& n, const Matrix& x) { n.value = x.replicate(rows, 1); });
}

Var block_matmul(Var x, Var weight, Index groups) {
  const Matrix& xv = x.value();
  const Matrix& w = weight.value();
  require(groups >= 1 && w.rows() % groups == 0 && xv.cols() == w.rows(), "block_matmul",
          "input " + shape(xv) + " and weight " + shape(w) + " do not split into " + std::to_string(groups) + " groups");
  return binary(Op::block_matmul, x, weight, [groups](Node& n, const Matrix& a, const Matrix& b) {
    const Index in = b.rows() / groups, out = b.cols();
    n.i0 = in;
    n.i1 = out;
    n.value.resize(a.rows(), groups * out);
    for (Index k = 0; k < groups; ++k)
      n.value.middleCols(k * out, out).noalias() = a.middleCols(k * in, in) * b.middleRows(k * in, in);
  });
}

}  // namespace cpo::nn
