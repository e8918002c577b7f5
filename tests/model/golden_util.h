// Shared by the model tests: the golden folder and one cached run of the golden checks.
#pragma once

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "io/safetensors.h"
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

// A copy of the golden folder in the temp folder `name` whose <component>/weights.safetensors has
// the tensors named in `tamper` changed by their functions (the other tensors as they were).
inline std::string tampered_golden_copy(
    const std::string& name, const std::string& component,
    const std::vector<std::pair<std::string, std::function<torch::Tensor(torch::Tensor)>>>&
        tamper) {
  namespace stdfs = std::filesystem;
  const auto dir = stdfs::temp_directory_path() / name;
  stdfs::remove_all(dir);
  stdfs::copy(golden_dir(), dir, stdfs::copy_options::recursive);
  const std::string w = (dir / component / "weights.safetensors").string();
  std::vector<std::pair<std::string, torch::Tensor>> tensors;
  size_t changed = 0;
  {
    io::SafeTensors st(w);
    for (const auto& n : st.names()) {
      auto t = st.load(n);
      for (const auto& [key, f] : tamper)
        if (key == n) {
          t = f(t);
          ++changed;
        }
      tensors.emplace_back(n, t);
    }
  }
  EXPECT_EQ(changed, tamper.size()) << "a tensor to tamper with is not in " << w;
  stdfs::permissions(w, stdfs::perms::owner_write, stdfs::perm_options::add);
  io::save_safetensors(w, tensors);
  return dir.string();
}

}  // namespace vecset::testing
