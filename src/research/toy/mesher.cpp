#include "toy/mesher.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace vecset::toy {

bool project_to_surface(const Shape& shape, Vec3& p, int max_iter, float tol) {
  for (int it = 0; it < max_iter; ++it) {
    Vec3 g;
    const float f = shape.sdf(p, nullptr, &g);
    if (std::abs(f) <= tol) return true;
    const float g2 = g.squaredNorm();
    if (g2 < 1e-12f) return false;
    p -= (f / g2) * g;
  }
  return std::abs(shape.sdf(p)) <= tol;
}

namespace {

constexpr int kEdges[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3},
                               {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};

struct Grid {
  int n;  // cells per axis
  float bound, h;
  std::vector<float> v;  // (n+1)^3 node values
  size_t node(int i, int j, int k) const {
    return size_t(i) + size_t(n + 1) * (size_t(j) + size_t(n + 1) * k);
  }
  Vec3 pos(int i, int j, int k) const {
    return Vec3(-bound + i * h, -bound + j * h, -bound + k * h);
  }
};

// Node values of the SDF, evaluated only in blocks near the surface; elsewhere the nodes get the
// value at their block's centre, which has the right sign.
void fill_grid(const Shape& shape, Grid& g) {
  const int n = g.n, B = 8, nb = (n + B - 1) / B;
  std::vector<float> center_value(size_t(nb) * nb * nb);
  std::vector<char> active(center_value.size());
  for (int bk = 0; bk < nb; ++bk)
    for (int bj = 0; bj < nb; ++bj)
      for (int bi = 0; bi < nb; ++bi) {
        const int i0 = bi * B, j0 = bj * B, k0 = bk * B;
        const int i1 = std::min(i0 + B, n), j1 = std::min(j0 + B, n), k1 = std::min(k0 + B, n);
        const Vec3 c = 0.5f * (g.pos(i0, j0, k0) + g.pos(i1, j1, k1));
        const float half_diag =
            0.5f * g.h *
            std::sqrt(float((i1 - i0) * (i1 - i0) + (j1 - j0) * (j1 - j0) + (k1 - k0) * (k1 - k0)));
        const float f = shape.sdf(c);
        const size_t b = size_t(bi) + size_t(nb) * (bj + size_t(nb) * bk);
        center_value[b] = f;
        // Margin: SDFs here are 1-Lipschitz except the ellipsoid approximation; 1.5x covers it.
        active[b] = std::abs(f) <= 1.5f * half_diag + 2.f * g.h;
      }
  g.v.assign(size_t(n + 1) * (n + 1) * (n + 1), 0.f);
  auto blocks_of = [&](int i, int* lo, int* hi) {
    *hi = std::min(i / B, nb - 1);
    *lo = (i % B == 0 && i > 0) ? i / B - 1 : *hi;
  };
  for (int k = 0; k <= n; ++k) {
    int bk0, bk1;
    blocks_of(k, &bk0, &bk1);
    for (int j = 0; j <= n; ++j) {
      int bj0, bj1;
      blocks_of(j, &bj0, &bj1);
      for (int i = 0; i <= n; ++i) {
        int bi0, bi1;
        blocks_of(i, &bi0, &bi1);
        bool any = false;
        float fill = 0.f;
        for (int bk = bk0; bk <= bk1 && !any; ++bk)
          for (int bj = bj0; bj <= bj1 && !any; ++bj)
            for (int bi = bi0; bi <= bi1 && !any; ++bi) {
              const size_t b = size_t(bi) + size_t(nb) * (bj + size_t(nb) * bk);
              any = active[b];
              fill = center_value[b];
            }
        g.v[g.node(i, j, k)] = any ? shape.sdf(g.pos(i, j, k)) : fill;
      }
    }
  }
}

// Vertex of one surface cell: quadric minimiser of the tangent planes at the edge crossings,
// truncated to the well-determined directions around the crossings' mean, kept inside the cell.
Vec3 cell_vertex(const Shape& shape, const Grid& g, int i, int j, int k, const float* cv,
                 bool sharp) {
  Vec3 corner[8];
  for (int c = 0; c < 8; ++c)
    corner[c] = g.pos(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
  Vec3 pts[12], nrm[12];
  int m = 0;
  Vec3 mean = Vec3::Zero();
  for (const auto& e : kEdges) {
    const float a = cv[e[0]], b = cv[e[1]];
    if ((a < 0.f) == (b < 0.f)) continue;
    const float t = a / (a - b);
    pts[m] = corner[e[0]] + t * (corner[e[1]] - corner[e[0]]);
    mean += pts[m];
    ++m;
  }
  mean /= float(m);
  if (!sharp) return mean;
  Eigen::Matrix3f ata = Eigen::Matrix3f::Zero();
  Vec3 atb = Vec3::Zero();
  for (int q = 0; q < m; ++q) {
    nrm[q] = shape.normal(pts[q]);
    ata += nrm[q] * nrm[q].transpose();
    atb += nrm[q] * nrm[q].dot(pts[q] - mean);
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f> es(ata);
  const Vec3 ev = es.eigenvalues();
  const float lmax = ev.maxCoeff();
  Vec3 x = mean;
  for (int d = 0; d < 3; ++d) {
    if (ev[d] < 0.02f * lmax || ev[d] <= 0.f) continue;
    const Vec3 u = es.eigenvectors().col(d);
    x += (u.dot(atb) / ev[d]) * u;
  }
  const Vec3 lo = corner[0].array() - 0.5f * g.h, hi = corner[7].array() + 0.5f * g.h;
  if ((x.array() < lo.array()).any() || (x.array() > hi.array()).any()) return mean;
  return x;
}

}  // namespace

geometry::Mesh mesh_shape(const Shape& shape, const MeshOptions& opt,
                          std::vector<int>* vertex_part) {
  VECSET_CHECK(opt.resolution >= 4 && opt.resolution <= 512, ErrorCode::kUsage,
               "mesh_shape: resolution must be in [4, 512], got ", opt.resolution);
  VECSET_CHECK(!shape.parts.empty(), ErrorCode::kInvalidInput,
               "mesh_shape: the shape has no parts");
  Grid g;
  g.n = opt.resolution;
  g.bound = opt.bound;
  g.h = 2.f * opt.bound / opt.resolution;
  fill_grid(shape, g);
  const int n = g.n;

  geometry::Mesh mesh;
  std::vector<int> cell_index(size_t(n) * n * n, -1);
  auto cell = [n](int i, int j, int k) {
    return size_t(i) + size_t(n) * (size_t(j) + size_t(n) * k);
  };
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        float cv[8];
        int inside = 0;
        for (int c = 0; c < 8; ++c) {
          cv[c] = g.v[g.node(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1))];
          inside += cv[c] < 0.f;
        }
        if (inside == 0 || inside == 8) continue;
        Vec3 x = cell_vertex(shape, g, i, j, k, cv, opt.sharp);
        if (opt.project) {
          // Keep the projection unless it jumped to a far sheet of the surface.
          Vec3 y = x;
          project_to_surface(shape, y, 8, 1e-6f);
          if ((y - x).norm() < 1.5f * g.h) x = y;
        }
        cell_index[cell(i, j, k)] = static_cast<int>(mesh.vertices.size());
        mesh.vertices.push_back(x);
      }

