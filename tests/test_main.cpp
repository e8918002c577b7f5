#include <gtest/gtest.h>
#include <torch/torch.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "core/allocator.h"
#include "core/log.h"
#include "core/threads.h"

int main(int argc, char** argv) {
  vecset::keep_freed_memory_for_reuse();  // as the vecset program does
  ::testing::InitGoogleTest(&argc, argv);
  torch::manual_seed(0);
  vecset::log::set_level(vecset::log::Level::kWarn);
  // ctest runs two test processes at once on the 2-core CI machine: one thread each.
  vecset::set_cpu_threads(1);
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
