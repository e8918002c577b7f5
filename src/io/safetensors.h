// safetensors: a memory-mapped reader with a validated header (io/safetensors_header.h), and an
// atomic writer.
#pragma once

#include <torch/torch.h>

#include "io/safetensors_header.h"

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace vecset::io {

torch::ScalarType to_scalar_type(DType d);

class SafeTensors {
 public:
  // Maps the file and validates the header: JSON syntax, dtype names, shapes, offsets inside the
  // buffer, sizes equal to the shape product times the element size, no overlaps.
  explicit SafeTensors(const std::string& path);
  ~SafeTensors();
  SafeTensors(const SafeTensors&) = delete;
  SafeTensors& operator=(const SafeTensors&) = delete;

  const std::string& path() const { return path_; }
  const std::vector<TensorInfo>& tensors() const { return tensors_; }
  const std::map<std::string, std::string>& metadata() const { return metadata_; }
  bool contains(const std::string& name) const;
  const TensorInfo& info(const std::string& name) const;
  // A copy of the tensor converted to `dtype` (floats to floats, ints to ints; F16/BF16 widen).
  torch::Tensor load(const std::string& name, torch::ScalarType dtype = torch::kFloat32) const;
  // As stored, without conversion (a copy, owning its memory).
  torch::Tensor load_raw(const std::string& name) const;
  std::vector<std::string> names() const;

 private:
  std::string path_;
  void* map_ = nullptr;
  size_t map_size_ = 0;
  const uint8_t* data_ = nullptr;  // start of the data buffer
  std::vector<TensorInfo> tensors_;
  std::map<std::string, size_t> index_;
  std::map<std::string, std::string> metadata_;
};

// Writes tensors (contiguous CPU copies are made as needed; F32/F16/BF16/I64/I32/U8/Bool kept)
// in name order, atomically.
void save_safetensors(const std::string& path,
                      const std::vector<std::pair<std::string, torch::Tensor>>& tensors,
                      const std::map<std::string, std::string>& metadata = {});

}  // namespace vecset::io
