// Which object each pixel sees, for scenes of several meshes (the objects of a glTF scene placed
// in one frame): an id image and, per object, how much of what is visible of it a mask covers.
#pragma once

#include <map>
#include <utility>
#include <vector>

#include "geometry/mesh.h"
#include "render/camera.h"

namespace vecset::render {

// camera.width * camera.height ids, row-major: for each pixel, the id (the int of its pair) of the
// object whose surface the ray through the pixel centre, camera.ray(x + 0.5, y + 0.5), hits first;
// -1 where it hits nothing (ids are meant to be >= 0; objects may share one). Triangles are
// two-sided (render/raycast.h); where two objects' surfaces meet at the same distance either may
// win. kUsage for a camera of no pixels, kInvalidInput (naming the object) for an invalid mesh.
std::vector<int> render_object_ids(const std::vector<std::pair<int, geometry::Mesh>>& objects,
                                   const Camera& camera);

// For every id >= 0 in `ids` (w * h, row-major): the share of its pixels where mask > 0.5 (mask:
// w * h values in [0, 1]). kUsage when the sizes do not match.
std::map<int, double> visible_share_in_mask(const std::vector<int>& ids, int w, int h,
                                            const std::vector<float>& mask);

}  // namespace vecset::render
