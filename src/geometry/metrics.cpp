#include "geometry/metrics.h"

#include <ATen/Parallel.h>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <tuple>

#include "core/error.h"
#include "geometry/sample.h"

#include <nanoflann.hpp>

namespace vecset::geometry {

std::vector<Vec3> voxel_downsample(const std::vector<Vec3>& points, float voxel) {
  if (voxel <= 0.f || points.empty()) return points;
  Eigen::Vector3d lo = points[0].cast<double>();
  for (const auto& p : points) lo = lo.cwiseMin(p.cast<double>());
  const Eigen::Vector3d origin = lo - Eigen::Vector3d::Constant(0.5 * voxel);
  struct Entry {
    int64_t x, y, z;
    int index;
  };
  std::vector<Entry> keys(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d r = (points[i].cast<double>() - origin) / double(voxel);
    keys[i] = {int64_t(std::floor(r.x())), int64_t(std::floor(r.y())), int64_t(std::floor(r.z())),
               int(i)};
  }
  std::sort(keys.begin(), keys.end(), [](const Entry& a, const Entry& b) {
    return std::tie(a.x, a.y, a.z, a.index) < std::tie(b.x, b.y, b.z, b.index);
  });
  std::vector<Vec3> out;
  for (size_t i = 0; i < keys.size();) {
    size_t j = i;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    while (j < keys.size() && keys[j].x == keys[i].x && keys[j].y == keys[i].y &&
           keys[j].z == keys[i].z)
      sum += points[keys[j++].index].cast<double>();
    out.push_back((sum / double(j - i)).cast<float>());
    i = j;
  }
  return out;
}

namespace {

struct CloudAdaptor {
  const std::vector<Vec3>& pts;
  size_t kdtree_get_point_count() const { return pts.size(); }
  float kdtree_get_pt(size_t i, size_t dim) const { return pts[i][dim]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};
using KdTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, CloudAdaptor>,
                                        CloudAdaptor, 3, uint32_t>;

}  // namespace

std::vector<float> nearest_distances(const std::vector<Vec3>& reference,
                                     const std::vector<Vec3>& queries, std::vector<int>* indices) {
  VECSET_CHECK(!reference.empty(), ErrorCode::kInvalidInput,
               "nearest-neighbour distances: the reference point set is empty");
  std::vector<float> out(queries.size());
  if (indices) indices->assign(queries.size(), -1);
  CloudAdaptor cloud{reference};
  KdTree tree(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(10));
  at::parallel_for(0, static_cast<int64_t>(queries.size()), 512, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      uint32_t idx = 0;
      float d2 = 0;
      tree.knnSearch(queries[i].data(), 1, &idx, &d2);
      // Recompute in full from the coordinates (nanoflann accumulates the same squares).
      out[i] = (reference[idx] - queries[i]).norm();
      if (indices) (*indices)[i] = static_cast<int>(idx);
    }
  });
  return out;
}

double chamfer_distance(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  VECSET_CHECK(!a.empty() && !b.empty(), ErrorCode::kInvalidInput,
               "Chamfer distance of an empty point set (", a.size(), " and ", b.size(), " points)");
  const std::vector<float> ab = nearest_distances(b, a);
  const std::vector<float> ba = nearest_distances(a, b);
  double sa = 0, sb = 0;
  for (float d : ab) sa += d;
  for (float d : ba) sb += d;
  return 0.5 * (sa / double(a.size()) + sb / double(b.size()));
}

double winding_number(const Mesh& volume, const Vec3& p) {
  // Van Oosterom & Strackee: tan(Omega/2) = a.(b x c) / (|a||b||c| + (a.b)|c| + (b.c)|a| +
  // (c.a)|b|), with a, b, c the corners relative to p.
  double w = 0;
  const Eigen::Vector3d q = p.cast<double>();
  for (const auto& t : volume.faces) {
    const Eigen::Vector3d a = volume.vertices[t[0]].cast<double>() - q;
    const Eigen::Vector3d b = volume.vertices[t[1]].cast<double>() - q;
    const Eigen::Vector3d c = volume.vertices[t[2]].cast<double>() - q;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    const double num = a.dot(b.cross(c));
    const double den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    w += 2.0 * std::atan2(num, den);
  }
  return w / (4.0 * M_PI);
}

