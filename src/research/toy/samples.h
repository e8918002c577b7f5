// Training samples of the toy world in the form the VecSet models see:
//  - surface points with outward unit normals ([S, 6], the VAE encoder input),
//  - SDF samples near the surface (Gaussian offsets of surface points, several sigmas) and uniform
//    in [-1, 1]^3, with their signed distances,
//  - a condition image: the front view (orthographic from +Z, +Y up), white background, part
//    colours with flat Lambert shading, the object centred (it is fitted to [-0.9, 0.9]^3).
//
// Surface points: area-weighted samples of the dual-contouring mesh of the analytic SDF (toy/
// mesher.h), each then Newton-projected onto the exact zero set (|sdf| < 1e-5 after projection;
// points that do not converge are redrawn); normals are the analytic SDF gradients there.
//
// Signs: sdf values are NEGATIVE INSIDE (the usual SDF convention). The VecSet decoder's field is
// positive inside: the training target is model_field = -sdf (see model_field()).
//
// Determinism: a sample depends only on (shape seed, draw index, options): the shape comes from
// generate_shape(shape_seed) and the point draws from a stream seeded by mix_seed(shape_seed,
// draw). Different draw indices give different points of the same shape.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <vector>

#include "core/image.h"
#include "geometry/mesh.h"
#include "toy/view.h"
#include "toy/world.h"

namespace vecset::toy {

struct SampleOptions {
  int surface_points = 8192;
  int near_points = 8192;  // split evenly over the sigmas
  std::vector<float> near_sigmas = {0.005f, 0.02f, 0.05f};
  int uniform_points = 8192;  // uniform in [-uniform_bound, uniform_bound]^3
  float uniform_bound = 1.f;
  int mesh_resolution = 64;  // grid of the mesh behind surface sampling
  bool image = true;         // render the condition image
  int image_size = 64;       // overrides view.width/height
  View view;                 // default: front, orthographic, [-1, 1]^2
  ViewOptions render;
};

struct TrainingSample {
  uint64_t shape_seed = 0;
  int draw = 0;
  std::string family;
  std::vector<std::string> part_names;
  torch::Tensor surface;         // [S, 6] float32: xyz, unit outward normal
  torch::Tensor surface_part;    // [S] int64: index into part_names
  torch::Tensor near_points;     // [Q, 3] float32
  torch::Tensor near_sdf;        // [Q] float32, negative inside
  torch::Tensor uniform_points;  // [U, 3] float32
  torch::Tensor uniform_sdf;     // [U] float32, negative inside
  Image image;                   // RGB condition image (empty when options.image is false)
};

// The shape generate_shape(shape_seed, world), sampled with draw index `draw`.
TrainingSample make_training_sample(uint64_t shape_seed, int draw = 0,
                                    const SampleOptions& options = {},
                                    const WorldOptions& world = {});
// Any shape (e.g. an edited one); `draw_seed` seeds the point draws.
TrainingSample sample_shape(const Shape& shape, uint64_t draw_seed,
                            const SampleOptions& options = {});

// Area-weighted points on the shape's exact surface with normals and part ids (see the header
// comment). `mesh` is the shape's mesh (mesh_shape).
void sample_surface(const Shape& shape, const geometry::Mesh& mesh, int count, uint64_t seed,
                    std::vector<Vec3>* points, std::vector<Vec3>* normals, std::vector<int>* parts);

// Signed distances (negative inside) of points [N, 3] -> [N] (float32, on the CPU).
torch::Tensor shape_sdf(const Shape& shape, const torch::Tensor& points);
// The VecSet field convention (positive inside): -sdf.
inline torch::Tensor model_field(const torch::Tensor& sdf) {
  return -sdf;
}

// The condition image of a shape (mesh at `mesh_resolution`, front camera).
Image condition_image(const Shape& shape, const SampleOptions& options = {});

// A picture sheet of the shapes of seeds seed .. seed + count - 1, `cols` per row; each cell is the
// front view over a three-quarter view (azimuth 35, elevation 20), `size` pixels wide.
Image shape_sheet(uint64_t seed, int count, int cols, int size, const WorldOptions& world = {},
                  int mesh_resolution = 96);

// Image [H, W, C] in [0, 1] -> float tensor [C, H, W].
torch::Tensor image_to_tensor(const Image& image);

}  // namespace vecset::toy
