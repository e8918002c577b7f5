#include "edit/keep_source.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <tuple>

#include "core/error.h"
#include "geometry/closest_point.h"

namespace vecset::edit {

using geometry::Mesh;
using geometry::Tri;
using geometry::Vec2;
using geometry::Vec3;

nlohmann::json KeepSourceOptions::to_json() const {
  return {{"enabled", enabled},
          {"tau", tau},
          {"grid", grid},
          {"margin", margin},
          {"mask_grow", mask_grow},
          {"max_gap", max_gap},
          {"depth_band", depth_band},
          {"keep_hidden", keep_hidden}};
}

void KeepSourceOptions::check() const {
  VECSET_CHECK(std::isfinite(tau) && tau > 0, ErrorCode::kUsage,
               "keep source: tau (--keep-tau) must be a positive distance, got ", tau);
  VECSET_CHECK(grid >= 8 && grid <= 512, ErrorCode::kUsage,
               "keep source: grid (grid must lie in [8, 512], got ", grid);
  VECSET_CHECK(margin >= 0 && margin <= grid / 2, ErrorCode::kUsage,
               "keep source: margin (--keep-margin) must lie in [0, grid / 2], got ", margin);
  VECSET_CHECK(std::isfinite(mask_grow) && mask_grow >= 0 && mask_grow <= 0.5f, ErrorCode::kUsage,
               "keep source: mask_grow must lie in [0, 0.5], got ", mask_grow);
  VECSET_CHECK(std::isfinite(max_gap) && max_gap > 0, ErrorCode::kUsage,
               "keep source: max_gap must be a positive distance, got ", max_gap);
  VECSET_CHECK(std::isfinite(depth_band) && depth_band > 0, ErrorCode::kUsage,
               "keep source: depth_band must be a positive distance, got ", depth_band);
}

// ---------------------------------------------------------------------------------------------
// The change region.

bool EditViewTests::seen_unchanged_front(const Vec3& p, float band) const {
  return seen_same && depth_behind && seen_same(p) && !seen_empty(p) && depth_behind(p) < band;
}

bool EditViewTests::seen_unchanged_surface(const Vec3& p, float band) const {
  return seen_same && depth_behind && seen_same(p) && !seen_empty(p) &&
         std::fabs(depth_behind(p)) < band;
}

int64_t ChangeRegion::voxels() const {
  return std::count(marked.begin(), marked.end(), uint8_t{1});
}

float ChangeRegion::phi(const Vec3& p) const {
  if (n == 0 || field.empty()) return -0.5f;
  float f[3];
  int i0[3];
  float a[3];
  for (int k = 0; k < 3; ++k) {
    f[k] = (p[k] - lo) / cell - 0.5f;
    if (!(f[k] > -1.f && f[k] < n)) return -0.5f;
    const float c = std::clamp(f[k], 0.f, static_cast<float>(n - 1));
    i0[k] = std::min(static_cast<int>(std::floor(c)), n - 2);
    a[k] = c - i0[k];
  }
  auto at = [&](int x, int y, int z) { return field[(static_cast<size_t>(z) * n + y) * n + x]; };
  float v = 0;
  for (int dz = 0; dz < 2; ++dz)
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx)
        v += (dx ? a[0] : 1 - a[0]) * (dy ? a[1] : 1 - a[1]) * (dz ? a[2] : 1 - a[2]) *
             at(i0[0] + dx, i0[1] + dy, i0[2] + dz);
  return v - 0.5f;
}

namespace {

// 1-D max (or mean) filter of radius r along axis `axis` of an n^3 grid.
template <typename T, typename Op>
std::vector<T> filter_axis(const std::vector<T>& in, int n, int axis, int r, Op op) {
  std::vector<T> out(in.size());
  const size_t stride = axis == 0   ? 1
                        : axis == 1 ? static_cast<size_t>(n)
                                    : static_cast<size_t>(n) * n;
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const int c[3] = {x, y, z};
        const size_t i = (static_cast<size_t>(z) * n + y) * n + x;
        out[i] = op(in, i, stride, std::max(0, c[axis] - r) - c[axis],
                    std::min(n - 1, c[axis] + r) - c[axis]);
      }
  return out;
}

}  // namespace

