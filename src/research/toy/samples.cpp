#include "toy/samples.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "toy/mesher.h"
#include "toy/rng.h"

namespace vecset::toy {

void sample_surface(const Shape& shape, const geometry::Mesh& mesh, int count, uint64_t seed,
                    std::vector<Vec3>* points, std::vector<Vec3>* normals,
                    std::vector<int>* parts) {
  VECSET_CHECK(!mesh.faces.empty(), ErrorCode::kInvalidInput, "sample_surface: the mesh of shape ",
               shape.family, " seed ", shape.seed, " is empty");
  std::vector<double> cdf(mesh.faces.size());
  double total = 0;
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    total += geometry::face_area(mesh, static_cast<int>(f));
    cdf[f] = total;
  }
  VECSET_CHECK(total > 0, ErrorCode::kInvalidInput, "sample_surface: the mesh has zero area");
  Rng rng(seed);
  points->clear();
  normals->clear();
  if (parts) parts->clear();
  int failures = 0;
  while (static_cast<int>(points->size()) < count) {
    const double u = rng.uniform() * total;
    const size_t f =
        std::min<size_t>(std::upper_bound(cdf.begin(), cdf.end(), u) - cdf.begin(), cdf.size() - 1);
    const double r1 = std::sqrt(rng.uniform()), r2 = rng.uniform();
    const auto& t = mesh.faces[f];
    Vec3 p = float(1 - r1) * mesh.vertices[t[0]] + float(r1 * (1 - r2)) * mesh.vertices[t[1]] +
             float(r1 * r2) * mesh.vertices[t[2]];
    if (!project_to_surface(shape, p, 10, 1e-6f) && std::abs(shape.sdf(p)) > 1e-5f) {
      VECSET_CHECK(++failures < 10 * count + 1000, ErrorCode::kRuntime,
                   "sample_surface: Newton projection keeps failing for shape ", shape.family,
                   " seed ", shape.seed);
      continue;
    }
    int part = -1;
    Vec3 g;
    shape.sdf(p, &part, &g);
    const float gn = g.norm();
    if (gn < 1e-6f) continue;
    points->push_back(p);
    normals->push_back(g / gn);
    if (parts) parts->push_back(part);
  }
}

torch::Tensor shape_sdf(const Shape& shape, const torch::Tensor& points) {
  VECSET_CHECK(points.dim() == 2 && points.size(1) == 3, ErrorCode::kShape,
               "shape_sdf: points must be [N, 3], got ", points.sizes());
  auto p = points.to(torch::kCPU, torch::kFloat32).contiguous();
  const int64_t n = p.size(0);
  auto out = torch::empty({n}, torch::kFloat32);
  const float* src = p.data_ptr<float>();
  float* dst = out.data_ptr<float>();
  for (int64_t i = 0; i < n; ++i)
    dst[i] = shape.sdf(Vec3(src[3 * i], src[3 * i + 1], src[3 * i + 2]));
  return out;
}

Image condition_image(const Shape& shape, const SampleOptions& options) {
  MeshOptions mo;
  mo.resolution = options.mesh_resolution;
  const geometry::Mesh mesh = mesh_shape(shape, mo);
  View cam = options.view;
  cam.width = cam.height = options.image_size;
  return render_view(mesh, cam, options.render);
}

Image shape_sheet(uint64_t seed, int count, int cols, int size, const WorldOptions& world,
                  int mesh_resolution) {
  VECSET_CHECK(count >= 1 && cols >= 1 && size >= 8, ErrorCode::kUsage,
               "shape_sheet: count and cols must be >= 1 and size >= 8");
  MeshOptions mo;
  mo.resolution = mesh_resolution;
  View front;
  front.width = front.height = size;
  View side = front;
  side.azimuth_deg = 35.f;
  side.elevation_deg = 20.f;
  side.ortho_half = 1.15f;
  std::vector<Image> rows, row;
  for (int i = 0; i < count; ++i) {
    const Shape shape = generate_shape(seed + static_cast<uint64_t>(i), world);
    const geometry::Mesh mesh = mesh_shape(shape, mo);
    row.push_back(vstack({render_view(mesh, front), render_view(mesh, side)}, 1.f));
    if (static_cast<int>(row.size()) == cols || i + 1 == count) {
      rows.push_back(hstack(row, 0.85f));
      row.clear();
    }
  }
  return vstack(rows, 0.85f);
}

