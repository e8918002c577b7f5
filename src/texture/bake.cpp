#include "texture/bake.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "geometry/closest_point.h"
#include "geometry/frame.h"
#include "render/raycast.h"
#include "render/renderer.h"
#include "texture/mask.h"

namespace vecset::texture {

using geometry::Mesh;
using geometry::Vec3;
using render::Camera;
using render::RayCaster;

const char* const kSixViewNames[6] = {"front", "right", "back", "left", "top", "bottom"};

namespace {

float bbox_diagonal(const Mesh& m) {
  return geometry::bounds(m).extent().norm();
}

nlohmann::json camera_json(const Camera& c) {
  return {{"eye", {c.eye.x(), c.eye.y(), c.eye.z()}},
          {"target", {c.target.x(), c.target.y(), c.target.z()}},
          {"up", {c.true_up().x(), c.true_up().y(), c.true_up().z()}},
          {"orthographic", c.orthographic},
          {"ortho_half", c.ortho_half},
          {"fov_deg", c.fov_deg},
          {"width", c.width},
          {"height", c.height}};
}

// Whether `p` is seen by `cam` (nothing of the caster's mesh in front of it, within eps), and
// where: pixel position (px, py) and the unit direction from p towards the camera.
bool visible_from(const RayCaster& caster, const Camera& cam, const Vec3& p, float eps, float* px,
                  float* py, Vec3* to_camera) {
  const Vec3 f = cam.forward();
  const float depth = (p - cam.eye).dot(f);
  if (depth <= 0) return false;
  const Vec3 proj = cam.project(p);
  if (!(proj.x() >= 0 && proj.y() >= 0 && proj.x() < cam.width && proj.y() < cam.height))
    return false;
  Vec3 origin, dir;
  float dist;
  if (cam.orthographic) {
    origin = p - f * depth;
    dir = f;
    dist = depth;
  } else {
    origin = cam.eye;
    const Vec3 d = p - cam.eye;
    dist = d.norm();
    dir = d / dist;
  }
  if (dist - eps > 0 && caster.occluded(origin, dir, 0.f, dist - eps)) return false;
  *px = proj.x();
  *py = proj.y();
  *to_camera = -dir;
  return true;
}

// Bilinear RGB lookup at image position (px, py) (pixel centres at +0.5), edge clamped. Returns
// false where the image has alpha below 0.5 at the nearest pixel.
bool sample_rgb(const Image& im, float px, float py, Vec3* out) {
  const int nx = std::clamp(static_cast<int>(px), 0, im.width - 1);
  const int ny = std::clamp(static_cast<int>(py), 0, im.height - 1);
  if (im.channels == 4 && im.at(nx, ny, 3) < 0.5f) return false;
  const float fx = px - 0.5f, fy = py - 0.5f;
  const int x0 = static_cast<int>(std::floor(fx)), y0 = static_cast<int>(std::floor(fy));
  const float ax = fx - x0, ay = fy - y0;
  Vec3 c(0, 0, 0);
  for (int dy = 0; dy < 2; ++dy)
    for (int dx = 0; dx < 2; ++dx) {
      const int x = std::clamp(x0 + dx, 0, im.width - 1), y = std::clamp(y0 + dy, 0, im.height - 1);
      const float w = (dx ? ax : 1 - ax) * (dy ? ay : 1 - ay);
      for (int k = 0; k < 3; ++k) c[k] += w * im.at(x, y, im.channels >= 3 ? k : 0);
    }
  *out = c;
  return true;
}

void check_image(const Image& im, const std::string& what) {
  VECSET_CHECK(!im.empty() && im.width > 0 && im.height > 0, ErrorCode::kInvalidInput, what,
               ": empty image");
  VECSET_CHECK(im.channels >= 1 && im.channels <= 4 &&
                   im.data.size() == size_t(im.width) * im.height * im.channels,
               ErrorCode::kInvalidInput, what, ": inconsistent image of ", im.width, "x", im.height,
               "x", im.channels);
}

}  // namespace

nlohmann::json BakeStats::to_json() const {
  return {{"vertices", vertices},
          {"changed", changed},
          {"projected", projected},
          {"multiview", multiview},
          {"filled", filled},
          {"changed_fraction", changed_fraction},
          {"projected_fraction", projected_fraction},
          {"multiview_fraction", multiview_fraction},
          {"filled_fraction", filled_fraction},
          {"tau_user", tau_user},
          {"tau_model", tau_model},
          {"frame_scale", frame_scale},
          {"mean_edge_length", mean_edge_length},
          {"coarse", coarse},
          {"diffusion_iterations", diffusion_iterations},
          {"seconds", seconds}};
}

Camera edit_camera(float azimuth_deg, float elevation_deg, float distance, float fov_deg, int width,
                   int height) {
  return render::orbit_camera(azimuth_deg, elevation_deg, distance, fov_deg, width, height);
}

float resolve_frame_scale(const Mesh& source, const BakeOptions& o) {
  if (o.frame_scale > 0) return o.frame_scale;
  VECSET_CHECK(o.frame_scale == 0, ErrorCode::kUsage, "frame scale ", o.frame_scale,
               " must be positive (or 0: automatic)");
  const float s = geometry::normalize_mesh(source).scale;
  VECSET_CHECK(std::isfinite(s) && s > 0, ErrorCode::kInvalidInput,
               "source mesh: zero extent, no frame scale");
  return s;
}

float resolve_tau(const Mesh& source, const BakeOptions& o) {
  VECSET_CHECK(o.tau >= 0 && std::isfinite(o.tau), ErrorCode::kUsage, "tau ", o.tau,
               " must be >= 0");
  if (o.tau > 0) return o.tau;
  VECSET_CHECK(o.tau_model > 0, ErrorCode::kUsage, "tau_model ", o.tau_model, " must be > 0");
  return o.tau_model / resolve_frame_scale(source, o);
}

std::vector<uint8_t> distance_changes(const Mesh& source, const Mesh& edited, float tau,
                                      std::vector<float>* distances) {
  geometry::SurfaceLocator loc(source);
  std::vector<float> d = loc.distances(edited.vertices);
  std::vector<uint8_t> out(d.size());
  for (size_t i = 0; i < d.size(); ++i) out[i] = d[i] > tau;
  if (distances) *distances = std::move(d);
  return out;
}

std::vector<Camera> six_views(const Mesh& source, int size) {
  VECSET_CHECK(size > 0, ErrorCode::kUsage, "view size ", size, " must be positive");
  const auto b = geometry::bounds(source);
  const float half = std::max(0.5f * b.extent().maxCoeff(), 1e-6f);
  const float az[6] = {0, 90, 180, 270, 0, 0};
  const float el[6] = {0, 0, 0, 0, 89.99f, -89.99f};
  std::vector<Camera> cams;
  for (int i = 0; i < 6; ++i)
    cams.push_back(
        render::ortho_camera(az[i], el[i], 4.f * half, 1.1f * half, size, size, b.center()));
  return cams;
}

namespace {

ViewMaps render_maps_with(const RayCaster& caster, const Mesh& mesh, const Camera& cam,
                          const Vec3& centre, float half) {
  const int W = cam.width, H = cam.height;
  ViewMaps m;
  m.position = Image(W, H, 3);
  m.normal = Image(W, H, 3);
  m.coverage = Image(W, H, 1);
  m.albedo = Image(W, H, 3, 0.5f);
  std::vector<Vec3> fn(mesh.faces.size());
  for (size_t f = 0; f < fn.size(); ++f) fn[f] = geometry::face_normal(mesh, static_cast<int>(f));
  at::parallel_for(0, H, 8, [&](int64_t y0, int64_t y1) {
    for (int y = static_cast<int>(y0); y < y1; ++y)
      for (int x = 0; x < W; ++x) {
        const render::Ray r = cam.ray(x + 0.5f, y + 0.5f);
        const render::Hit h = caster.intersect(r.origin, r.dir);
        if (!h.hit()) continue;
        const Vec3 p = r.origin + h.t * r.dir;
        const Vec3 q = (p - centre) / (2.f * half) + Vec3(0.5f, 0.5f, 0.5f);
        const Vec3 n = 0.5f * (fn[h.face] + Vec3(1, 1, 1));
        const Vec3 c = geometry::surface_color(mesh, h.face, h.b1, h.b2);
        for (int k = 0; k < 3; ++k) {
          m.position.at(x, y, k) = std::clamp(q[k], 0.f, 1.f);
          m.normal.at(x, y, k) = std::clamp(n[k], 0.f, 1.f);
          m.albedo.at(x, y, k) = std::clamp(c[k], 0.f, 1.f);
        }
        m.coverage.at(x, y, 0) = 1.f;
      }
  });
  return m;
}

}  // namespace

ViewMaps render_maps(const Mesh& mesh, const Camera& cam, const Vec3& centre, float half) {
  const RayCaster caster(mesh);
  return render_maps_with(caster, mesh, cam, centre, half);
}

RenderSpaceMasks render_space_masks(const Mesh& source, const Mesh& edited, const BakeOptions& o) {
  VECSET_CHECK(o.tau_texture > 0, ErrorCode::kUsage, "tau_texture ", o.tau_texture, " must be > 0");
  RenderSpaceMasks out;
  out.cameras = six_views(source, o.view_size);
  const auto b = geometry::bounds(source);
  out.centre = b.center();
  out.half = std::max(0.5f * b.extent().maxCoeff(), 1e-6f);
  const RayCaster edited_caster(edited), source_caster(source);
  for (const auto& cam : out.cameras) {
    out.edited.push_back(render_maps_with(edited_caster, edited, cam, out.centre, out.half));
    out.source.push_back(render_maps_with(source_caster, source, cam, out.centre, out.half));
    const auto& pe = out.edited.back().position;
    const auto& ps = out.source.back().position;
    const auto& ce = out.edited.back().coverage;
    const auto& cs = out.source.back().coverage;
    Image raw(cam.width, cam.height, 1);
    for (int y = 0; y < cam.height; ++y)
      for (int x = 0; x < cam.width; ++x) {
        float d = 0;
        if (ce.at(x, y, 0) != cs.at(x, y, 0)) {
          d = 1.f;  // one side hits, the other does not
        } else {
          for (int k = 0; k < 3; ++k) d += std::fabs(pe.at(x, y, k) - ps.at(x, y, k));
          d /= 3.f;
        }
        raw.at(x, y, 0) = d > o.tau_texture ? 1.f : 0.f;
      }
    out.cleaned.push_back(dilate(erode(raw, o.mask_erode_kernel, o.mask_erode_iterations),
                                 o.mask_dilate_kernel, o.mask_dilate_iterations));
    out.raw.push_back(std::move(raw));
  }
  return out;
}

std::vector<uint8_t> mask_changes(const Mesh& edited, const RenderSpaceMasks& masks,
                                  const std::vector<uint8_t>& fallback, float eps,
                                  float min_cosine) {
  VECSET_CHECK(fallback.size() == edited.vertices.size(), ErrorCode::kShape,
               "mask changes: fallback has ", fallback.size(), " values for ",
               edited.vertices.size(), " vertices");
  RayCaster caster(edited);
  const auto normals = render::vertex_normals(edited);
  const int64_t n = static_cast<int64_t>(edited.vertices.size());
  std::vector<uint8_t> out(n, 0);
  at::parallel_for(0, n, 256, [&](int64_t b, int64_t e) {
    for (int64_t v = b; v < e; ++v) {
      bool seen = false, flagged = false;
      for (size_t i = 0; i < masks.cameras.size() && !flagged; ++i) {
        float px, py;
        Vec3 dir;
        if (!visible_from(caster, masks.cameras[i], edited.vertices[v], eps, &px, &py, &dir))
          continue;
        if (normals[v].dot(dir) < min_cosine) continue;
        seen = true;
        const Image& m = masks.cleaned[i];
        const int x = std::clamp(static_cast<int>(px), 0, m.width - 1);
        const int y = std::clamp(static_cast<int>(py), 0, m.height - 1);
        if (m.at(x, y, 0) > 0.5f) flagged = true;
      }
      out[v] = seen ? flagged : fallback[v];
    }
  });
  return out;
}

int diffuse_colors(const Mesh& mesh, const std::vector<uint8_t>& known, std::vector<Vec3>& colors,
                   int max_iterations, float tolerance) {
  const size_t nv = mesh.vertices.size();
  VECSET_CHECK(known.size() == nv && colors.size() == nv, ErrorCode::kShape,
               "diffusion: ", known.size(), " flags and ", colors.size(), " colours for ", nv,
               " vertices");
  VECSET_CHECK(max_iterations >= 0, ErrorCode::kUsage, "diffusion iterations ", max_iterations,
               " must be >= 0");
  const Adjacency adj = mesh_adjacency(mesh);
  const int ng = adj.groups();
  std::vector<Vec3> gc(ng, Vec3::Zero());
  std::vector<int> count(ng, 0);
  std::vector<uint8_t> gknown(ng, 0), assigned(ng, 0);
  for (size_t v = 0; v < nv; ++v)
    if (known[v]) {
      const int g = adj.group[v];
      gc[g] += colors[v];
      ++count[g];
      gknown[g] = 1;
    }
  std::vector<int> queue;
  for (int g = 0; g < ng; ++g)
    if (gknown[g]) {
      gc[g] /= float(count[g]);
      assigned[g] = 1;
      queue.push_back(g);
    }
  // Breadth-first start: each unknown group gets the mean of its already assigned neighbours.
  std::vector<int> order;
  for (size_t head = 0; head < queue.size(); ++head) {
    const int g = queue[head];
    for (int k = adj.offset[g]; k < adj.offset[g + 1]; ++k) {
      const int h = adj.neighbours[k];
      if (assigned[h]) continue;
      Vec3 s(0, 0, 0);
      int c = 0;
      for (int j = adj.offset[h]; j < adj.offset[h + 1]; ++j)
        if (assigned[adj.neighbours[j]]) {
          s += gc[adj.neighbours[j]];
          ++c;
        }
      gc[h] = s / float(c);
      assigned[h] = 1;
      queue.push_back(h);
      order.push_back(h);
    }
  }
  // Gauss-Seidel sweeps over the unknown groups (known ones fixed).
  int it = 0;
  for (; it < max_iterations && !order.empty(); ++it) {
    float moved = 0;
    for (int g : order) {
      Vec3 s(0, 0, 0);
      const int deg = adj.offset[g + 1] - adj.offset[g];
      for (int k = adj.offset[g]; k < adj.offset[g + 1]; ++k) s += gc[adj.neighbours[k]];
      const Vec3 c = s / float(deg);
      moved = std::max(moved, (c - gc[g]).cwiseAbs().maxCoeff());
      gc[g] = c;
    }
    if (moved < tolerance) {
      ++it;
      break;
    }
  }
  for (size_t v = 0; v < nv; ++v)
    if (!known[v] && assigned[adj.group[v]]) colors[v] = gc[adj.group[v]];
  return it;
}

void write_multiview_inputs(const Mesh& source, const Mesh& edited, const Image& edited_view,
                            const Camera& camera, const BakeOptions& o, const std::string& dir) {
  geometry::validate(source, "bake: source mesh");
  geometry::validate(edited, "bake: edited mesh");
  check_image(edited_view, "bake: edited view");
  const RenderSpaceMasks masks = render_space_masks(source, edited, o);
  fs::make_dirs(dir);
  nlohmann::json views = nlohmann::json::array();
  for (int i = 0; i < 6; ++i) {
    const std::string s = std::to_string(i);
    write_png(fs::join(dir, "normal_" + s + ".png"), masks.edited[i].normal);
    write_png(fs::join(dir, "position_" + s + ".png"), masks.edited[i].position);
    write_png(fs::join(dir, "coverage_" + s + ".png"), masks.edited[i].coverage);
    write_png(fs::join(dir, "mask_" + s + ".png"), masks.cleaned[i]);
    write_png(fs::join(dir, "prior_" + s + ".png"), masks.source[i].albedo);
    views.push_back({{"index", i},
                     {"name", kSixViewNames[i]},
                     {"camera", camera_json(masks.cameras[i])},
                     {"result", "result_" + s + ".png"}});
  }
  write_png(fs::join(dir, "edited_view.png"), edited_view);
  fs::write_json_atomic(fs::join(dir, "views.json"),
                        {{"format", "vecset-multiview-1"},
                         {"views", views},
                         {"edited_view", "edited_view.png"},
                         {"edit_camera", camera_json(camera)},
                         {"position_map",
                          {{"centre", {masks.centre.x(), masks.centre.y(), masks.centre.z()}},
                           {"half", masks.half},
                           {"formula", "(p - centre) / (2 half) + 0.5"}}}});
}

BakeResult bake_texture(const Mesh& source, const Mesh& edited, const Image& edited_view,
                        const Camera& camera, const BakeOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  geometry::validate(source, "bake: source mesh");
  geometry::validate(edited, "bake: edited mesh");
  check_image(edited_view, "bake: edited view");
  VECSET_CHECK(camera.width == edited_view.width && camera.height == edited_view.height,
               ErrorCode::kInvalidInput, "bake: camera of ", camera.width, "x", camera.height,
               " for an edited view of ", edited_view.width, "x", edited_view.height);
  VECSET_CHECK(o.shrink_rings >= 0 && o.grow_rings >= 0, ErrorCode::kUsage,
               "bake: shrink/grow rings must be >= 0");
  VECSET_CHECK(o.min_cosine >= 0 && o.min_cosine < 1, ErrorCode::kUsage, "bake: min_cosine ",
               o.min_cosine, " must be in [0, 1)");
  VECSET_CHECK(o.multiview_results.empty() || o.multiview_results.size() == 6,
               ErrorCode::kInvalidInput, "bake: multi-view results: expected the six views' (",
               kSixViewNames[0], " ... ", kSixViewNames[5], "), got ", o.multiview_results.size());
  for (size_t i = 0; i < o.multiview_results.size(); ++i) {
    check_image(o.multiview_results[i], str("bake: multi-view result ", i));
    VECSET_CHECK(o.multiview_results[i].width == o.multiview_results[i].height,
                 ErrorCode::kInvalidInput, "bake: multi-view result ", i, " (", kSixViewNames[i],
                 ") is ", o.multiview_results[i].width, "x", o.multiview_results[i].height,
                 ", not square");
  }

  BakeResult res;
  BakeStats& st = res.stats;
  const size_t nv = edited.vertices.size();
  st.vertices = nv;
  st.frame_scale = resolve_frame_scale(source, o);
  st.tau_user = resolve_tau(source, o);
  st.tau_model = st.tau_user * st.frame_scale;
  const float eps = o.visibility_eps > 0 ? o.visibility_eps : 1e-3f * bbox_diagonal(edited);

  // 1. Change detection.
  geometry::SurfaceLocator loc(source);
  const auto cps = loc.closest(edited.vertices);
  res.distances.resize(nv);
  std::vector<uint8_t> changed(nv);
  for (size_t v = 0; v < nv; ++v) {
    res.distances[v] = cps[v].distance;
    changed[v] = cps[v].distance > st.tau_user;
  }
  RenderSpaceMasks masks;
  const bool need_masks =
      o.detection == ChangeDetection::kRenderSpace || !o.multiview_results.empty();
  if (need_masks) masks = render_space_masks(source, edited, o);
  if (o.detection == ChangeDetection::kRenderSpace)
    changed = mask_changes(edited, masks, changed, eps, o.min_cosine);
  const Adjacency adj = mesh_adjacency(edited);
  changed = grow(adj, shrink(adj, changed, o.shrink_rings), o.grow_rings);
  res.changed = changed;

  // 2. Unchanged: exact colour of the closest source point.
  Mesh& out = res.mesh;
  out.vertices = edited.vertices;
  out.faces = edited.faces;
  out.colors.assign(nv, Vec3(0.5f, 0.5f, 0.5f));
  out.base_color = Eigen::Vector4f(1, 1, 1, 1);
  res.sources.assign(nv, ColorSource::kSource);
  std::vector<uint8_t> known(nv, 0);
  for (size_t v = 0; v < nv; ++v)
    if (!changed[v]) {
      out.colors[v] = geometry::surface_color(source, cps[v].face, cps[v].barycentrics.x(),
                                              cps[v].barycentrics.y());
      known[v] = 1;
    }

  // 3. Changed and visible from the edit camera: I_E.
  RayCaster caster(edited);
  const auto normals = render::vertex_normals(edited);
  at::parallel_for(0, static_cast<int64_t>(nv), 256, [&](int64_t b, int64_t e) {
    for (int64_t v = b; v < e; ++v) {
      if (!changed[v]) continue;
      float px, py;
      Vec3 dir;
      if (!visible_from(caster, camera, edited.vertices[v], eps, &px, &py, &dir)) continue;
      if (normals[v].dot(dir) < o.min_cosine) continue;
      Vec3 c;
      if (!sample_rgb(edited_view, px, py, &c)) continue;
      out.colors[v] = c;
      known[v] = 1;
      res.sources[v] = ColorSource::kEditView;
    }
  });

  // 4a. A multi-view generator's pictures for the rest.
  if (!o.multiview_results.empty()) {
    const std::vector<Image>& results = o.multiview_results;
    std::vector<Camera> cams = masks.cameras;
    for (int i = 0; i < 6; ++i) cams[i].width = cams[i].height = results[i].width;
    at::parallel_for(0, static_cast<int64_t>(nv), 256, [&](int64_t b, int64_t e) {
      for (int64_t v = b; v < e; ++v) {
        if (known[v]) continue;
        Vec3 acc(0, 0, 0);
        float wsum = 0;
        for (int i = 0; i < 6; ++i) {
          float px, py;
          Vec3 d, c;
          if (!visible_from(caster, cams[i], edited.vertices[v], eps, &px, &py, &d)) continue;
          const float cosv = normals[v].dot(d);
          if (cosv < o.min_cosine) continue;
          if (!sample_rgb(results[i], px, py, &c)) continue;
          const float w = std::pow(cosv, o.cosine_power);
          acc += w * c;
          wsum += w;
        }
        if (wsum <= 0) continue;
        out.colors[v] = acc / wsum;
        known[v] = 1;
        res.sources[v] = ColorSource::kMultiView;
      }
    });
  }

  // 4b. Diffusion fill of whatever is still unknown.
  bool any_known = false;
  Vec3 mean(0, 0, 0);
  size_t nk = 0;
  for (size_t v = 0; v < nv; ++v)
    if (known[v]) {
      mean += out.colors[v];
      ++nk;
      any_known = true;
    }
  if (any_known) mean /= float(nk);
  for (size_t v = 0; v < nv; ++v)
    if (!known[v]) {
      out.colors[v] = any_known ? mean : Vec3(source.base_color.head<3>());
      res.sources[v] = ColorSource::kDiffused;
    }
  if (nk < nv && any_known)
    st.diffusion_iterations =
        diffuse_colors(out, known, out.colors, o.diffusion_iterations, o.diffusion_tolerance);

  // Statistics.
  for (size_t v = 0; v < nv; ++v) {
    st.changed += changed[v];
    st.projected += res.sources[v] == ColorSource::kEditView;
    st.multiview += res.sources[v] == ColorSource::kMultiView;
    st.filled += res.sources[v] == ColorSource::kDiffused;
  }
  const double inv = nv ? 1.0 / double(nv) : 0.0;
  st.changed_fraction = st.changed * inv;
  st.projected_fraction = st.projected * inv;
  st.multiview_fraction = st.multiview * inv;
  st.filled_fraction = st.filled * inv;
  double el = 0;
  for (const auto& f : edited.faces)
    for (int k = 0; k < 3; ++k)
      el += (edited.vertices[f[k]] - edited.vertices[f[(k + 1) % 3]]).norm();
  st.mean_edge_length = el / (3.0 * double(edited.faces.size()));
  st.coarse = st.mean_edge_length > o.coarse_edge_fraction * bbox_diagonal(edited);
  if (st.coarse)
    log::warn("bake: the edited mesh is coarse (mean edge ", st.mean_edge_length,
              "): per-vertex colours will blur the texture; nothing is subdivided");
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  log::info("bake: ", nv, " vertices, changed ", st.changed, " (tau ", st.tau_user,
            " user = ", st.tau_model, " model), projected ", st.projected, ", multi-view ",
            st.multiview, ", filled ", st.filled);
  return res;
}

}  // namespace vecset::texture
