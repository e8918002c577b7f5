// Where the TripoSG golden data lives: the repository copy (tests/data/golden/triposg) when it
// exists, else the shared reference folder; empty when neither is there.
#pragma once

#include <filesystem>
#include <string>

namespace vecset::testing_support {

inline std::string triposg_golden_dir() {
  namespace stdfs = std::filesystem;
  const stdfs::path repo = stdfs::path(VECSET_TEST_DATA) / "golden" / "triposg";
  if (stdfs::exists(repo / "scheduler" / "cases.safetensors")) return repo.string();
  const stdfs::path shared = stdfs::path(VECSET_SHARED_DIR) / "golden" / "triposg";
  if (stdfs::exists(shared / "scheduler" / "cases.safetensors")) return shared.string();
  return "";
}

}  // namespace vecset::testing_support
