// The machine's reference figure for compute-bound benchmarks: single-precision matrix products
// through the system BLAS (libblas.so.3; OpenBLAS-pthread with scripts/install-deps.sh), n x n,
// on every core OpenBLAS uses (OPENBLAS_NUM_THREADS, default all). Median of `reps` products.
// Called directly, not through LibTorch (whose torch::mm took another path here and ran at 138
// GFLOP/s where OpenBLAS's sgemm gives 214 on 2 cores).
#pragma once

#include <algorithm>
#include <chrono>
#include <vector>

extern "C" void sgemm_(const char* transa, const char* transb, const int* m, const int* n, const int* k,
                       const float* alpha, const float* a, const int* lda, const float* b, const int* ldb,
                       const float* beta, float* c, const int* ldc);

namespace geosem::bench {

inline double SgemmGflops(int n = 2048, int reps = 5) {
  std::vector<float> a(size_t(n) * n), b(size_t(n) * n), c(size_t(n) * n);
  for (size_t i = 0; i < a.size(); ++i) {
    a[i] = float((i * 2654435761u) % 1000) / 1000.f;
    b[i] = float((i * 40503u) % 1000) / 1000.f;
  }
  const float alpha = 1.f, beta = 0.f;
  auto once = [&] { sgemm_("N", "N", &n, &n, &n, &alpha, a.data(), &n, b.data(), &n, &beta, c.data(), &n); };
  once();  // warm-up (threads, pages)
  std::vector<double> t;
  for (int i = 0; i < std::max(1, reps); ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    once();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(t.begin(), t.end());
  return 2.0 * double(n) * n * n / t[t.size() / 2] / 1e9;
}

}  // namespace geosem::bench
