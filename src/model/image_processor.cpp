#include "model/image_processor.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/fs.h"

namespace vecset::model {

ImageU8 to_u8(const Image& image) {
  ImageU8 out(image.width, image.height, image.channels);
  for (size_t i = 0; i < image.data.size(); ++i) {
    const float v = std::clamp(image.data[i], 0.f, 1.f) * 255.f;
    out.data[i] = static_cast<uint8_t>(std::lround(v));
  }
  return out;
}

Image to_float(const ImageU8& image) {
  Image out(image.width, image.height, image.channels);
  for (size_t i = 0; i < image.data.size(); ++i) out.data[i] = image.data[i] / 255.f;
  return out;
}

// ---------------------------------------------------------------------------------------------
// PIL-compatible convolution resampling (Pillow's Resample.c, re-derived). Kept of our own in
// place of stb_image_resize: its Catmull-Rom (PIL's bicubic) misses the Pillow values of
// tests/model/image_processor_test.cpp, which the parity tests require exactly (13x9 -> 5x4: 48 of
// 60 values off, by up to 10; 4x3 -> 9x7: 43 of 63, up to 5; its triangle filter vs PIL bilinear
// 13x9 -> 6x5: 24 of 30, up to 10), and 15.7% of the values of a smooth 640x480 -> 341x256 resize
// differ by 1 (float passes instead of PIL's 22-bit fixed point with an 8-bit intermediate).

namespace {

constexpr int kPrecisionBits = 32 - 8 - 2;  // fixed-point coefficient precision for 8-bit data
constexpr double kPi = 3.14159265358979323846;

struct Filter {
  double support;
  double (*fn)(double);
};

double box_filter(double x) {
  return (x > -0.5 && x <= 0.5) ? 1.0 : 0.0;
}
double bilinear_filter(double x) {
  x = std::fabs(x);
  return x < 1.0 ? 1.0 - x : 0.0;
}
double hamming_filter(double x) {
  x = std::fabs(x);
  if (x == 0.0) return 1.0;
  if (x >= 1.0) return 0.0;
  x *= kPi;
  return std::sin(x) / x * (0.54 + 0.46 * std::cos(x));
}
double bicubic_filter(double x) {
  constexpr double a = -0.5;
  x = std::fabs(x);
  if (x < 1.0) return ((a + 2.0) * x - (a + 3.0)) * x * x + 1.0;
  if (x < 2.0) return (((x - 5.0) * x + 8.0) * x - 4.0) * a;
  return 0.0;
}
double sinc(double x) {
  if (x == 0.0) return 1.0;
  x *= kPi;
  return std::sin(x) / x;
}
double lanczos_filter(double x) {
  return (-3.0 <= x && x < 3.0) ? sinc(x) * sinc(x / 3.0) : 0.0;
}

Filter filter_for(Resample r) {
  switch (r) {
    case Resample::kBox:
      return {0.5, box_filter};
    case Resample::kBilinear:
      return {1.0, bilinear_filter};
    case Resample::kHamming:
      return {1.0, hamming_filter};
    case Resample::kBicubic:
      return {2.0, bicubic_filter};
    case Resample::kLanczos:
      return {3.0, lanczos_filter};
  }
  fail(ErrorCode::kUnsupported, "resize: unknown resample filter ", static_cast<int>(r));
}

// Per output index: the first input index, the tap count and `ksize` fixed-point coefficients.
struct Coeffs {
  int ksize = 0;
  std::vector<int> first, count;
  std::vector<int32_t> k;  // out_size * ksize
};

Coeffs precompute(int in_size, int out_size, const Filter& f) {
  const double scale = static_cast<double>(in_size) / out_size;
  const double filterscale = std::max(scale, 1.0);
  const double support = f.support * filterscale;
  Coeffs c;
  c.ksize = static_cast<int>(std::ceil(support)) * 2 + 1;
  c.first.resize(out_size);
  c.count.resize(out_size);
  c.k.assign(size_t(out_size) * c.ksize, 0);
  std::vector<double> w(c.ksize);
  const double ss = 1.0 / filterscale;
  for (int xx = 0; xx < out_size; ++xx) {
    const double center = (xx + 0.5) * scale;
    int xmin = static_cast<int>(center - support + 0.5);
    if (xmin < 0) xmin = 0;
    int xmax = static_cast<int>(center + support + 0.5);
    if (xmax > in_size) xmax = in_size;
    xmax -= xmin;
    double ww = 0.0;
    for (int x = 0; x < xmax; ++x) {
      w[x] = f.fn((x + xmin - center + 0.5) * ss);
      ww += w[x];
    }
    for (int x = 0; x < xmax; ++x) {
      const double v = ww != 0.0 ? w[x] / ww : w[x];
      const double scaled = v * static_cast<double>(1 << kPrecisionBits);
      c.k[size_t(xx) * c.ksize + x] = static_cast<int32_t>(v < 0 ? -0.5 + scaled : 0.5 + scaled);
    }
    c.first[xx] = xmin;
    c.count[xx] = xmax;
  }
  return c;
}

inline uint8_t clip8(int64_t v) {
  if (v >= (int64_t(1) << kPrecisionBits << 8)) return 255;
  if (v <= 0) return 0;
  return static_cast<uint8_t>(v >> kPrecisionBits);
}

ImageU8 resample_horizontal(const ImageU8& in, int out_w, const Coeffs& c) {
  ImageU8 out(out_w, in.height, in.channels);
  const int ch = in.channels;
  for (int y = 0; y < in.height; ++y) {
    const uint8_t* row = &in.data[size_t(y) * in.width * ch];
    uint8_t* orow = &out.data[size_t(y) * out_w * ch];
    for (int xx = 0; xx < out_w; ++xx) {
      const int32_t* k = &c.k[size_t(xx) * c.ksize];
      const int xmin = c.first[xx], n = c.count[xx];
      for (int cc = 0; cc < ch; ++cc) {
        int64_t ss = int64_t(1) << (kPrecisionBits - 1);
        for (int x = 0; x < n; ++x) ss += int64_t(row[(x + xmin) * ch + cc]) * k[x];
        orow[xx * ch + cc] = clip8(ss);
      }
    }
  }
  return out;
}

ImageU8 resample_vertical(const ImageU8& in, int out_h, const Coeffs& c) {
  ImageU8 out(in.width, out_h, in.channels);
  const int ch = in.channels;
  const size_t stride = size_t(in.width) * ch;
  for (int yy = 0; yy < out_h; ++yy) {
    const int32_t* k = &c.k[size_t(yy) * c.ksize];
    const int ymin = c.first[yy], n = c.count[yy];
    uint8_t* orow = &out.data[size_t(yy) * stride];
    for (size_t i = 0; i < stride; ++i) {
      int64_t ss = int64_t(1) << (kPrecisionBits - 1);
      for (int y = 0; y < n; ++y) ss += int64_t(in.data[size_t(y + ymin) * stride + i]) * k[y];
      orow[i] = clip8(ss);
    }
  }
  return out;
}

}  // namespace

ImageU8 resize_pil(const ImageU8& image, int out_w, int out_h, Resample resample) {
  VECSET_CHECK(image.width > 0 && image.height > 0 && image.channels > 0, ErrorCode::kInvalidInput,
               "resize: empty image");
  VECSET_CHECK(image.data.size() == size_t(image.width) * image.height * image.channels,
               ErrorCode::kShape, "resize: pixel buffer does not match ", image.width, "x",
               image.height, "x", image.channels);
  VECSET_CHECK(out_w > 0 && out_h > 0, ErrorCode::kUsage, "resize: output size ", out_w, "x", out_h,
               " must be positive");
  const Filter f = filter_for(resample);
  ImageU8 cur = image;
  // PIL runs the horizontal pass first (only when the width changes), then the vertical pass.
  if (out_w != image.width)
    cur = resample_horizontal(cur, out_w, precompute(image.width, out_w, f));
  if (out_h != image.height)
    cur = resample_vertical(cur, out_h, precompute(image.height, out_h, f));
  return cur;
}

// ---------------------------------------------------------------------------------------------
// Processor.

BitImageProcessor::BitImageProcessor(BitImageProcessorConfig config) : config_(config) {}

ProcessorGeometry BitImageProcessor::geometry(int width, int height) const {
  VECSET_CHECK(width > 0 && height > 0, ErrorCode::kInvalidInput, "image processor: empty image (",
               width, "x", height, ")");
  ProcessorGeometry g;
  g.in_w = width;
  g.in_h = height;
  g.resized_w = width;
  g.resized_h = height;
  if (config_.do_resize) {
    if (config_.shortest_edge > 0) {
      // transformers get_resize_output_image_size(default_to_square=False).
      const int s = config_.shortest_edge;
      const bool portrait = width <= height;
      const int short_side = portrait ? width : height;
      const int long_side = portrait ? height : width;
      const int new_long = static_cast<int>(static_cast<double>(s) * long_side / short_side);
      g.resized_w = portrait ? s : new_long;
      g.resized_h = portrait ? new_long : s;
    } else {
      g.resized_w = config_.resize_w;
      g.resized_h = config_.resize_h;
    }
  }
  g.out_w = g.resized_w;
  g.out_h = g.resized_h;
  if (config_.do_center_crop) {
    // transformers center_crop: floor division, zero padding when the crop is larger.
    auto floordiv2 = [](int v) { return v >= 0 ? v / 2 : -((-v + 1) / 2); };
    g.crop_top = floordiv2(g.resized_h - config_.crop_h);
    g.crop_left = floordiv2(g.resized_w - config_.crop_w);
    g.out_w = config_.crop_w;
    g.out_h = config_.crop_h;
  }
  return g;
}

ImageU8 BitImageProcessor::resize_and_crop(const ImageU8& rgb) const {
  const ProcessorGeometry g = geometry(rgb.width, rgb.height);
  ImageU8 resized = (g.resized_w == rgb.width && g.resized_h == rgb.height)
                        ? rgb
                        : resize_pil(rgb, g.resized_w, g.resized_h, config_.resample);
  if (!config_.do_center_crop) return resized;
  ImageU8 out(g.out_w, g.out_h, resized.channels, 0);
  for (int y = 0; y < g.out_h; ++y) {
    const int sy = y + g.crop_top;
    if (sy < 0 || sy >= resized.height) continue;
    for (int x = 0; x < g.out_w; ++x) {
      const int sx = x + g.crop_left;
      if (sx < 0 || sx >= resized.width) continue;
      for (int c = 0; c < resized.channels; ++c) out.at(x, y, c) = resized.at(sx, sy, c);
    }
  }
  return out;
}

torch::Tensor BitImageProcessor::preprocess(const ImageU8& image) const {
  VECSET_CHECK(image.channels == 3 || (image.channels == 1 && config_.do_convert_rgb),
               ErrorCode::kInvalidInput, "image processor: expected an RGB 8-bit image, got ",
               image.channels, " channels");
  ImageU8 rgb = image;
  if (image.channels == 1) {
    rgb = ImageU8(image.width, image.height, 3);
    for (size_t i = 0; i < image.data.size(); ++i) {
      for (int c = 0; c < 3; ++c) rgb.data[i * 3 + c] = image.data[i];
    }
  }
  const ImageU8 px = resize_and_crop(rgb);
  auto out = torch::empty({1, 3, px.height, px.width}, torch::kFloat32);
  auto acc = out.accessor<float, 4>();
  // transformers: rescale in float64 then float32; normalise in float32.
  for (int c = 0; c < 3; ++c) {
    const float mean = config_.image_mean[c], std = config_.image_std[c];
    for (int y = 0; y < px.height; ++y) {
      for (int x = 0; x < px.width; ++x) {
        float v = px.at(x, y, c);
        if (config_.do_rescale) v = static_cast<float>(px.at(x, y, c) * config_.rescale_factor);
        if (config_.do_normalize) v = (v - mean) / std;
        acc[0][c][y][x] = v;
      }
    }
  }
  return out;
}

torch::Tensor BitImageProcessor::preprocess(const Image& image) const {
  VECSET_CHECK(!image.empty(), ErrorCode::kInvalidInput, "image processor: empty image");
  if (image.channels == 4) return preprocess(to_u8(composite_over(image, 1.f, 1.f, 1.f)));
  if (image.channels == 1 || image.channels == 3) return preprocess(to_u8(image));
  fail(ErrorCode::kInvalidInput, "image processor: unsupported channel count ", image.channels);
}

// ---------------------------------------------------------------------------------------------
// Mask -> patch grid.

namespace {

// Mean of `m` (1 channel) over the rectangle [x0, x1) x [y0, y1) in pixel units, with fractional
// coverage of border pixels; the part outside the frame counts as 0.
double box_mean(const Image& m, double x0, double x1, double y0, double y1) {
  const double area = (x1 - x0) * (y1 - y0);
  if (area <= 0) return 0.0;
  const int ix0 = std::max(0, static_cast<int>(std::floor(x0)));
  const int ix1 = std::min(m.width, static_cast<int>(std::ceil(x1)));
  const int iy0 = std::max(0, static_cast<int>(std::floor(y0)));
  const int iy1 = std::min(m.height, static_cast<int>(std::ceil(y1)));
  double sum = 0.0;
  for (int y = iy0; y < iy1; ++y) {
    const double wy = std::min<double>(y + 1, y1) - std::max<double>(y, y0);
    if (wy <= 0) continue;
    for (int x = ix0; x < ix1; ++x) {
      const double wx = std::min<double>(x + 1, x1) - std::max<double>(x, x0);
      if (wx <= 0) continue;
      sum += wx * wy * m.at(x, y, 0);
    }
  }
  return sum / area;
}

}  // namespace

PatchMask map_mask_to_patches(const Image& mask, const BitImageProcessor& processor, int patch_size,
                              MaskMapping mapping, float threshold) {
  VECSET_CHECK(!mask.empty(), ErrorCode::kInvalidInput, "mask: empty image");
  VECSET_CHECK(patch_size > 0, ErrorCode::kUsage, "mask: patch size must be positive");
  const Image grey = mask.channels == 1 ? mask : to_grey(mask, mask.channels == 4);
  const ProcessorGeometry g = processor.geometry(grey.width, grey.height);
  VECSET_CHECK(g.out_w % patch_size == 0 && g.out_h % patch_size == 0, ErrorCode::kUsage,
               "mask: processed size ", g.out_w, "x", g.out_h, " is not a multiple of patch size ",
               patch_size);
  PatchMask pm;
  pm.grid_w = g.out_w / patch_size;
  pm.grid_h = g.out_h / patch_size;
  pm.weights = torch::zeros({int64_t(pm.grid_h) * pm.grid_w}, torch::kFloat32);
  auto w = pm.weights.accessor<float, 1>();
  if (mapping == MaskMapping::kFullFrame) {
    // PIL's default filter for an "L" image resize is bicubic.
    const ImageU8 small = resize_pil(to_u8(grey), pm.grid_w, pm.grid_h, Resample::kBicubic);
    for (int i = 0; i < pm.grid_h * pm.grid_w; ++i) w[i] = small.data[i] / 255.f;
  } else {
    // Crop pixel (x', y') sits at resized (x' + left, y' + top), i.e. at original
    // ((x' + left) * in_w / resized_w, ...): each patch is a rectangle of the original frame.
    const double sx = static_cast<double>(g.in_w) / g.resized_w;
    const double sy = static_cast<double>(g.in_h) / g.resized_h;
    for (int r = 0; r < pm.grid_h; ++r) {
      for (int c = 0; c < pm.grid_w; ++c) {
        const double x0 = (double(c) * patch_size + g.crop_left) * sx;
        const double x1 = (double(c + 1) * patch_size + g.crop_left) * sx;
        const double y0 = (double(r) * patch_size + g.crop_top) * sy;
        const double y1 = (double(r + 1) * patch_size + g.crop_top) * sy;
        w[r * pm.grid_w + c] = static_cast<float>(box_mean(grey, x0, x1, y0, y1));
      }
    }
  }
  pm.selected = pm.weights > threshold;
  return pm;
}

}  // namespace vecset::model
