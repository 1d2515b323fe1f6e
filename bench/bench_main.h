// The main() of geosem's benchmarks that time whole frames: as geosem's command line does, the
// process keeps the memory it frees (core/allocator.h), so a frame's buffers are reused instead
// of page-faulted in again. Use GEOSEM_BENCHMARK_MAIN() in place of BENCHMARK_MAIN().
#pragma once

#include <benchmark/benchmark.h>

#include "geosem/core/allocator.h"

#define GEOSEM_BENCHMARK_MAIN()                                         \
  int main(int argc, char** argv) {                                     \
    geosem::KeepFreedMemory();                                          \
    benchmark::Initialize(&argc, argv);                                 \
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;   \
    benchmark::RunSpecifiedBenchmarks();                                \
    benchmark::Shutdown();                                              \
    return 0;                                                           \
  }
