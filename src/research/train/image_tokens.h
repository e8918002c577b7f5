// The condition image's patch grid as the trainers and the evaluation see it:
//
//   project_to_patches(points, geometry, image_size, patch)  where a model-frame point [.., 3]
//       lands on the processed image's patch grid (front orthographic view: image x = +X, image
//       y down = -Y), in patch units [.., 2] = (column, row), continuous (patch c spans [c, c+1))
//   patch_cells(uv, grid_w, grid_h)        the patch (column, row) containing each projection,
//                                          clamped to the grid: int64 [.., 2]
//   sincos_position_table(grid, dim)       a 2-D sin-cos table [1, 1 + grid^2, dim] in the DINOv2
//                                          layout (row 0 the CLS entry, zero; then row-major
//                                          patches); half the channels encode the column, half
//                                          the row, each as sin | cos of geometric frequencies
//   permute_patches(pixels, patch, seed)   the same images [B, 3, H, W] with their patch tiles
//                                          moved by one random permutation (contents kept,
//                                          layout destroyed): the "position" control
//   patch_targets(uv, grid_w, grid_h, std) per token a distribution over the grid's patches
//                                          [.., grid_w * grid_h]: a Gaussian of `std` patches
//                                          around the projection, normalised
#pragma once

#include <torch/torch.h>

#include <cstdint>

#include "model/image_processor.h"

namespace vecset::train {

torch::Tensor project_to_patches(const torch::Tensor& points, const model::ProcessorGeometry& geo,
                                 int image_size, int patch);
torch::Tensor patch_cells(const torch::Tensor& uv, int64_t grid_w, int64_t grid_h);
torch::Tensor sincos_position_table(int64_t grid, int64_t dim);
torch::Tensor permute_patches(const torch::Tensor& pixels, int64_t patch, uint64_t seed);
torch::Tensor patch_targets(const torch::Tensor& uv, int64_t grid_w, int64_t grid_h, double std);

}  // namespace vecset::train
