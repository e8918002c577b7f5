// Rendering and iso-surface extraction timings.
//   bench/render_bench --benchmark_filter=Render   1024 px renders (Embree and own BVH)
//   bench/render_bench --benchmark_filter=Extract  analytic-SDF extraction (queries, seconds)
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdlib>
#include <string>

#include "core/fs.h"
#include "geometry/extract.h"
#include "geometry/marching.h"
#include "render/camera.h"
#include "render/renderer.h"

#if __has_include("io/mesh_io.h")
#include "io/mesh_io.h"
#define VECSET_BENCH_HAVE_MESH_IO 1
#endif

namespace {
using vecset::geometry::Vec3;

// A bumpy sphere: smooth enough for coarse-to-fine, detailed enough to be a fair workload.
float bumpy(const Vec3& p) {
  return 0.6f - p.norm() + 0.04f * std::sin(11 * p.x()) * std::sin(9 * p.y()) * std::sin(7 * p.z());
}

void field(const float* xyz, int64_t n, float* out) {
  for (int64_t i = 0; i < n; ++i) out[i] = bumpy(Vec3(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]));
}

const vecset::geometry::Mesh& bumpy_mesh() {
  static const vecset::geometry::Mesh m = [] {
    vecset::geometry::ExtractOptions o;
    o.resolutions = {255};
    return vecset::geometry::extract_mesh(field, o).mesh;
  }();
  return m;
}

void render_bench(benchmark::State& state, const vecset::geometry::Mesh& mesh,
                  vecset::render::Backend backend) {
  vecset::render::RenderOptions opt;
  opt.backend = backend;
  opt.supersample = static_cast<int>(state.range(0));
  const vecset::render::RayCaster caster(mesh, backend);
  const auto cam = vecset::render::benchmark_camera(0.f, 15.f, 1024);
  for (auto _ : state) {
    auto r = vecset::render::render(caster, mesh, cam, opt);
    benchmark::DoNotOptimize(r.mask.data.data());
  }
  state.counters["faces"] = static_cast<double>(mesh.faces.size());
  state.counters["rays/s"] = benchmark::Counter(
      1024.0 * 1024.0 * (opt.supersample == 1 ? 1 : 1 + opt.supersample * opt.supersample),
      benchmark::Counter::kIsIterationInvariantRate);
}

void BM_RenderBumpy1024(benchmark::State& state) {
  render_bench(state, bumpy_mesh(), vecset::render::Backend::kAuto);
}
BENCHMARK(BM_RenderBumpy1024)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_RenderBumpy1024OwnBvh(benchmark::State& state) {
  render_bench(state, bumpy_mesh(), vecset::render::Backend::kBvh);
}
BENCHMARK(BM_RenderBumpy1024OwnBvh)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_RenderChicken1024(benchmark::State& state) {
#ifdef VECSET_BENCH_HAVE_MESH_IO
  // The shared data folder: $VECSET_SHARED_DIR, else beside the source tree (this file is
  // <root>/bench/render_bench.cpp, compiled with its absolute path).
  std::string shared;
  if (const char* env = std::getenv("VECSET_SHARED_DIR")) {
    shared = env;
  } else {
    shared = __FILE__;
    shared = shared.substr(0, shared.rfind('/')) + "/../../shared";
  }
  const std::string path = shared + "/data/chicken_racer/model.glb";
  if (!vecset::fs::exists(path)) {
    state.SkipWithError("chicken_racer/model.glb not found");
    return;
  }
  static const vecset::geometry::Mesh mesh = vecset::io::read_mesh(path);
  render_bench(state, mesh, vecset::render::Backend::kAuto);
#else
  state.SkipWithError("no mesh reader");
#endif
}
BENCHMARK(BM_RenderChicken1024)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_MarchingCubes256(benchmark::State& state) {
  vecset::geometry::ScalarGrid g;
  g.dims = {256, 256, 256};
  const float h = 2.f / 255;
  g.origin = Vec3(-1, -1, -1);
  g.spacing = Vec3(h, h, h);
  g.values.resize(size_t(g.size()));
  for (int64_t i = 0; i < 256; ++i)
    for (int64_t j = 0; j < 256; ++j)
      for (int64_t k = 0; k < 256; ++k)
        g.values[g.index(i, j, k)] = bumpy(g.origin + h * Vec3(i, j, k));
  size_t faces = 0;
  for (auto _ : state) faces = vecset::geometry::marching_cubes(g).faces.size();
  state.counters["faces"] = static_cast<double>(faces);
}
BENCHMARK(BM_MarchingCubes256)->Unit(benchmark::kMillisecond)->UseRealTime();

// range(0): octree depth of the flash ladder (8: 63..252, 9: 63..504); 0: dense 255 cells.
void BM_ExtractBumpy(benchmark::State& state) {
  vecset::geometry::ExtractOptions o;
  o.band = 0.02f;  // the field is a distance: a thin band
  o.resolutions = state.range(0) == 0 ? std::vector<int>{255}
                                      : vecset::geometry::flash_ladder(int(state.range(0)));
  vecset::geometry::ExtractResult r;
  for (auto _ : state) r = vecset::geometry::extract_mesh(field, o);
  state.counters["queries"] = static_cast<double>(r.queries);
  state.counters["query_s"] = r.query_seconds;
  state.counters["marching_s"] = r.marching_seconds;
  state.counters["faces"] = static_cast<double>(r.mesh.faces.size());
}
BENCHMARK(BM_ExtractBumpy)
    ->Arg(0)
    ->Arg(8)
    ->Arg(9)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

}  // namespace
