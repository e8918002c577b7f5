// Measuring how well a bake preserves the source's appearance: masked PSNR/SSIM (the
// Edit3D-Bench recipe of geometry::masked_psnr / masked_ssim) between renders of the baked mesh
// and of the source over the 16 benchmark views, on the pixels outside the edit masks (all pixels
// when no masks are given). Both meshes are rendered with the same renderer and lighting,
// composited on grey 127/255 at `size` x `size`. Also a re-meshing function for round-trip figures:
// marching cubes of a mesh's own signed distance.
#pragma once

#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/image.h"
#include "geometry/mesh.h"

namespace vecset::texture {

struct PreservationOptions {
  int size = 512;
  int supersample = 2;
  bool shading = true;
  // Optional 16 masks (1 channel, any size: resized nearest-neighbour); set = edited pixels.
  const std::vector<Image>* masks = nullptr;
};

struct PreservationMetrics {
  double psnr_masked = 0;  // mean over the views with a finite PSNR
  double ssim_masked = 0;  // mean over the views with included pixels
  int views = 0;
  std::vector<std::optional<double>> psnr, ssim;  // per view
  nlohmann::json to_json() const;
};

PreservationMetrics measure_preservation(const geometry::Mesh& baked, const geometry::Mesh& source,
                                         const PreservationOptions& options = {});

// Marching cubes (coarse-to-fine, geometry::extract_mesh) of the signed distance to `mesh`
// (positive inside; the sign from the closest face's normal, or from a ray-parity vote where the
// closest point lies on an edge or vertex) over the mesh's bounding cube grown by `margin` of its
// size, with `cells` cells per axis at the finest level (a multiple of 4). The result has no
// colours.
geometry::Mesh remesh_signed_distance(const geometry::Mesh& mesh, int cells, float margin = 0.05f);

}  // namespace vecset::texture
