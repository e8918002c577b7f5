#include "core/threads.h"

#include <dlfcn.h>
#include <torch/torch.h>

#include <algorithm>
#include <thread>

#include "core/log.h"

namespace vecset {

namespace {

using SetThreads = void (*)(int);
using GetThreads = int (*)();

// OpenBLAS is reached through LibTorch's own dependency, so it is looked up at run time and never
// linked by name: builds against MKL simply do not find it.
SetThreads openblas_setter() {
  return reinterpret_cast<SetThreads>(::dlsym(RTLD_DEFAULT, "openblas_set_num_threads"));
}
GetThreads openblas_getter() {
  return reinterpret_cast<GetThreads>(::dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
}

}  // namespace

void set_cpu_threads(int threads) {
  int n = threads > 0 ? threads : static_cast<int>(std::thread::hardware_concurrency());
  if (n <= 0) n = 1;
  if (auto set = openblas_setter()) {
    set(n);
    torch::set_num_threads(1);
    log::debug("threads: OpenBLAS pool ", n, ", LibTorch intra-op 1");
  } else {
    torch::set_num_threads(n);
    log::debug("threads: LibTorch intra-op ", n);
  }
}

void prefer_intra_op_threads() {
  auto get = openblas_getter();
  auto set = openblas_setter();
  if (!get || !set) return;
  const int n = std::max(get(), torch::get_num_threads());
  if (n <= 1) return;
  torch::set_num_threads(n);
  set(1);
  log::debug("threads: LibTorch intra-op ", n, ", OpenBLAS pool 1 (bf16 products in oneDNN)");
}

void set_blas_pool_threads(int threads) {
  if (auto set = openblas_setter()) set(std::max(1, threads));
}

int blas_pool_threads() {
  auto get = openblas_getter();
  return get ? get() : 0;
}

}  // namespace vecset
