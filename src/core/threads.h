// CPU thread policy for LibTorch and the BLAS library beneath it.
#pragma once

namespace vecset {

// Runs CPU work on `threads` cores (0: every core). When LibTorch's BLAS is OpenBLAS with its own
// thread pool (Debian's libopenblas0-pthread), LibTorch's intra-op pool and OpenBLAS's pool would
// each start one thread per core and contend; then OpenBLAS gets the cores and LibTorch runs one
// intra-op thread. With any other BLAS (MKL on OpenMP, as in pip builds) the cores go to LibTorch.
// Measured on a 2-core machine, `vecset demo`: 31.9 s with both pools at 2, 19.5 s with
// OpenBLAS at 1, 16.2 s with OpenBLAS at 2 and LibTorch at 1.
void set_cpu_threads(int threads);

// Threads of OpenBLAS's own pool, or 0 when LibTorch does not use a pthread OpenBLAS.
int blas_pool_threads();

}  // namespace vecset
