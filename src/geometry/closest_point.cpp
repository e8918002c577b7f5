#include "geometry/closest_point.h"

#include <ATen/Parallel.h>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "geometry/embree_scene.h"

namespace vecset::geometry {

Vec3 closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c,
                               Vec2* bary) {
  // Ericson 5.1.5: find the Voronoi region of p among the triangle's vertices, edges and face.
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const float d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.f && d2 <= 0.f) {
    *bary = Vec2(0, 0);
    return a;
  }
  const Vec3 bp = p - b;
  const float d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.f && d4 <= d3) {
    *bary = Vec2(1, 0);
    return b;
  }
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0.f && d1 >= 0.f && d3 <= 0.f) {
    const float v = d1 / (d1 - d3);
    *bary = Vec2(v, 0);
    return a + v * ab;
  }
  const Vec3 cp = p - c;
  const float d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.f && d5 <= d6) {
    *bary = Vec2(0, 1);
    return c;
  }
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0.f && d2 >= 0.f && d6 <= 0.f) {
    const float w = d2 / (d2 - d6);
    *bary = Vec2(0, w);
    return a + w * ac;
  }
  const float va = d3 * d6 - d5 * d4;
  if (va <= 0.f && (d4 - d3) >= 0.f && (d5 - d6) >= 0.f) {
    const float w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    *bary = Vec2(1 - w, w);
    return b + w * (c - b);
  }
  const float sum = va + vb + vc;
  if (!(sum > 0.f)) {  // degenerate triangle: fall back to the nearest vertex
    const float da = (p - a).squaredNorm(), db = (p - b).squaredNorm(), dc = (p - c).squaredNorm();
    if (da <= db && da <= dc) {
      *bary = Vec2(0, 0);
      return a;
    }
    if (db <= dc) {
      *bary = Vec2(1, 0);
      return b;
    }
    *bary = Vec2(0, 1);
    return c;
  }
  const float denom = 1.f / sum;
  const float v = vb * denom, w = vc * denom;
  *bary = Vec2(v, w);
  return a + v * ab + w * ac;
}

// Embree's point query where the build has it. 100k queries, one thread, the same triangle
// routine and tie rule: identical distances and faces; near-surface queries 1.42-2.07x (50k
// faces) and 1.24-1.26x (500k) faster than our BVH, queries spread over the bounding box
// 1.21-1.40x and 0.91-1.08x (two runs each on a shared 2-core machine; docs/architecture.md,
// "Libraries instead of code of our own"). Our BVH stays for builds without Embree and for
// ray_crossings.
#ifdef VECSET_HAVE_EMBREE
struct SurfaceLocator::Embree {
  RTCScene scene = nullptr;
  const SurfaceLocator* owner = nullptr;
  Embree(const SurfaceLocator* o, const Mesh& mesh)
      : scene(embree_triangle_scene(mesh, RTC_BUILD_QUALITY_MEDIUM, RTC_SCENE_FLAG_NONE,
                                    "point-to-mesh distance")),
        owner(o) {}
  ~Embree() { rtcReleaseScene(scene); }

  struct Query {
    const SurfaceLocator* owner;
    ClosestPoint best;
    float best_sq;
  };
  // Called for each face whose bounds meet the query sphere; shrinking the radius prunes the rest.
  static bool visit(RTCPointQueryFunctionArguments* args) {
    Query* q = static_cast<Query*>(args->userPtr);
    const int f = static_cast<int>(args->primID);
    const Tri& t = q->owner->faces_[f];
    const std::vector<Vec3>& v = q->owner->vertices_;
    const Vec3 p(args->query->x, args->query->y, args->query->z);
    Vec2 bc;
    const Vec3 c = closest_point_on_triangle(p, v[t[0]], v[t[1]], v[t[2]], &bc);
    const float d = (c - p).squaredNorm();
    if (!(d < q->best_sq || (d == q->best_sq && f < q->best.face))) return false;
    q->best_sq = d;
    q->best.face = f;
    q->best.barycentrics = bc;
    q->best.point = c;
    args->query->radius = std::sqrt(d);
    return true;
  }
  ClosestPoint closest(const Vec3& p) const {
    RTCPointQuery pq;
    pq.x = p.x();
    pq.y = p.y();
    pq.z = p.z();
    pq.time = 0.f;
    pq.radius = std::numeric_limits<float>::infinity();
    RTCPointQueryContext ctx;
    rtcInitPointQueryContext(&ctx);
    Query q{owner, {}, std::numeric_limits<float>::infinity()};
    rtcPointQuery(scene, &pq, &ctx, &Embree::visit, &q);
    q.best.distance = std::sqrt(q.best_sq);
    return q.best;
  }
};
#else
struct SurfaceLocator::Embree {
  Embree(const SurfaceLocator*, const Mesh&) {}
  ClosestPoint closest(const Vec3&) const { return {}; }
};
#endif

