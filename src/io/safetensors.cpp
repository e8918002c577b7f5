#include "io/safetensors.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/fs.h"

namespace vecset::io {
namespace {

// LibTorch's scalar type of each safetensors dtype.
struct ScalarEntry {
  DType dtype;
  torch::ScalarType scalar;
};
const ScalarEntry kScalars[] = {
    {DType::kF64, torch::kFloat64}, {DType::kF32, torch::kFloat32},
    {DType::kF16, torch::kFloat16}, {DType::kBF16, torch::kBFloat16},
    {DType::kI64, torch::kInt64},   {DType::kI32, torch::kInt32},
    {DType::kI16, torch::kInt16},   {DType::kI8, torch::kInt8},
    {DType::kU8, torch::kUInt8},    {DType::kBool, torch::kBool},
};

DType from_scalar(torch::ScalarType t, const std::string& name) {
  for (const auto& e : kScalars)
    if (e.scalar == t) return e.dtype;
  fail(ErrorCode::kUnsupported, "safetensors: tensor '", name,
       "' has a dtype that cannot be saved");
}

}  // namespace

torch::ScalarType to_scalar_type(DType d) {
  for (const auto& e : kScalars)
    if (e.dtype == d) return e.scalar;
  fail(ErrorCode::kRuntime, "unknown dtype");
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
  SafeTensorsHeader header;
  try {
    header = parse_safetensors_header(bytes, map_size_, path);
  } catch (...) {
    // A constructor that throws runs no destructor: unmap here, or every refused file stays
    // mapped for the life of the process.
    ::munmap(map_, map_size_);
    map_ = nullptr;
    throw;
  }
  data_ = bytes + header.data_begin;
  metadata_ = std::move(header.metadata);
  tensors_ = std::move(header.tensors);
  for (size_t i = 0; i < tensors_.size(); ++i) index_[tensors_[i].name] = i;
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
  if (want_float != is_float_dtype(ti.dtype) && ti.dtype != DType::kBool)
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
