// A plain image type (float channels in [0, 1], row-major, interleaved) with PNG/JPEG I/O.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace vecset {

struct Image {
  int width = 0;
  int height = 0;
  int channels = 0;         // 1 (grey/mask), 3 (RGB) or 4 (RGBA)
  std::vector<float> data;  // height * width * channels, values in [0, 1]

  Image() = default;
  Image(int w, int h, int c, float fill = 0.f)
      : width(w), height(h), channels(c), data(size_t(w) * h * c, fill) {}
  bool empty() const { return data.empty(); }
  float& at(int x, int y, int ch) { return data[(size_t(y) * width + x) * channels + ch]; }
  float at(int x, int y, int ch) const { return data[(size_t(y) * width + x) * channels + ch]; }
};

// Reads PNG/BMP/TGA (stb_image) and JPEG (libjpeg-turbo; stb_image in a build without it).
// Throws kNotFound / kCorrupt naming `what` and the path.
Image read_image(const std::string& path, const std::string& what = "image");
// The same from encoded bytes in memory (an embedded texture). Throws kCorrupt naming `what`.
Image decode_image(const uint8_t* data, size_t size, const std::string& what);
// Why encoded image bytes must not be decoded, or nullptr: a PNG whose first IDAT chunk is empty
// (stb_image 2.27 copies it to a null buffer) or whose chunk runs past the end of the data (stb
// allocates its declared length first), a JPEG whose header libjpeg refuses, an image of more
// than 2^25 pixels or of more than 16384 pixels a byte of the file. Every decode checks this
// first. Without libjpeg-turbo, also the JPEG tables that stb mishandles.
const char* image_bytes_problem(const uint8_t* data, size_t size);
// Writes an 8-bit PNG atomically (values clamped to [0, 1] and rounded).
void write_png(const std::string& path, const Image& image);
// Encodes an 8-bit PNG into memory.
std::vector<uint8_t> encode_png(const Image& image);

// Channel conversions: RGBA -> RGB composited over a background colour; any -> 1-channel (mean of
// RGB, or alpha when `use_alpha`); grey -> RGB.
Image composite_over(const Image& rgba, float r, float g, float b);
Image to_grey(const Image& image, bool use_alpha = false);
Image to_rgb(const Image& image);
// Places images left to right (heights padded with `fill`), for side-by-side sheets.
Image hstack(const std::vector<Image>& images, float fill = 1.f);
Image vstack(const std::vector<Image>& images, float fill = 1.f);
// Linear-filter resize (stb_image_resize's triangle filter, edges clamped, any channel count):
// bilinear with pixel centres aligned when enlarging; when shrinking the tent widens to the scale,
// so every source pixel counts (an area-weighted average, no aliasing). Throws kUsage for a size
// that is not positive, kInvalidInput for an empty image.
Image resize_linear(const Image& image, int width, int height);

}  // namespace vecset