torch::Tensor image_to_tensor(const Image& image) {
  VECSET_CHECK(!image.empty(), ErrorCode::kUsage, "image_to_tensor: empty image");
  auto t = torch::from_blob(const_cast<float*>(image.data.data()),
                            {image.height, image.width, image.channels}, torch::kFloat32);
  return t.permute({2, 0, 1}).contiguous();
}

TrainingSample sample_shape(const Shape& shape, uint64_t draw_seed, const SampleOptions& opt) {
  VECSET_CHECK(opt.surface_points > 0 && opt.near_points >= 0 && opt.uniform_points >= 0,
               ErrorCode::kUsage, "sample_shape: point counts must be positive");
  VECSET_CHECK(!opt.near_sigmas.empty() || opt.near_points == 0, ErrorCode::kUsage,
               "sample_shape: near_sigmas is empty");
  TrainingSample s;
  s.shape_seed = shape.seed;
  s.family = shape.family;
  for (const auto& p : shape.parts) s.part_names.push_back(p.name);

  MeshOptions mo;
  mo.resolution = opt.mesh_resolution;
  mo.colors = opt.image;
  const geometry::Mesh mesh = mesh_shape(shape, mo);

  std::vector<Vec3> pts, nrm;
  std::vector<int> parts;
  sample_surface(shape, mesh, opt.surface_points, mix_seed(draw_seed, 1), &pts, &nrm, &parts);
  const int S = opt.surface_points;
  s.surface = torch::empty({S, 6}, torch::kFloat32);
  s.surface_part = torch::empty({S}, torch::kInt64);
  {
    float* d = s.surface.data_ptr<float>();
    int64_t* q = s.surface_part.data_ptr<int64_t>();
    for (int i = 0; i < S; ++i) {
      for (int k = 0; k < 3; ++k) {
        d[6 * i + k] = pts[i][k];
        d[6 * i + 3 + k] = nrm[i][k];
      }
      q[i] = parts[i];
    }
  }

  // Near-surface samples: fresh surface points plus isotropic Gaussian offsets.
  Rng rng(mix_seed(draw_seed, 2));
  const int Q = opt.near_points;
  s.near_points = torch::empty({Q, 3}, torch::kFloat32);
  s.near_sdf = torch::empty({Q}, torch::kFloat32);
  if (Q > 0) {
    std::vector<Vec3> base, base_n;
    sample_surface(shape, mesh, Q, mix_seed(draw_seed, 3), &base, &base_n, nullptr);
    float* d = s.near_points.data_ptr<float>();
    float* v = s.near_sdf.data_ptr<float>();
    const int ns = static_cast<int>(opt.near_sigmas.size());
    for (int i = 0; i < Q; ++i) {
      const float sigma = opt.near_sigmas[static_cast<size_t>(i) * ns / Q];
      const Vec3 p =
          base[i] + sigma * Vec3(float(rng.normal()), float(rng.normal()), float(rng.normal()));
      for (int k = 0; k < 3; ++k) d[3 * i + k] = p[k];
      v[i] = shape.sdf(p);
    }
  }
  const int U = opt.uniform_points;
  s.uniform_points = torch::empty({U, 3}, torch::kFloat32);
  s.uniform_sdf = torch::empty({U}, torch::kFloat32);
  {
    Rng ur(mix_seed(draw_seed, 4));
    float* d = s.uniform_points.data_ptr<float>();
    float* v = s.uniform_sdf.data_ptr<float>();
    const double b = opt.uniform_bound;
    for (int i = 0; i < U; ++i) {
      const Vec3 p(ur.uniformf(-b, b), ur.uniformf(-b, b), ur.uniformf(-b, b));
      for (int k = 0; k < 3; ++k) d[3 * i + k] = p[k];
      v[i] = shape.sdf(p);
    }
  }
  if (opt.image) {
    View cam = opt.view;
    cam.width = cam.height = opt.image_size;
    s.image = render_view(mesh, cam, opt.render);
  }
  return s;
}

TrainingSample make_training_sample(uint64_t shape_seed, int draw, const SampleOptions& options,
                                    const WorldOptions& world) {
  const Shape shape = generate_shape(shape_seed, world);
  TrainingSample s =
      sample_shape(shape, mix_seed(shape_seed, static_cast<uint64_t>(draw) + 0x5eed), options);
  s.draw = draw;
  return s;
}

}  // namespace vecset::toy