SurfaceLocator::SurfaceLocator(const Mesh& mesh, bool embree)
    : vertices_(mesh.vertices), faces_(mesh.faces) {
  VECSET_CHECK(!faces_.empty(), ErrorCode::kInvalidInput,
               "point-to-mesh distance: the mesh has no faces");
#ifdef VECSET_HAVE_EMBREE
  if (embree) embree_ = std::make_unique<Embree>(this, mesh);
#endif
  if (!embree_) bvh();
}

SurfaceLocator::~SurfaceLocator() = default;

const std::vector<SurfaceLocator::Node>& SurfaceLocator::bvh() const {
  std::call_once(bvh_once_, [this] {
    order_.resize(faces_.size());
    for (size_t i = 0; i < order_.size(); ++i) order_[i] = static_cast<int>(i);
    nodes_.reserve(2 * faces_.size() / 4 + 2);
    build(0, static_cast<int>(faces_.size()), 0);
  });
  return nodes_;
}

int SurfaceLocator::build(int first, int count, int depth) const {
  Node node;
  node.lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::infinity());
  node.hi = -node.lo;
  Eigen::Vector3f clo = node.lo, chi = node.hi;  // bounds of face centroids
  for (int i = first; i < first + count; ++i) {
    const Tri& t = faces_[order_[i]];
    Vec3 centroid = Vec3::Zero();
    for (int k = 0; k < 3; ++k) {
      node.lo = node.lo.cwiseMin(vertices_[t[k]]);
      node.hi = node.hi.cwiseMax(vertices_[t[k]]);
      centroid += vertices_[t[k]] / 3.f;
    }
    clo = clo.cwiseMin(centroid);
    chi = chi.cwiseMax(centroid);
  }
  const int index = static_cast<int>(nodes_.size());
  nodes_.push_back(node);
  if (count <= 4 || depth > 60) {
    nodes_[index].first = first;
    nodes_[index].count = count;
    return index;
  }
  int axis = 0;
  (chi - clo).maxCoeff(&axis);
  const int mid = first + count / 2;
  auto centroid_axis = [&](int f) {
    const Tri& t = faces_[f];
    return vertices_[t[0]][axis] + vertices_[t[1]][axis] + vertices_[t[2]][axis];
  };
  std::nth_element(order_.begin() + first, order_.begin() + mid, order_.begin() + first + count,
                   [&](int a, int b) {
                     const float ca = centroid_axis(a), cb = centroid_axis(b);
                     return ca < cb || (ca == cb && a < b);
                   });
  const int left = build(first, mid - first, depth + 1);
  const int right = build(mid, first + count - mid, depth + 1);
  nodes_[index].left = left;
  nodes_[index].right = right;
  return index;
}

namespace {

inline float box_distance_sq(const Vec3& p, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi) {
  const Eigen::Vector3f d = (lo - p).cwiseMax(p - hi).cwiseMax(0.f);
  return d.squaredNorm();
}

}  // namespace

ClosestPoint SurfaceLocator::closest(const Vec3& p) const {
  return embree_ ? embree_->closest(p) : closest_bvh(p);
}

