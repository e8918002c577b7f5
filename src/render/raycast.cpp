#include "render/raycast.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <mutex>
#include <vector>

#include "core/error.h"

#include "geometry/embree_scene.h"

namespace vecset::render {

// ---------------------------------------------------------------------------------------------
// Own BVH: binned SAH over triangle centroids, leaves of up to 4 triangles. Kept (Backend::kBvh)
// because runtime-only builds (VECSET_RUNTIME_ONLY) have no Embree and must still render; where
// Embree is present it is the default (kAuto) and this BVH only serves tests comparing the two.

struct RayCaster::Bvh {
  struct Node {
    Vec3 lo, hi;
    int first = 0;  // leaf: first triangle; inner: left child (right child = first + 1)
    int count = 0;  // > 0: leaf
  };
  struct Tri {
    Vec3 v0, e1, e2;
    int face;
  };
  std::vector<Node> nodes;
  std::vector<Tri> tris;

  explicit Bvh(const geometry::Mesh& mesh) {
    const int n = static_cast<int>(mesh.faces.size());
    std::vector<Vec3> lo(n), hi(n), c(n);
    for (int f = 0; f < n; ++f) {
      const auto& t = mesh.faces[f];
      const Vec3 &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &d = mesh.vertices[t[2]];
      lo[f] = a.cwiseMin(b).cwiseMin(d);
      hi[f] = a.cwiseMax(b).cwiseMax(d);
      c[f] = 0.5f * (lo[f] + hi[f]);
    }
    std::vector<int> order(n);
    for (int f = 0; f < n; ++f) order[f] = f;
    nodes.reserve(size_t(2 * n + 1));
    nodes.emplace_back();
    build(0, 0, n, order, lo, hi, c);
    tris.resize(n);
    for (int i = 0; i < n; ++i) {
      const auto& t = mesh.faces[order[i]];
      const Vec3 &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &d = mesh.vertices[t[2]];
      tris[i] = {a, b - a, d - a, order[i]};
    }
  }

