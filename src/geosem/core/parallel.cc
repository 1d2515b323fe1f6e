#include "geosem/core/parallel.h"

#include <algorithm>
#include <thread>

#include "geosem/core/error.h"

namespace geosem {

int ResolveThreads(int threads) {
  GEOSEM_CHECK(threads >= 0, "threads: expected >= 0 (0 = all cores), got ", threads);
  if (threads > 0) return threads;
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

}  // namespace geosem
