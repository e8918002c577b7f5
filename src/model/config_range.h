// Ranges of the integer fields of model configs, checked before any module is built: a config
// that asks for 10^6 layers is refused with the field's name instead of building them.
#pragma once

#include <cstdint>
#include <string>

#include "core/error.h"

namespace vecset::model {

// Far above every released VecSet, TripoSG and DINOv2 config (21 DiT layers of width 2048, 24
// DINOv2 layers of 1024, 16 VAE layers of 1024), far below what would not fit in memory.
constexpr int64_t kMaxConfigLayers = 512;
constexpr int64_t kMaxConfigWidth = 16384;
constexpr int64_t kMaxConfigHeads = 1024;
// The side of an image a config resizes or crops to (DINOv2 reads 224-518).
constexpr int64_t kMaxConfigImageSide = 8192;

inline void check_config_range(int64_t value, const char* key, int64_t lo, int64_t hi,
                               const std::string& what) {
  VECSET_CHECK(value >= lo && value <= hi, ErrorCode::kCorrupt, what, ": config field \"", key,
               "\" is ", value, "; expected ", lo, " to ", hi);
}

}  // namespace vecset::model
