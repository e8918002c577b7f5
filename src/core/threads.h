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

// For bf16 work on the CPU: its matrix products run in oneDNN on LibTorch's intra-op pool, not in
// OpenBLAS, so the cores that set_cpu_threads gave OpenBLAS go to LibTorch (OpenBLAS keeps one
// thread for the few float32 products left). No change without a pthread OpenBLAS. Measured on a
// 2-core AVX512-BF16 machine: a bf16 2048 x 2048 x 8192 product at 424 GFLOP/s on one intra-op
// thread, 581 on two (beside other load).
void prefer_intra_op_threads();
// Sets OpenBLAS's pool alone (no-op without a pthread OpenBLAS).
void set_blas_pool_threads(int threads);

}  // namespace vecset
