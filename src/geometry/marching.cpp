#include "geometry/marching.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace vecset::geometry {
namespace {

// Cube geometry in corner-bit coordinates: corner c = (c & 1, (c >> 1) & 1, (c >> 2) & 1).
Vec3 corner_pos(int c) {
  return Vec3(float(c & 1), float((c >> 1) & 1), float((c >> 2) & 1));
}

// The two other axes of `axis`, lower first.
void other_axes(int axis, int& b, int& c) {
  b = axis == 0 ? 1 : 0;
  c = axis == 2 ? 1 : 2;
}

// Edge id of the edge along `axis` whose other corner bits are those of corner `c`.
int edge_id(int axis, int corner) {
  int b, c;
  other_axes(axis, b, c);
  return 4 * axis + ((corner >> b) & 1) + 2 * ((corner >> c) & 1);
}

// Lower corner of edge e (axis bit cleared).
int edge_lower_corner(int e) {
  const int axis = e / 4, combo = e % 4;
  int b, c;
  other_axes(axis, b, c);
  return ((combo & 1) << b) | (((combo >> 1) & 1) << c);
}

Vec3 edge_mid(int e) {
  const int lo = edge_lower_corner(e);
  Vec3 p = corner_pos(lo);
  p[e / 4] += 0.5f;
  return p;
}

// The two cube faces that contain edge e, as a 6-bit set (bit 2 * axis + side).
int edge_faces(int e) {
  const int axis = e / 4, lo = edge_lower_corner(e);
  int b, c;
  other_axes(axis, b, c);
  return (1 << (2 * b + ((lo >> b) & 1))) | (1 << (2 * c + ((lo >> c) & 1)));
}

// A triangle edge joining the crossings of two cube edges that lie on a common cube face would be
// shared with the neighbouring cell whenever that cell's triangulation picks the same chord
// (a loop passing through an ambiguous face twice), giving a non-manifold edge. Chords are
// therefore restricted to pairs of cube edges with no common face; loop segments themselves are
// fine.
bool chord_allowed(int e1, int e2) {
  return (edge_faces(e1) & edge_faces(e2)) == 0;
}

// Triangulates the polygon `poly` (cube edge ids in loop order) with allowed chords only,
// by backtracking on the apex of the triangle over the edge poly[0]-poly[1].
bool triangulate(const std::vector<int>& poly, std::vector<std::array<int, 3>>& out) {
  const size_t k = poly.size();
  if (k < 3) return k == 0;
  if (k == 3) {
    out.push_back({poly[0], poly[1], poly[2]});
    return true;
  }
  for (size_t m = 2; m < k; ++m) {
    if (m != 2 && !chord_allowed(poly[1], poly[m])) continue;
    if (m != k - 1 && !chord_allowed(poly[m], poly[0])) continue;
    std::vector<int> left(poly.begin() + 1, poly.begin() + m + 1);  // poly[1..m]
    std::vector<int> right(poly.begin() + m, poly.end());           // poly[m..k-1], poly[0]
    right.push_back(poly[0]);
    const size_t mark = out.size();
    out.push_back({poly[0], poly[1], poly[m]});
    if ((left.size() < 3 || triangulate(left, out)) &&
        (right.size() < 3 || triangulate(right, out)))
      return true;
    out.resize(mark);
  }
  return false;
}

// Builds the triangle list of one case by chaining per-face segments into loops.
std::vector<std::array<int, 3>> build_case(int mask) {
  auto inside = [mask](int c) { return ((mask >> c) & 1) != 0; };
  int next[12];
  int starts[12] = {0}, ends[12] = {0};
  std::fill(next, next + 12, -1);
  auto add_segment = [&](int e1, int e2, const Vec3& inside_point, const Vec3& f_out) {
    // Orient so that the inside lies on the right of the segment seen from outside the cube:
    // ((Q - P) x (inside - P)) . f_out < 0. This winds the loops counter-clockwise around the
    // outward surface normal.
    const Vec3 p = edge_mid(e1), q = edge_mid(e2);
    if ((q - p).cross(inside_point - p).dot(f_out) > 0) std::swap(e1, e2);
    next[e1] = e2;
    ++starts[e1];
    ++ends[e2];
  };
  for (int axis = 0; axis < 3; ++axis) {
    int b, c;
    other_axes(axis, b, c);
    for (int side = 0; side < 2; ++side) {
      Vec3 f_out(0, 0, 0);
      f_out[axis] = side ? 1.f : -1.f;
      // Corners of this face in cyclic order.
      int q[4];
      const int base = side << axis;
      q[0] = base;
      q[1] = base | (1 << b);
      q[2] = base | (1 << b) | (1 << c);
      q[3] = base | (1 << c);
      int cross[4];  // edge between q[i] and q[i+1] when it crosses, else -1
      int n_cross = 0;
      for (int i = 0; i < 4; ++i) {
        const int u = q[i], v = q[(i + 1) % 4];
        if (inside(u) != inside(v)) {
          const int diff = u ^ v;
          const int ax = diff == (1 << b) ? b : c;
          cross[i] = edge_id(ax, u & ~diff);
          ++n_cross;
        } else {
          cross[i] = -1;
        }
      }
      if (n_cross == 2) {
        int e[2], m = 0;
        Vec3 centroid(0, 0, 0);
        int n_in = 0;
        for (int i = 0; i < 4; ++i) {
          if (cross[i] >= 0) e[m++] = cross[i];
          if (inside(q[i])) {
            centroid += corner_pos(q[i]);
            ++n_in;
          }
        }
        add_segment(e[0], e[1], centroid / float(n_in), f_out);
      } else if (n_cross == 4) {
        // Ambiguous face: cut off each inside corner separately.
        for (int i = 0; i < 4; ++i)
          if (inside(q[i])) add_segment(cross[(i + 3) % 4], cross[i], corner_pos(q[i]), f_out);
      }
    }
  }
  std::vector<std::array<int, 3>> tris;
  bool used[12] = {false};
  for (int e = 0; e < 12; ++e) {
    if (starts[e] == 0 || used[e]) continue;
    std::vector<int> loop;
    int cur = e;
    while (!used[cur]) {
      used[cur] = true;
      loop.push_back(cur);
      cur = next[cur];
      VECSET_CHECK(cur >= 0, ErrorCode::kRuntime, "marching cubes table: open loop in case ", mask);
    }
    VECSET_CHECK(cur == e, ErrorCode::kRuntime, "marching cubes table: bad loop in case ", mask);
    VECSET_CHECK(triangulate(loop, tris), ErrorCode::kRuntime,
                 "marching cubes table: no face-free triangulation in case ", mask);
  }
  for (int e = 0; e < 12; ++e)
    VECSET_CHECK(starts[e] == ends[e] && starts[e] <= 1, ErrorCode::kRuntime,
                 "marching cubes table: inconsistent segments in case ", mask);
  return tris;
}

struct CaseTable {
  std::vector<std::array<int, 3>> cases[256];
  CaseTable() {
    for (int m = 0; m < 256; ++m) cases[m] = build_case(m);
  }
};

const CaseTable& table() {
  static const CaseTable t;
  return t;
}

}  // namespace

