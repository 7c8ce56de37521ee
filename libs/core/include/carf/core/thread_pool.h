// One fixed-size thread pool for the whole process.
//
// Work maps to threads as contiguous chunks: ParallelFor(begin, end, fn)
// splits [begin, end) into at most `chunks` contiguous ranges and calls
// fn(i) for each index; the calling thread works too, so nested use from a
// worker runs inline instead of deadlocking. Exceptions thrown by fn are
// rethrown (the first one) in the caller after all chunks finished.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <functional>
#include <future>
#include <mutex>
#include <queue>
#include <thread>
#include <vector>

namespace carf {

class ThreadPool {
 public:
  // num_threads <= 0: CARF_NUM_THREADS from the environment, else the number
  // of hardware threads.
  explicit ThreadPool(int num_threads = 0);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  // The process-wide pool.
  static ThreadPool& Global();

  int num_threads() const { return static_cast<int>(workers_.size()) + 1; }

  // Runs fn(i) for i in [begin, end).
  void ParallelFor(std::ptrdiff_t begin, std::ptrdiff_t end,
                   const std::function<void(std::ptrdiff_t)>& fn);

  // Runs fn(chunk_begin, chunk_end, worker_slot) over contiguous chunks;
  // worker_slot is in [0, num_threads()) and unique among concurrently
  // running chunks, so callers can keep per-slot scratch buffers. The caller
  // runs as slot 0: call from one controlling thread at a time (or from a
  // worker, which runs inline under its own slot). Which chunk gets which slot
  // depends on scheduling, so sums over per-slot buffers are not bit-stable;
  // index buffers by a fixed partition instead where that matters.
  void ParallelForChunks(std::ptrdiff_t begin, std::ptrdiff_t end,
                         const std::function<void(std::ptrdiff_t, std::ptrdiff_t, int)>& fn,
                         std::ptrdiff_t min_chunk = 1);

  // Queues a task; the future carries its result or exception.
  std::future<void> Submit(std::function<void()> task);

  // True when called from one of this pool's workers.
  bool InWorker() const;

 private:
  void WorkerLoop(int slot);

  std::vector<std::thread> workers_;
  std::queue<std::function<void(int)>> tasks_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool stop_ = false;
};

}  // namespace carf