ChangeRegion change_region(const Mesh& source_model, const Mesh& edited_model,
                           const Mesh& roundtrip_model, const EditViewTests& view,
                           const KeepSourceOptions& o) {
  o.check();
  ChangeRegion r;
  r.n = o.grid;
  r.lo = -geometry::kDecodeHalfExtent;
  r.cell = 2.f * geometry::kDecodeHalfExtent / r.n;
  const int n = r.n;
  std::vector<uint8_t> marks(static_cast<size_t>(n) * n * n, 0);
  // Points of `from` farther than tau from the surface `to` (all of them when `to` is empty).
  std::vector<uint8_t> protect(marks.size(), 0);
  auto voxel = [&](const Vec3& p) -> int64_t {
    int i[3];
    for (int k = 0; k < 3; ++k) {
      i[k] = static_cast<int>(std::floor((p[k] - r.lo) / r.cell));
      if (i[k] < 0 || i[k] >= n) return -1;
    }
    return (static_cast<int64_t>(i[2]) * n + i[1]) * n + i[0];
  };
  auto far_from = [&](const Mesh& from, const Mesh& to) {
    std::vector<float> d(from.vertices.size(), std::numeric_limits<float>::infinity());
    if (!to.empty() && !from.vertices.empty())
      d = geometry::SurfaceLocator(to).distances(from.vertices);
    std::vector<uint8_t> far(d.size());
    for (size_t v = 0; v < d.size(); ++v) far[v] = d[v] > o.tau;
    return far;
  };
  // Appeared or moved.
  const auto appeared = far_from(edited_model, roundtrip_model);
  for (size_t v = 0; v < appeared.size(); ++v) {
    const Vec3& p = edited_model.vertices[v];
    const int64_t i = voxel(p);
    // Drift: in front of (or on) a source surface that I_E shows unchanged, it would be seen;
    // in a hidden part of the source, it cannot have been asked for.
    if (appeared[v] && i >= 0 && view.allowed(p) && !view.seen_unchanged_front(p, o.depth_band) &&
        !(o.keep_hidden && view.is_hidden(p)))
      marks[i] = 1;
  }
  // Went away, as I_E shows: source vertices and face centres on I_E's background.
  auto went_away = [&](const Vec3& p) {
    const int64_t i = voxel(p);
    if (i >= 0 && view.allowed(p) && view.seen_empty(p)) marks[i] = 1;
  };
  // Seen and unchanged: the source's surface that I_E shows as I_S did is protected, and so are
  // its hidden parts.
  auto visit_source = [&](const Vec3& p) {
    went_away(p);
    const int64_t i = voxel(p);
    if (i >= 0 &&
        (view.seen_unchanged_surface(p, o.depth_band) || (o.keep_hidden && view.is_hidden(p))))
      protect[i] = 1;
  };
  for (const auto& p : source_model.vertices) visit_source(p);
  for (const auto& t : source_model.faces)
    visit_source(
        (source_model.vertices[t[0]] + source_model.vertices[t[1]] + source_model.vertices[t[2]]) /
        3.f);
  // Lost by the decode: a change where I_E shows background there (it went away) or differs
  // from I_S (it was replaced); where I_E shows the object as I_S did, the decode broke it and the
  // source keeps it (protected). Without the views the decode is believed.
  const auto lost = far_from(roundtrip_model, edited_model);
  for (size_t v = 0; v < lost.size(); ++v) {
    if (!lost[v]) continue;
    const Vec3& p = roundtrip_model.vertices[v];
    const int64_t i = voxel(p);
    if (i < 0) continue;
    if ((view.seen_same && view.seen_same(p) && !view.seen_empty(p)) ||
        (o.keep_hidden && view.is_hidden(p)))
      protect[i] = 1;
    else if (view.allowed(p))
      marks[i] = 1;
  }
  r.seed_voxels = std::count(marks.begin(), marks.end(), uint8_t{1});

  auto max_op = [](const std::vector<uint8_t>& g, size_t i, size_t s, int a, int b) {
    uint8_t m = 0;
    for (int k = a; k <= b; ++k) m = std::max(m, g[i + static_cast<std::ptrdiff_t>(k) * s]);
    return m;
  };
  for (int axis = 0; axis < 3 && o.margin > 0; ++axis)
    marks = filter_axis(marks, n, axis, o.margin, max_op);
  for (size_t i = 0; i < marks.size(); ++i)
    if (protect[i]) marks[i] = 0;
  r.marked = marks;

  // Smoothed indicator (3-voxel box filter per axis), so that the boundary is not a staircase.
  std::vector<float> f(marks.begin(), marks.end());
  auto mean_op = [](const std::vector<float>& g, size_t i, size_t s, int a, int b) {
    float m = 0;
    for (int k = a; k <= b; ++k) m += g[i + static_cast<std::ptrdiff_t>(k) * s];
    return m / 3.f;  // zero padding outside the box
  };
  for (int axis = 0; axis < 3; ++axis) f = filter_axis(f, n, axis, 1, mean_op);
  r.field = std::move(f);
  return r;
}