const std::vector<std::array<int, 3>>& marching_cubes_case(int mask) {
  VECSET_CHECK(mask >= 0 && mask < 256, ErrorCode::kUsage, "marching_cubes_case: mask ", mask,
               " is outside 0..255");
  return table().cases[mask];
}

Mesh marching_cubes(const ScalarGrid& grid, float iso, MarchingStats* stats) {
  const int64_t nx = grid.dims[0], ny = grid.dims[1], nz = grid.dims[2];
  VECSET_CHECK(nx >= 2 && ny >= 2 && nz >= 2, ErrorCode::kShape,
               "marching_cubes: grid needs at least 2 points per axis, got ", nx, "x", ny, "x", nz);
  VECSET_CHECK(static_cast<int64_t>(grid.values.size()) == nx * ny * nz, ErrorCode::kShape,
               "marching_cubes: grid has ", grid.values.size(), " values, expected ", nx * ny * nz);
  const CaseTable& tab = table();
  const float* val = grid.values.data();
  const int64_t plane = ny * nz;

  // Offsets of the 8 corners in the value array.
  int64_t corner_off[8];
  for (int c = 0; c < 8; ++c)
    corner_off[c] = (c & 1) * plane + ((c >> 1) & 1) * nz + ((c >> 2) & 1);

  // Vertex ids of grid edges: x-edges of the current cell layer; y- and z-edges of the planes
  // i (slot 0) and i + 1 (slot 1). -1 = not created yet.
  std::vector<int32_t> xe(plane),
      ye[2] = {std::vector<int32_t>(plane), std::vector<int32_t>(plane)},
      ze[2] = {std::vector<int32_t>(plane), std::vector<int32_t>(plane)};
  std::fill(ye[0].begin(), ye[0].end(), -1);
  std::fill(ze[0].begin(), ze[0].end(), -1);

  Mesh mesh;
  MarchingStats st;
  const Vec3 o = grid.origin, h = grid.spacing;

  for (int64_t i = 0; i + 1 < nx; ++i) {
    std::fill(xe.begin(), xe.end(), -1);
    std::fill(ye[1].begin(), ye[1].end(), -1);
    std::fill(ze[1].begin(), ze[1].end(), -1);
    for (int64_t j = 0; j + 1 < ny; ++j) {
      for (int64_t k = 0; k + 1 < nz; ++k) {
        const int64_t base = i * plane + j * nz + k;
        float v[8];
        int mask = 0;
        bool has_nan = false;
        for (int c = 0; c < 8; ++c) {
          v[c] = val[base + corner_off[c]];
          if (v[c] > iso) mask |= 1 << c;
          has_nan |= std::isnan(v[c]);
        }
        if (has_nan) {
          ++st.nan_cells;
          continue;
        }
        if (mask == 0 || mask == 255) continue;
        const auto& tris = tab.cases[mask];
        if (tris.empty()) continue;
        ++st.surface_cells;
        int32_t ids[12];
        std::fill(ids, ids + 12, -1);
        auto vertex = [&](int e) -> int32_t {
          if (ids[e] >= 0) return ids[e];
          const int axis = e / 4, combo = e % 4;
          int32_t* slot;
          int dx = 0, dy = 0, dz = 0;
          if (axis == 0) {
            dy = combo & 1;
            dz = combo >> 1;
            slot = &xe[(j + dy) * nz + (k + dz)];
          } else if (axis == 1) {
            dx = combo & 1;
            dz = combo >> 1;
            slot = &ye[dx][j * nz + (k + dz)];
          } else {
            dx = combo & 1;
            dy = combo >> 1;
            slot = &ze[dx][(j + dy) * nz + k];
          }
          if (*slot < 0) {
            const int lo = edge_lower_corner(e);
            const int hi = lo | (1 << axis);
            const float va = v[lo], vb = v[hi];
            const float t = (iso - va) / (vb - va);
            Eigen::Vector3f idx(float(i + dx), float(j + dy), float(k + dz));
            idx[axis] += t;
            *slot = static_cast<int32_t>(mesh.vertices.size());
            mesh.vertices.emplace_back(o + idx.cwiseProduct(h));
          }
          return ids[e] = *slot;
        };
        for (const auto& t : tris)
          mesh.faces.emplace_back(vertex(t[0]), vertex(t[1]), vertex(t[2]));
      }
    }
    std::swap(ye[0], ye[1]);
    std::swap(ze[0], ze[1]);
  }
  VECSET_CHECK(mesh.vertices.size() < size_t(INT32_MAX), ErrorCode::kUnsupported,
               "marching_cubes: more than 2^31 vertices");
  if (stats) *stats = st;
  return mesh;
}

}  // namespace vecset::geometry
