// The model folder's config readers (model/config.h): numbers that do
// not fit their field are refused by name instead of being cast (a cast of 1e30 to an integer, or
// of 1e300 to a float, is undefined behaviour), and sizes are bounded before anything is built.
#include "model/config.h"

#include <gtest/gtest.h>

#include <string>

#include "core/error.h"
#include "expect_error.h"

namespace {
using nlohmann::json;
using vecset::ErrorCode;
using vecset::testing::expect_error;
namespace model = vecset::model;

json tiny_vae() {
  return {{"in_channels", 3},        {"latent_channels", 8}, {"num_attention_heads", 2},
          {"width_encoder", 16},     {"width_decoder", 16},  {"num_layers_encoder", 1},
          {"num_layers_decoder", 1}, {"embed_frequency", 4}};
}

TEST(UnitConfig, NumbersThatDoNotFitTheirFieldAreRefusedByName) {
  expect_error(
      [] {
        model::Dinov2Config::from_json({{"hidden_size", 1e30}}, "d.json");
      },
      ErrorCode::kCorrupt, "d.json: field 'hidden_size' is 1e+30; expected an integer");
  expect_error(
      [] {
        model::Dinov2Config::from_json({{"num_hidden_layers", 2.5}}, "d.json");
      },
      ErrorCode::kCorrupt, "field 'num_hidden_layers' is 2.5; expected an integer");
  expect_error(
      [] {
        model::Dinov2Config::from_json({{"mlp_ratio", "4"}}, "d.json");
      },
      ErrorCode::kCorrupt, "field 'mlp_ratio' has the wrong type");
  expect_error(
      [] {
        model::BitImageProcessorConfig::from_json({{"image_mean", {1e300, 0, 0}}}, "p.json");
      },
      ErrorCode::kCorrupt, "field 'image_mean' is 1e+300; expected a finite number");
  expect_error(
      [] {
        model::BitImageProcessorConfig::from_json({{"size", 1e30}}, "p.json");
      },
      ErrorCode::kCorrupt, "field 'size' is 1e+30; expected an integer");
  expect_error(
      [] {
        model::BitImageProcessorConfig::from_json({{"crop_size", 4294967297LL}}, "p.json");
      },
      ErrorCode::kCorrupt, "field 'crop_size' is 4294967297; expected an integer");
  // What a released config writes is read as before: 224.0 is the integer 224.
  const auto p = model::BitImageProcessorConfig::from_json(
      {{"size", {{"shortest_edge", 224.0}}}, {"crop_size", 224}}, "p.json");
  EXPECT_EQ(p.shortest_edge, 224);
  EXPECT_EQ(p.crop_h, 224);
  const auto d = model::Dinov2Config::from_json(
      {{"hidden_size", 64}, {"num_attention_heads", 4}, {"layer_norm_eps", 1e-6}}, "d.json");
  EXPECT_EQ(d.hidden_size, 64);
  EXPECT_DOUBLE_EQ(d.layer_norm_eps, 1e-6);
}

TEST(UnitConfig, ImageSizesAreBoundedBeforeAnImageIsMade) {
  expect_error(
      [] {
        model::BitImageProcessorConfig::from_json({{"size", {{"shortest_edge", 2000000000}}}},
                                                  "p.json");
      },
      ErrorCode::kCorrupt, "config field \"size.shortest_edge\" is 2000000000; expected 0 to 8192");
  expect_error(
      [] {
        model::BitImageProcessorConfig::from_json(
            {{"crop_size", {{"height", 100000}, {"width", 224}}}}, "p.json");
      },
      ErrorCode::kCorrupt, "\"crop_size.height\" is 100000; expected 0 to 8192");
}

TEST(UnitConfig, VaeAndDitConfigsRoundTripThroughTheirJson) {
  const auto vae = model::TripoSGVAEConfig::from_json(tiny_vae(), "vae");
  const auto again = model::TripoSGVAEConfig::from_json(vae.to_json(), "vae");
  EXPECT_EQ(again.to_json(), vae.to_json());
  EXPECT_EQ(vae.width_decoder, 16);
  json j = tiny_vae();
  j["num_layers_decoder"] = 1e30;
  expect_error([&] { model::TripoSGVAEConfig::from_json(j, "vae.json"); }, ErrorCode::kCorrupt,
               "vae.json: config field \"num_layers_decoder\" must be an integer, got 1e+30");
  const json dit = {{"num_attention_heads", 2},
                    {"width", 16},
                    {"in_channels", 8},
                    {"num_layers", 3},
                    {"cross_attention_dim", 12}};
  const auto c = model::TripoSGDiTConfig::from_json(dit, "dit");
  EXPECT_EQ(model::TripoSGDiTConfig::from_json(c.to_json(), "dit").to_json(), c.to_json());
}

}  // namespace
