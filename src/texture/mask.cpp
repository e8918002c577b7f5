#include "texture/mask.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <unordered_map>

#include "core/error.h"

namespace vecset::texture {

std::vector<uint8_t> ellipse_kernel(int k) {
  VECSET_CHECK(k >= 1 && k % 2 == 1, ErrorCode::kUsage, "ellipse kernel size ", k,
               " must be odd and positive");
  // cv::getStructuringElement(MORPH_ELLIPSE): for each row, the columns within the ellipse of
  // semi-axes (k/2, k/2) centred on the middle cell.
  std::vector<uint8_t> out(size_t(k) * k, 0);
  const int r = k / 2;
  if (r == 0) {
    out[0] = 1;
    return out;
  }
  const double inv_r2 = 1.0 / (double(r) * r);
  for (int i = 0; i < k; ++i) {
    const int dy = i - r;
    int dx = 0;
    if (std::abs(dy) <= r)
      dx = static_cast<int>(std::lround(r * std::sqrt(std::max(0.0, 1.0 - dy * dy * inv_r2))));
    for (int j = std::max(0, r - dx); j <= std::min(k - 1, r + dx); ++j) out[size_t(i) * k + j] = 1;
  }
  return out;
}

namespace {

Image morph(const Image& mask, int k, int iterations, bool dilation) {
  VECSET_CHECK(mask.channels == 1, ErrorCode::kShape,
               "mask morphology: expected a 1-channel mask, got ", mask.channels, " channels");
  VECSET_CHECK(iterations >= 0, ErrorCode::kUsage, "mask morphology: iterations ", iterations,
               " must be >= 0");
  const auto ker = ellipse_kernel(k);
  const int r = k / 2, W = mask.width, H = mask.height;
  std::vector<uint8_t> cur(size_t(W) * H), next(size_t(W) * H);
  for (size_t i = 0; i < cur.size(); ++i) cur[i] = mask.data[i] > 0.5f;
  for (int it = 0; it < iterations; ++it) {
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        bool v = !dilation;
        for (int i = 0; i < k && v != dilation; ++i) {
          const int yy = y + i - r;
          if (yy < 0 || yy >= H) continue;  // outside: neutral element of either operation
          for (int j = 0; j < k; ++j) {
            if (!ker[size_t(i) * k + j]) continue;
            const int xx = x + j - r;
            if (xx < 0 || xx >= W) continue;
            const bool s = cur[size_t(yy) * W + xx];
            if (dilation && s) {
              v = true;
              break;
            }
            if (!dilation && !s) {
              v = false;
              break;
            }
          }
        }
        next[size_t(y) * W + x] = v;
      }
    cur.swap(next);
  }
  Image out(W, H, 1);
  for (size_t i = 0; i < cur.size(); ++i) out.data[i] = cur[i] ? 1.f : 0.f;
  return out;
}

struct PosKey {
  uint32_t x, y, z;
  bool operator==(const PosKey& o) const { return x == o.x && y == o.y && z == o.z; }
};
struct PosHash {
  size_t operator()(const PosKey& k) const {
    return (size_t(k.x) * 73856093u) ^ (size_t(k.y) * 19349663u) ^ (size_t(k.z) * 83492791u);
  }
};

}  // namespace

Image erode(const Image& mask, int k, int iterations) {
  return morph(mask, k, iterations, false);
}
Image dilate(const Image& mask, int k, int iterations) {
  return morph(mask, k, iterations, true);
}

std::vector<int> weld_groups(const geometry::Mesh& mesh, int* groups) {
  std::unordered_map<PosKey, int, PosHash> ids;
  ids.reserve(mesh.vertices.size() * 2);
  std::vector<int> out(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    PosKey key;
    // +0.0 and -0.0 are one position.
    const float x = mesh.vertices[i].x() + 0.f, y = mesh.vertices[i].y() + 0.f,
                z = mesh.vertices[i].z() + 0.f;
    std::memcpy(&key.x, &x, 4);
    std::memcpy(&key.y, &y, 4);
    std::memcpy(&key.z, &z, 4);
    auto it = ids.emplace(key, static_cast<int>(ids.size())).first;
    out[i] = it->second;
  }
  if (groups) *groups = static_cast<int>(ids.size());
  return out;
}

Adjacency mesh_adjacency(const geometry::Mesh& mesh) {
  Adjacency adj;
  int n = 0;
  adj.group = weld_groups(mesh, &n);
  std::vector<std::vector<int>> lists(n);
  for (const auto& f : mesh.faces)
    for (int e = 0; e < 3; ++e) {
      const int a = adj.group[f[e]], b = adj.group[f[(e + 1) % 3]];
      if (a == b) continue;
      lists[a].push_back(b);
      lists[b].push_back(a);
    }
  adj.offset.assign(n + 1, 0);
  for (int g = 0; g < n; ++g) {
    auto& l = lists[g];
    std::sort(l.begin(), l.end());
    l.erase(std::unique(l.begin(), l.end()), l.end());
    adj.offset[g + 1] = adj.offset[g] + static_cast<int>(l.size());
  }
  adj.neighbours.reserve(adj.offset[n]);
  for (const auto& l : lists) adj.neighbours.insert(adj.neighbours.end(), l.begin(), l.end());
  return adj;
}

namespace {

std::vector<uint8_t> morph_groups(const Adjacency& adj, const std::vector<uint8_t>& flags,
                                  int rings, bool growing) {
  VECSET_CHECK(flags.size() == adj.group.size(), ErrorCode::kShape, "vertex flags: ", flags.size(),
               " values for ", adj.group.size(), " vertices");
  VECSET_CHECK(rings >= 0, ErrorCode::kUsage, "rings ", rings, " must be >= 0");
  const int n = adj.groups();
  std::vector<uint8_t> g(n, 0), next;
  for (size_t v = 0; v < flags.size(); ++v)
    if (flags[v]) g[adj.group[v]] = 1;
  for (int r = 0; r < rings; ++r) {
    next = g;
    for (int i = 0; i < n; ++i) {
      if (bool(g[i]) == growing) continue;
      for (int k = adj.offset[i]; k < adj.offset[i + 1]; ++k)
        if (bool(g[adj.neighbours[k]]) == growing) {
          next[i] = growing;
          break;
        }
    }
    g.swap(next);
  }
  std::vector<uint8_t> out(flags.size());
  for (size_t v = 0; v < flags.size(); ++v) out[v] = g[adj.group[v]];
  return out;
}

}  // namespace

std::vector<uint8_t> grow(const Adjacency& adj, const std::vector<uint8_t>& flags, int rings) {
  return morph_groups(adj, flags, rings, true);
}
std::vector<uint8_t> shrink(const Adjacency& adj, const std::vector<uint8_t>& flags, int rings) {
  return morph_groups(adj, flags, rings, false);
}

}  // namespace vecset::texture
