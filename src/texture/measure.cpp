#include "texture/measure.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "geometry/closest_point.h"
#include "geometry/extract.h"
#include "geometry/metrics.h"
#include "render/raycast.h"
#include "render/renderer.h"

namespace vecset::texture {

using geometry::Mesh;
using geometry::Vec3;

nlohmann::json PreservationMetrics::to_json() const {
  nlohmann::json pv = nlohmann::json::array(), sv = nlohmann::json::array();
  for (const auto& p : psnr) pv.push_back(p ? nlohmann::json(*p) : nlohmann::json(nullptr));
  for (const auto& s : ssim) sv.push_back(s ? nlohmann::json(*s) : nlohmann::json(nullptr));
  return {{"psnr_masked", psnr_masked},
          {"ssim_masked", ssim_masked},
          {"views", views},
          {"psnr_per_view", pv},
          {"ssim_per_view", sv}};
}

namespace {

// Nearest-neighbour, kept of our own: the masks must stay 0/1 and stb_image_resize 0.97 has no
// point-sample filter (box, triangle and the cubics all blend neighbours: core/image.h's
// resize_linear gives fractional values along every mask edge).
Image resize_nearest(const Image& m, int w, int h) {
  Image out(w, h, m.channels);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int sx = std::min(m.width - 1, static_cast<int>((x + 0.5) * m.width / w));
      const int sy = std::min(m.height - 1, static_cast<int>((y + 0.5) * m.height / h));
      for (int c = 0; c < m.channels; ++c) out.at(x, y, c) = m.at(sx, sy, c);
    }
  return out;
}

}  // namespace

PreservationMetrics measure_preservation(const Mesh& baked, const Mesh& source,
                                         const PreservationOptions& o) {
  VECSET_CHECK(o.size > 0 && o.supersample > 0, ErrorCode::kUsage,
               "preservation: size and supersample must be positive");
  const auto cams = render::benchmark_views(o.size);
  if (o.masks)
    VECSET_CHECK(o.masks->size() == cams.size(), ErrorCode::kShape,
                 "preservation: ", o.masks->size(), " masks for ", cams.size(), " views");
  render::RenderOptions ro;
  ro.supersample = o.supersample;
  ro.shading = o.shading;
  const float grey = 127.f / 255.f;
  ro.background = Vec3(grey, grey, grey);
  const auto rb = render::render_views(baked, cams, ro);
  const auto rs = render::render_views(source, cams, ro);
  PreservationMetrics m;
  double ps = 0, ss = 0;
  int np = 0, ns = 0;
  for (size_t i = 0; i < cams.size(); ++i) {
    const Image a = composite_over(rb[i].color, grey, grey, grey);
    const Image b = composite_over(rs[i].color, grey, grey, grey);
    Image mask;
    if (o.masks) {
      const Image g = to_grey((*o.masks)[i]);
      mask = resize_nearest(g, o.size, o.size);
    }
    const auto p = geometry::masked_psnr(a, b, o.masks ? &mask : nullptr);
    const auto s = geometry::masked_ssim(a, b, o.masks ? &mask : nullptr);
    m.psnr.push_back(p);
    m.ssim.push_back(s);
    if (p) {
      ps += *p;
      ++np;
    }
    if (s) {
      ss += *s;
      ++ns;
    }
  }
  m.views = static_cast<int>(cams.size());
  m.psnr_masked = np ? ps / np : std::numeric_limits<double>::infinity();
  m.ssim_masked = ns ? ss / ns : 0.0;
  return m;
}

Mesh remesh_signed_distance(const Mesh& mesh, int cells, float margin) {
  geometry::validate(mesh, "remesh: mesh");
  VECSET_CHECK(cells >= 8 && cells % 4 == 0, ErrorCode::kUsage, "remesh: cells ", cells,
               " must be a multiple of 4, at least 8");
  const geometry::SurfaceLocator loc(mesh);
  const render::RayCaster caster(mesh);
  std::vector<Vec3> fn(mesh.faces.size());
  for (size_t f = 0; f < fn.size(); ++f) fn[f] = geometry::face_normal(mesh, static_cast<int>(f));
  const Vec3 dirs[3] = {Vec3(0.5773f, 0.5774f, 0.5773f).normalized(),
                        Vec3(-0.6f, 0.31f, 0.7378f).normalized(),
                        Vec3(0.21f, -0.83f, 0.5166f).normalized()};
  auto parity_inside = [&](const Vec3& p) {
    int votes = 0;
    for (const auto& d : dirs) {
      int hits = 0;
      float t = 0.f;
      for (int k = 0; k < 256; ++k) {
        const auto h = caster.intersect(p, d, t);
        if (!h.hit()) break;
        ++hits;
        t = h.t + 1e-6f;
      }
      votes += hits % 2;
    }
    return votes >= 2;
  };
  const auto b = geometry::bounds(mesh);
  const float size = b.extent().maxCoeff();
  const Vec3 c = b.center();
  geometry::ExtractOptions eo;
  eo.bound_min = -0.5f * size * (1 + 2 * margin);
  eo.bound_max = 0.5f * size * (1 + 2 * margin);
  eo.resolutions = {cells / 4, cells / 2, cells};
  eo.band = 3.f * (eo.bound_max - eo.bound_min) / (cells / 4);
  auto field = [&](const float* xyz, int64_t n, float* out) {
    at::parallel_for(0, n, 512, [&](int64_t s, int64_t e) {
      for (int64_t i = s; i < e; ++i) {
        const Vec3 p = Vec3(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]) + c;
        const auto cp = loc.closest(p);
        const float b1 = cp.barycentrics.x(), b2 = cp.barycentrics.y(), b0 = 1 - b1 - b2;
        bool inside;
        if (std::min({b0, b1, b2}) > 1e-4f && cp.distance > 0)
          inside = (p - cp.point).dot(fn[cp.face]) < 0;
        else
          inside = parity_inside(p);
        out[i] = inside ? cp.distance : -cp.distance;
      }
    });
  };
  Mesh out = geometry::extract_mesh(field, eo).mesh;
  for (auto& v : out.vertices) v += c;
  return out;
}

}  // namespace vecset::texture
