// Runs the built vecset program (VECSET_BINARY) with arguments, capturing its exit code and its
// combined stdout and stderr (for the end-to-end CLI tests).
#pragma once

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace vecset::testing {

struct CliRun {
  int code = -1;
  std::string out;
};

inline CliRun run_vecset(const std::string& args) {
  const auto log = (std::filesystem::temp_directory_path() / "vecset_cli_run.log").string();
  const std::string cmd = std::string(VECSET_BINARY) + " " + args + " > " + log + " 2>&1";
  CliRun r;
  const int status = std::system(cmd.c_str());
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  r.out = ss.str();
  return r;
}

}  // namespace vecset::testing
