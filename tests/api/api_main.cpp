// The API tests' main: like tests/test_main.cpp, with the public API only.
#include <gtest/gtest.h>
#include <unistd.h>

#include <vecset/vecset.h>

#include <cstdlib>
#include <filesystem>
#include <string>

int main(int argc, char** argv) {
  vecset::keep_freed_memory_for_reuse();
  ::testing::InitGoogleTest(&argc, argv);
  vecset::set_log_level(vecset::LogLevel::kWarn);
  vecset::set_threads(1);  // ctest runs two test processes at once
  namespace stdfs = std::filesystem;
  const stdfs::path tmp =
      stdfs::temp_directory_path() / ("vecset_test_" + std::to_string(::getpid()));
  stdfs::remove_all(tmp);
  stdfs::create_directories(tmp);
  ::setenv("TMPDIR", tmp.c_str(), 1);
  std::error_code ec;
  stdfs::current_path(tmp, ec);
  const int rc = RUN_ALL_TESTS();
  stdfs::current_path("/", ec);
  stdfs::remove_all(tmp, ec);
  return rc;
}
