// Toy scene cases (docs/scenes.md): two to four toy edit cases' source objects side by side on a
// ground plane, one of them edited by its own case's edit, seen from the front through one
// orthographic camera of the whole scene, with the truth of every object.
//
// Layout (benchmark frame, as the cases): object j of n at x = (j - (n - 1) / 2) * spacing, its
// node's matrix that translation and its mesh the case's source mesh (centred, within +-0.45);
// the ground is a thin grey box under them (top at y = -0.47). The view: azimuth 0, elevation 0,
// orthographic at the cases' own distance, 1.2 units high, pixels_per_unit per unit (the cases'
// 64 px views show 1 unit), so each object is seen at its own case's resolution. The edited view
// is the scene with the edited object's target mesh; the mask is the cases' difference mask of the
// two scene views (toy/cases.h difference_mask, the cases' threshold and dilation).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/image.h"
#include "geometry/mesh.h"
#include "toy/cases.h"
#include "toy/view.h"

namespace vecset::toy {

constexpr const char* kToySceneFormat = "vecset-toy-scene/1";

struct SceneCaseOptions {
  int min_objects = 2;
  int max_objects = 4;
  float spacing = 1.f;
  int pixels_per_unit = 64;
  CaseOptions object;  // each object's case
};

struct ToySceneObject {
  std::string name;  // "object_<j>" (its node's name)
  ToyCase c;         // its case (benchmark frame, centred)
  float offset_x = 0.f;
};

struct ToyScene {
  std::string name;  // "scene_<seed>"
  uint64_t seed = 0;
  std::vector<ToySceneObject> objects;
  int edited = 0;  // the object whose case's edit the edited view shows
  geometry::Mesh ground;
  View view;  // benchmark frame
  Image source_view, edited_view, mask;
  // The scene as world meshes (the objects at their offsets, then the ground), with the edited
  // object's target instead of its source when `target`.
  std::vector<geometry::Mesh> world_meshes(bool target = false) const;
};

// The scene of `seed`: n = min + seed-drawn count objects, object j the case of
// mix_seed(seed, j), the edited object drawn from the seed.
ToyScene make_toy_scene(uint64_t seed, const SceneCaseOptions& options = {});

// Writes dir/: scene.glb (nodes object_0.., ground), target_scene.glb (the edited object's target
// in its node), source_view.png, edited_view.png, mask.png, scene.json (format, seed, camera,
// objects with their offsets and case folders, the edited one) and object_<j>/ (its toy case).
void write_toy_scene(const ToyScene& scene, const std::string& dir);

}  // namespace vecset::toy
