// Shared by the model tests: the golden folder and one cached run of the golden checks.
#pragma once

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "model/golden.h"

namespace vecset::testing {

inline std::string golden_dir() {
  return std::string(VECSET_TEST_DATA) + "/golden/triposg";
}
inline bool have_golden() {
  return std::filesystem::exists(golden_dir() + "/vae/cases.safetensors");
}

// Expects every check whose name starts with `prefix` (and whose group starts with `group`) to
// pass, at least one to exist, and prints the largest error.
inline void expect_checks(const model::GoldenReport& r, const std::string& prefix,
                          const std::string& group) {
  int n = 0;
  double worst = 0;
  std::string worst_name;
  for (const auto& c : r.checks) {
    if (c.name.rfind(prefix, 0) != 0 || c.group.rfind(group, 0) != 0) continue;
    ++n;
    EXPECT_TRUE(c.pass) << c.file << ":" << c.name << " max abs " << c.max_abs << " > tol " << c.tol
                        << " (" << c.note << ")";
    if (c.max_abs >= worst) {
      worst = c.max_abs;
      worst_name = c.name;
    }
  }
  EXPECT_GT(n, 0) << "no golden checks for " << prefix << "* in group " << group;
  std::printf("[golden] %-6s %-14s %3d tensors, max abs %.3g (%s)\n", prefix.c_str(), group.c_str(),
              n, worst, worst_name.c_str());
}

}  // namespace vecset::testing
