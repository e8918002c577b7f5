// The Edit3D-Bench metrics (VoxHammer Edit3D-Bench/eval_modules), reimplemented:
//
// * CD (unedited region): for each of the two meshes, 20,480 area-uniform surface samples
//   (geometry::sample_surface; the reference is unseeded, here a seed is given), the samples
//   inside the edit-region volume removed (inside_volume), Open3D-style voxel downsampling at
//   0.01 (voxel_downsample), then chamfer_distance = 0.5 * (mean_i min_j |a_i - b_j| +
//   mean_j min_i |b_j - a_i|), plain Euclidean (not squared), exact nearest neighbours (nanoflann
//   KD-tree). No normalisation or alignment.
// * PSNR (M) and SSIM (M) of renders: pixels where the mask is 0 are included (the unedited
//   region, background included). The images are expected already composited on grey
//   (127/255) and resized to 512 x 512 by the caller (mask resized nearest-neighbour).
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "core/image.h"
#include "geometry/closest_point.h"
#include "geometry/mesh.h"

namespace vecset::geometry {

// Open3D PointCloud::VoxelDownSample: voxel index = floor((p - (min_bound - voxel/2)) / voxel)
// with min_bound the componentwise minimum of the points; each occupied voxel yields the mean
// of its points. Output sorted by voxel index (x, then y, then z) for determinism; Open3D's order
// differs, which no metric here depends on. voxel <= 0 returns the points unchanged.
std::vector<Vec3> voxel_downsample(const std::vector<Vec3>& points, float voxel);

// For each query point, the Euclidean distance to its nearest neighbour in `reference` (exact,
// nanoflann KD-tree; parallel over queries). Optionally the index of that neighbour.
std::vector<float> nearest_distances(const std::vector<Vec3>& reference,
                                     const std::vector<Vec3>& queries,
                                     std::vector<int>* indices = nullptr);

// 0.5 * (mean NN distance a->b + mean NN distance b->a). Throws kInvalidInput when either set is
// empty.
double chamfer_distance(const std::vector<Vec3>& a, const std::vector<Vec3>& b);

// Inside test against a volume mesh, defined by the generalized winding number (Jacobson et al.
// 2013): w(p) = sum over faces of the signed solid angle / 4 pi; inside when |w| >= 0.5 (either
// face orientation). Robust to holes and self-intersections. Points outside the volume's bounding
// box are outside. Fast path for closed meshes (is_closed): the parity of the crossings of one
// ray (BVH, O(log F)), equal to the winding test unless the mesh intersects itself; rays that
// graze an edge or vertex fall back to the winding number (O(F)). Parallel over points.
std::vector<uint8_t> inside_volume(const Mesh& volume, const std::vector<Vec3>& points);
double winding_number(const Mesh& volume, const Vec3& p);
// Every edge (vertices welded by exact position) shared by an even, non-zero number of faces.
bool is_closed(const Mesh& mesh);

struct BenchChamferOptions {
  int64_t samples = 20480;  // per mesh
  float voxel = 0.01f;      // Open3D voxel_down_sample size; <= 0 skips downsampling
  uint64_t seed = 0;        // the source mesh uses seed, the edited mesh seed + 1
};

struct BenchChamfer {
  double chamfer = 0;        // NaN when a side has no points left outside the edit region
  size_t source_points = 0;  // after edit-region removal and downsampling
  size_t edited_points = 0;
};

// CD of the unedited region between source and edited meshes; `edit_region` may be null (no
// removal).
BenchChamfer bench_chamfer(const Mesh& source, const Mesh& edited, const Mesh* edit_region,
                           const BenchChamferOptions& options = {});

// Masked PSNR on the 0-255 scale: MSE = mean over included pixels of the per-pixel mean over
// channels of (255 a - 255 b)^2; PSNR = 20 log10(255 / sqrt(MSE)). A pixel is included where the
// mask (1 channel; nullptr: all pixels) is 0 (exactly, i.e. below 0.5/255). Returns nullopt when
// MSE is 0 (the benchmark skips such images) or no pixel is included. Images must match in size
// and channel count; the mask in size.
std::optional<double> masked_psnr(const Image& a, const Image& b, const Image* mask);

// Masked SSIM on [0, 1] images: Gaussian window 11 x 11, sigma 1.5 (normalised), zero padding
// (same-size maps, as a grouped conv2d with padding 5), C1 = 0.01^2, C2 = 0.03^2; the SSIM map is
// averaged over channels, then over included pixels (mask == 0). nullopt when no pixel is included.
std::optional<double> masked_ssim(const Image& a, const Image& b, const Image* mask);

}  // namespace vecset::geometry