  void build(int node, int begin, int end, std::vector<int>& order, const std::vector<Vec3>& lo,
             const std::vector<Vec3>& hi, const std::vector<Vec3>& c) {
    Vec3 blo = lo[order[begin]], bhi = hi[order[begin]];
    Vec3 clo = c[order[begin]], chi = clo;
    for (int i = begin; i < end; ++i) {
      blo = blo.cwiseMin(lo[order[i]]);
      bhi = bhi.cwiseMax(hi[order[i]]);
      clo = clo.cwiseMin(c[order[i]]);
      chi = chi.cwiseMax(c[order[i]]);
    }
    nodes[node].lo = blo;
    nodes[node].hi = bhi;
    const int count = end - begin;
    auto make_leaf = [&] {
      nodes[node].first = begin;
      nodes[node].count = count;
    };
    if (count <= 4) return make_leaf();
    int axis = 0;
    const Vec3 ext = chi - clo;
    if (ext.y() > ext[axis]) axis = 1;
    if (ext.z() > ext[axis]) axis = 2;
    if (ext[axis] <= 0) return make_leaf();
    // Binned SAH.
    constexpr int kBins = 16;
    struct Bin {
      Vec3 lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
      int n = 0;
    };
    std::array<Bin, kBins> bins;
    const float scale = kBins / ext[axis];
    auto bin_of = [&](int f) {
      return std::min(kBins - 1, static_cast<int>((c[f][axis] - clo[axis]) * scale));
    };
    for (int i = begin; i < end; ++i) {
      Bin& b = bins[bin_of(order[i])];
      b.lo = b.lo.cwiseMin(lo[order[i]]);
      b.hi = b.hi.cwiseMax(hi[order[i]]);
      ++b.n;
    }
    auto area = [](const Vec3& a, const Vec3& b) {
      const Vec3 d = (b - a).cwiseMax(0.f);
      return d.x() * d.y() + d.y() * d.z() + d.z() * d.x();
    };
    std::array<float, kBins - 1> left_cost;
    {
      Vec3 l{1e30f, 1e30f, 1e30f}, h{-1e30f, -1e30f, -1e30f};
      int cnt = 0;
      for (int s = 0; s < kBins - 1; ++s) {
        if (bins[s].n) {
          l = l.cwiseMin(bins[s].lo);
          h = h.cwiseMax(bins[s].hi);
        }
        cnt += bins[s].n;
        left_cost[s] = cnt ? cnt * area(l, h) : 0.f;
      }
    }
    float best = 1e30f;
    int best_split = -1;
    {
      Vec3 l{1e30f, 1e30f, 1e30f}, h{-1e30f, -1e30f, -1e30f};
      int cnt = 0;
      for (int s = kBins - 1; s > 0; --s) {
        if (bins[s].n) {
          l = l.cwiseMin(bins[s].lo);
          h = h.cwiseMax(bins[s].hi);
        }
        cnt += bins[s].n;
        const float cost = left_cost[s - 1] + (cnt ? cnt * area(l, h) : 0.f);
        if (cost < best && cnt < count && cnt > 0) {
          best = cost;
          best_split = s;
        }
      }
    }
    int mid;
    if (best_split < 0) {
      mid = begin + count / 2;
      std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end,
                       [&](int a, int b) { return c[a][axis] < c[b][axis]; });
    } else {
      mid = static_cast<int>(std::partition(order.begin() + begin, order.begin() + end,
                                            [&](int f) { return bin_of(f) < best_split; }) -
                             order.begin());
      if (mid == begin || mid == end) {
        mid = begin + count / 2;
        std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end,
                         [&](int a, int b) { return c[a][axis] < c[b][axis]; });
      }
    }
    const int left = static_cast<int>(nodes.size());
    nodes.emplace_back();
    nodes.emplace_back();
    nodes[node].first = left;
    nodes[node].count = 0;
    build(left, begin, mid, order, lo, hi, c);
    build(left + 1, mid, end, order, lo, hi, c);
  }

  static bool slab(const Node& nd, const Vec3& o, const Vec3& inv, float t0, float t1,
                   float& t_enter) {
    for (int a = 0; a < 3; ++a) {
      float ta = (nd.lo[a] - o[a]) * inv[a];
      float tb = (nd.hi[a] - o[a]) * inv[a];
      if (ta > tb) std::swap(ta, tb);
      if (!(ta <= tb)) {  // NaN from 0 * inf: the ray lies in the slab plane
        ta = -1e30f;
        tb = 1e30f;
      }
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
      if (t0 > t1) return false;
    }
    t_enter = t0;
    return true;
  }

  // Moeller-Trumbore, two-sided.
  static bool tri_hit(const Tri& tr, const Vec3& o, const Vec3& d, float t_near, float t_far,
                      float& t, float& u, float& v) {
    const Vec3 p = d.cross(tr.e2);
    const float det = tr.e1.dot(p);
    if (std::fabs(det) < 1e-20f) return false;
    const float inv = 1.f / det;
    const Vec3 s = o - tr.v0;
    u = s.dot(p) * inv;
    if (u < 0.f || u > 1.f) return false;
    const Vec3 q = s.cross(tr.e1);
    v = d.dot(q) * inv;
    if (v < 0.f || u + v > 1.f) return false;
    t = tr.e2.dot(q) * inv;
    return t >= t_near && t <= t_far;
  }

  Hit intersect(const Vec3& o, const Vec3& d, float t_near, float t_far, bool any) const {
    Hit best;
    if (tris.empty()) return best;
    const Vec3 inv(1.f / d.x(), 1.f / d.y(), 1.f / d.z());
    int stack[128];
    int sp = 0;
    float te;
    if (!slab(nodes[0], o, inv, t_near, t_far, te)) return best;
    stack[sp++] = 0;
    float t_max = t_far;
    while (sp > 0) {
      const Node& nd = nodes[stack[--sp]];
      if (nd.count > 0) {
        for (int i = nd.first; i < nd.first + nd.count; ++i) {
          float t, u, v;
          if (tri_hit(tris[i], o, d, t_near, t_max, t, u, v)) {
            best.t = t;
            best.face = tris[i].face;
            best.b1 = u;
            best.b2 = v;
            t_max = t;
            if (any) return best;
          }
        }
        continue;
      }
      float ta, tb;
      const bool ha = slab(nodes[nd.first], o, inv, t_near, t_max, ta);
      const bool hb = slab(nodes[nd.first + 1], o, inv, t_near, t_max, tb);
      if (ha && hb) {
        // Visit the nearer child first (pushed last).
        if (ta < tb) {
          stack[sp++] = nd.first + 1;
          stack[sp++] = nd.first;
        } else {
          stack[sp++] = nd.first;
          stack[sp++] = nd.first + 1;
        }
      } else if (ha) {
        stack[sp++] = nd.first;
      } else if (hb) {
        stack[sp++] = nd.first + 1;
      }
      VECSET_CHECK(sp < 126, ErrorCode::kRuntime, "ray caster: BVH deeper than its stack");
    }
    return best;
  }
};