bool is_closed(const Mesh& mesh) {
  // Weld by exact position (exporters split vertices at UV and normal seams), then require every
  // undirected edge to be used by an even, non-zero number of faces.
  std::map<std::tuple<float, float, float>, int> ids;
  std::vector<int> weld(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Vec3& v = mesh.vertices[i];
    weld[i] = ids.emplace(std::make_tuple(v.x(), v.y(), v.z()), int(ids.size())).first->second;
  }
  std::map<std::pair<int, int>, int> edges;
  for (const auto& f : mesh.faces)
    for (int k = 0; k < 3; ++k) {
      const int a = weld[f[k]], b = weld[f[(k + 1) % 3]];
      if (a == b) continue;
      ++edges[std::minmax(a, b)];
    }
  if (edges.empty()) return false;
  for (const auto& e : edges)
    if (e.second % 2) return false;
  return true;
}

std::vector<uint8_t> inside_volume(const Mesh& volume, const std::vector<Vec3>& points) {
  VECSET_CHECK(!volume.faces.empty(), ErrorCode::kInvalidInput,
               "inside test: the volume mesh has no faces");
  const Bounds b = bounds(volume);
  const bool closed = is_closed(volume);
  std::unique_ptr<SurfaceLocator> bvh;
  if (closed) bvh = std::make_unique<SurfaceLocator>(volume);
  // A fixed direction along no axis or diagonal, so that axis-aligned edges are rarely grazed.
  const Vec3 dir = Vec3(0.5404f, 0.7191f, 0.4367f).normalized();
  std::vector<uint8_t> out(points.size(), 0);
  at::parallel_for(0, static_cast<int64_t>(points.size()), 64, [&](int64_t s, int64_t e) {
    for (int64_t i = s; i < e; ++i) {
      const Vec3& p = points[i];
      if ((p.array() < b.min.array()).any() || (p.array() > b.max.array()).any()) continue;
      if (bvh) {
        bool ambiguous = false;
        const int crossings = bvh->ray_crossings(p, dir, &ambiguous);
        if (!ambiguous) {
          out[i] = crossings % 2;
          continue;
        }
      }
      out[i] = std::abs(winding_number(volume, p)) >= 0.5 ? 1 : 0;
    }
  });
  return out;
}

BenchChamfer bench_chamfer(const Mesh& source, const Mesh& edited, const Mesh* edit_region,
                           const BenchChamferOptions& options) {
  auto prepare = [&](const Mesh& mesh, uint64_t seed) {
    std::vector<Vec3> pts = sample_surface(mesh, options.samples, seed).points;
    if (edit_region) {
      const std::vector<uint8_t> inside = inside_volume(*edit_region, pts);
      std::vector<Vec3> kept;
      kept.reserve(pts.size());
      for (size_t i = 0; i < pts.size(); ++i)
        if (!inside[i]) kept.push_back(pts[i]);
      pts.swap(kept);
    }
    return voxel_downsample(pts, options.voxel);
  };
  const std::vector<Vec3> a = prepare(source, options.seed);
  const std::vector<Vec3> b = prepare(edited, options.seed + 1);
  BenchChamfer r;
  r.source_points = a.size();
  r.edited_points = b.size();
  r.chamfer =
      (a.empty() || b.empty()) ? std::numeric_limits<double>::quiet_NaN() : chamfer_distance(a, b);
  return r;
}

