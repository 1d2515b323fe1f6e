#include "geosem/core/allocator.h"

#include <cstdlib>
#include <string>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace geosem {

bool KeepFreedMemory() {
  // The ablation switch: GEOSEM_MALLOC_DEFAULT=1 leaves glibc's defaults (docs/net.md, "Speed").
  if (const char* e = std::getenv("GEOSEM_MALLOC_DEFAULT"); e != nullptr && std::string(e) == "1") return false;
#if defined(__GLIBC__)
  // 32 MiB is the largest mmap threshold glibc accepts on 64-bit (HEAP_MAX_SIZE / 2); setting it
  // also stops glibc from moving it. Both are needed: setting the trim threshold alone pins the
  // mmap threshold at its 128 KiB start, so every large block is mmap'd afresh (measured 7x
  // slower than both, docs/net.md).
  const bool a = mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024) == 1;
  const bool b = mallopt(M_TRIM_THRESHOLD, 1 << 30) == 1;
  // One arena for every thread. A thread that finds the main arena busy otherwise gets an arena
  // of its own, made of 64 MiB mmap'd heaps that glibc unmaps or MADV_DONTNEEDs as they empty
  // whatever the two settings above say. Which threads get one depends on timing, so a run of
  // `geosem infer --channels-last` was either 46-51 ms or 90-121 ms per network call with
  // 63 K or 300-490 K page faults (perf stat); with one arena, 8 of 8 runs were 47-52 ms with
  // 55-59 K faults (docs/net.md, "Speed"). geosem's threads allocate few, large blocks, so the
  // arena's lock is not contended. Takes effect for threads that have not allocated yet.
  const bool c = mallopt(M_ARENA_MAX, 1) == 1;
  return a && b && c;
#else
  return false;
#endif
}

}  // namespace geosem
