#include "io/safetensors.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/fs.h"

namespace vecset::io {
namespace {

constexpr uint64_t kMaxHeaderBytes = uint64_t(16) << 20;

struct DTypeEntry {
  const char* name;
  DType dtype;
  size_t size;
  torch::ScalarType scalar;
};
const DTypeEntry kDTypes[] = {
    {"F64", DType::kF64, 8, torch::kFloat64}, {"F32", DType::kF32, 4, torch::kFloat32},
    {"F16", DType::kF16, 2, torch::kFloat16}, {"BF16", DType::kBF16, 2, torch::kBFloat16},
    {"I64", DType::kI64, 8, torch::kInt64},   {"I32", DType::kI32, 4, torch::kInt32},
    {"I16", DType::kI16, 2, torch::kInt16},   {"I8", DType::kI8, 1, torch::kInt8},
    {"U8", DType::kU8, 1, torch::kUInt8},     {"BOOL", DType::kBool, 1, torch::kBool},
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

DType from_scalar(torch::ScalarType t, const std::string& name) {
  for (const auto& e : kDTypes)
    if (e.scalar == t) return e.dtype;
  fail(ErrorCode::kUnsupported, "safetensors: tensor '", name,
       "' has a dtype that cannot be saved");
}

bool is_float(DType d) {
  return d == DType::kF64 || d == DType::kF32 || d == DType::kF16 || d == DType::kBF16;
}

}  // namespace

const char* dtype_name(DType d) {
  return entry(d).name;
}
size_t dtype_size(DType d) {
  return entry(d).size;
}
torch::ScalarType to_scalar_type(DType d) {
  return entry(d).scalar;
}

int64_t TensorInfo::numel() const {
  int64_t n = 1;
  for (auto s : shape) n *= s;
  return n;
}

SafeTensors::SafeTensors(const std::string& path) : path_(path) {
  fs::require_file(path, "safetensors");
  int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0)
    fail(ErrorCode::kNotFound, "safetensors: cannot open ", path, ": ", std::strerror(errno));
  struct stat st {};
  ::fstat(fd, &st);
  map_size_ = static_cast<size_t>(st.st_size);
  if (map_size_ < 8) {
    ::close(fd);
    fail(ErrorCode::kCorrupt, "safetensors: ", path, " is truncated (", map_size_,
         " bytes; a header needs at least 8)");
  }
  map_ = ::mmap(nullptr, map_size_, PROT_READ, MAP_PRIVATE, fd, 0);
  ::close(fd);
  if (map_ == MAP_FAILED) {
    map_ = nullptr;
    fail(ErrorCode::kCorrupt, "safetensors: cannot map ", path, ": ", std::strerror(errno));
  }
  const auto* bytes = static_cast<const uint8_t*>(map_);
  uint64_t header_len = 0;
  for (int i = 7; i >= 0; --i) header_len = (header_len << 8) | bytes[i];
  if (header_len > map_size_ - 8) {
    fail(ErrorCode::kCorrupt, "safetensors: ", path, " header length ", header_len,
         " exceeds the file size ", map_size_, " (truncated or not a safetensors file)");
  }
  // Checked before the JSON is parsed (a parsed header takes many times its size). Released
  // checkpoints have headers of well under 1 MiB (TripoSG's DiT: 554 tensors, about 60 KB).
  if (header_len > kMaxHeaderBytes) {
    fail(ErrorCode::kCorrupt, "safetensors: ", path, " header length ", header_len,
         " is over the limit of ", kMaxHeaderBytes, " bytes (16 MiB) for a header");
  }
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(bytes + 8, bytes + 8 + header_len);
  } catch (const nlohmann::json::exception& e) {
    fail(ErrorCode::kCorrupt, "safetensors: ", path, " header is not valid JSON (", e.what(), ")");
  }
  if (!header.is_object())
    fail(ErrorCode::kCorrupt, "safetensors: ", path, " header is not an object");
  data_ = bytes + 8 + header_len;
  const uint64_t buffer_size = map_size_ - 8 - header_len;