// ---------------------------------------------------------------------------------------------
// Embree 3.

#ifdef VECSET_HAVE_EMBREE
struct RayCaster::Embree {
  RTCScene scene = nullptr;
  explicit Embree(const geometry::Mesh& mesh)
      : scene(geometry::embree_triangle_scene(mesh, RTC_BUILD_QUALITY_HIGH, RTC_SCENE_FLAG_ROBUST,
                                              "ray caster")) {}
  ~Embree() {
    if (scene) rtcReleaseScene(scene);
  }
  Hit intersect(const Vec3& o, const Vec3& d, float t_near, float t_far) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRayHit rh;
    rh.ray.org_x = o.x();
    rh.ray.org_y = o.y();
    rh.ray.org_z = o.z();
    rh.ray.dir_x = d.x();
    rh.ray.dir_y = d.y();
    rh.ray.dir_z = d.z();
    rh.ray.tnear = t_near;
    rh.ray.tfar = t_far;
    rh.ray.time = 0.f;
    rh.ray.mask = 0xFFFFFFFFu;
    rh.ray.id = 0;
    rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene, &ctx, &rh);
    Hit h;
    if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
      h.t = rh.ray.tfar;
      h.face = static_cast<int>(rh.hit.primID);
      h.b1 = rh.hit.u;
      h.b2 = rh.hit.v;
    }
    return h;
  }
  bool occluded(const Vec3& o, const Vec3& d, float t_near, float t_far) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRay r;
    r.org_x = o.x();
    r.org_y = o.y();
    r.org_z = o.z();
    r.dir_x = d.x();
    r.dir_y = d.y();
    r.dir_z = d.z();
    r.tnear = t_near;
    r.tfar = t_far;
    r.time = 0.f;
    r.mask = 0xFFFFFFFFu;
    r.id = 0;
    r.flags = 0;
    rtcOccluded1(scene, &ctx, &r);
    return r.tfar < 0.f;  // set to -inf on a hit
  }
};
#else
struct RayCaster::Embree {
  explicit Embree(const geometry::Mesh&) {}
  Hit intersect(const Vec3&, const Vec3&, float, float) const { return {}; }
  bool occluded(const Vec3&, const Vec3&, float, float) const { return false; }
};
#endif

// ---------------------------------------------------------------------------------------------

bool RayCaster::embree_available() {
#ifdef VECSET_HAVE_EMBREE
  return true;
#else
  return false;
#endif
}

RayCaster::RayCaster(const geometry::Mesh& mesh, Backend backend) {
  geometry::validate(mesh, "ray caster mesh");
  if (backend == Backend::kAuto) backend = embree_available() ? Backend::kEmbree : Backend::kBvh;
  VECSET_CHECK(backend != Backend::kEmbree || embree_available(), ErrorCode::kUnsupported,
               "ray caster: this build has no Embree (built with VECSET_RUNTIME_ONLY)");
  backend_ = backend;
  if (backend_ == Backend::kEmbree)
    embree_ = std::make_unique<Embree>(mesh);
  else
    bvh_ = std::make_unique<Bvh>(mesh);
}

RayCaster::~RayCaster() = default;

Hit RayCaster::intersect(const Vec3& o, const Vec3& d, float t_near, float t_far) const {
  if (embree_) return embree_->intersect(o, d, t_near, t_far);
  return bvh_->intersect(o, d, t_near, t_far, false);
}

bool RayCaster::occluded(const Vec3& o, const Vec3& d, float t_near, float t_far) const {
  if (embree_) return embree_->occluded(o, d, t_near, t_far);
  return bvh_->intersect(o, d, t_near, t_far, true).hit();
}

}  // namespace vecset::render
