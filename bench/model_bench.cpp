// Image-condition path: PIL-compatible resize, BitImageProcessor, and DINOv2 forwards.
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include "core/image.h"
#include "model/dinov2.h"
#include "model/image_processor.h"

namespace {
using namespace vecset;

model::ImageU8 noise_image(int w, int h, int c) {
  model::ImageU8 im(w, h, c);
  uint32_t s = 12345;
  for (auto& v : im.data) {
    s = s * 1664525u + 1013904223u;
    v = static_cast<uint8_t>(s >> 24);
  }
  return im;
}

void BM_PilBicubicResize1024To256(benchmark::State& state) {
  const auto im = noise_image(1024, 1024, 3);
  for (auto _ : state) benchmark::DoNotOptimize(model::resize_pil(im, 256, 256).data.data());
  state.SetItemsProcessed(state.iterations() * 1024 * 1024);
}
BENCHMARK(BM_PilBicubicResize1024To256)->Unit(benchmark::kMillisecond);

void BM_BitImageProcessor1024(benchmark::State& state) {
  const auto im = noise_image(1024, 1024, 3);
  model::BitImageProcessor p;
  for (auto _ : state) benchmark::DoNotOptimize(p.preprocess(im).data_ptr());
}
BENCHMARK(BM_BitImageProcessor1024)->Unit(benchmark::kMillisecond);

void BM_MaskToPatchesCropAligned1024(benchmark::State& state) {
  Image m(1024, 1024, 1, 0.f);
  for (int y = 300; y < 700; ++y)
    for (int x = 200; x < 600; ++x) m.at(x, y, 0) = 1.f;
  model::BitImageProcessor p;
  for (auto _ : state) benchmark::DoNotOptimize(model::map_mask_to_patches(m, p, 14).count());
}
BENCHMARK(BM_MaskToPatchesCropAligned1024)->Unit(benchmark::kMillisecond);

// Arg: hidden size / layer count scale. 0: a small 6-layer model; 1: DINOv2-L (304 M parameters,
// 257 tokens at 224 px, about 0.16 TFLOP per image).
void BM_Dinov2Forward224(benchmark::State& state) {
  torch::NoGradGuard ng;
  model::Dinov2Config c = model::Dinov2Config::large();
  if (state.range(0) == 0) {
    c.hidden_size = 384;
    c.num_hidden_layers = 6;
    c.num_attention_heads = 6;
  }
  model::Dinov2Model m(c);
  auto px = torch::randn({1, 3, 224, 224});
  for (auto _ : state) benchmark::DoNotOptimize(m->forward(px).data_ptr());
  const double D = double(c.hidden_size), L = 257.0, layers = double(c.num_hidden_layers);
  const double flops = layers * (24.0 * L * D * D + 4.0 * L * L * D);
  state.counters["GFLOP/s"] =
      benchmark::Counter(flops * 1e-9 * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["threads"] = torch::get_num_threads();
}
BENCHMARK(BM_Dinov2Forward224)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