  for (auto it = header.begin(); it != header.end(); ++it) {
    const std::string& name = it.key();
    const auto& v = it.value();
    if (name == "__metadata__") {
      if (!v.is_object())
        fail(ErrorCode::kCorrupt, "safetensors: ", path, " __metadata__ is not an object");
      for (auto m = v.begin(); m != v.end(); ++m)
        metadata_[m.key()] =
            m.value().is_string() ? m.value().get<std::string>() : m.value().dump();
      continue;
    }
    auto bad = [&](const std::string& why) {
      fail(ErrorCode::kCorrupt, "safetensors: ", path, ": tensor '", name, "': ", why);
    };
    if (!v.is_object() || !v.contains("dtype") || !v.contains("shape") ||
        !v.contains("data_offsets"))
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
    index_[name] = tensors_.size();
    tensors_.push_back(std::move(info));
  }
  // Overlap check: sorted by begin, each must start at or after the previous end.
  std::vector<const TensorInfo*> sorted;
  for (const auto& t : tensors_) sorted.push_back(&t);
  std::sort(sorted.begin(), sorted.end(),
            [](const TensorInfo* a, const TensorInfo* b) { return a->begin < b->begin; });
  for (size_t i = 1; i < sorted.size(); ++i) {
    if (sorted[i]->begin < sorted[i - 1]->end && sorted[i]->end > sorted[i]->begin)
      fail(ErrorCode::kCorrupt, "safetensors: ", path, ": tensors '", sorted[i - 1]->name,
           "' and '", sorted[i]->name, "' overlap");
  }
}

SafeTensors::~SafeTensors() {
  if (map_) ::munmap(map_, map_size_);
}

bool SafeTensors::contains(const std::string& name) const {
  return index_.count(name) > 0;
}

const TensorInfo& SafeTensors::info(const std::string& name) const {
  auto it = index_.find(name);
  if (it == index_.end())
    fail(ErrorCode::kNotFound, "safetensors: ", path_, " has no tensor '", name, "'");
  return tensors_[it->second];
}

std::vector<std::string> SafeTensors::names() const {
  std::vector<std::string> out;
  for (const auto& t : tensors_) out.push_back(t.name);
  return out;
}

torch::Tensor SafeTensors::load_raw(const std::string& name) const {
  const TensorInfo& ti = info(name);
  auto opts = torch::TensorOptions().dtype(to_scalar_type(ti.dtype));
  torch::Tensor out = torch::empty(ti.shape, opts);
  if (ti.end > ti.begin) std::memcpy(out.data_ptr(), data_ + ti.begin, ti.end - ti.begin);
  return out;
}

torch::Tensor SafeTensors::load(const std::string& name, torch::ScalarType dtype) const {
  const TensorInfo& ti = info(name);
  torch::Tensor raw = load_raw(name);
  const bool want_float = torch::isFloatingType(dtype);
  if (want_float != is_float(ti.dtype) && ti.dtype != DType::kBool)
    fail(ErrorCode::kCorrupt, "safetensors: ", path_, ": tensor '", name, "' is ",
         dtype_name(ti.dtype), " but a ", want_float ? "floating-point" : "integer",
         " tensor was expected");
  return raw.scalar_type() == dtype ? raw : raw.to(dtype);
}

void save_safetensors(const std::string& path,
                      const std::vector<std::pair<std::string, torch::Tensor>>& tensors,
                      const std::map<std::string, std::string>& metadata) {
  std::vector<std::pair<std::string, torch::Tensor>> sorted;
  for (const auto& [name, t] : tensors)
    sorted.emplace_back(name, t.detach().to(torch::kCPU).contiguous());
  std::sort(sorted.begin(), sorted.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  for (size_t i = 1; i < sorted.size(); ++i)
    if (sorted[i].first == sorted[i - 1].first)
      fail(ErrorCode::kUsage, "safetensors: duplicate tensor name '", sorted[i].first, "'");
  nlohmann::json header = nlohmann::json::object();
  uint64_t offset = 0;
  for (const auto& [name, t] : sorted) {
    DType d = from_scalar(t.scalar_type(), name);
    const uint64_t nbytes = static_cast<uint64_t>(t.numel()) * dtype_size(d);
    header[name] = {{"dtype", dtype_name(d)},
                    {"shape", t.sizes().vec()},
                    {"data_offsets", {offset, offset + nbytes}}};
    offset += nbytes;
  }
  if (!metadata.empty()) header["__metadata__"] = metadata;
  std::string h = header.dump();
  while ((h.size() + 8) % 8 != 0) h.push_back(' ');
  std::string blob;
  blob.resize(8 + h.size() + offset);
  uint64_t len = h.size();
  for (int i = 0; i < 8; ++i) blob[i] = static_cast<char>((len >> (8 * i)) & 0xff);
  std::memcpy(&blob[8], h.data(), h.size());
  size_t pos = 8 + h.size();
  for (const auto& [name, t] : sorted) {
    const size_t nbytes = static_cast<size_t>(t.numel()) * t.element_size();
    if (nbytes) std::memcpy(&blob[pos], t.data_ptr(), nbytes);
    pos += nbytes;
  }
  fs::write_bytes_atomic(path, blob.data(), blob.size());
}

}  // namespace vecset::io
