// Image preprocessing for the DINOv2 condition (transformers BitImageProcessor, read from
// feature_extractor_dinov2/preprocessor_config.json), and the mapping of a 2-D edit mask onto the
// same patch grid.
//
// Pipeline: RGB (RGBA composited over white) as 8-bit -> resize so the shorter side is
// size.shortest_edge (longer side int(s * long / short)) with a PIL-compatible resampler ->
// centre crop (offset (H - h) // 2, (W - w) // 2) -> x * rescale_factor -> (x - mean) / std ->
// [1, 3, h, w] float32.
#pragma once

#include <torch/torch.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/image.h"
#include "model/config.h"

namespace vecset::model {

// 8-bit interleaved pixels, row-major (what PIL holds for mode "L"/"RGB"/"RGBA").
struct ImageU8 {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<uint8_t> data;  // height * width * channels

  ImageU8() = default;
  ImageU8(int w, int h, int c, uint8_t fill = 0)
      : width(w), height(h), channels(c), data(size_t(w) * h * c, fill) {}
  uint8_t& at(int x, int y, int ch) { return data[(size_t(y) * width + x) * channels + ch]; }
  uint8_t at(int x, int y, int ch) const { return data[(size_t(y) * width + x) * channels + ch]; }
};

// Float [0, 1] -> 8 bit with rounding (exact for images read from 8-bit files).
ImageU8 to_u8(const Image& image);
Image to_float(const ImageU8& image);

// PIL Image.resize((out_w, out_h), resample) on 8-bit data, reproduced bit for bit: separable
// filter (bicubic a = -0.5, support widened by the downscale factor), 22-bit fixed-point
// coefficients, horizontal pass first with uint8 rounding and clipping, then the vertical pass.
ImageU8 resize_pil(const ImageU8& image, int out_w, int out_h,
                   Resample resample = Resample::kBicubic);

// Where the pixels of an input image end up.
struct ProcessorGeometry {
  int in_w = 0, in_h = 0;
  int resized_w = 0, resized_h = 0;
  int crop_left = 0, crop_top = 0;  // crop origin in the resized image (negative: zero padding)
  int out_w = 0, out_h = 0;
};

class BitImageProcessor {
 public:
  explicit BitImageProcessor(BitImageProcessorConfig config = {});
  const BitImageProcessorConfig& config() const { return config_; }

  ProcessorGeometry geometry(int width, int height) const;

  // [1, 3, out_h, out_w] float32. 1-channel input is replicated to RGB; RGBA is composited over
  // white (in float, then rounded to 8 bit).
  torch::Tensor preprocess(const Image& image) const;
  torch::Tensor preprocess(const ImageU8& image) const;
  // The 8-bit RGB image after resize and crop (before rescale/normalise).
  ImageU8 resize_and_crop(const ImageU8& rgb) const;

 private:
  BitImageProcessorConfig config_;
};

// How a 2-D mask (same frame as the condition image) becomes per-patch weights.
enum class MaskMapping {
  // Through the processor's own resize and centre crop: patch (r, c) covers crop pixels
  // [p*c, p*(c+1)) x [p*r, p*(r+1)), i.e. a rectangle of the original frame; its weight is the
  // area-weighted mean of the mask over that rectangle. Aligned with what DINOv2 sees.
  kCropAligned,
  // VecSet-Edit's reference behaviour: the whole frame resized to grid_w x grid_h (PIL bicubic on
  // 8-bit) and divided by 255, ignoring the centre crop (misaligned by up to ~1 patch at borders).
  kFullFrame,
};

struct PatchMask {
  int grid_h = 0, grid_w = 0;
  torch::Tensor weights;   // [grid_h * grid_w] float32 in [0, 1], raster order (row-major)
  torch::Tensor selected;  // [grid_h * grid_w] bool: weights > threshold
  int64_t count() const { return selected.sum().item<int64_t>(); }
};

// `mask` is 1 channel (other channel counts: the mean of RGB, or alpha for RGBA via to_grey),
// values in [0, 1]. The grid is (crop size / patch_size) in each direction.
PatchMask map_mask_to_patches(const Image& mask, const BitImageProcessor& processor, int patch_size,
                              MaskMapping mapping = MaskMapping::kCropAligned,
                              float threshold = 0.5f);

}  // namespace vecset::model