// ---------------------------------------------------------------------------------------------
// Cutting a mesh along the zero of a per-vertex field.

Mesh clip_mesh(const Mesh& mesh, const std::vector<float>& phi, bool keep_inside,
               std::vector<uint8_t>* cut, const std::vector<uint8_t>* cut_before) {
  VECSET_CHECK(!cut_before || cut_before->size() == mesh.vertices.size(), ErrorCode::kShape,
               "clip_mesh: cut flags do not match the vertices");
  VECSET_CHECK(phi.size() == mesh.vertices.size(), ErrorCode::kShape, "clip_mesh: ", phi.size(),
               " field values for ", mesh.vertices.size(), " vertices");
  const bool uv = mesh.uvs.size() == mesh.vertices.size() && !mesh.uvs.empty();
  const bool col = mesh.has_colors();
  auto in = [&](int v) { return keep_inside ? phi[v] >= 0.f : phi[v] < 0.f; };

  Mesh out;
  out.texture = mesh.texture;
  out.base_color = mesh.base_color;
  std::vector<uint8_t> is_cut;
  // Whole vertices in their original order (only those a kept part uses).
  std::vector<uint8_t> used(mesh.vertices.size(), 0);
  for (const auto& t : mesh.faces)
    if (in(t[0]) || in(t[1]) || in(t[2]))
      for (int k = 0; k < 3; ++k)
        if (in(t[k])) used[t[k]] = 1;
  std::vector<int> remap(mesh.vertices.size(), -1);
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    if (!used[v]) continue;
    remap[v] = static_cast<int>(out.vertices.size());
    out.vertices.push_back(mesh.vertices[v]);
    if (uv) out.uvs.push_back(mesh.uvs[v]);
    if (col) out.colors.push_back(mesh.colors[v]);
    is_cut.push_back(cut_before ? (*cut_before)[v] : 0);
  }
  // One new vertex per cut edge, interpolated from the lower index to the higher one.
  std::map<std::pair<int, int>, int> edge_point;
  auto cut_point = [&](int a, int b) {
    const auto key = std::minmax(a, b);
    auto it = edge_point.find(key);
    if (it != edge_point.end()) return it->second;
    const int p = key.first, q = key.second;
    const float t = phi[p] / (phi[p] - phi[q]);
    const int id = static_cast<int>(out.vertices.size());
    out.vertices.push_back(mesh.vertices[p] + t * (mesh.vertices[q] - mesh.vertices[p]));
    if (uv) out.uvs.push_back(mesh.uvs[p] + t * (mesh.uvs[q] - mesh.uvs[p]));
    if (col) out.colors.push_back(mesh.colors[p] + t * (mesh.colors[q] - mesh.colors[p]));
    is_cut.push_back(1);
    edge_point.emplace(key, id);
    return id;
  };
  for (const auto& t : mesh.faces) {
    const int count = in(t[0]) + in(t[1]) + in(t[2]);
    if (count == 0) continue;
    if (count == 3) {
      out.faces.emplace_back(remap[t[0]], remap[t[1]], remap[t[2]]);
      continue;
    }
    // Rotate (keeping the winding) so that vertex 0 is the lone one: inside when count == 1,
    // outside when count == 2.
    int r = 0;
    while (in(t[r]) != (count == 1)) ++r;
    const int a = t[r], b = t[(r + 1) % 3], c = t[(r + 2) % 3];
    if (count == 1) {  // a inside: (a, ab, ca)
      out.faces.emplace_back(remap[a], cut_point(a, b), cut_point(c, a));
    } else {  // a outside, b and c inside: quad (b, c, ca, ab)
      const int ab = cut_point(a, b), ca = cut_point(c, a);
      out.faces.emplace_back(remap[b], remap[c], ca);
      out.faces.emplace_back(remap[b], ca, ab);
    }
  }
  if (cut) *cut = std::move(is_cut);
  return out;
}

// ---------------------------------------------------------------------------------------------
// Cut loops and the bridge between two of them.

namespace {

using PosKey = std::tuple<uint32_t, uint32_t, uint32_t>;
PosKey pos_key(const Vec3& p) {
  uint32_t k[3];
  for (int i = 0; i < 3; ++i) {
    float v = p[i] == 0.f ? 0.f : p[i];  // -0 and +0 are one point
    std::memcpy(&k[i], &v, 4);
  }
  return {k[0], k[1], k[2]};
}

}  // namespace

