// Shared helpers of the fuzz targets: a per-process scratch file under /dev/shm (the readers
// take paths) and a quiet log.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "core/log.h"

namespace vecset::fuzz {

// A folder of its own per process, so that nothing else sits beside the input (an OBJ looks
// for its .mtl files there).
inline const std::string& scratch_dir() {
  static const std::string dir = [] {
    const std::string d = "/dev/shm/vecset-fuzz-" + std::to_string(getpid());
    std::filesystem::create_directories(d);
    log::set_level(log::Level::kQuiet);
    return d;
  }();
  return dir;
}

// Writes the input to scratch_dir()/name and returns the path.
inline std::string write_input(const std::string& name, const uint8_t* data, size_t size) {
  const std::string path = scratch_dir() + "/" + name;
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

}  // namespace vecset::fuzz
