#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "core/allocator.h"
#include "core/log.h"

// VECSET_TEST_NO_TORCH: the test programs of scripts/sanitize/build_notorch.sh (core, geometry,
// io, render), which do not compile LibTorch's headers.
#ifndef VECSET_TEST_NO_TORCH
#include <torch/torch.h>

#include "core/threads.h"
#endif

int main(int argc, char** argv) {
  vecset::keep_freed_memory_for_reuse();  // as the vecset program does
  ::testing::InitGoogleTest(&argc, argv);
  vecset::log::set_level(vecset::log::Level::kWarn);
#ifndef VECSET_TEST_NO_TORCH
  torch::manual_seed(0);
  // ctest runs two test processes at once on the 2-core CI machine: one thread each.
  vecset::set_cpu_threads(1);
#endif
  // ctest runs every test in its own process, several at once: each process gets its own temporary
  // folder (TMPDIR, which temp_directory_path() and the vecset processes the tests start both use),
  // so tests that reuse a fixed temporary name never share it.
  namespace stdfs = std::filesystem;
  const stdfs::path tmp =
      stdfs::temp_directory_path() / ("vecset_test_" + std::to_string(::getpid()));
  stdfs::remove_all(tmp);
  stdfs::create_directories(tmp);
  ::setenv("TMPDIR", tmp.c_str(), 1);
  const int rc = RUN_ALL_TESTS();
  std::error_code ec;
  stdfs::remove_all(tmp, ec);
  return rc;
}
