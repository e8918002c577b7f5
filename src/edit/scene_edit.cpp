#include "edit/scene_edit.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace vecset::edit {

std::vector<ScenePick> pick_objects(const std::vector<int>& ids, int w, int h, const Image& mask,
                                    int count, double min_share) {
  VECSET_CHECK(min_share > 0.0 && min_share <= 1.0, ErrorCode::kUsage,
               "min_share: expected a share of an object's visible pixels in (0, 1], got ",
               min_share);
  VECSET_CHECK(w > 0 && h > 0 && ids.size() == size_t(w) * h, ErrorCode::kUsage,
               "pick_objects: ", ids.size(), " ids for a ", w, " x ", h, " view");
  VECSET_CHECK(mask.width == w && mask.height == h && mask.channels == 1, ErrorCode::kUsage,
               "pick_objects: the mask is ", mask.width, " x ", mask.height, " x ", mask.channels,
               ", the id render ", w, " x ", h, " x 1");
  std::vector<ScenePick> picks(std::max(count, 0));
  for (int i = 0; i < count; ++i) picks[i].id = i;
  for (size_t p = 0; p < ids.size(); ++p) {
    const int id = ids[p];
    if (id < 0 || id >= count) continue;
    ++picks[id].visible_pixels;
    picks[id].masked_pixels += mask.data[p] > 0.5f;
  }
  int64_t masked_on_objects = 0;
  for (const auto& pick : picks) masked_on_objects += pick.masked_pixels;
  bool any = false;
  ScenePick* most = nullptr;
  for (auto& pick : picks) {
    pick.share = pick.visible_pixels > 0 ? double(pick.masked_pixels) / pick.visible_pixels : 0.0;
    pick.mask_part =
        masked_on_objects > 0 ? double(pick.masked_pixels) / double(masked_on_objects) : 0.0;
    pick.picked =
        pick.visible_pixels > 0 && pick.share >= min_share && pick.mask_part >= kMinMaskPart;
    any = any || pick.picked;
    if (pick.masked_pixels > 0 && (!most || pick.masked_pixels > most->masked_pixels)) most = &pick;
  }
  if (!any && most) {  // a small edit of one object: the object under most of the mask
    most->picked = true;
    most->by_most_pixels = true;
  }
  return picks;
}

std::pair<float, float> view_angles_of(const render::Camera& camera, const geometry::Vec3& point) {
  geometry::Vec3 back =
      camera.orthographic ? geometry::Vec3(-camera.forward()) : geometry::Vec3(camera.eye - point);
  if (back.norm() < 1e-12f) back = -camera.forward();
  back.normalize();
  // eye - target = (cos(el) sin(az), sin(el), cos(el) cos(az))
  const double az = std::atan2(double(back.x()), double(back.z()));
  const double el = std::asin(std::clamp(double(back.y()), -1.0, 1.0));
  constexpr double kDeg = 180.0 / 3.14159265358979323846;
  return {float(az * kDeg) + 0.f, float(el * kDeg) + 0.f};  // + 0: no "-0" in messages
}

namespace {

// Bilinear read of channel c at image position (px, py) (pixel centres at +0.5), edges clamped.
float bilinear(const Image& im, float px, float py, int c) {
  const float fx = std::clamp(px - 0.5f, 0.f, float(im.width - 1));
  const float fy = std::clamp(py - 0.5f, 0.f, float(im.height - 1));
  const int x0 = int(fx), y0 = int(fy);
  const int x1 = std::min(x0 + 1, im.width - 1), y1 = std::min(y0 + 1, im.height - 1);
  const float ax = fx - x0, ay = fy - y0;
  return (1 - ay) * ((1 - ax) * im.at(x0, y0, c) + ax * im.at(x1, y0, c)) +
         ay * ((1 - ax) * im.at(x0, y1, c) + ax * im.at(x1, y1, c));
}

}  // namespace

CarriedView carry_view(const render::Camera& scene_camera, const std::vector<int>& scene_ids,
                       const Image& scene_edited, const Image& scene_mask, int id,
                       const render::Camera& object_camera, const geometry::Vec3& centre,
                       const Image& object_source) {
  const int SW = scene_camera.width, SH = scene_camera.height;
  VECSET_CHECK(
      scene_edited.width == SW && scene_edited.height == SH && scene_edited.channels >= 3 &&
          (scene_mask.empty() ||
           (scene_mask.width == SW && scene_mask.height == SH && scene_mask.channels == 1)) &&
          scene_ids.size() == size_t(SW) * SH,
      ErrorCode::kUsage, "carry_view: the scene's edited view (", scene_edited.width, " x ",
      scene_edited.height, "), mask (", scene_mask.width, " x ", scene_mask.height,
      ") and ids must all be the scene camera's ", SW, " x ", SH);
  const int W = object_camera.width, H = object_camera.height;
  VECSET_CHECK(object_source.width == W && object_source.height == H && object_source.channels >= 3,
               ErrorCode::kUsage, "carry_view: the object's source view is ", object_source.width,
               " x ", object_source.height, ", its camera ", W, " x ", H);
  CarriedView out;
  out.edited_view = Image(W, H, 3);
  out.mask = Image(W, H, 1);
  const geometry::Vec3 n = object_camera.forward();
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      bool masked = false;
      float rgb[3] = {object_source.at(x, y, 0), object_source.at(x, y, 1),
                      object_source.at(x, y, 2)};
      const render::Ray r = object_camera.ray(x + 0.5f, y + 0.5f);
      const float denom = r.dir.dot(n);
      if (std::fabs(denom) > 1e-8f) {
        const float t = (centre - r.origin).dot(n) / denom;
        const geometry::Vec3 q = scene_camera.project(r.origin + t * r.dir);
        const bool in_view = std::isfinite(q.x()) && std::isfinite(q.y()) && q.x() >= 0.f &&
                             q.y() >= 0.f && q.x() < float(SW) && q.y() < float(SH) &&
                             (scene_camera.orthographic || q.z() > 0.f);
        if (in_view) {
          const int sx = std::min(int(q.x()), SW - 1), sy = std::min(int(q.y()), SH - 1);
          const size_t p = size_t(sy) * SW + sx;
          const int seen = scene_ids[p];
          const bool ours = seen == id || seen < 0;
          masked = ours && !scene_mask.empty() && scene_mask.data[p] > 0.5f;
          if (ours)
            for (int c = 0; c < 3; ++c) rgb[c] = bilinear(scene_edited, q.x(), q.y(), c);
        }
      }
      for (int c = 0; c < 3; ++c) out.edited_view.at(x, y, c) = rgb[c];
      out.mask.at(x, y, 0) = masked ? 1.f : 0.f;
      out.mask_pixels += masked;
    }
  return out;
}

}  // namespace vecset::edit
