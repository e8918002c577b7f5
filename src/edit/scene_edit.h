// Editing objects inside a scene (the paper's multi-object use): which objects a scene view's mask
// picks, and the scene's edited view and mask carried into one object's own view, so that each
// picked object is edited alone in its own frame (docs/scenes.md).
//
// Carrying a view: every pixel of the object's view (its model camera, placed about the object
// seen from the scene camera's side) casts its ray onto the plane through the object's centre
// that faces that camera; the point found there is projected into the scene view, whose edited
// pixel (bilinear) and mask pixel (nearest) it takes. When both cameras are orthographic and look
// the same way (the scene camera is orthographic: every object is seen along its axis), this is
// exactly a crop and resample of the scene view about the object; with a perspective scene camera
// it is the plane's homography, exact at the object's centre depth. Only the scene's pixels that
// see the object itself or nothing are carried (masked or not): where the scene view shows
// another object (a neighbour in the crop, an occluder), or nothing of the scene view lies, the
// object's own source view, rendered from the object alone, takes their place, so that other
// objects never reach its edit; the carried mask is the scene mask on the carried pixels.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "core/image.h"
#include "geometry/mesh.h"
#include "render/camera.h"

namespace vecset::edit {

// One object of a scene view: its visible pixels, those the mask covers, and whether it is edited.
struct ScenePick {
  int id = -1;
  int64_t visible_pixels = 0;
  int64_t masked_pixels = 0;
  double share = 0.0;      // masked / visible (0 when not visible)
  double mask_part = 0.0;  // masked / the mask's pixels on any object
  bool picked = false;
  bool by_most_pixels = false;  // picked as the object under most of the mask (no share reached)
};

// For ids 0 .. count - 1 of an object-id render (w * h, -1: nothing) and a mask of the same size
// (> 0.5: masked): an object is picked when the mask covers at least `min_share` of its visible
// pixels and it holds at least kMinMaskPart of the mask's pixels on objects (so that a brush
// stroke that spills over a neighbour or a thin ground strip does not edit it); when no object
// qualifies, the object with the most masked pixels is picked (a small edit of one object; ties:
// the first), and none when the mask covers no object. kUsage for a share outside (0, 1] or for
// sizes that do not agree.
constexpr double kMinMaskPart = 0.1;
std::vector<ScenePick> pick_objects(const std::vector<int>& ids, int w, int h, const Image& mask,
                                    int count, double min_share);

// The side from which `camera` sees `point`: (azimuth, elevation) in degrees of the orbit
// convention (render/camera.h) for the direction from the point to the eye; an orthographic
// camera sees every point along its own axis.
std::pair<float, float> view_angles_of(const render::Camera& camera, const geometry::Vec3& point);

struct CarriedView {
  Image edited_view;  // RGB, the object camera's size
  Image mask;         // 1 channel, 0 or 1
  int64_t mask_pixels = 0;
};

// A scene view (RGB or RGBA, the scene camera's size; the edited view, or the source view with an
// empty mask), its mask (1 channel, same size, or empty: none) and object-id render carried into
// the view of object `id` through `object_camera` (see above), with `object_source` (RGB, the
// object camera's size) where the scene view shows another object or nothing of it lies. kUsage
// for sizes that do not agree.
CarriedView carry_view(const render::Camera& scene_camera, const std::vector<int>& scene_ids,
                       const Image& scene_edited, const Image& scene_mask, int id,
                       const render::Camera& object_camera, const geometry::Vec3& centre,
                       const Image& object_source);

}  // namespace vecset::edit