namespace {

void check_pair(const Image& a, const Image& b, const Image* mask, const char* what) {
  VECSET_CHECK(!a.empty() && a.width == b.width && a.height == b.height && a.channels == b.channels,
               ErrorCode::kShape, what, ": images differ in size or channels (", a.width, "x",
               a.height, "x", a.channels, " vs ", b.width, "x", b.height, "x", b.channels, ")");
  if (mask)
    VECSET_CHECK(mask->width == a.width && mask->height == a.height && mask->channels >= 1,
                 ErrorCode::kShape, what, ": the mask is ", mask->width, "x", mask->height,
                 ", the images ", a.width, "x", a.height);
}

inline bool included(const Image* mask, int x, int y) {
  return !mask || mask->at(x, y, 0) < 0.5f / 255.f;
}

// Same-size "conv2d with zero padding" by the separable kernel g (odd length).
std::vector<double> blur(const std::vector<double>& in, int w, int h,
                         const std::vector<double>& g) {
  const int r = static_cast<int>(g.size()) / 2;
  std::vector<double> tmp(in.size(), 0.0), out(in.size(), 0.0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double s = 0;
      for (int k = -r; k <= r; ++k) {
        const int xx = x + k;
        if (xx >= 0 && xx < w) s += g[k + r] * in[size_t(y) * w + xx];
      }
      tmp[size_t(y) * w + x] = s;
    }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double s = 0;
      for (int k = -r; k <= r; ++k) {
        const int yy = y + k;
        if (yy >= 0 && yy < h) s += g[k + r] * tmp[size_t(yy) * w + x];
      }
      out[size_t(y) * w + x] = s;
    }
  return out;
}

}  // namespace

std::optional<double> masked_psnr(const Image& a, const Image& b, const Image* mask) {
  check_pair(a, b, mask, "masked PSNR");
  const int c = a.channels;
  double sum = 0;
  size_t n = 0;
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x) {
      if (!included(mask, x, y)) continue;
      double px = 0;
      for (int k = 0; k < c; ++k) {
        const double d = 255.0 * (double(a.at(x, y, k)) - double(b.at(x, y, k)));
        px += d * d;
      }
      sum += px / c;
      ++n;
    }
  if (n == 0) return std::nullopt;
  const double mse = sum / double(n);
  if (!(mse > 0)) return std::nullopt;
  return 20.0 * std::log10(255.0 / std::sqrt(mse));
}

std::optional<double> masked_ssim(const Image& a, const Image& b, const Image* mask) {
  check_pair(a, b, mask, "masked SSIM");
  const int w = a.width, h = a.height, c = a.channels;
  constexpr int kWindow = 11;
  constexpr double kSigma = 1.5, C1 = 0.01 * 0.01, C2 = 0.03 * 0.03;
  std::vector<double> g(kWindow);
  double gs = 0;
  for (int i = 0; i < kWindow; ++i) {
    const double x = i - kWindow / 2;
    g[i] = std::exp(-x * x / (2 * kSigma * kSigma));
    gs += g[i];
  }
  for (auto& v : g) v /= gs;

  const size_t np = size_t(w) * h;
  std::vector<double> map(np, 0.0);
  std::vector<double> x1(np), x2(np), x11(np), x22(np), x12(np);
  for (int k = 0; k < c; ++k) {
    for (size_t i = 0; i < np; ++i) {
      const double p = a.data[i * c + k], q = b.data[i * c + k];
      x1[i] = p;
      x2[i] = q;
      x11[i] = p * p;
      x22[i] = q * q;
      x12[i] = p * q;
    }
    const auto mu1 = blur(x1, w, h, g), mu2 = blur(x2, w, h, g);
    const auto s11 = blur(x11, w, h, g), s22 = blur(x22, w, h, g), s12 = blur(x12, w, h, g);
    for (size_t i = 0; i < np; ++i) {
      const double m1 = mu1[i], m2 = mu2[i];
      const double v1 = s11[i] - m1 * m1, v2 = s22[i] - m2 * m2, v12 = s12[i] - m1 * m2;
      map[i] += ((2 * m1 * m2 + C1) * (2 * v12 + C2)) / ((m1 * m1 + m2 * m2 + C1) * (v1 + v2 + C2));
    }
  }
  double sum = 0;
  size_t n = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (included(mask, x, y)) {
        sum += map[size_t(y) * w + x] / c;
        ++n;
      }
  if (n == 0) return std::nullopt;
  return sum / double(n);
}

}  // namespace vecset::geometry
