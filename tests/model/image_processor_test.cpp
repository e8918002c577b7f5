#include "model/image_processor.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <vector>

#include "core/error.h"

namespace {
using vecset::Image;
using vecset::model::BitImageProcessor;
using vecset::model::BitImageProcessorConfig;
using vecset::model::ImageU8;
using vecset::model::MaskMapping;
using vecset::model::Resample;
using vecset::model::resize_pil;

// A deterministic non-smooth test pattern; the expected values below are what Pillow 9.4
// (Image.resize) produced for the same pattern.
ImageU8 pattern(int w, int h, int c) {
  ImageU8 im(w, h, c);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int ch = 0; ch < c; ++ch)
        im.at(x, y, ch) =
            static_cast<uint8_t>((x * 37 + y * 91 + ch * 53 + (x * y) % 7 * 11) % 256);
  return im;
}

std::vector<int> as_ints(const ImageU8& im) {
  return {im.data.begin(), im.data.end()};
}

TEST(ParityPilResize, BicubicDownscaleMatchesPillow) {
  const std::vector<int> want = {105, 132, 147, 128, 141, 162, 129, 125, 142, 121, 135, 150,
                                 125, 152, 126, 132, 156, 105, 125, 121, 105, 122, 105, 142,
                                 134, 162, 96,  131, 106, 131, 114, 177, 123, 129, 135, 81,
                                 128, 162, 112, 116, 173, 115, 143, 133, 81,  126, 141, 113,
                                 144, 137, 92,  135, 108, 128, 136, 156, 108, 144, 98,  94};
  EXPECT_EQ(as_ints(resize_pil(pattern(13, 9, 3), 5, 4)), want);
}

TEST(ParityPilResize, BicubicUpscaleMatchesPillow) {
  const std::vector<int> want = {0,   0,   11,  29,  46,  61,  80,  95,  102, 7,   12,  28,  48,
                                 66,  84,  103, 120, 127, 42,  49,  67,  90,  117, 144, 167, 185,
                                 193, 86,  96,  117, 142, 163, 184, 209, 230, 240, 131, 144, 174,
                                 190, 161, 132, 148, 178, 191, 168, 183, 222, 228, 146, 63,  69,
                                 108, 122, 185, 200, 243, 245, 141, 36,  38,  81,  96};
  EXPECT_EQ(as_ints(resize_pil(pattern(4, 3, 1), 9, 7)), want);
}

TEST(ParityPilResize, WidthOnlyAndOtherFiltersMatchPillow) {
  EXPECT_EQ(as_ints(resize_pil(pattern(10, 3, 1), 4, 3)),
            (std::vector<int>{30, 125, 158, 43, 141, 146, 85, 150, 175, 86, 178, 164}));
  EXPECT_EQ(as_ints(resize_pil(pattern(13, 9, 1), 6, 5, Resample::kBilinear)),
            (std::vector<int>{83,  130, 134, 100, 129, 125, 138, 129, 137, 137,
                              134, 138, 125, 102, 119, 119, 118, 113, 111, 148,
                              151, 105, 142, 172, 122, 133, 137, 143, 130, 131}));
  EXPECT_EQ(as_ints(resize_pil(pattern(13, 9, 1), 6, 5, Resample::kLanczos)),
            (std::vector<int>{82,  128, 134, 103, 125, 119, 146, 139, 128, 139,
                              146, 136, 118, 92,  126, 121, 100, 120, 111, 154,
                              147, 99,  147, 170, 125, 134, 137, 141, 135, 130}));
}

TEST(UnitPilResize, ConstantsAndIdentityArePreserved) {
  for (int v : {0, 1, 128, 254, 255}) {
    ImageU8 c(53, 37, 1, static_cast<uint8_t>(v));
    auto r = resize_pil(c, 7, 5);
    EXPECT_EQ(*std::min_element(r.data.begin(), r.data.end()), v);
    EXPECT_EQ(*std::max_element(r.data.begin(), r.data.end()), v);
  }
  auto p = pattern(11, 6, 3);
  EXPECT_EQ(resize_pil(p, 11, 6).data, p.data);
}

TEST(UnitPilResize, LinearRampStaysLinearInTheInterior) {
  // A horizontal ramp 0, 2, 4, ... downscaled 2x: bicubic reproduces linear functions, so interior
  // outputs are the ramp at the output pixel centres (2 * (2x + 0.5)) rounded.
  ImageU8 ramp(64, 4, 1);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 64; ++x) ramp.at(x, y, 0) = static_cast<uint8_t>(2 * x);
  auto r = resize_pil(ramp, 32, 4);
  for (int x = 2; x < 30; ++x) EXPECT_NEAR(r.at(x, 2, 0), 2.0 * (2 * x + 0.5), 0.51) << x;
}

