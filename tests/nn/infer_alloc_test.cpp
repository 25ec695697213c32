// Proves the no-grad inference paths allocate nothing once warmed up.
//
// Counting happens at the C allocator: Eigen allocates with std::malloc and operator new ends in
// malloc too, so interposing malloc/calloc/realloc (forwarding to glibc's __libc_* entry points)
// sees every heap allocation of this test binary.
#include <gtest/gtest.h>

#include <atomic>
#include <cstddef>

#include "core/rng.hpp"
#include "nn/layers.hpp"

// Sanitizers replace malloc themselves; under them the counter stays off and the tests skip.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define CPO_COUNT_ALLOCATIONS 0
#else
#define CPO_COUNT_ALLOCATIONS 1
#endif

namespace {
std::atomic<long> g_allocations{0};
}

#if CPO_COUNT_ALLOCATIONS
extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t count, std::size_t size);
void* __libc_realloc(void* pointer, std::size_t size);

void* malloc(std::size_t size) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(size);
}
void* calloc(std::size_t count, std::size_t size) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(count, size);
}
void* realloc(void* pointer, std::size_t size) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(pointer, size);
}
}
#endif

namespace cpo::nn {
namespace {

long allocations() { return g_allocations.load(std::memory_order_relaxed); }

class InferAllocation : public ::testing::Test {
  void SetUp() override {
    if (!CPO_COUNT_ALLOCATIONS) GTEST_SKIP() << "allocation counting is off under sanitizers";
  }
};

TEST_F(InferAllocation, TheCounterSeesEigenAndOperatorNew) {
  const long before = allocations();
  Matrix m = Matrix::Ones(64, 64);
  auto* boxed = new int(3);
  EXPECT_GE(allocations() - before, 2);
  delete boxed;
  EXPECT_EQ(m.sum(), 4096.0);
}

TEST_F(InferAllocation, MLPInferAllocatesNothingAfterWarmUp) {
  Rng rng(1);
  MLPDef def;
  def.input = 8;
  def.hidden = {64, 64};
  def.output = 2;
  const MLP mlp("policy", def, rng);
  for (const Index batch : {1, 7, 512}) {
    const Matrix x = Matrix::Random(batch, 8);
    Workspace workspace;
    mlp.infer(x, workspace);  // warm-up sizes the buffers
    const long before = allocations();
    double checksum = 0.0;
    for (int k = 0; k < 100; ++k) checksum += mlp.infer(x, workspace)(0, 0);
    EXPECT_EQ(allocations() - before, 0) << "batch " << batch;
    EXPECT_TRUE(std::isfinite(checksum));
  }
}

TEST_F(InferAllocation, WideInputsAllocateNothingEither) {
  Rng rng(3);
  MLPDef def;
  def.input = 1024;  // beyond the packed-product depth: rows go through matrix-vector products
  def.hidden = {512};
  def.output = 4;
  MLP mlp("encoder", def, rng);
  const Matrix x = Matrix::Random(40, 1024);
  Workspace workspace;
  mlp.infer(x, workspace);
  const long before = allocations();
  const Matrix& y = mlp.infer(x, workspace);
  EXPECT_EQ(allocations() - before, 0);
  Tape tape;
  EXPECT_TRUE(y.isApprox(mlp.forward(tape, tape.constant(x)).value(), 1e-13));
}

TEST_F(InferAllocation, GRUStepAllocatesNothingAfterWarmUp) {
  Rng rng(2);
  const GRU gru("memory", {8, 32, 2}, rng);
  const Matrix x = Matrix::Random(4, 8);
  Matrix reset = Matrix::Zero(4, 1);
  reset(2, 0) = 1.0;
  std::vector<Matrix> hidden = gru.zero_hidden(4);
  Workspace workspace;
  gru.step(x, hidden, workspace, reset);
  const Matrix no_reset;
  const long before = allocations();
  for (int k = 0; k < 100; ++k) gru.step(x, hidden, workspace, k % 10 == 0 ? reset : no_reset);
  EXPECT_EQ(allocations() - before, 0);
  EXPECT_TRUE(hidden[1].allFinite());
}

}  // namespace
}  // namespace cpo::nn
