#include "core/thread_pool.hpp"

#include <algorithm>
#include <cstdint>

namespace cpo {

ThreadPool::ThreadPool(int threads) {
  const int total = std::max(threads, 1);
  errors_.resize(static_cast<std::size_t>(total));
  for (int worker = 1; worker < total; ++worker) {
    workers_.emplace_back([this, worker] { worker_loop(static_cast<std::size_t>(worker)); });
  }
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  work_ready_.notify_all();
  for (auto& worker : workers_) worker.join();
}

void ThreadPool::run_chunk(std::size_t chunk) {
  const std::size_t begin = chunk * n_ / chunks_;
  const std::size_t end = (chunk + 1) * n_ / chunks_;
  try {
    (*body_)(begin, end);
  } catch (...) {
    errors_[chunk] = std::current_exception();
  }
}

void ThreadPool::worker_loop(std::size_t worker) {
  std::uint64_t seen = 0;
  for (;;) {
    {
      std::unique_lock lock(mutex_);
      work_ready_.wait(lock, [&] { return stopping_ || generation_ != seen; });
      if (stopping_) return;
      seen = generation_;
      if (worker >= chunks_) continue;
    }
    run_chunk(worker);
    {
      std::lock_guard lock(mutex_);
      --pending_;
    }
    work_done_.notify_one();
  }
}

void ThreadPool::parallel_for(std::size_t n, const std::function<void(std::size_t, std::size_t)>& body) {
  if (n == 0) return;
  const std::size_t chunks = std::min<std::size_t>(static_cast<std::size_t>(size()), n);
  if (chunks == 1) {
    body(0, n);
    return;
  }
  {
    std::lock_guard lock(mutex_);
    body_ = &body;
    n_ = n;
    chunks_ = chunks;
    pending_ = chunks - 1;
    std::fill(errors_.begin(), errors_.end(), nullptr);
    ++generation_;
  }
  work_ready_.notify_all();
  run_chunk(0);
  {
    std::unique_lock lock(mutex_);
    work_done_.wait(lock, [&] { return pending_ == 0; });
    body_ = nullptr;
  }
  for (const auto& error : errors_) {
    if (error) std::rethrow_exception(error);
  }
}

}  // namespace cpo
