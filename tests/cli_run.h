// Runs the built vecset program (VECSET_BINARY) with arguments, capturing its exit code and its
// combined stdout and stderr (for the end-to-end CLI tests), and checks a refused command.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace vecset::testing {

struct CliRun {
  int code = -1;
  std::string out;
};

inline CliRun run_vecset(const std::string& args) {
  // One log per process: ctest -j runs several test programs at once.
  const auto log = (std::filesystem::temp_directory_path() /
                    ("vecset_cli_run." + std::to_string(::getpid()) + ".log"))
                       .string();
  const std::string cmd = std::string(VECSET_BINARY) + " " + args + " > " + log + " 2>&1";
  CliRun r;
  const int status = std::system(cmd.c_str());
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  r.out = ss.str();
  std::filesystem::remove(log);
  return r;
}

// The allocator policy that `vecset version` reports ("... allocator: <policy>)") in this
// environment.
inline std::string program_allocator_policy() {
  const auto r = run_vecset("version");
  EXPECT_EQ(r.code, 0) << r.out;
  const auto at = r.out.find("allocator: "), end = r.out.rfind(')');
  if (at == std::string::npos || end == std::string::npos || end < at)
    return "(none: " + r.out + ")";
  return r.out.substr(at + 11, end - at - 11);
}

// A refused command: exactly `code`, a message that contains `needle`, and none of `outputs`
// written (nor a temporary file beside one of them).
inline void expect_cli_failure(const CliRun& r, int code, const std::string& needle,
                               const std::vector<std::string>& outputs) {
  EXPECT_EQ(r.code, code) << r.out;
  EXPECT_NE(r.out.find(needle), std::string::npos) << "no '" << needle << "' in:\n" << r.out;
  for (const auto& o : outputs) {
    const std::filesystem::path p(o);
    EXPECT_FALSE(std::filesystem::exists(p)) << "an output was written for bad input: " << o;
    std::error_code ec;
    const auto parent = p.has_parent_path() ? p.parent_path() : std::filesystem::path(".");
    for (const auto& e : std::filesystem::directory_iterator(parent, ec)) {
      const std::string name = e.path().filename().string();
      EXPECT_NE(name.rfind(p.filename().string() + ".tmp", 0), 0u)
          << "a temporary output was left behind: " << e.path();
    }
  }
}

}  // namespace vecset::testing
