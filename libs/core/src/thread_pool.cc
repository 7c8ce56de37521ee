#include "carf/core/thread_pool.h"

#include <sched.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <exception>

namespace carf {
namespace {
thread_local const ThreadPool* tls_pool = nullptr;
thread_local int tls_slot = 0;

int ResolveThreadCount(int requested) {
  if (requested > 0) return requested;
  if (const char* env = std::getenv("CARF_NUM_THREADS")) {
    const int n = std::atoi(env);
    if (n > 0) return n;
  }
  // The CPUs this process may run on (taskset, a cgroup cpuset, a batch
  // job's binding), not the machine's; and within a Slurm job no more than
  // it was given, since not every cluster binds jobs to their CPUs.
  int n = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  cpu_set_t set;
  CPU_ZERO(&set);
  if (::sched_getaffinity(0, sizeof(set), &set) == 0) n = std::max(1, CPU_COUNT(&set));
  if (const char* env = std::getenv("SLURM_CPUS_PER_TASK")) {
    const int given = std::atoi(env);
    if (given > 0) n = std::min(n, given);
  }
  return n;
}
}  // namespace

ThreadPool::ThreadPool(int num_threads) {
  const int n = ResolveThreadCount(num_threads);
  // The calling thread takes part in ParallelFor, so n threads = n-1 workers.
  for (int i = 1; i < n; ++i) workers_.emplace_back([this, i] { WorkerLoop(i); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  for (auto& w : workers_) w.join();
}

ThreadPool& ThreadPool::Global() {
  static ThreadPool pool;
  return pool;
}

bool ThreadPool::InWorker() const { return tls_pool == this; }

void ThreadPool::WorkerLoop(int slot) {
  tls_pool = this;
  tls_slot = slot;
  for (;;) {
    std::function<void(int)> task;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [this] { return stop_ || !tasks_.empty(); });
      if (stop_ && tasks_.empty()) return;
      task = std::move(tasks_.front());
      tasks_.pop();
    }
    task(slot);
  }
}

std::future<void> ThreadPool::Submit(std::function<void()> task) {
  auto packaged = std::make_shared<std::packaged_task<void()>>(std::move(task));
  std::future<void> future = packaged->get_future();
  if (workers_.empty()) {
    (*packaged)();
    return future;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    tasks_.push([packaged](int) { (*packaged)(); });
  }
  cv_.notify_one();
  return future;
}

void ThreadPool::ParallelFor(std::ptrdiff_t begin, std::ptrdiff_t end,
                             const std::function<void(std::ptrdiff_t)>& fn) {
  ParallelForChunks(begin, end, [&fn](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    for (std::ptrdiff_t i = b; i < e; ++i) fn(i);
  });
}

void ThreadPool::ParallelForChunks(
    std::ptrdiff_t begin, std::ptrdiff_t end,
    const std::function<void(std::ptrdiff_t, std::ptrdiff_t, int)>& fn, std::ptrdiff_t min_chunk) {
  const std::ptrdiff_t n = end - begin;
  if (n <= 0) return;
  min_chunk = std::max<std::ptrdiff_t>(1, min_chunk);
  // Nested calls from a worker, or tiny ranges, run inline on the caller.
  if (InWorker() || workers_.empty() || n <= min_chunk) {
    fn(begin, end, InWorker() ? tls_slot : 0);
    return;
  }
  // Dynamic scheduling: chunks are claimed from an atomic counter so uneven
  // work (tiles with many Gaussians) balances across threads. Each thread
  // runs under its own slot id, so per-slot scratch buffers are race-free.
  const int threads = num_threads();
  const std::ptrdiff_t chunk =
      std::max(min_chunk, (n + threads * 4 - 1) / (threads * 4));
  std::atomic<std::ptrdiff_t> next{begin};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto run = [&](int slot) {
    for (;;) {
      const std::ptrdiff_t b = next.fetch_add(chunk);
      if (b >= end) return;
      try {
        fn(b, std::min(end, b + chunk), slot);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        next.store(end);
      }
    }
  };
  // Completion count guarded by done_mutex: a helper decrements and notifies
  // while holding it, so the caller cannot see zero, return and destroy these
  // locals while a helper is still about to touch them.
  const int helpers = static_cast<int>(workers_.size());
  int remaining = helpers;
  std::mutex done_mutex;
  std::condition_variable done_cv;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (int i = 0; i < helpers; ++i) {
      tasks_.push([&](int slot) {
        run(slot);
        std::lock_guard<std::mutex> l(done_mutex);
        if (--remaining == 0) done_cv.notify_one();
      });
    }
  }
  cv_.notify_all();
  run(0);
  std::unique_lock<std::mutex> lock(done_mutex);
  done_cv.wait(lock, [&] { return remaining == 0; });
  if (error) std::rethrow_exception(error);
}

}  // namespace carf
