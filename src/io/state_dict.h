// Strict state-dict loading: every missing, unexpected or mis-shaped key is reported by name and the
// load fails. Modules register parameters under exactly the checkpoint's key names, so no renaming
// happens here.
#pragma once

#include <torch/torch.h>

#include <string>
#include <utility>
#include <vector>

#include "io/safetensors.h"

namespace vecset::io {

struct KeyShape {
  std::string name;
  std::vector<int64_t> shape;
};

// Parameters and buffers of `module` in registration order, with their shapes.
std::vector<KeyShape> state_dict_shapes(const torch::nn::Module& module);
int64_t count_parameters(const torch::nn::Module& module);

// Copies tensors named `prefix + key` from `file` into the module (converted to each parameter's
// dtype and device). Throws kCorrupt listing every problem when any key is missing, unexpected
// (present in the file under `prefix` but not in the module) or of another shape.
void load_state_dict_strict(torch::nn::Module& module, const SafeTensors& file,
                            const std::string& prefix = "");

// The state dict as (name, tensor) pairs, ready for save_safetensors.
std::vector<std::pair<std::string, torch::Tensor>> state_dict(const torch::nn::Module& module);

std::string shape_str(const std::vector<int64_t>& shape);

}  // namespace vecset::io
