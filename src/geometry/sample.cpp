#include "geometry/sample.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <random>

#include "core/error.h"

namespace vecset::geometry {

namespace {

// 53-bit uniform double in [0, 1) from one 64-bit draw (portable, unlike
// std::uniform_real_distribution whose algorithm is implementation-defined).
inline double uniform01(std::mt19937_64& rng) {
  return double(rng() >> 11) * 0x1.0p-53;
}

}  // namespace

SurfaceSamples sample_surface(const Mesh& mesh, int64_t count, uint64_t seed) {
  VECSET_CHECK(count >= 0, ErrorCode::kUsage, "sample count must be >= 0, got ", count);
  VECSET_CHECK(!mesh.faces.empty(), ErrorCode::kInvalidInput, "cannot sample an empty mesh");
  const size_t nf = mesh.faces.size();
  // Cumulative doubled areas in double precision.
  std::vector<double> cdf(nf);
  double total = 0;
  for (size_t f = 0; f < nf; ++f) {
    const Tri& t = mesh.faces[f];
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
    const Eigen::Vector3d e1 = mesh.vertices[t[1]].cast<double>() - a;
    const Eigen::Vector3d e2 = mesh.vertices[t[2]].cast<double>() - a;
    total += e1.cross(e2).norm();
    cdf[f] = total;
  }
  VECSET_CHECK(total > 0 && std::isfinite(total), ErrorCode::kInvalidInput,
               "cannot sample a mesh of zero (or non-finite) surface area");

  SurfaceSamples s;
  s.points.resize(count);
  s.normals.resize(count);
  s.face_ids.resize(count);
  s.barycentrics.resize(count);
  std::vector<Vec3> normals(nf);
  std::vector<char> have_normal(nf, 0);
  std::mt19937_64 rng(seed);
  for (int64_t i = 0; i < count; ++i) {
    const double r0 = uniform01(rng) * total;
    size_t f = static_cast<size_t>(std::upper_bound(cdf.begin(), cdf.end(), r0) - cdf.begin());
    if (f >= nf) f = nf - 1;
    double r1 = uniform01(rng), r2 = uniform01(rng);
    if (r1 + r2 > 1.0) {
      r1 = 1.0 - r1;
      r2 = 1.0 - r2;
    }
    const Tri& t = mesh.faces[f];
    const Vec3& a = mesh.vertices[t[0]];
    const float b1 = float(r1), b2 = float(r2);
    s.points[i] = a + b1 * (mesh.vertices[t[1]] - a) + b2 * (mesh.vertices[t[2]] - a);
    if (!have_normal[f]) {
      normals[f] = face_normal(mesh, static_cast<int>(f));
      have_normal[f] = 1;
    }
    s.normals[i] = normals[f];
    s.face_ids[i] = static_cast<int>(f);
    s.barycentrics[i] = Vec2(b1, b2);
  }
  return s;
}

std::vector<Vec3> sample_colors(const Mesh& mesh, const SurfaceSamples& samples) {
  std::vector<Vec3> out(samples.size());
  for (size_t i = 0; i < samples.size(); ++i)
    out[i] = surface_color(mesh, samples.face_ids[i], samples.barycentrics[i].x(),
                           samples.barycentrics[i].y());
  return out;
}

std::vector<float> points_with_normals(const SurfaceSamples& samples) {
  std::vector<float> out(samples.size() * 6);
  for (size_t i = 0; i < samples.size(); ++i) {
    for (int k = 0; k < 3; ++k) out[i * 6 + k] = samples.points[i][k];
    for (int k = 0; k < 3; ++k) out[i * 6 + 3 + k] = samples.normals[i][k];
  }
  return out;
}

}  // namespace vecset::geometry
