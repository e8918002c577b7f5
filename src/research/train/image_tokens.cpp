#include "train/image_tokens.h"

#include <ATen/CPUGeneratorImpl.h>

#include <cmath>

#include "core/error.h"
#include "toy/rng.h"

namespace vecset::train {

torch::Tensor project_to_patches(const torch::Tensor& points, const model::ProcessorGeometry& geo,
                                 int image_size, int patch) {
  VECSET_CHECK(points.size(-1) == 3, ErrorCode::kShape,
               "project_to_patches: expected [.., 3], got ", points.sizes());
  auto p = points.to(torch::kFloat64);
  auto u = (p.select(-1, 0) + 1.0) * 0.5 * image_size;  // image x = world +X
  auto v = (1.0 - p.select(-1, 1)) * 0.5 * image_size;  // image y down = world -Y
  auto ru = u * (double(geo.resized_w) / geo.in_w) - geo.crop_left;
  auto rv = v * (double(geo.resized_h) / geo.in_h) - geo.crop_top;
  return torch::stack({ru / patch, rv / patch}, -1).to(torch::kFloat32);
}

torch::Tensor patch_cells(const torch::Tensor& uv, int64_t grid_w, int64_t grid_h) {
  auto c = uv.select(-1, 0).floor().clamp(0, double(grid_w - 1));
  auto r = uv.select(-1, 1).floor().clamp(0, double(grid_h - 1));
  return torch::stack({c, r}, -1).to(torch::kInt64);
}

torch::Tensor sincos_position_table(int64_t grid, int64_t dim) {
  VECSET_CHECK(grid > 0 && dim % 4 == 0 && dim > 0, ErrorCode::kUsage,
               "sincos_position_table: dim must be a positive multiple of 4, got ", dim);
  const int64_t quarter = dim / 4;
  // Frequencies 1 / 10000^(i / quarter), as in the usual 1-D sin-cos table.
  auto omega = 1.0 / torch::pow(10000.0, torch::arange(quarter, torch::kFloat64) / double(quarter));
  auto pos = torch::arange(grid, torch::kFloat64);
  auto ang = pos.unsqueeze(1) * omega.unsqueeze(0);               // [g, quarter]
  auto axis = torch::cat({torch::sin(ang), torch::cos(ang)}, 1);  // [g, dim / 2]
  auto col = axis.unsqueeze(0).expand({grid, grid, dim / 2});     // [row, col, .] by column
  auto row = axis.unsqueeze(1).expand({grid, grid, dim / 2});     // by row
  auto patches = torch::cat({col, row}, 2).reshape({grid * grid, dim});
  auto table = torch::cat({torch::zeros({1, dim}, torch::kFloat64), patches}, 0);
  return table.unsqueeze(0).to(torch::kFloat32);
}

torch::Tensor permute_patches(const torch::Tensor& pixels, int64_t patch, uint64_t seed) {
  VECSET_CHECK(pixels.dim() == 4 && pixels.size(2) % patch == 0 && pixels.size(3) % patch == 0,
               ErrorCode::kShape, "permute_patches: expected [B, C, H, W] with H, W multiples of ",
               patch, ", got ", pixels.sizes());
  const int64_t B = pixels.size(0), C = pixels.size(1), gh = pixels.size(2) / patch,
                gw = pixels.size(3) / patch;
  auto gen = at::detail::createCPUGenerator(toy::mix64(seed));
  auto perm = torch::randperm(gh * gw, gen, torch::kInt64);
  // [B, C, gh, p, gw, p] -> tiles [B, gh*gw, C, p, p]
  auto tiles = pixels.reshape({B, C, gh, patch, gw, patch})
                   .permute({0, 2, 4, 1, 3, 5})
                   .reshape({B, gh * gw, C, patch, patch});
  auto moved = tiles.index_select(1, perm);
  return moved.reshape({B, gh, gw, C, patch, patch})
      .permute({0, 3, 1, 4, 2, 5})
      .reshape(pixels.sizes())
      .contiguous();
}

torch::Tensor patch_targets(const torch::Tensor& uv, int64_t grid_w, int64_t grid_h, double std) {
  VECSET_CHECK(std > 0, ErrorCode::kUsage, "patch_targets: std must be > 0, got ", std);
  auto cx = torch::arange(grid_w, torch::kFloat32) + 0.5f;  // patch centres
  auto cy = torch::arange(grid_h, torch::kFloat32) + 0.5f;
  auto centres_x = cx.repeat({grid_h});  // row-major: column varies fastest
  auto centres_y = cy.repeat_interleave(grid_w);
  auto du = uv.select(-1, 0).unsqueeze(-1) - centres_x;  // [.., P]
  auto dv = uv.select(-1, 1).unsqueeze(-1) - centres_y;
  auto logits = -(du * du + dv * dv) / float(2 * std * std);
  return torch::softmax(logits, -1);
}

}  // namespace vecset::train