ClosestPoint SurfaceLocator::closest_bvh(const Vec3& p) const {
  ClosestPoint best;
  float best_sq = std::numeric_limits<float>::infinity();
  int stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[stack[--top]];
    // Boxes exactly at the best distance are still opened: every face at the minimum distance is
    // compared, so the lowest index wins whatever the traversal order (as with Embree).
    if (box_distance_sq(p, n.lo, n.hi) > best_sq) continue;
    if (n.left < 0) {
      for (int i = n.first; i < n.first + n.count; ++i) {
        const int f = order_[i];
        const Tri& t = faces_[f];
        Vec2 bc;
        const Vec3 q =
            closest_point_on_triangle(p, vertices_[t[0]], vertices_[t[1]], vertices_[t[2]], &bc);
        const float d = (q - p).squaredNorm();
        if (d < best_sq || (d == best_sq && f < best.face)) {
          best_sq = d;
          best.face = f;
          best.barycentrics = bc;
          best.point = q;
        }
      }
      continue;
    }
    const float dl = box_distance_sq(p, nodes_[n.left].lo, nodes_[n.left].hi);
    const float dr = box_distance_sq(p, nodes_[n.right].lo, nodes_[n.right].hi);
    // Push the farther child first so that the nearer one is visited first.
    if (dl <= dr) {
      if (dr <= best_sq) stack[top++] = n.right;
      if (dl <= best_sq) stack[top++] = n.left;
    } else {
      if (dl <= best_sq) stack[top++] = n.left;
      if (dr <= best_sq) stack[top++] = n.right;
    }
  }
  best.distance = std::sqrt(best_sq);
  return best;
}

int SurfaceLocator::ray_crossings(const Vec3& origin, const Vec3& dir, bool* ambiguous) const {
  const Eigen::Vector3d o = origin.cast<double>(), d = dir.cast<double>();
  const Eigen::Vector3d inv(1.0 / d.x(), 1.0 / d.y(), 1.0 / d.z());  // +-inf for 0 components
  *ambiguous = false;
  int hits = 0;
  const std::vector<Node>& nodes = bvh();
  int stack[128];
  int top = 0;
  stack[top++] = 0;
  constexpr double kEdge = 1e-7;
  while (top > 0) {
    const Node& n = nodes[stack[--top]];
    // Slab test against the node box (t >= 0).
    double t0 = 0, t1 = std::numeric_limits<double>::infinity();
    bool miss = false;
    for (int k = 0; k < 3 && !miss; ++k) {
      double a = (double(n.lo[k]) - o[k]) * inv[k], b = (double(n.hi[k]) - o[k]) * inv[k];
      if (std::isnan(a) || std::isnan(b)) {  // ray parallel to and on a slab plane
        if (o[k] < n.lo[k] || o[k] > n.hi[k]) miss = true;
        continue;
      }
      if (a > b) std::swap(a, b);
      t0 = std::max(t0, a);
      t1 = std::min(t1, b);
      miss = t0 > t1;
    }
    if (miss) continue;
    if (n.left >= 0) {
      stack[top++] = n.left;
      stack[top++] = n.right;
      continue;
    }
    for (int i = n.first; i < n.first + n.count; ++i) {
      const Tri& t = faces_[order_[i]];
      const Eigen::Vector3d a = vertices_[t[0]].cast<double>();
      const Eigen::Vector3d e1 = vertices_[t[1]].cast<double>() - a;
      const Eigen::Vector3d e2 = vertices_[t[2]].cast<double>() - a;
      const Eigen::Vector3d pv = d.cross(e2);
      const double det = e1.dot(pv);
      const double scale = e1.norm() * e2.norm() * d.norm();
      if (std::abs(det) <= 1e-12 * scale) continue;  // parallel (or degenerate face): no crossing
      const Eigen::Vector3d tv = o - a;
      const double u = tv.dot(pv) / det;
      const Eigen::Vector3d qv = tv.cross(e1);
      const double v = d.dot(qv) / det;
      const double w = e2.dot(qv) / det;  // ray parameter
      if (u < -kEdge || v < -kEdge || u + v > 1 + kEdge) continue;
      const double reach = std::max(e1.norm(), e2.norm()) / d.norm();
      if (w < -kEdge * reach) continue;
      if (u < kEdge || v < kEdge || u + v > 1 - kEdge || std::abs(w) <= kEdge * reach) {
        *ambiguous = true;
        return hits;
      }
      ++hits;
    }
  }
  return hits;
}

std::vector<ClosestPoint> SurfaceLocator::closest(const std::vector<Vec3>& points) const {
  std::vector<ClosestPoint> out(points.size());
  at::parallel_for(0, static_cast<int64_t>(points.size()), 256, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) out[i] = closest(points[i]);
  });
  return out;
}

std::vector<float> SurfaceLocator::distances(const std::vector<Vec3>& points) const {
  std::vector<float> out(points.size());
  at::parallel_for(0, static_cast<int64_t>(points.size()), 256, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) out[i] = closest(points[i]).distance;
  });
  return out;
}

}  // namespace vecset::geometry
