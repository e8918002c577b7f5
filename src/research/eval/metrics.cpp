#include "eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "geometry/closest_point.h"
#include "geometry/metrics.h"
#include "geometry/sample.h"

namespace vecset::eval {

std::vector<Vec3> region_samples(const Mesh& mesh, const Mesh* region, bool keep_inside,
                                 const ChamferOptions& options) {
  VECSET_CHECK(options.samples > 0, ErrorCode::kUsage, "chamfer samples must be positive, got ",
               options.samples);
  const auto s = geometry::sample_surface(mesh, options.samples, options.seed);
  std::vector<Vec3> kept;
  if (region == nullptr) {
    VECSET_CHECK(!keep_inside, ErrorCode::kUsage, "region_samples: keep_inside needs a region");
    kept = s.points;
  } else {
    const auto inside = geometry::inside_volume(*region, s.points);
    kept.reserve(s.points.size());
    for (size_t i = 0; i < s.points.size(); ++i)
      if ((inside[i] != 0) == keep_inside) kept.push_back(s.points[i]);
  }
  return geometry::voxel_downsample(kept, options.voxel);
}

namespace {
RegionChamfer chamfer_of(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  RegionChamfer r;
  r.a_points = a.size();
  r.b_points = b.size();
  r.chamfer = (a.empty() || b.empty()) ? std::numeric_limits<double>::quiet_NaN()
                                       : geometry::chamfer_distance(a, b);
  return r;
}
}  // namespace

RegionChamfer unedited_chamfer(const Mesh& source, const Mesh& result, const Mesh* region,
                               const ChamferOptions& options) {
  geometry::validate(source, "unedited_chamfer source");
  geometry::validate(result, "unedited_chamfer result");
  return chamfer_of(region_samples(source, region, false, options),
                    region_samples(result, region, false, options));
}

RegionChamfer unedited_surface_chamfer(const Mesh& source, const Mesh& result, const Mesh* region,
                                       const ChamferOptions& options) {
  geometry::validate(source, "unedited_surface_chamfer source");
  geometry::validate(result, "unedited_surface_chamfer result");
  // No voxel downsampling: a voxel's mean point lies off a curved surface.
  ChamferOptions raw = options;
  raw.voxel = 0.f;
  const auto a = region_samples(source, region, false, raw);
  const auto b = region_samples(result, region, false, raw);
  RegionChamfer r;
  r.a_points = a.size();
  r.b_points = b.size();
  if (a.empty() || b.empty()) {
    r.chamfer = std::numeric_limits<double>::quiet_NaN();
    return r;
  }
  auto mean_to = [](const Mesh& surface, const std::vector<Vec3>& points) {
    const auto d = geometry::SurfaceLocator(surface).distances(points);
    double sum = 0;
    for (float v : d) sum += v;
    return sum / static_cast<double>(d.size());
  };
  r.a_to_b = mean_to(result, a);
  r.b_to_a = mean_to(source, b);
  r.chamfer = 0.5 * (r.a_to_b + r.b_to_a);
  return r;
}

RegionChamfer edited_chamfer_to_target(const Mesh& result, const Mesh& target, const Mesh& region,
                                       const ChamferOptions& options) {
  geometry::validate(result, "edited_chamfer_to_target result");
  geometry::validate(target, "edited_chamfer_to_target target");
  geometry::validate(region, "edit region");
  return chamfer_of(region_samples(result, &region, true, options),
                    region_samples(target, &region, true, options));
}

SelectionScore selection_score(const std::vector<int64_t>& selected,
                               const std::vector<int64_t>& relevant) {
  auto s = selected, r = relevant;
  for (auto* v : {&s, &r}) {
    std::sort(v->begin(), v->end());
    v->erase(std::unique(v->begin(), v->end()), v->end());
  }
  std::vector<int64_t> both;
  std::set_intersection(s.begin(), s.end(), r.begin(), r.end(), std::back_inserter(both));
  SelectionScore out;
  out.selected = s.size();
  out.relevant = r.size();
  out.hits = both.size();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  out.precision = s.empty() ? nan : double(both.size()) / double(s.size());
  out.recall = r.empty() ? nan : double(both.size()) / double(r.size());
  return out;
}

std::vector<int64_t> tokens_inside(const Mesh& region, const std::vector<Vec3>& points,
                                   float scale) {
  geometry::validate(region, "edit region");
  std::vector<Vec3> p(points.size());
  for (size_t i = 0; i < points.size(); ++i) p[i] = points[i] * scale;
  const auto inside = geometry::inside_volume(region, p);
  std::vector<int64_t> out;
  for (size_t i = 0; i < inside.size(); ++i)
    if (inside[i]) out.push_back(int64_t(i));
  return out;
}

double psnr_masked_capped(const Image& a, const Image& b, const Image* mask, double cap) {
  const auto p = geometry::masked_psnr(a, b, mask);
  if (p) return *p;
  bool any = mask == nullptr ? !a.empty() : false;
  if (mask != nullptr)
    for (float v : mask->data) any = any || v < 0.5f / 255.f;
  return any ? cap : std::numeric_limits<double>::quiet_NaN();
}

CaseGeometryScore score_toy_case(const toy::ToyCase& c, const Mesh& result,
                                 const ChamferOptions& options) {
  CaseGeometryScore s;
  s.unedited = unedited_chamfer(c.source_mesh, result, &c.region_mesh, options);
  s.unedited_surface = unedited_surface_chamfer(c.source_mesh, result, &c.region_mesh, options);
  s.edited = edited_chamfer_to_target(result, c.target_mesh, c.region_mesh, options);
  return s;
}

}  // namespace vecset::eval