std::vector<std::vector<int>> cut_loops(const Mesh& mesh, const std::vector<uint8_t>& cut,
                                        int* open_chains) {
  VECSET_CHECK(cut.size() == mesh.vertices.size(), ErrorCode::kShape,
               "cut_loops: cut flags do not match the vertices");
  // Weld by position.
  std::map<PosKey, int> ids;
  std::vector<int> weld(mesh.vertices.size());
  for (size_t v = 0; v < mesh.vertices.size(); ++v)
    weld[v] = ids.emplace(pos_key(mesh.vertices[v]), static_cast<int>(ids.size())).first->second;
  std::map<std::pair<int, int>, int> directed;  // welded edge -> count
  for (const auto& t : mesh.faces)
    for (int k = 0; k < 3; ++k) ++directed[{weld[t[k]], weld[t[(k + 1) % 3]]}];
  // Boundary half-edges between cut vertices: welded start -> (mesh vertex, welded end).
  std::multimap<int, std::pair<int, int>> next;
  for (const auto& t : mesh.faces)
    for (int k = 0; k < 3; ++k) {
      const int a = t[k], b = t[(k + 1) % 3];
      if (!cut[a] || !cut[b] || weld[a] == weld[b]) continue;
      if (directed.count({weld[b], weld[a]})) continue;
      next.emplace(weld[a], std::make_pair(a, weld[b]));
    }
  // Chains are traced from their first point (a start no edge ends at), loops from anywhere.
  std::map<int, int> incoming;
  for (const auto& [from, e] : next) ++incoming[e.second];
  std::vector<std::vector<int>> loops;
  while (!next.empty()) {
    auto it = next.begin();
    for (auto c = next.begin(); c != next.end(); ++c)
      if (incoming[c->first] == 0) {
        it = c;
        break;
      }
    const int start = it->first;
    std::vector<int> loop;
    int at = start;
    bool closed = false;
    while (true) {
      auto e = next.find(at);
      if (e == next.end()) break;
      loop.push_back(e->second.first);
      at = e->second.second;
      --incoming[at];
      next.erase(e);
      if (at == start) {
        closed = true;
        break;
      }
    }
    if (closed && loop.size() >= 3)
      loops.push_back(std::move(loop));
    else if (open_chains)
      ++*open_chains;
  }
  return loops;
}

std::vector<Tri> zip_loops(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  const int n = static_cast<int>(a.size()), m = static_cast<int>(b.size());
  std::vector<Tri> tris;
  if (n < 2 || m < 2) return tris;
  // c_k = b[-k mod m] runs the same way round as a.
  auto c_index = [&](int k) { return ((-k) % m + m) % m; };
  int i0 = 0, k0 = 0;
  float best = std::numeric_limits<float>::infinity();
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < m; ++k) {
      const float d = (a[i] - b[c_index(k)]).squaredNorm();
      if (d < best) best = d, i0 = i, k0 = k;
    }
  int di = 0, dk = 0;
  while (di < n || dk < m) {
    const int ia = (i0 + di) % n, ia1 = (i0 + di + 1) % n;
    const int kc = c_index(k0 + dk), kc1 = c_index(k0 + dk + 1);
    bool step_a = di < n;
    if (step_a && dk < m) step_a = (a[ia1] - b[kc]).squaredNorm() <= (b[kc1] - a[ia]).squaredNorm();
    if (step_a) {
      tris.emplace_back(ia1, ia, n + kc);
      ++di;
    } else {
      tris.emplace_back(n + kc, n + kc1, ia);
      ++dk;
    }
  }
  return tris;
}

// ---------------------------------------------------------------------------------------------
// The assembly.

nlohmann::json KeptSource::to_json() const {
  return {{"region_empty", region_empty},
          {"region_volume_model", region_volume},
          {"source_faces", source_faces},
          {"source_faces_kept", source_faces_kept},
          {"source_faces_cut", source_faces_cut},
          {"added_faces", added.faces.size()},
          {"loops_zipped", loops_zipped},
          {"loops_capped", loops_capped},
          {"carved_faces", carved_faces},
          {"loops_open", loops_open},
          {"seam_length", seam_length},
          {"max_gap", max_gap},
          {"seconds", seconds}};
}

