#include "render/renderer.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <thread>

#include "core/error.h"

namespace vecset::render {

Pass parse_pass(const std::string& name) {
  if (name == "color" || name == "colour") return Pass::kColor;
  if (name == "normal") return Pass::kNormal;
  if (name == "depth") return Pass::kDepth;
  if (name == "mask" || name == "alpha") return Pass::kMask;
  if (name == "face" || name == "face_id") return Pass::kFaceId;
  fail(ErrorCode::kUsage, "render pass '", name,
       "' is not one of color, normal, depth, mask, face");
}

std::vector<Vec3> vertex_normals(const geometry::Mesh& mesh) {
  std::vector<Vec3> n(mesh.vertices.size(), Vec3(0, 0, 0));
  for (const auto& t : mesh.faces) {
    // The cross product's length is twice the area: area weighting for free.
    const Vec3 c = (mesh.vertices[t[1]] - mesh.vertices[t[0]])
                       .cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    for (int k = 0; k < 3; ++k) n[t[k]] += c;
  }
  for (auto& v : n) {
    const float len = v.norm();
    if (len > 0) v /= len;
  }
  return n;
}

Image RenderResult::depth_image(float near, float far) const {
  Image im(width, height, 4, 0.f);
  if (near <= 0.f || far <= 0.f) {
    near = std::numeric_limits<float>::infinity();
    far = 0.f;
    for (float d : depth)
      if (std::isfinite(d)) {
        near = std::min(near, d);
        far = std::max(far, d);
      }
  }
  const float span = far > near ? far - near : 1.f;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const float d = depth[size_t(y) * width + x];
      if (!std::isfinite(d)) continue;
      const float g = 1.f - 0.8f * std::clamp((d - near) / span, 0.f, 1.f);
      for (int c = 0; c < 3; ++c) im.at(x, y, c) = g;
      im.at(x, y, 3) = 1.f;
    }
  return im;
}

Image RenderResult::face_image() const {
  Image im(width, height, 4, 0.f);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const int32_t f = face_id[size_t(y) * width + x];
      if (f < 0) continue;
      uint32_t h = static_cast<uint32_t>(f) * 2654435761u;
      h ^= h >> 15;
      h *= 2246822519u;
      h ^= h >> 13;
      for (int c = 0; c < 3; ++c) im.at(x, y, c) = float((h >> (8 * c)) & 255u) / 255.f;
      im.at(x, y, 3) = 1.f;
    }
  return im;
}

Image RenderResult::pass_image(Pass pass) const {
  switch (pass) {
    case Pass::kColor:
      return color;
    case Pass::kNormal:
      return normal;
    case Pass::kMask:
      return mask;
    case Pass::kDepth:
      return depth_image();
    case Pass::kFaceId:
      return face_image();
  }
  return color;
}

RenderResult render(const RayCaster& caster, const geometry::Mesh& mesh, const Camera& cam,
                    const RenderOptions& opt) {
  VECSET_CHECK(cam.width > 0 && cam.height > 0, ErrorCode::kUsage, "render: image size ", cam.width,
               "x", cam.height, " must be positive");
  VECSET_CHECK(opt.supersample >= 1 && opt.supersample <= 16, ErrorCode::kUsage,
               "render: supersample ", opt.supersample, " must be in 1..16");
  const int W = cam.width, H = cam.height, ss = opt.supersample;
  RenderResult res;
  res.width = W;
  res.height = H;
  res.color = Image(W, H, 4, 0.f);
  res.normal = Image(W, H, 4, 0.f);
  res.mask = Image(W, H, 1, 0.f);
  res.depth.assign(size_t(W) * H, std::numeric_limits<float>::infinity());
  res.face_id.assign(size_t(W) * H, -1);

  std::vector<Vec3> fnormals(mesh.faces.size());
  for (size_t f = 0; f < mesh.faces.size(); ++f)
    fnormals[f] = geometry::face_normal(mesh, static_cast<int>(f));
  const std::vector<Vec3> vnormals =
      opt.smooth_normals ? vertex_normals(mesh) : std::vector<Vec3>{};

  auto shade_normal = [&](const Hit& h) -> Vec3 {
    if (!opt.smooth_normals) return fnormals[h.face];
    const auto& t = mesh.faces[h.face];
    Vec3 n = (1.f - h.b1 - h.b2) * vnormals[t[0]] + h.b1 * vnormals[t[1]] + h.b2 * vnormals[t[2]];
    const float len = n.norm();
    return len > 0 ? Vec3(n / len) : fnormals[h.face];
  };

  auto do_row = [&](int y) {
    for (int x = 0; x < W; ++x) {
      const size_t pix = size_t(y) * W + x;
      const Ray centre = cam.ray(x + 0.5f, y + 0.5f);
      const Hit hc = caster.intersect(centre.origin, centre.dir);
      if (hc.hit()) {
        res.depth[pix] = cam.depth_along(centre, hc.t);
        res.face_id[pix] = hc.face;
      }
      Vec3 acc_c(0, 0, 0), acc_n(0, 0, 0);
      int hits = 0;
      for (int sy = 0; sy < ss; ++sy)
        for (int sx = 0; sx < ss; ++sx) {
          Ray r;
          Hit h;
          if (ss == 1) {
            r = centre;
            h = hc;
          } else {
            r = cam.ray(x + (sx + 0.5f) / ss, y + (sy + 0.5f) / ss);
            h = caster.intersect(r.origin, r.dir);
          }
          if (!h.hit()) continue;
          ++hits;
          const Vec3 n = shade_normal(h);
          Vec3 c = geometry::surface_color(mesh, h.face, h.b1, h.b2);
          if (opt.shading) c *= opt.ambient + opt.diffuse * std::fabs(n.dot(r.dir));
          acc_c += c;
          acc_n += 0.5f * (n + Vec3(1, 1, 1));
        }
      const float alpha = float(hits) / float(ss * ss);
      const Vec3 c = hits ? Vec3(acc_c / float(hits)) : opt.background;
      const Vec3 nn = hits ? Vec3(acc_n / float(hits)) : Vec3(0, 0, 0);
      for (int k = 0; k < 3; ++k) {
        res.color.at(x, y, k) = std::clamp(c[k], 0.f, 1.f);
        res.normal.at(x, y, k) = std::clamp(nn[k], 0.f, 1.f);
      }
      res.color.at(x, y, 3) = alpha;
      res.normal.at(x, y, 3) = alpha;
      res.mask.at(x, y, 0) = alpha;
    }
  };

  int threads =
      opt.threads > 0 ? opt.threads : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::clamp(threads, 1, H);
  if (threads == 1) {
    for (int y = 0; y < H; ++y) do_row(y);
    return res;
  }
  std::vector<std::thread> pool;
  std::vector<std::exception_ptr> errors(threads);
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      try {
        for (int y = t; y < H; y += threads) do_row(y);
      } catch (...) {
        errors[t] = std::current_exception();
      }
    });
  for (auto& th : pool) th.join();
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);
  return res;
}

RenderResult render(const geometry::Mesh& mesh, const Camera& camera, const RenderOptions& opt) {
  RayCaster caster(mesh, opt.backend);
  return render(caster, mesh, camera, opt);
}

std::vector<RenderResult> render_views(const geometry::Mesh& mesh,
                                       const std::vector<Camera>& cameras,
                                       const RenderOptions& opt) {
  RayCaster caster(mesh, opt.backend);
  std::vector<RenderResult> out;
  out.reserve(cameras.size());
  for (const auto& c : cameras) out.push_back(render(caster, mesh, c, opt));
  return out;
}

}  // namespace vecset::render
