// A whole safetensors file in memory: io::parse_safetensors_header, then every tensor's bytes are
// read where the header says they are (what SafeTensors::load_raw copies), so that an extent the
// checks let through reads outside the input under ASan. Only vecset::Error is a clean refusal.
#include <vecset/error.h>

#include <cstring>
#include <vector>

#include "fuzz_common.h"
#include "io/safetensors_header.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  vecset::fuzz::scratch_dir();  // quiet log
  // A copy of exactly `size` bytes, so that ASan sees a read one past the end.
  const std::vector<uint8_t> file(data, data + size);
  try {
    const auto header = vecset::io::parse_safetensors_header(file.data(), file.size(), "fuzz");
    std::vector<uint8_t> copy;
    for (const auto& t : header.tensors) {
      if (static_cast<uint64_t>(t.numel()) * vecset::io::dtype_size(t.dtype) != t.end - t.begin)
        __builtin_trap();  // the header check promises this
      copy.resize(t.end - t.begin);
      if (!copy.empty())
        std::memcpy(copy.data(), file.data() + header.data_begin + t.begin, copy.size());
    }
  } catch (const vecset::Error&) {
  }
  return 0;
}
