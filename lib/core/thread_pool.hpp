#pragma once
/// A small fixed pool of worker threads with a deterministic parallel_for: [0, n) is cut into
/// one contiguous chunk per thread, always the same cut for the same n and thread count, so
/// work that writes only to its own indices gives the same result on every run.
#include <condition_variable>
#include <cstddef>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace cpo {

class ThreadPool {
 public:
  /// A pool running work on `threads` threads in total (the caller counts as one, so
  /// threads - 1 workers are started). threads < 1 is treated as 1.
  explicit ThreadPool(int threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  /// Threads that run a parallel_for (workers + the caller).
  int size() const { return static_cast<int>(workers_.size()) + 1; }

  /// Calls body(begin, end) on disjoint chunks covering [0, n): chunk k is
  /// [k·n/T, (k+1)·n/T) for T = min(size(), n) chunks. The caller runs chunk 0 and returns once
  /// every chunk is done; the first exception (by chunk index) is re-thrown. Not reentrant.
  void parallel_for(std::size_t n, const std::function<void(std::size_t begin, std::size_t end)>& body);

 private:
  void worker_loop(std::size_t worker);
  void run_chunk(std::size_t chunk);

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable work_ready_, work_done_;
  const std::function<void(std::size_t, std::size_t)>* body_ = nullptr;
  std::size_t n_ = 0, chunks_ = 0, pending_ = 0;
  std::uint64_t generation_ = 0;
  bool stopping_ = false;
  std::vector<std::exception_ptr> errors_;
};

}  // namespace cpo
