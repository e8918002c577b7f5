// Object ids: the objects merged into one mesh, one ray cast per pixel, the face mapped back to
// its object.
#include "render/object_ids.h"

#include <algorithm>
#include <exception>
#include <thread>

#include "core/error.h"
#include "render/raycast.h"

namespace vecset::render {

std::vector<int> render_object_ids(const std::vector<std::pair<int, geometry::Mesh>>& objects,
                                   const Camera& camera) {
  const int W = camera.width, H = camera.height;
  VECSET_CHECK(W > 0 && H > 0, ErrorCode::kUsage, "render_object_ids: the camera has ", W, " x ", H,
               " pixels");
  std::vector<int> ids(size_t(W) * H, -1);
  geometry::Mesh merged;
  std::vector<int> object_of;  // per face of `merged`
  for (size_t k = 0; k < objects.size(); ++k) {
    const auto& [id, mesh] = objects[k];
    geometry::validate(mesh, str("render_object_ids: object ", k, " (id ", id, ")"));
    const int base = static_cast<int>(merged.vertices.size());
    merged.vertices.insert(merged.vertices.end(), mesh.vertices.begin(), mesh.vertices.end());
    for (const auto& f : mesh.faces) {
      merged.faces.push_back(f + geometry::Tri::Constant(base));
      object_of.push_back(id);
    }
  }
  if (merged.faces.empty()) return ids;
  const RayCaster caster(merged);
  auto do_row = [&](int y) {
    for (int x = 0; x < W; ++x) {
      const Ray r = camera.ray(x + 0.5f, y + 0.5f);
      const Hit hit = caster.intersect(r.origin, r.dir);
      if (hit.hit()) ids[size_t(y) * W + x] = object_of[size_t(hit.face)];
    }
  };
  const int threads = std::clamp(static_cast<int>(std::thread::hardware_concurrency()), 1, H);
  if (threads == 1) {
    for (int y = 0; y < H; ++y) do_row(y);
    return ids;
  }
  std::vector<std::thread> pool;
  std::vector<std::exception_ptr> errors(static_cast<size_t>(threads));
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      try {
        for (int y = t; y < H; y += threads) do_row(y);
      } catch (...) {
        errors[size_t(t)] = std::current_exception();
      }
    });
  for (auto& th : pool) th.join();
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
  return ids;
}

std::map<int, double> visible_share_in_mask(const std::vector<int>& ids, int w, int h,
                                            const std::vector<float>& mask) {
  VECSET_CHECK(w >= 0 && h >= 0 && ids.size() == size_t(w) * size_t(h) && mask.size() == ids.size(),
               ErrorCode::kUsage, "visible_share_in_mask: ", ids.size(), " ids and ", mask.size(),
               " mask values for a ", w, " x ", h, " image");
  std::map<int, std::pair<size_t, size_t>> counts;  // id -> (visible, covered)
  for (size_t i = 0; i < ids.size(); ++i) {
    if (ids[i] < 0) continue;
    auto& c = counts[ids[i]];
    ++c.first;
    if (mask[i] > 0.5f) ++c.second;
  }
  std::map<int, double> share;
  for (const auto& [id, c] : counts) share[id] = double(c.second) / double(c.first);
  return share;
}

}  // namespace vecset::render