TEST(UnitImageProcessor, GeometryFollowsShortestEdgeAndCentreCrop) {
  BitImageProcessor p;
  auto g = p.geometry(300, 260);
  EXPECT_EQ(g.resized_w, 295);  // int(256 * 300 / 260)
  EXPECT_EQ(g.resized_h, 256);
  EXPECT_EQ(g.crop_left, 35);  // (295 - 224) // 2
  EXPECT_EQ(g.crop_top, 16);
  EXPECT_EQ(g.out_w, 224);
  auto q = p.geometry(1024, 1024);
  EXPECT_EQ(q.resized_w, 256);
  EXPECT_EQ(q.crop_left, 16);
  auto t = p.geometry(500, 1000);  // portrait
  EXPECT_EQ(t.resized_w, 256);
  EXPECT_EQ(t.resized_h, 512);
  EXPECT_EQ(t.crop_top, 144);
}

TEST(ParityImageProcessor, FullPipelineMatchesTransformersOnPillow) {
  BitImageProcessor p;
  auto crop = p.resize_and_crop(pattern(300, 260, 3));
  ASSERT_EQ(crop.width, 224);
  ASSERT_EQ(crop.height, 224);
  int64_t sum = 0;
  for (auto v : crop.data) sum += v;
  EXPECT_EQ(sum, 19182955);
  EXPECT_EQ(crop.at(0, 0, 0), 207);
  EXPECT_EQ(crop.at(0, 0, 2), 88);
  EXPECT_EQ(crop.at(37, 100, 1), 234);
  EXPECT_EQ(crop.at(223, 223, 2), 132);
  auto x = p.preprocess(pattern(300, 260, 3));
  ASSERT_EQ(x.sizes(), (std::vector<int64_t>{1, 3, 224, 224}));
  EXPECT_EQ(x[0][0][0][0].item<float>(), 1.4269200563430786f);
  EXPECT_EQ(x[0][1][100][37].item<float>(), 2.0609242916107178f);
  EXPECT_EQ(x[0][2][223][223].item<float>(), 0.49620935320854187f);
  EXPECT_NEAR(x.to(torch::kFloat64).sum().item<double>(), 33944.37626869092, 1e-2);
}

TEST(UnitImageProcessor, ConstantWhiteAndRgbaOverWhite) {
  BitImageProcessor p;
  // Fully transparent RGBA is white after compositing: (1 - mean) / std per channel.
  Image rgba(320, 240, 4, 0.f);
  auto x = p.preprocess(rgba);
  const float mean[] = {0.485f, 0.456f, 0.406f}, stdv[] = {0.229f, 0.224f, 0.225f};
  for (int c = 0; c < 3; ++c) {
    EXPECT_FLOAT_EQ(x[0][c].min().item<float>(), (1.f - mean[c]) / stdv[c]);
    EXPECT_FLOAT_EQ(x[0][c].max().item<float>(), (1.f - mean[c]) / stdv[c]);
  }
  // Opaque RGBA equals its RGB.
  Image rgb(96, 80, 3);
  Image opaque(96, 80, 4);
  for (int y = 0; y < 80; ++y)
    for (int xx = 0; xx < 96; ++xx) {
      for (int c = 0; c < 3; ++c) {
        rgb.at(xx, y, c) = opaque.at(xx, y, c) = ((xx * 7 + y * 3 + c * 50) % 256) / 255.f;
      }
      opaque.at(xx, y, 3) = 1.f;
    }
  EXPECT_TRUE(torch::equal(p.preprocess(rgb), p.preprocess(opaque)));
  // Grey input is replicated to three channels.
  Image grey(64, 64, 1, 0.5f);
  auto g = p.preprocess(grey);
  EXPECT_FLOAT_EQ(g[0][0][5][5].item<float>(), (128.f / 255.f - mean[0]) / stdv[0]);
}

TEST(UnitImageProcessor, ConfigFromJson) {
  auto c = BitImageProcessorConfig::from_json(nlohmann::json::parse(R"({
    "crop_size": {"height": 224, "width": 224}, "do_center_crop": true, "do_convert_rgb": true,
    "do_normalize": true, "do_rescale": true, "do_resize": true,
    "image_mean": [0.5, 0.5, 0.5], "image_processor_type": "BitImageProcessor",
    "image_std": [0.25, 0.5, 1.0], "resample": 2, "rescale_factor": 0.00392156862745098,
    "size": {"shortest_edge": 128}})"));
  EXPECT_EQ(c.shortest_edge, 128);
  EXPECT_EQ(c.resample, Resample::kBilinear);
  EXPECT_EQ(c.image_std[1], 0.5f);
  EXPECT_EQ(
      BitImageProcessorConfig::from_json(nlohmann::json::parse(R"({"crop_size": 112})")).crop_w,
      112);
  EXPECT_THROW(
      BitImageProcessorConfig::from_json(nlohmann::json::parse(R"({"image_mean": [1, 2]})")),
      vecset::Error);
  EXPECT_THROW(BitImageProcessorConfig::from_json(nlohmann::json::parse(R"({"resample": 0})")),
               vecset::Error);
  EXPECT_THROW(
      BitImageProcessorConfig::from_json(nlohmann::json::parse(R"({"size": {"longest": 3}})")),
      vecset::Error);
}

