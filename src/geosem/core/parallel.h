// The one place thread counts and parallel loops are handled (TBB underneath).
//
// Thread-count convention, everywhere in geosem: an options field `threads` (or `num_threads`)
// of 0 means all cores, n > 0 means at most n threads, negative values are rejected by the
// component's Check().
//
// Results never depend on the thread count: every caller splits work into index ranges and
// writes each result to its own index (or reduces integers / merges per-index parts in index
// order), so 1 thread, n threads and all cores give bit-identical output. Keep it that way when
// adding a loop: no floating-point reduction in completion order.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <cstddef>
#include <memory>

namespace geosem {

// The number of threads a `threads` option stands for: threads itself when > 0, else the number
// of cores (std::thread::hardware_concurrency(), at least 1). Throws geosem::Error when < 0.
// For libraries with their own pools (LibTorch) and for sizing work by thread count.
int ResolveThreads(int threads);

// Runs fn() with at most `threads` threads for the TBB work inside it (a tbb::task_arena);
// threads = 0: fn() runs directly in the caller's arena (all cores by default).
template <typename Fn>
void RunWithThreadLimit(int threads, Fn&& fn) {
  if (threads > 0) {
    tbb::task_arena arena(threads);
    arena.execute(fn);
  } else {
    fn();
  }
}

// RunWithThreadLimit for a component that runs many times with the same limit: the task_arena
// is made once (in the constructor) and reused by every Run.
class ThreadLimit {
 public:
  explicit ThreadLimit(int threads = 0)
      : arena_(threads > 0 ? std::make_unique<tbb::task_arena>(threads) : nullptr) {}
  template <typename Fn>
  void Run(Fn&& fn) const {
    if (arena_) arena_->execute(fn);
    else fn();
  }

 private:
  std::unique_ptr<tbb::task_arena> arena_;
};

// Calls fn(begin, end) (size_t) on disjoint sub-ranges covering [0, n), each of at least `grain`
// indices where n allows (grain 0 counts as 1), with at most `threads` threads (0: all cores, or
// the limit of the arena the caller runs in). threads = 1 runs fn(0, n) once on the calling
// thread. The split into ranges is TBB's and varies between runs: fn must write by index. fn may
// take int indices where n fits an int.
template <typename Fn>
void ParallelFor(size_t n, int threads, size_t grain, const Fn& fn) {
  if (n == 0) return;
  if (threads == 1) {
    RunWithThreadLimit(1, [&] { fn(size_t{0}, n); });  // nested TBB work inside fn stays on 1 thread
    return;
  }
  RunWithThreadLimit(threads, [&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, grain > 0 ? grain : 1),
                      [&](const tbb::blocked_range<size_t>& r) { fn(r.begin(), r.end()); });
  });
}

}  // namespace geosem
