// Toy edit cases for the benchmark: a source shape, one part edit, and everything an editing
// method and its evaluation need, written as a versioned folder (docs/toy-cases.md):
//   case.json            "format": "vecset-toy-case/1", the file names, camera, part table, edit,
//                        edit region (box), analytic source/target shapes
//   source.glb           source mesh with vertex colours (benchmark frame, see below)
//   target.glb           the true edited mesh
//   edit_region.glb      closed box mesh of the edit region
//   source_view.png      I_S: the source rendered from the case camera
//   edited_view.png      I_E: the target rendered from the SAME camera
//   mask.png             2-D edit mask: pixels where I_S and I_E differ, dilated
//   region_mask.png      silhouette of the edit-region box from the camera
//   labels.json          per-vertex part ids of source.glb and target.glb (ids of the part table)
//   visual.png           I_S | I_E | mask overlay, for inspection
//
// Frames: meshes, the edit region box and the camera are in the BENCHMARK frame (like
// Edit3D-Bench meshes): the model frame divided by `model_scale` = 2, so shapes lie in
// [-0.45, 0.45]^3; an editing method multiplies by 2 to reach the model frame (VecSet-Edit's
// --scale 2.0). The analytic shapes in case.json ("source_shape", "target_shape") are in the model
// frame.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/image.h"
#include "geometry/mesh.h"
#include "io/mesh_io.h"
#include "toy/view.h"
#include "toy/world.h"

namespace vecset::toy {

constexpr const char* kToyCaseFormat = "vecset-toy-case/1";
constexpr const char* kToyCaseIndexFormat = "vecset-toy-cases/1";
constexpr float kModelScale = 2.f;  // model frame = benchmark frame * 2

struct CaseOptions {
  int mesh_resolution = 128;  // dual-contouring grid of the source/target meshes
  View view;                  // model-frame camera (front, orthographic, [-1, 1]^2)
  int image_size = 64;        // overrides view.width/height
  ViewOptions render;
  float mask_threshold = 0.02f;  // a pixel differs when any channel differs by more than this
  int mask_dilate = 2;           // mask dilation radius in pixels (square)
  int min_mask_pixels = 6;       // edits whose difference covers fewer pixels are redrawn
  int max_attempts = 24;         // edit draws per case before giving up
  EditOptions edit;
  WorldOptions world;
};

struct CasePart {
  int id = 0;
  std::string name;
  Vec3 color{0, 0, 0};
  bool in_source = false, in_target = false, changed = false;
};

struct ToyCase {
  std::string name;  // folder name: "toy_<seed>"
  uint64_t seed = 0;
  Shape source;                 // model frame
  EditResult edit;              // target shape, region (model frame), changed parts, description
  std::vector<CasePart> parts;  // source parts in order, then parts only in the target
  View view;                    // benchmark frame (the model-frame view scaled by 1 / model_scale)
  geometry::Mesh source_mesh, target_mesh, region_mesh;  // benchmark frame
  std::vector<int> source_labels, target_labels;         // per vertex: CasePart id
  Image source_view, edited_view;                        // RGB
  Image mask, region_mask;                               // 1 channel, 0 or 1
  float mask_threshold = 0.02f;                          // how `mask` was made (difference_mask)
  int mask_dilate = 2;
  OrientedBox region() const;  // the edit region in the benchmark frame
};

// Builds the case of `seed` (source = generate_shape(seed, options.world)). Edits are drawn with
// random_edit(source, mix_seed(seed, attempt)) until one changes at least min_mask_pixels pixels.
ToyCase make_toy_case(uint64_t seed, const CaseOptions& options = {});

// The 2-D mask: max-channel |a - b| > threshold, dilated by `dilate` pixels (square window).
Image difference_mask(const Image& a, const Image& b, float threshold, int dilate);
// A 0/1 mask (1 channel) dilated by `radius` pixels (square window); radius <= 0: unchanged.
Image dilate_square(const Image& mask, int radius);

void write_toy_case(const ToyCase& c, const std::string& dir);
// How the toy world writes its meshes: marked as toy-world objects (io::toy_world_mark) with the
// case's seed and family and the mesh's role ("source", "target", "edit_region", "scene"), so that
// a toy model's notice is kept for inputs from elsewhere.
io::GlbWriteOptions toy_glb_options(const ToyCase& c, const std::string& role);
// Reads a case folder written by write_toy_case (checks the format string and every file).
ToyCase read_toy_case(const std::string& dir);

// Writes cases for seeds seed_base .. seed_base + count - 1 into dir/toy_<seed>/ and an index
// dir/cases.json ("format": "vecset-toy-cases/1"). Returns the case folder names. Warns when the
// seeds overlap the training range [0, kTrainSeedEnd).
std::vector<std::string> make_toy_cases(uint64_t seed_base, int count, const std::string& dir,
                                        const CaseOptions& options = {});
// Case folder names listed in dir/cases.json.
std::vector<std::string> list_toy_cases(const std::string& dir);

}  // namespace vecset::toy
