#pragma once
/// Matrix-level reverse-mode automatic differentiation.
///
/// A Tape records one node per operation; a node holds an Eigen matrix value, its gradient and
/// the operation that produced it. Rows are batch items, columns are features. Build a
/// computation with the free functions below, call `tape.backward(loss)` on a 1x1 result, and
/// the gradients land in each `Parameter::grad` (accumulated, so call zero_grad between steps).
/// `tape.clear()` forgets the nodes but keeps their storage, so a training loop that records
/// the same shapes every minibatch stops allocating after the first one.
#include <Eigen/Core>
#include <cstdint>
#include <deque>
#include <span>
#include <string>
#include <vector>

namespace cpo::nn {

using Matrix = Eigen::MatrixXd;
using Index = Eigen::Index;

/// A trainable matrix with a stable name (used as its key in checkpoints, e.g. "policy/l0/weight").
/// `grad` has the shape of `value` once a backward pass or zero_grad has touched it.
struct Parameter {
  std::string name;
  Matrix value;
  Matrix grad;
};

class Tape;

/// A handle to one node of a Tape. Cheap to copy; valid until the tape is cleared.
struct Var {
  Tape* tape = nullptr;
  std::int32_t index = -1;

  /// The node's value (stays valid while more nodes are recorded).
  const Matrix& value() const;
  /// Rows of the value (batch size for activations).
  Index rows() const { return value().rows(); }
  /// Columns of the value (features).
  Index cols() const { return value().cols(); }
  /// The value of a 1x1 node.
  double item() const;
};

/// The operation that produced a node; backward dispatches on it (no per-node closures).
enum class Op : std::uint8_t {
  constant, parameter, matmul, transpose, linear, add_bias, add, sub, mul, div, scale,
  add_scalar, neg, tanh, sigmoid, relu, exp, log, softplus, square, sqrt, sum, mean,
  rowwise_sum, colwise_sum, rowwise_mean, colwise_mean, concat_cols, concat_rows, slice_cols,
  slice_rows, log_softmax, gather, minimum, maximum, clamp, broadcast_rows, block_matmul
};

class Tape {
 public:
  /// Records a constant input (copied): no gradient flows into it.
  Var constant(const Eigen::Ref<const Matrix>& value);
  /// Records a trainable parameter by reference; backward adds its gradient into `p.grad`.
  /// `p` must outlive the tape's use of it (until clear()).
  Var parameter(Parameter& p);
  /// Back-propagates from a 1x1 `loss` (d loss / d loss = 1) into every parameter it depends on.
  void backward(Var loss);
  /// Forgets all nodes, keeping their storage for the next recording.
  void clear();
  /// Number of nodes recorded since the last clear().
  std::size_t size() const { return size_; }

 private:
  friend struct Var;
  friend struct TapeOps;
  struct Node {
    Matrix value;
    Matrix grad;
    Matrix cache;                      // an intermediate some backward passes reuse (softmax)
    std::vector<Index> indices;        // gather's column per row
    Parameter* param = nullptr;        // set for Op::parameter: value and grad live there
    Op op = Op::constant;
    std::int32_t a = -1, b = -1, c = -1;  // parent node indices
    double s0 = 0.0, s1 = 0.0;          // scalar arguments (scale, clamp bounds)
    Index i0 = 0, i1 = 0;               // slice start and count
    bool requires_grad = false;        // some parameter is upstream
    bool grad_ready = false;           // grad has been written during this backward pass
  };
  Node& push(Op op, bool requires_grad);
  Node& node(std::int32_t index) { return nodes_[static_cast<std::size_t>(index)]; }
  const Node& node(std::int32_t index) const { return nodes_[static_cast<std::size_t>(index)]; }