namespace {

double loop_length(const std::vector<Vec3>& p) {
  double s = 0;
  for (size_t i = 0; i < p.size(); ++i) s += (p[(i + 1) % p.size()] - p[i]).norm();
  return s;
}

// Largest and mean distance from the points of a to the polyline b.
std::pair<double, double> loop_distance(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  double worst = 0, sum = 0;
  for (const auto& p : a) {
    float best = std::numeric_limits<float>::infinity();
    for (size_t j = 0; j < b.size(); ++j) {
      const Vec3 &q0 = b[j], &q1 = b[(j + 1) % b.size()];
      const Vec3 e = q1 - q0;
      const float t =
          std::clamp(e.squaredNorm() > 0 ? (p - q0).dot(e) / e.squaredNorm() : 0.f, 0.f, 1.f);
      best = std::min(best, (q0 + t * e - p).norm());
    }
    worst = std::max(worst, static_cast<double>(best));
    sum += best;
  }
  return {worst, a.empty() ? 0.0 : sum / a.size()};
}

// Closes a boundary loop of `m` (vertex indices in the order of its boundary half-edges) with a fan
// about its centroid, wound like the faces beside it.
void cap_loop(Mesh& m, const std::vector<int>& loop) {
  Vec3 c = Vec3::Zero();
  for (int v : loop) c += m.vertices[v];
  c /= static_cast<float>(loop.size());
  const int centre = static_cast<int>(m.vertices.size());
  m.vertices.push_back(c);
  const size_t n = loop.size();
  for (size_t i = 0; i < n; ++i) m.faces.emplace_back(loop[(i + 1) % n], loop[i], centre);
}

std::vector<Vec3> points_of(const Mesh& m, const std::vector<int>& loop) {
  std::vector<Vec3> p;
  p.reserve(loop.size());
  for (int v : loop) p.push_back(m.vertices[v]);
  return p;
}

}  // namespace

