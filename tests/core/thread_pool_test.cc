#include "carf/core/thread_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <numeric>
#include <stdexcept>

namespace carf {
namespace {

TEST(ThreadPool, ParallelForVisitsEveryIndexOnce) {
  ThreadPool pool(4);
  std::vector<std::atomic<int>> hits(10007);
  pool.ParallelFor(0, static_cast<std::ptrdiff_t>(hits.size()), [&](std::ptrdiff_t i) { hits[i]++; });
  for (auto& h : hits) EXPECT_EQ(h.load(), 1);
}

TEST(ThreadPool, SlotsAreExclusiveSoPerSlotBuffersAreRaceFree) {
  ThreadPool pool(3);
  std::vector<long long> per_slot(pool.num_threads(), 0);
  std::vector<std::atomic<int>> busy(pool.num_threads());
  std::atomic<bool> overlap{false};
  pool.ParallelForChunks(0, 100000, [&](std::ptrdiff_t b, std::ptrdiff_t e, int slot) {
    if (busy[slot].fetch_add(1) != 0) overlap = true;
    for (std::ptrdiff_t i = b; i < e; ++i) per_slot[slot] += i;
    busy[slot].fetch_sub(1);
  }, 64);
  EXPECT_FALSE(overlap.load());
  EXPECT_EQ(std::accumulate(per_slot.begin(), per_slot.end(), 0LL), 100000LL * 99999 / 2);
}

TEST(ThreadPool, ExceptionsPropagateToCaller) {
  ThreadPool pool(2);
  EXPECT_THROW(pool.ParallelFor(0, 1000, [](std::ptrdiff_t i) {
    if (i == 777) throw std::runtime_error("boom");
  }), std::runtime_error);
  // The pool is still usable afterwards.
  std::atomic<int> n{0};
  pool.ParallelFor(0, 10, [&](std::ptrdiff_t) { n++; });
  EXPECT_EQ(n.load(), 10);
}

TEST(ThreadPool, NestedParallelForRunsInline) {
  ThreadPool pool(2);
  std::atomic<int> n{0};
  pool.ParallelFor(0, 8, [&](std::ptrdiff_t) {
    pool.ParallelFor(0, 8, [&](std::ptrdiff_t) { n++; });
  });
  EXPECT_EQ(n.load(), 64);
}

TEST(ThreadPool, SubmitReturnsFuture) {
  ThreadPool pool(2);
  std::atomic<int> n{0};
  auto f = pool.Submit([&] { n = 42; });
  f.get();
  EXPECT_EQ(n.load(), 42);
}

}  // namespace
}  // namespace carf
