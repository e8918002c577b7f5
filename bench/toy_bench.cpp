// Toy world costs: one training sample (8192 surface + 8192 near + 8192 uniform points and a
// 64x64 view), the shape meshes behind it, and one edit case at the default 128^3.
#include <benchmark/benchmark.h>

#include "toy/cases.h"
#include "toy/mesher.h"
#include "toy/samples.h"

namespace {
using namespace vecset::toy;

void BM_TrainingSample(benchmark::State& state) {
  uint64_t seed = 0;
  for (auto _ : state) benchmark::DoNotOptimize(make_training_sample(seed++, 0));
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_TrainingSample)->Unit(benchmark::kMillisecond);

void BM_MeshShape(benchmark::State& state) {
  MeshOptions mo;
  mo.resolution = static_cast<int>(state.range(0));
  uint64_t seed = 0;
  for (auto _ : state) benchmark::DoNotOptimize(mesh_shape(generate_shape(seed++), mo));
}
BENCHMARK(BM_MeshShape)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond);

void BM_ToyCase(benchmark::State& state) {
  uint64_t seed = kEvalSeedBase;
  for (auto _ : state) benchmark::DoNotOptimize(make_toy_case(seed++));
}
BENCHMARK(BM_ToyCase)->Unit(benchmark::kMillisecond)->Iterations(8);

}  // namespace
