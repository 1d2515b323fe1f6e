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
  return a && b;
#else
  return false;
#endif
}

}  // namespace geosem
