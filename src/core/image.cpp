#include "core/image.h"

#include <algorithm>
#include <cmath>

#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STBI_WINDOWS_UTF8
#include <stb_image.h>
#include <stb_image_write.h>

#include "core/error.h"
#include "core/fs.h"

namespace vecset {

Image read_image(const std::string& path, const std::string& what) {
  auto bytes = fs::read_bytes(path, what);
  int w = 0, h = 0, c = 0;
  unsigned char* px = stbi_load_from_memory(bytes.data(), static_cast<int>(bytes.size()), &w, &h, &c, 0);
  if (!px) fail(ErrorCode::kCorrupt, what, ": cannot decode image ", path, " (", stbi_failure_reason(), ")");
  Image img(w, h, c == 2 ? 4 : c);
  for (size_t i = 0; i < size_t(w) * h; ++i) {
    if (c == 2) {  // grey + alpha -> RGBA
      for (int k = 0; k < 3; ++k) img.data[i * 4 + k] = px[i * 2] / 255.f;
      img.data[i * 4 + 3] = px[i * 2 + 1] / 255.f;
    } else {
      for (int k = 0; k < c; ++k) img.data[i * c + k] = px[i * c + k] / 255.f;
    }
  }
  stbi_image_free(px);
  return img;
}

static std::vector<uint8_t> to_bytes(const Image& image) {
  VECSET_CHECK(!image.empty() && image.channels >= 1 && image.channels <= 4, ErrorCode::kUsage,
               "cannot encode an empty image");
  std::vector<uint8_t> out(image.data.size());
  for (size_t i = 0; i < out.size(); ++i) {
    float v = image.data[i];
    if (!(v == v)) v = 0.f;
    out[i] = static_cast<uint8_t>(std::lround(std::clamp(v, 0.f, 1.f) * 255.f));
  }
  return out;
}

std::vector<uint8_t> encode_png(const Image& image) {
  auto bytes = to_bytes(image);
  std::vector<uint8_t> png;
  stbi_write_png_to_func(
      [](void* ctx, void* data, int size) {
        auto* v = static_cast<std::vector<uint8_t>*>(ctx);
        v->insert(v->end(), static_cast<uint8_t*>(data), static_cast<uint8_t*>(data) + size);
      },
      &png, image.width, image.height, image.channels, bytes.data(), image.width * image.channels);
  return png;
}

void write_png(const std::string& path, const Image& image) {
  auto png = encode_png(image);
  fs::write_bytes_atomic(path, png.data(), png.size());
}

Image composite_over(const Image& rgba, float r, float g, float b) {
  if (rgba.channels != 4) return to_rgb(rgba);
  Image out(rgba.width, rgba.height, 3);
  const float bg[3] = {r, g, b};
  for (size_t i = 0; i < size_t(rgba.width) * rgba.height; ++i) {
    const float a = rgba.data[i * 4 + 3];
    for (int k = 0; k < 3; ++k) out.data[i * 3 + k] = rgba.data[i * 4 + k] * a + bg[k] * (1.f - a);
  }
  return out;
}

Image to_grey(const Image& image, bool use_alpha) {
  Image out(image.width, image.height, 1);
  for (size_t i = 0; i < size_t(image.width) * image.height; ++i) {
    const float* p = &image.data[i * image.channels];
    if (image.channels == 1) out.data[i] = p[0];
    else if (use_alpha && image.channels == 4) out.data[i] = p[3];
    else out.data[i] = (p[0] + p[1] + p[2]) / 3.f;
  }
  return out;
}

Image to_rgb(const Image& image) {
  if (image.channels == 3) return image;
  if (image.channels == 4) return composite_over(image, 1.f, 1.f, 1.f);
  Image out(image.width, image.height, 3);
  for (size_t i = 0; i < size_t(image.width) * image.height; ++i)
    for (int k = 0; k < 3; ++k) out.data[i * 3 + k] = image.data[i];
  return out;
}

Image hstack(const std::vector<Image>& images, float fill) {
  int w = 0, h = 0;
  for (const auto& im : images) {
    w += im.width;
    h = std::max(h, im.height);
  }
  Image out(w, h, 3, fill);
  int x0 = 0;
  for (const auto& im0 : images) {
    Image im = to_rgb(im0);
    for (int y = 0; y < im.height; ++y)
      for (int x = 0; x < im.width; ++x)
        for (int k = 0; k < 3; ++k) out.at(x0 + x, y, k) = im.at(x, y, k);
    x0 += im.width;
  }
  return out;
}

Image vstack(const std::vector<Image>& images, float fill) {
  int w = 0, h = 0;
  for (const auto& im : images) {
    h += im.height;
    w = std::max(w, im.width);
  }
  Image out(w, h, 3, fill);
  int y0 = 0;
  for (const auto& im0 : images) {
    Image im = to_rgb(im0);
    for (int y = 0; y < im.height; ++y)
      for (int x = 0; x < im.width; ++x)
        for (int k = 0; k < 3; ++k) out.at(x, y0 + y, k) = im.at(x, y, k);
    y0 += im.height;
  }
  return out;
}

}  // namespace vecset
