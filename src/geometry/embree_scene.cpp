#include "geometry/embree_scene.h"

#ifdef VECSET_HAVE_EMBREE

#include "core/error.h"

namespace vecset::geometry {

RTCDevice embree_device() {
  static RTCDevice device = [] {
    RTCDevice d = rtcNewDevice(nullptr);
    VECSET_CHECK(d != nullptr, ErrorCode::kRuntime, "Embree: cannot create a device (error ",
                 static_cast<int>(rtcGetDeviceError(nullptr)), ")");
    return d;
  }();
  return device;
}

RTCScene embree_triangle_scene(const Mesh& mesh, RTCBuildQuality quality, RTCSceneFlags flags,
                               const std::string& what) {
  RTCDevice device = embree_device();
  RTCScene scene = rtcNewScene(device);
  VECSET_CHECK(scene != nullptr, ErrorCode::kRuntime, what, ": Embree cannot create a scene");
  rtcSetSceneFlags(scene, flags);
  rtcSetSceneBuildQuality(scene, quality);
  RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(
      geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), mesh.vertices.size()));
  auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
      geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), mesh.faces.size()));
  if (!vb || !ib) {
    rtcReleaseGeometry(geom);
    rtcReleaseScene(scene);
    fail(ErrorCode::kRuntime, what, ": Embree cannot allocate geometry buffers for ",
         mesh.vertices.size(), " vertices and ", mesh.faces.size(), " faces");
  }
  for (size_t i = 0; i < mesh.vertices.size(); ++i)
    for (int a = 0; a < 3; ++a) vb[3 * i + a] = mesh.vertices[i][a];
  for (size_t f = 0; f < mesh.faces.size(); ++f)
    for (int a = 0; a < 3; ++a) ib[3 * f + a] = static_cast<unsigned>(mesh.faces[f][a]);
  rtcCommitGeometry(geom);
  rtcAttachGeometry(scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(scene);
  const RTCError err = rtcGetDeviceError(device);
  if (err != RTC_ERROR_NONE) {
    rtcReleaseScene(scene);
    fail(ErrorCode::kRuntime, what, ": Embree scene build failed (error ", static_cast<int>(err),
         ")");
  }
  return scene;
}

}  // namespace vecset::geometry

#endif  // VECSET_HAVE_EMBREE
