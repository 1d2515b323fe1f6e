#include "geosem/core/parallel.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <atomic>
#include <thread>
#include <vector>

#include "geosem/core/error.h"

namespace geosem {
namespace {

TEST(Parallel, ResolveThreads) {
  EXPECT_EQ(ResolveThreads(3), 3);
  EXPECT_EQ(ResolveThreads(0), static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
  EXPECT_THROW(ResolveThreads(-1), Error);
}

TEST(Parallel, ParallelForCoversEveryIndexOnceForAnyThreadCount) {
  for (int threads : {0, 1, 2, 3}) {
    for (size_t n : {size_t{0}, size_t{1}, size_t{7}, size_t{1000}}) {
      std::vector<int> hits(n, 0);
      std::atomic<size_t> calls{0};
      ParallelFor(n, threads, 16, [&](size_t b, size_t e) {
        ASSERT_LT(b, e);
        ASSERT_LE(e, n);
        for (size_t i = b; i < e; ++i) ++hits[i];
        ++calls;
      });
      for (size_t i = 0; i < n; ++i) ASSERT_EQ(hits[i], 1) << "threads " << threads << " n " << n << " i " << i;
      if (threads == 1 && n > 0) {
        EXPECT_EQ(calls.load(), 1u);  // one call on the calling thread
      }
    }
  }
}

TEST(Parallel, ThreadLimitBoundsConcurrency) {
  RunWithThreadLimit(2, [] { EXPECT_EQ(tbb::this_task_arena::max_concurrency(), 2); });
  const ThreadLimit one(1);
  one.Run([] { EXPECT_EQ(tbb::this_task_arena::max_concurrency(), 1); });
  ParallelFor(10, 1, 1, [](size_t, size_t) { EXPECT_EQ(tbb::this_task_arena::max_concurrency(), 1); });
  const int outside = tbb::this_task_arena::max_concurrency();
  ThreadLimit().Run([&] { EXPECT_EQ(tbb::this_task_arena::max_concurrency(), outside); });
  RunWithThreadLimit(0, [&] { EXPECT_EQ(tbb::this_task_arena::max_concurrency(), outside); });
}

}  // namespace
}  // namespace geosem
