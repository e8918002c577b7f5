// Encoder pre-training on per-patch occupancy: the target against a shape worked out by hand,
// and a pre-training run that beats the all-empty predictor on held-back images.
#include <gtest/gtest.h>

#include "model/image_processor.h"
#include "train/dit_train.h"
#include "train/encoder_pretrain.h"
#include "train/export.h"
#include "train/toy_data.h"

namespace {

using namespace vecset;
using namespace vecset::train;

TEST(UnitEncoderPretrain, OccupancyFollowsTheFrontViewOfTheShape) {
  // A sphere of radius 0.5 at (0.5, 0.5, 0): it covers the upper-right quarter of the view.
  toy::Shape s;
  toy::Part p;
  p.name = "ball";
  p.prim.type = toy::PrimitiveType::kSphere;
  p.prim.center = toy::Vec3(0.5f, 0.5f, 0.f);
  p.prim.radius = 0.5f;
  s.parts.push_back(p);
  auto occ = patch_occupancy(s, 4, 2, 8);  // 4 x 4 patches, 2 x 2 rays, 8 depths
  ASSERT_EQ(occ.sizes(), (std::vector<int64_t>{16, 32}));
  // Patch row 0 is the top of the image (+Y), column 3 the right (+X): the sphere's centre lies
  // on the corner of patches (row 0, col 2), (0, 3), (1, 2), (1, 3).
  auto per_patch = occ.sum(1);
  EXPECT_GT(per_patch[0 * 4 + 2].item<float>(), 4.f);
  EXPECT_GT(per_patch[1 * 4 + 3].item<float>(), 4.f);
  // The lower-left half is empty.
  for (int r = 2; r < 4; ++r)
    for (int c = 0; c < 2; ++c) EXPECT_EQ(per_patch[r * 4 + c].item<float>(), 0.f);
  // Along a ray through the sphere the occupied samples are the middle ones (z in [-0.5, 0.5]):
  // ray (0, 0) of patch (1, 2) passes at (0.25, 0.25), inside for |z| < 0.35.
  auto ray = occ[1 * 4 + 2].slice(0, 0, 8);
  EXPECT_EQ(ray[0].item<float>(), 0.f);  // z = 0.875
  EXPECT_EQ(ray[3].item<float>(), 1.f);  // z = 0.125
  EXPECT_EQ(ray[4].item<float>(), 1.f);  // z = -0.125
  EXPECT_EQ(ray[7].item<float>(), 0.f);  // z = -0.875
}

TEST(UnitEncoderPretrain, BeatsTheAllEmptyPredictorOnHeldBackImages) {
  ToyDataOptions d;
  d.seed_begin = 300;
  d.count = 24;
  d.surface_points = 64;
  d.near_points = 0;
  d.uniform_points = 0;
  d.image_size = 32;
  d.mesh_resolution = 24;
  const ToyData data = generate_toy_data(d);
  model::BitImageProcessor proc(tiny_processor_config(32));
  auto pixels = preprocess_images(data.images, proc);
  EncoderPretrainOptions o;
  o.steps = 150;
  o.batch = 8;
  o.lr = 2e-3;
  o.warmup = 10;
  o.rays = 2;
  o.depths = 4;
  o.val_shapes = 6;
  std::vector<torch::Tensor> t;
  for (auto seed : data.seeds) t.push_back(patch_occupancy(toy::generate_shape(seed), 4, 2, 4));
  auto targets = torch::stack(t);  // [24, 16, 16]
  model::Dinov2Config c;
  c.hidden_size = 32;
  c.num_hidden_layers = 1;
  c.num_attention_heads = 2;
  c.patch_size = 8;
  c.image_size = 32;
  model::Dinov2Model enc(c);
  auto r = pretrain_encoder(*enc, pixels, targets, o, 1);
  EXPECT_GT(r.val_accuracy, r.val_empty_accuracy + 0.03)
      << "accuracy " << r.val_accuracy << " all-empty " << r.val_empty_accuracy;
  EXPECT_LT(r.val_bce, 0.5);
}

}  // namespace