  std::deque<Node> nodes_;  // a deque: references to values stay valid while recording
  std::size_t size_ = 0;
};

// ---- Operations. Shapes: N rows (batch), K columns; "row" means a 1xK matrix. ----

/// Matrix product a·b ((N x M)·(M x K) -> N x K).
Var matmul(Var a, Var b);
/// Transpose aᵀ.
Var transpose(Var a);
/// Affine layer x·Wᵀ + b: x is N x in, weight W is out x in, bias b is 1 x out -> N x out.
Var linear(Var x, Var weight, Var bias);
/// x + b with the 1 x K row b added to every row of the N x K matrix x.
Var add_bias(Var x, Var bias);
/// Elementwise a + b (same shape).
Var add(Var a, Var b);
/// Elementwise a - b (same shape).
Var sub(Var a, Var b);
/// Elementwise product a ⊙ b (same shape).
Var mul(Var a, Var b);
/// Elementwise quotient a / b (same shape; b must be nonzero).
Var div(Var a, Var b);
/// s · a for a constant scalar s.
Var scale(Var a, double s);
/// a + s elementwise for a constant scalar s.
Var add_scalar(Var a, double s);
/// -a.
Var neg(Var a);
/// Elementwise tanh.
Var tanh(Var a);
/// Elementwise logistic sigmoid 1 / (1 + e^-a).
Var sigmoid(Var a);
/// Elementwise max(a, 0).
Var relu(Var a);
/// Elementwise e^a.
Var exp(Var a);
/// Elementwise natural log (a > 0).
Var log(Var a);
/// Elementwise log(1 + e^a), computed without overflow.
Var softplus(Var a);
/// Elementwise a².
Var square(Var a);
/// Elementwise √a (a > 0 where a gradient is needed).
Var sqrt(Var a);
/// Sum of all entries -> 1x1.
Var sum(Var a);
/// Mean of all entries -> 1x1.
Var mean(Var a);
/// Sum of each row -> N x 1 (Eigen's rowwise().sum()).
Var rowwise_sum(Var a);
/// Sum of each column -> 1 x K (Eigen's colwise().sum()).
Var colwise_sum(Var a);
/// Mean of each row -> N x 1.
Var rowwise_mean(Var a);
/// Mean of each column -> 1 x K.
Var colwise_mean(Var a);
/// [a b]: columns of a then columns of b (same rows).
Var concat_cols(Var a, Var b);
/// [a; b]: rows of a then rows of b (same columns).
Var concat_rows(Var a, Var b);
/// Columns start .. start+count-1 of a.
Var slice_cols(Var a, Index start, Index count);
/// Rows start .. start+count-1 of a.
Var slice_rows(Var a, Index start, Index count);
/// Per-row log-softmax: a - log Σ_j exp(a_j), computed stably -> N x K.
Var log_softmax(Var a);
/// Picks a(i, column[i]) for every row i -> N x 1. `column.size()` must equal a.rows().
Var gather(Var a, std::span<const Index> column);
/// Elementwise min(a, b) (same shape; ties send the gradient to a).
Var minimum(Var a, Var b);
/// Elementwise max(a, b) (same shape; ties send the gradient to a).
Var maximum(Var a, Var b);
/// Elementwise clamp to [lo, hi] (constant bounds; gradient passes where lo <= a <= hi).
Var clamp(Var a, double lo, double hi);
/// Repeats the 1 x K row `row` n times -> n x K (e.g. a state-independent log-std).
Var broadcast_rows(Var row, Index n);
/// `groups` independent products side by side (a locally connected layer): x is N x (G·I) and
/// weight (G·I) x O; block g of the N x (G·O) result is x's columns g·I .. g·I+I-1 times
/// weight's rows g·I .. g·I+I-1. One small network per group without the zeros of a
/// block-diagonal matmul (NOTEARS-MLP's per-variable layers).
Var block_matmul(Var x, Var weight, Index groups);

inline Var operator+(Var a, Var b) { return add(a, b); }
inline Var operator-(Var a, Var b) { return sub(a, b); }
inline Var operator-(Var a) { return neg(a); }
inline Var operator*(Var a, double s) { return scale(a, s); }
inline Var operator*(double s, Var a) { return scale(a, s); }
inline Var operator/(Var a, double s) { return scale(a, 1.0 / s); }
inline Var operator+(Var a, double s) { return add_scalar(a, s); }
inline Var operator+(double s, Var a) { return add_scalar(a, s); }
inline Var operator-(Var a, double s) { return add_scalar(a, -s); }
inline Var operator-(double s, Var a) { return add_scalar(neg(a), s); }

}  // namespace cpo::nn
