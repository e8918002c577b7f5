// Geometry hot paths: surface sampling for the TripoSG encoder (204,800 points), the benchmark's
// Chamfer distance (two ~20k-point sets), inside tests and point-to-mesh queries.
#include <benchmark/benchmark.h>

#include <random>

#include "geometry/closest_point.h"
#include "geometry/metrics.h"
#include "geometry/primitives.h"
#include "geometry/sample.h"

namespace {
using namespace vecset::geometry;

// 20,480 faces: about the size of a decoded TripoSG mesh after light decimation.
const Mesh& sphere() {
  static const Mesh m = make_icosphere(5, 0.5f);
  return m;
}

void BM_SampleSurface(benchmark::State& state) {
  const Mesh& m = sphere();
  const int64_t n = state.range(0);
  sample_surface(m, n, 0);  // warm-up
  uint64_t seed = 42;
  for (auto _ : state) benchmark::DoNotOptimize(sample_surface(m, n, seed++));
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_SampleSurface)->Arg(204800)->Unit(benchmark::kMillisecond);

void BM_Chamfer(benchmark::State& state) {
  const int64_t n = state.range(0);
  const auto a = sample_surface(sphere(), n, 1).points;
  const auto b = sample_surface(sphere(), n, 2).points;
  for (auto _ : state) benchmark::DoNotOptimize(chamfer_distance(a, b));
  state.SetItemsProcessed(state.iterations() * 2 * n);
}
BENCHMARK(BM_Chamfer)->Arg(20000)->Unit(benchmark::kMillisecond);

// The whole CD recipe: 2 x 20,480 samples, edit-region removal (960-face sphere), voxel 0.01.
void BM_BenchChamfer(benchmark::State& state) {
  const Mesh region = make_icosphere(3, 0.35f, Vec3(0, 0.3f, 0));
  for (auto _ : state) benchmark::DoNotOptimize(bench_chamfer(sphere(), sphere(), &region));
}
BENCHMARK(BM_BenchChamfer)->Unit(benchmark::kMillisecond);

void BM_InsideVolume(benchmark::State& state) {
  const Mesh region = make_icosphere(3, 0.35f);  // 1,280 faces
  const auto pts = sample_surface(sphere(), 20480, 3).points;
  for (auto _ : state) benchmark::DoNotOptimize(inside_volume(region, pts));
  state.SetItemsProcessed(state.iterations() * pts.size());
}
BENCHMARK(BM_InsideVolume)->Unit(benchmark::kMillisecond);

// Texture transfer queries: points near the surface (samples jittered by up to 0.01).
void BM_ClosestPointNearSurface(benchmark::State& state) {
  const SurfaceLocator loc(sphere());
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(-0.01f, 0.01f);
  std::vector<Vec3> pts = sample_surface(sphere(), 100000, 5).points;
  for (auto& p : pts) p += Vec3(u(rng), u(rng), u(rng));
  for (auto _ : state) benchmark::DoNotOptimize(loc.closest(pts));
  state.SetItemsProcessed(state.iterations() * pts.size());
}
BENCHMARK(BM_ClosestPointNearSurface)->Unit(benchmark::kMillisecond);

// Worst case for the hierarchy: points anywhere in the bounding cube, many far inside the sphere
// where all faces are nearly equidistant.
void BM_ClosestPointInVolume(benchmark::State& state) {
  const SurfaceLocator loc(sphere());
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(-0.6f, 0.6f);
  std::vector<Vec3> pts(20000);
  for (auto& p : pts) p = Vec3(u(rng), u(rng), u(rng));
  for (auto _ : state) benchmark::DoNotOptimize(loc.closest(pts));
  state.SetItemsProcessed(state.iterations() * pts.size());
}
BENCHMARK(BM_ClosestPointInVolume)->Unit(benchmark::kMillisecond);

}  // namespace