KeptSource keep_source(const Mesh& source_user, const Mesh& edited_model,
                       const Mesh& roundtrip_model, const geometry::Similarity& to_model,
                       const EditViewTests& view, const KeepSourceOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  KeptSource ks;
  ks.source_faces = static_cast<int64_t>(source_user.faces.size());
  const auto region = change_region(geometry::transformed(source_user, to_model), edited_model,
                                    roundtrip_model, view, o);
  ks.region_volume = region.volume();
  ks.region_empty = region.empty();
  auto finish = [&] {
    ks.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return ks;
  };
  if (region.empty()) {
    ks.kept = source_user;
    ks.source_faces_kept = ks.source_faces;
    return finish();
  }
  const auto to_user = to_model.inverse();

  // The source outside R.
  std::vector<float> phi_s(source_user.vertices.size());
  for (size_t v = 0; v < phi_s.size(); ++v)
    phi_s[v] = region.phi(to_model.apply(source_user.vertices[v]));
  std::vector<uint8_t> cut_s, cut_e;
  ks.kept = clip_mesh(source_user, phi_s, false, &cut_s);
  for (const auto& t : source_user.faces) {
    const int out = (phi_s[t[0]] >= 0) + (phi_s[t[1]] >= 0) + (phi_s[t[2]] >= 0);
    ks.source_faces_kept += out == 0;
    ks.source_faces_cut += out == 1 || out == 2;
  }

  // The edited decode inside R, in the user frame.
  std::vector<float> phi_e(edited_model.vertices.size());
  for (size_t v = 0; v < phi_e.size(); ++v) phi_e[v] = region.phi(edited_model.vertices[v]);
  Mesh inside = clip_mesh(edited_model, phi_e, true, &cut_e);
  if (view.silhouette) {  // carve by I_E's silhouette inside the mask frustum
    std::vector<float> psi(inside.vertices.size());
    for (size_t v = 0; v < psi.size(); ++v) {
      const Vec3& p = inside.vertices[v];
      psi[v] = view.allowed(p) ? view.silhouette(p) : 0.5f;
      // In front of a source surface that I_E shows unchanged: it would hide that surface.
      if (view.seen_same && view.depth_behind && view.seen_same(p))
        psi[v] = std::min(psi[v],
                          0.5f * std::clamp(view.depth_behind(p) / o.depth_band + 1.f, -1.f, 1.f));
    }
    std::vector<uint8_t> cut_psi;
    Mesh carved = clip_mesh(inside, psi, true, &cut_psi, &cut_e);
    for (const auto& t : inside.faces)
      ks.carved_faces += psi[t[0]] < 0 || psi[t[1]] < 0 || psi[t[2]] < 0;
    inside = std::move(carved);
    cut_e = std::move(cut_psi);
  }
  ks.added = geometry::transformed(inside, to_user);
  ks.added.colors.clear();
  ks.added.uvs.clear();
  ks.added.texture.reset();
  ks.added.base_color = source_user.base_color;

  // Zip each cut loop of the kept part to the nearest unused cut loop of the added part.
  const auto loops_s = cut_loops(ks.kept, cut_s, &ks.loops_open);
  const auto loops_e = cut_loops(ks.added, cut_e, &ks.loops_open);
  std::vector<std::vector<Vec3>> pts_e;
  for (const auto& l : loops_e) pts_e.push_back(points_of(ks.added, l));
  std::vector<uint8_t> used(loops_e.size(), 0);
  const double max_gap_user = o.max_gap / to_model.scale;
  for (const auto& ls : loops_s) {
    const auto ps = points_of(ks.kept, ls);
    ks.seam_length += loop_length(ps);
    int best = -1;
    double best_mean = std::numeric_limits<double>::infinity(), best_worst = 0;
    for (size_t j = 0; j < loops_e.size(); ++j) {
      if (used[j]) continue;
      const auto [worst, mean] = loop_distance(ps, pts_e[j]);
      const double mean_back = loop_distance(pts_e[j], ps).second;
      if (mean > max_gap_user || mean_back > max_gap_user) continue;
      if (mean < best_mean) best = static_cast<int>(j), best_mean = mean, best_worst = worst;
    }
    if (best < 0) {  // nothing to join: a fan about the centroid closes it
      const int base = static_cast<int>(ks.added.vertices.size());
      for (const auto& p : ps) ks.added.vertices.push_back(p);
      std::vector<int> copy(ps.size());
      for (size_t i = 0; i < ps.size(); ++i) copy[i] = base + static_cast<int>(i);
      cap_loop(ks.added, copy);
      ++ks.loops_capped;
      continue;
    }
    used[best] = 1;
    ++ks.loops_zipped;
    ks.max_gap = std::max(ks.max_gap, best_worst);
    // The bridge references copies of the kept loop's points, appended to the added part.
    const int base = static_cast<int>(ks.added.vertices.size());
    for (const auto& p : ps) ks.added.vertices.push_back(p);
    const int n = static_cast<int>(ps.size());
    for (const auto& t : zip_loops(ps, pts_e[best])) {
      Tri f;
      for (int k = 0; k < 3; ++k) f[k] = t[k] < n ? base + t[k] : loops_e[best][t[k] - n];
      ks.added.faces.push_back(f);
    }
  }
  // The decode's own loops without a partner (its cut where the source has no surface, and the
  // silhouette carving) are capped too.
  for (size_t j = 0; j < loops_e.size(); ++j)
    if (!used[j]) {
      cap_loop(ks.added, loops_e[j]);
      ++ks.loops_capped;
    }
  return finish();
}

Mesh merge_parts(const Mesh& kept, const Mesh& added) {
  Mesh out;
  out.vertices = kept.vertices;
  out.vertices.insert(out.vertices.end(), added.vertices.begin(), added.vertices.end());
  out.faces = kept.faces;
  const int off = static_cast<int>(kept.vertices.size());
  for (const auto& f : added.faces) out.faces.emplace_back(f[0] + off, f[1] + off, f[2] + off);
  const bool kept_coloured = kept.has_colors() || kept.has_texture();
  const bool added_coloured = added.has_colors() || added.has_texture();
  if (!kept_coloured && !added_coloured) {
    out.base_color = kept.base_color;
    return out;
  }
  // Per-vertex colours of a part: its own, its texture at the vertex, or its base colour.
  auto colours_of = [](const Mesh& m, std::vector<Vec3>& dst) {
    if (m.has_colors() && !m.has_texture()) {
      dst.insert(dst.end(), m.colors.begin(), m.colors.end());  // as surface_color reads them
      return;
    }
    std::vector<Vec3> c(m.vertices.size(), m.base_color.head<3>());
    if (m.has_texture())
      for (size_t f = 0; f < m.faces.size(); ++f)
        for (int k = 0; k < 3; ++k)
          c[m.faces[f][k]] = geometry::surface_color(m, static_cast<int>(f), k == 1 ? 1.f : 0.f,
                                                     k == 2 ? 1.f : 0.f);
    dst.insert(dst.end(), c.begin(), c.end());
  };
  colours_of(kept, out.colors);
  colours_of(added, out.colors);
  return out;
}

}  // namespace vecset::edit
