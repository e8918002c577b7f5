// The header of a safetensors file, read and checked without LibTorch (io/safetensors.h maps the
// file and makes tensors from it; fuzz/safetensors_fuzz.cpp reads it under sanitizers).
// Format: u64-LE header length N, N bytes of JSON {name: {dtype, shape, data_offsets:[b,e]},
// "__metadata__": {str: str}}, then the raw little-endian data buffer.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace vecset::io {

enum class DType { kF64, kF32, kF16, kBF16, kI64, kI32, kI16, kI8, kU8, kBool };

const char* dtype_name(DType d);
size_t dtype_size(DType d);
bool is_float_dtype(DType d);

struct TensorInfo {
  std::string name;
  DType dtype;
  std::vector<int64_t> shape;
  uint64_t begin = 0;  // byte offsets into the data buffer
  uint64_t end = 0;
  int64_t numel() const;
};

struct SafeTensorsHeader {
  uint64_t data_begin = 0;          // where the data buffer starts in the file: 8 + N
  uint64_t data_size = 0;           // its length: the rest of the file
  std::vector<TensorInfo> tensors;  // in the header's (sorted by name) order
  std::map<std::string, std::string> metadata;
};

// Headers of released checkpoints are well under 1 MiB (TripoSG's DiT: 554 tensors, about 60 KB).
constexpr uint64_t kMaxSafeTensorsHeaderBytes = uint64_t(16) << 20;

// Checks the `size` bytes of a safetensors file at `bytes` (all of it: the data must be there
// too) and returns its header. Refused with kCorrupt naming `path` and the tensor: a length past
// the file or over kMaxSafeTensorsHeaderBytes (checked before the JSON is parsed), JSON that is
// not an object, an unknown dtype, a negative or non-integer shape, offsets that are not two
// ordered integers inside the buffer, a byte count other than shape x dtype (computed without
// overflow), or two tensors that overlap.
SafeTensorsHeader parse_safetensors_header(const uint8_t* bytes, size_t size,
                                           const std::string& path);

}  // namespace vecset::io
