// Cameras: perspective or orthographic, looking at a target, in the mesh's own frame (glTF:
// right-handed, +Y up, object front facing +Z).
//
// Orbit convention (orbit_camera): the eye sits at
//   target + distance * (cos(el) sin(az), sin(el), cos(el) cos(az)),
// so azimuth 0 puts the camera on +Z (the front view), azimuth 90 on +X, azimuth 180 on -Z, and a
// positive elevation raises it towards +Y. Up is +Y.
//
// Edit3D-Bench agreement: the benchmark renders with Blender (bpy-renderer) cameras at
// (r cos(el) cos(a), r cos(el) sin(a), r sin(el)) in Blender's Z-up frame, where a glTF point
// (x, y, z) imports as (x, -z, y). A benchmark azimuth a is therefore our azimuth a + 90: its
// list {0, 45, ..., 315} - 90 is our {0, 45, ..., 315}, and its front view (a = -90) is our 0.
// The benchmark camera: distance 1.8, fov 49.13 degrees (35 mm lens on a 32 mm sensor), 1024^2.
//
// Image convention: pixel (x, y) covers [x, x + 1) x [y, y + 1), x to the right, y downwards; its
// centre is (x + 0.5, y + 0.5). The field of view is the full vertical angle (for square images,
// also the horizontal one, as in Blender's automatic sensor fit). Orthographic cameras show
// [-ortho_half * aspect, ortho_half * aspect] x [-ortho_half, ortho_half] around the target.
#pragma once

#include <vector>

#include "geometry/mesh.h"

namespace vecset::render {

using geometry::Vec3;

struct Ray {
  Vec3 origin;
  Vec3 dir;  // unit length
};

struct Camera {
  Vec3 eye{0, 0, 1.8f};
  Vec3 target{0, 0, 0};
  Vec3 up{0, 1, 0};
  float fov_deg = 49.13f;  // perspective: full vertical angle
  bool orthographic = false;
  float ortho_half = 0.55f;  // orthographic: half height of the view in world units
  int width = 1024;
  int height = 1024;

  // Orthonormal view basis: forward (eye -> target), right, and the up actually used.
  Vec3 forward() const;
  Vec3 right() const;
  Vec3 true_up() const;
  // The ray through image point (px, py) in pixel units (pixel centres at +0.5).
  Ray ray(float px, float py) const;
  // Image position (px, py) and view depth (distance along forward) of a world point.
  Vec3 project(const Vec3& p) const;
  // View depth of a point at parameter t along ray(px, py).
  float depth_along(const Ray& r, float t) const { return t * r.dir.dot(forward()); }
};

// A camera on a sphere around `target` (see the orbit convention above). Angles in degrees.
Camera orbit_camera(float azimuth_deg, float elevation_deg, float distance, float fov_deg,
                    int width, int height, const Vec3& target = Vec3(0, 0, 0));
// Orthographic variant: same placement, `ortho_half` = half height of the view.
Camera ortho_camera(float azimuth_deg, float elevation_deg, float distance, float ortho_half,
                    int width, int height, const Vec3& target = Vec3(0, 0, 0));

// The camera a model's condition images come from, stated in the model frame (+Y up, front +Z,
// the object fitted into the +-1 box as the edit frames it): the front camera at `distance` on
// +Z looking at the origin. A model folder states it in vecset_defaults.json ("camera");
// TripoSG's default is Edit3D-Bench's camera (distance 1.8 at the benchmark's x0.5 scale, so 3.6
// in the model frame, fov 49.13 degrees). vecset-tiny: orthographic, [-1, 1]^2, 64 px.
struct ModelCamera {
  bool orthographic = false;
  float distance = 3.6f;   // model frame
  float fov_deg = 49.13f;  // perspective: full vertical angle
  float ortho_half = 1.f;  // orthographic: half height of the view, model frame
  int image_size = 512;    // the size its views are rendered at unless asked otherwise
  Vec3 background{1, 1, 1};
  bool operator==(const ModelCamera& o) const {
    return orthographic == o.orthographic && distance == o.distance && fov_deg == o.fov_deg &&
           ortho_half == o.ortho_half && image_size == o.image_size && background == o.background;
  }
};

// Edit3D-Bench camera constants.
constexpr float kBenchDistance = 1.8f;
constexpr float kBenchFovDeg = 49.13f;
constexpr float kBenchElevationDeg = 15.f;
constexpr int kBenchSize = 1024;

// The benchmark camera at an azimuth/elevation of ours (2d_render.png: azimuth 0, elevation 15).
Camera benchmark_camera(float azimuth_deg = 0.f, float elevation_deg = kBenchElevationDeg,
                        int size = kBenchSize);
// The 16 evaluation views of Edit3D-Bench in file order render_0000 .. render_0015: elevation 15
// for views 0-7 and 30 for views 8-15, azimuths 0, 45, ..., 315 (ours) within each elevation.
std::vector<Camera> benchmark_views(int size = kBenchSize);

}  // namespace vecset::render