  auto quad = [&](size_t c0, size_t c1, size_t c2, size_t c3, bool flip) {
    int q[4] = {cell_index[c0], cell_index[c1], cell_index[c2], cell_index[c3]};
    if (q[0] < 0 || q[1] < 0 || q[2] < 0 || q[3] < 0) return;
    if (flip) std::swap(q[1], q[3]);
    const auto& V = mesh.vertices;
    if ((V[q[0]] - V[q[2]]).squaredNorm() <= (V[q[1]] - V[q[3]]).squaredNorm()) {
      mesh.faces.emplace_back(q[0], q[1], q[2]);
      mesh.faces.emplace_back(q[0], q[2], q[3]);
    } else {
      mesh.faces.emplace_back(q[0], q[1], q[3]);
      mesh.faces.emplace_back(q[1], q[2], q[3]);
    }
  };
  for (int k = 0; k <= n; ++k)
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) {
        const bool in0 = g.v[g.node(i, j, k)] < 0.f;
        if (i < n && j > 0 && k > 0 && j < n && k < n && in0 != (g.v[g.node(i + 1, j, k)] < 0.f))
          quad(cell(i, j - 1, k - 1), cell(i, j, k - 1), cell(i, j, k), cell(i, j - 1, k), !in0);
        if (j < n && i > 0 && k > 0 && i < n && k < n && in0 != (g.v[g.node(i, j + 1, k)] < 0.f))
          quad(cell(i - 1, j, k - 1), cell(i - 1, j, k), cell(i, j, k), cell(i, j, k - 1), !in0);
        if (k < n && i > 0 && j > 0 && i < n && j < n && in0 != (g.v[g.node(i, j, k + 1)] < 0.f))
          quad(cell(i - 1, j - 1, k), cell(i, j - 1, k), cell(i, j, k), cell(i - 1, j, k), !in0);
      }

  std::vector<int> parts(mesh.vertices.size());
  for (size_t v = 0; v < mesh.vertices.size(); ++v) parts[v] = shape.part_at(mesh.vertices[v]);
  if (opt.colors) {
    mesh.colors.resize(mesh.vertices.size());
    for (size_t v = 0; v < mesh.vertices.size(); ++v) mesh.colors[v] = shape.parts[parts[v]].color;
  }
  if (vertex_part) *vertex_part = std::move(parts);
  return mesh;
}

}  // namespace vecset::toy
