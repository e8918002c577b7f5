#include "io/safetensors_header.h"

#include <algorithm>
#include <limits>
#include <nlohmann/json.hpp>

#include "core/error.h"

namespace vecset::io {
namespace {

struct DTypeEntry {
  const char* name;
  DType dtype;
  size_t size;
};
const DTypeEntry kDTypes[] = {
    {"F64", DType::kF64, 8},   {"F32", DType::kF32, 4}, {"F16", DType::kF16, 2},
    {"BF16", DType::kBF16, 2}, {"I64", DType::kI64, 8}, {"I32", DType::kI32, 4},
    {"I16", DType::kI16, 2},   {"I8", DType::kI8, 1},   {"U8", DType::kU8, 1},
    {"BOOL", DType::kBool, 1},
};

const DTypeEntry& entry(DType d) {
  for (const auto& e : kDTypes)
    if (e.dtype == d) return e;
  fail(ErrorCode::kRuntime, "unknown dtype");
}

bool parse_dtype(const std::string& s, DType* out) {
  for (const auto& e : kDTypes)
    if (s == e.name) {
      *out = e.dtype;
      return true;
    }
  return false;
}

// One entry {dtype, shape, data_offsets} of the header; `bad` throws naming the tensor.
template <typename Bad>
TensorInfo tensor_entry(const std::string& name, const nlohmann::json& v, uint64_t buffer_size,
                        const Bad& bad) {
  if (!v.is_object() || !v.contains("dtype") || !v.contains("shape") || !v.contains("data_offsets"))
    bad("entry needs dtype, shape and data_offsets");
  TensorInfo info;
  info.name = name;
  if (!v["dtype"].is_string() || !parse_dtype(v["dtype"].get<std::string>(), &info.dtype))
    bad("unknown dtype " + v["dtype"].dump());
  if (!v["shape"].is_array()) bad("shape is not an array");
  for (const auto& s : v["shape"]) {
    if (!s.is_number_integer() || s.get<int64_t>() < 0)
      bad("shape has a negative or non-integer entry");
    info.shape.push_back(s.get<int64_t>());
  }
  const auto& off = v["data_offsets"];
  if (!off.is_array() || off.size() != 2 || !off[0].is_number_unsigned() ||
      !off[1].is_number_unsigned())
    bad("data_offsets must be two non-negative integers");
  info.begin = off[0].get<uint64_t>();
  info.end = off[1].get<uint64_t>();
  if (info.end < info.begin) bad("data_offsets end before they begin");
  if (info.end > buffer_size)
    bad(str("data ends at byte ", info.end, " but the buffer holds ", buffer_size,
            " bytes (file truncated?)"));
  // The shape's byte count without overflow: a product that would wrap around 2^64 (and could
  // then match the data offsets) is refused before numel() is asked for.
  uint64_t expect = dtype_size(info.dtype);
  for (const int64_t d : info.shape) {
    if (d != 0 && expect > std::numeric_limits<uint64_t>::max() / static_cast<uint64_t>(d))
      bad(str("shape ", v["shape"].dump(), " holds more than 2^64 bytes"));
    expect *= static_cast<uint64_t>(d);
  }
  if (info.end - info.begin != expect)
    bad(str("holds ", info.end - info.begin, " bytes but shape x dtype needs ", expect));
  return info;
}

}  // namespace

const char* dtype_name(DType d) {
  return entry(d).name;
}
size_t dtype_size(DType d) {
  return entry(d).size;
}
bool is_float_dtype(DType d) {
  return d == DType::kF64 || d == DType::kF32 || d == DType::kF16 || d == DType::kBF16;
}

int64_t TensorInfo::numel() const {
  // A zero anywhere makes the product 0 before [2^40, 2^40, 0] could overflow; without one, the
  // header check bounds the product by the file's size.
  if (std::find(shape.begin(), shape.end(), 0) != shape.end()) return 0;
  int64_t n = 1;
  for (auto s : shape) n *= s;
  return n;
}

SafeTensorsHeader parse_safetensors_header(const uint8_t* bytes, size_t size,
                                           const std::string& path) {
  if (size < 8)
    fail(ErrorCode::kCorrupt, "safetensors: ", path, " is truncated (", size,
         " bytes; a header needs at least 8)");
  uint64_t header_len = 0;
  for (int i = 7; i >= 0; --i) header_len = (header_len << 8) | bytes[i];
  if (header_len > size - 8) {
    fail(ErrorCode::kCorrupt, "safetensors: ", path, " header length ", header_len,
         " exceeds the file size ", size, " (truncated or not a safetensors file)");
  }
  // Checked before the JSON is parsed (a parsed header takes many times its size).
  if (header_len > kMaxSafeTensorsHeaderBytes) {
    fail(ErrorCode::kCorrupt, "safetensors: ", path, " header length ", header_len,
         " is over the limit of ", kMaxSafeTensorsHeaderBytes, " bytes (16 MiB) for a header");
  }
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(bytes + 8, bytes + 8 + header_len);
  } catch (const nlohmann::json::exception& e) {
    fail(ErrorCode::kCorrupt, "safetensors: ", path, " header is not valid JSON (", e.what(), ")");
  }
  if (!header.is_object())
    fail(ErrorCode::kCorrupt, "safetensors: ", path, " header is not an object");
  SafeTensorsHeader out;
  out.data_begin = 8 + header_len;
  out.data_size = size - 8 - header_len;

  for (auto it = header.begin(); it != header.end(); ++it) {
    const std::string& name = it.key();
    const auto& v = it.value();
    if (name == "__metadata__") {
      if (!v.is_object())
        fail(ErrorCode::kCorrupt, "safetensors: ", path, " __metadata__ is not an object");
      for (auto m = v.begin(); m != v.end(); ++m)
        out.metadata[m.key()] =
            m.value().is_string() ? m.value().get<std::string>() : m.value().dump();
      continue;
    }
    auto bad = [&](const std::string& why) {
      fail(ErrorCode::kCorrupt, "safetensors: ", path, ": tensor '", name, "': ", why);
    };
    out.tensors.push_back(tensor_entry(name, v, out.data_size, bad));
  }
  // Overlap check: in the order of their first byte, each tensor that holds bytes must start at
  // or after the end of every earlier one (the furthest end so far, not only the previous one's:
  // an empty tensor between two overlapping ones must not hide them).
  std::vector<const TensorInfo*> sorted;
  for (const auto& t : out.tensors)
    if (t.end > t.begin) sorted.push_back(&t);
  std::sort(sorted.begin(), sorted.end(),
            [](const TensorInfo* a, const TensorInfo* b) { return a->begin < b->begin; });
  const TensorInfo* furthest = nullptr;
  for (const TensorInfo* t : sorted) {
    if (furthest && t->begin < furthest->end)
      fail(ErrorCode::kCorrupt, "safetensors: ", path, ": tensors '", furthest->name, "' and '",
           t->name, "' overlap");
    if (!furthest || t->end > furthest->end) furthest = t;
  }
  return out;
}

}  // namespace vecset::io