TEST(UnitImageProcessor, CropLargerThanImagePadsWithZeros) {
  BitImageProcessorConfig c;
  c.do_resize = false;
  c.do_rescale = false;
  c.do_normalize = false;
  c.crop_h = 6;
  c.crop_w = 4;
  BitImageProcessor p(c);
  ImageU8 im(2, 2, 3, 200);
  auto x = p.preprocess(im);
  ASSERT_EQ(x.sizes(), (std::vector<int64_t>{1, 3, 6, 4}));
  // top = (2 - 6) // 2 = -2, left = (2 - 4) // 2 = -1: the image sits at rows 2..3, cols 1..2.
  EXPECT_EQ(x[0][0][2][1].item<float>(), 200.f);
  EXPECT_EQ(x[0][0][3][2].item<float>(), 200.f);
  EXPECT_EQ(x[0][0][1][1].item<float>(), 0.f);
  EXPECT_EQ(x.sum().item<float>(), 3 * 4 * 200.f);
}

TEST(UnitMaskMapping, CropAlignedWeightsAreExactCoverage) {
  BitImageProcessor p;
  // 1024 x 1024: resized 256, crop offset 16 -> original offset 64; patches of 56 px.
  Image m(1024, 1024, 1, 0.f);
  // Fill original columns [64 + 56*3, 64 + 56*3 + 28) in rows [64, 120): half of patch (0, 3).
  for (int y = 64; y < 120; ++y)
    for (int x = 64 + 168; x < 64 + 168 + 28; ++x) m.at(x, y, 0) = 1.f;
  // Something outside the crop must not count anywhere.
  for (int y = 0; y < 60; ++y)
    for (int x = 0; x < 60; ++x) m.at(x, y, 0) = 1.f;
  auto pm = vecset::model::map_mask_to_patches(m, p, 14);
  ASSERT_EQ(pm.grid_h, 16);
  ASSERT_EQ(pm.grid_w, 16);
  ASSERT_EQ(pm.weights.numel(), 256);
  EXPECT_FLOAT_EQ(pm.weights[3].item<float>(), 0.5f);  // raster order: row 0, col 3
  EXPECT_FLOAT_EQ(pm.weights.sum().item<float>(), 0.5f);
  EXPECT_EQ(pm.count(), 0);  // threshold is strict: > 0.5
  auto pm2 = vecset::model::map_mask_to_patches(m, p, 14, MaskMapping::kCropAligned, 0.4f);
  EXPECT_EQ(pm2.count(), 1);
  EXPECT_TRUE(pm2.selected[3].item<bool>());
}

TEST(UnitMaskMapping, NonSquareFrameUsesTheCropOffset) {
  BitImageProcessor p;
  // 600 x 300: resized 512 x 256, crop left (512 - 224) // 2 = 144 -> original x = 144 * 600/512.
  Image m(600, 300, 1, 0.f);
  const double sx = 600.0 / 512.0;
  // Light exactly the original region of crop column 0 (crop x in [0, 14)) over all rows.
  const int x0 = static_cast<int>(std::ceil(144 * sx)), x1 = static_cast<int>(158 * sx);
  for (int y = 0; y < 300; ++y)
    for (int x = x0; x < x1; ++x) m.at(x, y, 0) = 1.f;
  auto pm = vecset::model::map_mask_to_patches(m, p, 14);
  auto grid = pm.weights.view({16, 16});
  EXPECT_GT(grid.select(1, 0).min().item<float>(), 0.8f);  // first patch column lit on all rows
  EXPECT_EQ(grid.slice(1, 1).max().item<float>(), 0.f);
}

TEST(ParityMaskMapping, ChickenRacerFullFrameAndCropAligned) {
  const auto path =
      std::filesystem::path(VECSET_SHARED_DIR) / "data" / "chicken_racer" / "2d_mask.png";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared example data not found: " << path;
  Image m = vecset::read_image(path.string(), "mask");
  BitImageProcessor p;
  // The reference (PIL bicubic resize of the whole frame to 16 x 16, /255, > 0.5) selects 34
  // patches in these rows; through the crop the same mask covers 44 (Pillow + numpy box mean).
  auto ff = vecset::model::map_mask_to_patches(m, p, 14, MaskMapping::kFullFrame);
  EXPECT_EQ(ff.count(), 34);
  const char* rows[16] = {
      "0000000000000000", "0000000000000000", "0000000110000000", "0000001111000000",
      "0000011111100000", "0000011111100000", "0000011111100000", "0000011111100000",
      "0000001111000000", "0000000000000000", "0000000000000000", "0000000000000000",
      "0000000000000000", "0000000000000000", "0000000000000000", "0000000000000000"};
  for (int r = 0; r < 16; ++r)
    for (int c = 0; c < 16; ++c)
      EXPECT_EQ(ff.selected[r * 16 + c].item<bool>(), rows[r][c] == '1') << r << "," << c;
  auto ca = vecset::model::map_mask_to_patches(m, p, 14);
  EXPECT_EQ(ca.count(), 44);
}

}  // namespace
