#include "core/image.h"

#include <algorithm>
#include <cmath>
#include <csetjmp>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#if VECSET_HAVE_LIBJPEG
#include <jpeglib.h>
#endif

#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STBI_WINDOWS_UTF8
// Only the decoders of the formats vecset reads (PNG, BMP, TGA, GIF so that its size check names
// it, and JPEG where libjpeg-turbo is missing). stb 2.27's PNM header parser overflows an int on a
// 20-digit width (found by the image fuzz target); the PSD, PIC and HDR decoders are left out
// with it. Its JPEG decoder shifts by 32 and more on corrupt entropy-coded data (UB that no check
// of the file's bytes can foresee), so JPEG goes to libjpeg-turbo wherever the build has it.
#if VECSET_HAVE_LIBJPEG
#define STBI_NO_JPEG
#endif
#define STBI_NO_PNM
#define STBI_NO_PSD
#define STBI_NO_PIC
#define STBI_NO_HDR
#include <stb_image.h>
#include <stb_image_write.h>
#define STB_IMAGE_RESIZE_IMPLEMENTATION
#include <stb_image_resize.h>

#include "core/error.h"
#include "core/fs.h"

namespace vecset {

namespace {

// A problem's text, kept per thread so that the pointer stays valid until this thread's next call.
const char* kept_message(std::string text) {
  thread_local std::string message;
  message = std::move(text);
  return message.c_str();
}

// Inputs that stb_image 2.27 itself mishandles.
const char* stb_bug_problem(const uint8_t* data, size_t size) {
  static const uint8_t kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  if (size >= 8 && std::memcmp(data, kPng, 8) == 0) {
    // Chunks: 4-byte big-endian length, 4-byte type, data, 4-byte CRC, up to IEND. stb copies
    // an empty first IDAT into a buffer it has not allocated yet, and grows its IDAT buffer to a
    // chunk's declared length before it reads the chunk: a 2 KB file declaring a 1 GB IDAT made
    // it allocate 1 GB. A chunk must therefore fit in the bytes that are there.
    size_t i = 8;
    bool seen_idat = false;
    while (i + 8 <= size) {
      const size_t length = (size_t(data[i]) << 24) | (size_t(data[i + 1]) << 16) |
                            (size_t(data[i + 2]) << 8) | size_t(data[i + 3]);
      const bool idat = std::memcmp(data + i + 4, "IDAT", 4) == 0;
      if (idat && !seen_idat && length == 0) return "the first IDAT chunk of the PNG is empty";
      seen_idat = seen_idat || idat;
      if (std::memcmp(data + i + 4, "IEND", 4) == 0) break;
      if (length > size - i - 8)
        return "a PNG chunk declares more bytes than the file holds (truncated or corrupt)";
      i += 12 + length;
    }
    return nullptr;
  }
#if VECSET_HAVE_LIBJPEG
  return nullptr;  // JPEG goes to libjpeg-turbo
#else
  // JPEG: SOI (FF D8, stb takes any number of FF fill bytes before it), then the markers the way
  // stb_image meets them: FF xx with a 2-byte length, except fill bytes (FF FF), stuffed bytes
  // (FF 00), TEM, RSTn and SOI; bytes between segments (entropy-coded data) are passed over one
  // at a time.
  if (size < 2 || data[0] != 0xFF) return nullptr;
  size_t i = 1;
  while (i < size && data[i] == 0xFF) ++i;
  if (i >= size || data[i] != 0xD8) return nullptr;  // not PNG, not JPEG
  ++i;
  // Quantization tables defined so far (DQT), and the tables the frame's components use (SOF0-2):
  // stb dequantizes with whatever its allocated decoder holds for a table never defined.
  bool defined[4] = {false, false, false, false};
  std::vector<int> frame_tables;
  while (i + 1 < size) {
    const uint8_t m = data[i + 1];
    if (data[i] != 0xFF || m == 0xFF) {
      ++i;
      continue;
    }
    if (m == 0x00 || m == 0x01 || (m >= 0xD0 && m <= 0xD8)) {
      i += 2;
      continue;
    }
    if (m == 0xD9 || i + 3 >= size) break;  // EOI, or no room for a length
    const long length = (long(data[i + 2]) << 8) | data[i + 3];
    if (m == 0xDB) {  // DQT: tables of 1 precision/id byte and 64 values of 1 or 2 bytes
      size_t p = i + 4;
      for (long left = length - 2; left > 0 && p < size;) {
        const size_t n = 1 + 64 * ((data[p] >> 4) != 0 ? 2 : 1);
        if ((data[p] & 15) < 4) defined[data[p] & 15] = true;
        p += n;
        left -= long(n);
      }
    } else if (m >= 0xC0 && m <= 0xC2 && i + 9 < size) {  // SOF: P, Y, X, Nf, then C, H/V, Tq
      frame_tables.clear();
      for (size_t k = 0, p = i + 10; k < data[i + 9] && p + 2 < size; ++k, p += 3)
        frame_tables.push_back(data[p + 2]);
    } else if (m == 0xDA) {  // SOS: the frame's tables must be there before its first scan
      for (int t : frame_tables)
        if (t < 4 && !defined[t])
          return kept_message("the JPEG frame uses quantization table " + std::to_string(t) +
                              ", which no DQT before its scan defines");
    }
    if (m != 0xC4) {
      i += 2 + size_t(length);
      continue;
    }
    // DHT: tables of 1 class/id byte, 16 code counts and the symbols, until the length is used up
    // (stb reads zeros past the end of the data).
    long left = length - 2;
    size_t p = i + 4;
    while (left > 0 && p < size) {
      size_t codes = 0;
      for (size_t k = 1; k <= 16 && p + k < size; ++k) codes += data[p + k];
      if (codes > 256) return "a JPEG Huffman table defines more than 256 codes";
      p += 17 + codes;
      left -= long(17 + codes);
    }
    i = p;
  }
  return nullptr;
#endif
}

// 2^25 pixels (e.g. 8192 x 4096): the float image of a larger one takes over 512 MiB.
constexpr double kMaxPixels = double(1 << 25);
// Pixels a file may declare per byte it holds. stb fills the pixels it cannot read (a TGA, BMP or
// JPEG cut short decodes whole), so 25 bytes could make a 24-Mpx image. No format packs more than
// about 8,300 pixels into a byte: a 1-bit PNG at deflate's best ratio (1032:1); GIF's LZW stays
// under 1,400, JPEG, RLE TGA and BMP under 300.
constexpr double kMaxPixelsPerByte = 16384;

#if VECSET_HAVE_LIBJPEG
// What stb would take for a JPEG: SOI after any number of FF fill bytes. libjpeg refuses the fill.
bool looks_like_jpeg(const uint8_t* data, size_t size) {
  return size >= 2 && data[0] == 0xFF && (data[1] == 0xD8 || data[1] == 0xFF);
}

// A progressive JPEG may hold any number of scans, each a pass over the whole image: thousands of
// them make a small file take minutes. libjpeg-turbo's own TurboJPEG API stops at 500.
constexpr int kMaxJpegScans = 500;

struct JpegPixels {
  int width = 0, height = 0, channels = 0;  // 1 (grey) or 3 (RGB)
  std::vector<uint8_t> bytes;
};

// libjpeg reports errors through a callback that must not return: it jumps back to the reader's
// setjmp with the message kept. Its warnings (corrupt entropy-coded data, a file that ends before
// the image does, bytes between markers) are errors too, since it would fill what it could not
// read with grey. Allocated on the heap: the jump may not carry changes to locals.
struct JpegReader {
  jpeg_decompress_struct cinfo{};
  jpeg_error_mgr errors{};
  jpeg_progress_mgr progress{};
  std::jmp_buf jump{};
  char message[JMSG_LENGTH_MAX + 64] = {};
  ~JpegReader() { jpeg_destroy_decompress(&cinfo); }
};

[[noreturn]] void jpeg_fail(j_common_ptr cinfo) {
  auto* reader = static_cast<JpegReader*>(cinfo->client_data);
  (*cinfo->err->format_message)(cinfo, reader->message);
  std::longjmp(reader->jump, 1);
}

void jpeg_emit(j_common_ptr cinfo, int level) {
  if (level < 0) jpeg_fail(cinfo);  // a warning; levels 0 and up are trace messages
}

void jpeg_scans(j_common_ptr cinfo) {
  auto* d = reinterpret_cast<j_decompress_ptr>(cinfo);
  if (d->input_scan_number <= kMaxJpegScans) return;
  auto* reader = static_cast<JpegReader*>(cinfo->client_data);
  std::snprintf(reader->message, sizeof reader->message,
                "the progressive JPEG has more than %d scans", kMaxJpegScans);
  std::longjmp(reader->jump, 1);
}

// Reads the header (`pixels` null) or the whole image. nullptr, or why the JPEG cannot be read.
const char* read_jpeg(const uint8_t* data, size_t size, JpegPixels& out, bool pixels) {
  const auto reader = std::make_unique<JpegReader>();
  jpeg_decompress_struct& cinfo = reader->cinfo;
  cinfo.err = jpeg_std_error(&reader->errors);
  reader->errors.error_exit = jpeg_fail;
  reader->errors.emit_message = jpeg_emit;
  cinfo.client_data = reader.get();  // kept by jpeg_create_decompress
  if (setjmp(reader->jump)) return kept_message(reader->message);
  jpeg_create_decompress(&cinfo);
  reader->progress.progress_monitor = jpeg_scans;
  cinfo.progress = &reader->progress;
  jpeg_mem_src(&cinfo, data, static_cast<unsigned long>(size));
  jpeg_read_header(&cinfo, TRUE);
  if (cinfo.jpeg_color_space == JCS_CMYK || cinfo.jpeg_color_space == JCS_YCCK)
    return "the JPEG is CMYK; vecset reads grey and RGB JPEGs (save it as RGB)";
  out.width = int(cinfo.image_width);
  out.height = int(cinfo.image_height);
  out.channels = cinfo.num_components == 1 ? 1 : 3;
  if (!pixels) return nullptr;
  cinfo.out_color_space = out.channels == 1 ? JCS_GRAYSCALE : JCS_RGB;
  jpeg_start_decompress(&cinfo);
  const size_t row = size_t(cinfo.output_width) * cinfo.output_components;
  out.bytes.assign(row * cinfo.output_height, 0);
  while (cinfo.output_scanline < cinfo.output_height) {
    JSAMPROW rows[1] = {out.bytes.data() + row * cinfo.output_scanline};
    jpeg_read_scanlines(&cinfo, rows, 1);
  }
  jpeg_finish_decompress(&cinfo);
  return nullptr;
}
#endif

// 8-bit pixels (1 to 4 channels) to an Image: grey + alpha becomes RGBA.
Image from_bytes(const uint8_t* px, int w, int h, int c) {
  Image img(w, h, c == 2 ? 4 : c);
  for (size_t i = 0; i < size_t(w) * h; ++i) {
    if (c == 2) {
      for (int k = 0; k < 3; ++k) img.data[i * 4 + k] = px[i * 2] / 255.f;
      img.data[i * 4 + 3] = px[i * 2 + 1] / 255.f;
    } else {
      for (int k = 0; k < c; ++k) img.data[i * c + k] = px[i * c + k] / 255.f;
    }
  }
  return img;
}

// Decodes checked bytes; `where` is " <path>" or empty.
Image decode_checked(const uint8_t* data, size_t size, const std::string& what,
                     const std::string& where) {
  if (const char* problem = image_bytes_problem(data, size))
    fail(ErrorCode::kCorrupt, what, ": cannot decode image", where, " (", problem, ")");
#if VECSET_HAVE_LIBJPEG
  if (looks_like_jpeg(data, size)) {
    JpegPixels jpeg;
    if (const char* problem = read_jpeg(data, size, jpeg, true))
      fail(ErrorCode::kCorrupt, what, ": cannot decode image", where, " (", problem, ")");
    return from_bytes(jpeg.bytes.data(), jpeg.width, jpeg.height, jpeg.channels);
  }
#endif
  int w = 0, h = 0, c = 0;
  std::unique_ptr<unsigned char, void (*)(void*)> px(
      stbi_load_from_memory(data, static_cast<int>(size), &w, &h, &c, 0), stbi_image_free);
  if (!px)
    fail(ErrorCode::kCorrupt, what, ": cannot decode image", where, " (", stbi_failure_reason(),
         ")");
  return from_bytes(px.get(), w, h, c);
}

}  // namespace

const char* image_bytes_problem(const uint8_t* data, size_t size) {
  if (const char* problem = stb_bug_problem(data, size)) return problem;
  int w = 0, h = 0, c = 0;
  // PNG: the size from IHDR itself (stb's header scan refuses sizes over 2^30 bytes without
  // saying which); other formats: stb's header scan.
  const bool png_ihdr = size >= 24 && std::memcmp(data, "\x89PNG\r\n\x1a\n", 8) == 0 &&
                        std::memcmp(data + 12, "IHDR", 4) == 0;
  auto be32 = [&](size_t at) {
    return uint32_t(data[at]) << 24 | uint32_t(data[at + 1]) << 16 | uint32_t(data[at + 2]) << 8 |
           uint32_t(data[at + 3]);
  };
  uint32_t dw = 0, dh = 0;  // the declared size
  if (png_ihdr) {
    dw = be32(16);
    dh = be32(20);
#if VECSET_HAVE_LIBJPEG
  } else if (looks_like_jpeg(data, size)) {
    JpegPixels header;
    if (const char* problem = read_jpeg(data, size, header, false)) return problem;
    dw = uint32_t(header.width);
    dh = uint32_t(header.height);
#endif
  } else if (size <= size_t(std::numeric_limits<int>::max()) &&
             stbi_info_from_memory(data, int(size), &w, &h, &c)) {
    dw = uint32_t(w);
    dh = uint32_t(h);
  }
  const double pixels = double(dw) * dh;
  const std::string declared =
      "the image declares " + std::to_string(dw) + " x " + std::to_string(dh) + " pixels";
  if (pixels > kMaxPixels)
    return kept_message(declared + ", more than 2^25 pixels (33554432, e.g. 8192 x 4096)");
  if (pixels > kMaxPixelsPerByte * double(size))
    return kept_message(declared + " in " + std::to_string(size) +
                        " bytes, more than 16384 pixels a byte: the file is cut short or not an "
                        "image");
  return nullptr;
}

Image read_image(const std::string& path, const std::string& what) {
  const auto bytes = fs::read_bytes(path, what);
  return decode_checked(bytes.data(), bytes.size(), what, " " + path);
}

Image decode_image(const uint8_t* data, size_t size, const std::string& what) {
  VECSET_CHECK(data && size > 0, ErrorCode::kCorrupt, what, ": the image data is empty");
  return decode_checked(data, size, what, "");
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
    if (image.channels == 1)
      out.data[i] = p[0];
    else if (use_alpha && image.channels == 4)
      out.data[i] = p[3];
    else
      out.data[i] = (p[0] + p[1] + p[2]) / 3.f;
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

namespace {

// The images side by side (along x) or one above the other, as RGB over `fill`.
Image stack(const std::vector<Image>& images, float fill, bool along_x) {
  int w = 0, h = 0;
  for (const auto& im : images) {
    w = along_x ? w + im.width : std::max(w, im.width);
    h = along_x ? std::max(h, im.height) : h + im.height;
  }
  Image out(w, h, 3, fill);
  int offset = 0;
  for (const auto& im0 : images) {
    const Image im = to_rgb(im0);
    const int x0 = along_x ? offset : 0, y0 = along_x ? 0 : offset;
    for (int y = 0; y < im.height; ++y)
      for (int x = 0; x < im.width; ++x)
        for (int k = 0; k < 3; ++k) out.at(x0 + x, y0 + y, k) = im.at(x, y, k);
    offset += along_x ? im.width : im.height;
  }
  return out;
}

}  // namespace

Image hstack(const std::vector<Image>& images, float fill) {
  return stack(images, fill, true);
}
Image vstack(const std::vector<Image>& images, float fill) {
  return stack(images, fill, false);
}

Image resize_linear(const Image& image, int width, int height) {
  VECSET_CHECK(width > 0 && height > 0, ErrorCode::kUsage, "resize: output size ", width, "x",
               height, " must be positive");
  VECSET_CHECK(image.width > 0 && image.height > 0 && image.channels > 0 &&
                   image.data.size() == size_t(image.width) * image.height * image.channels,
               ErrorCode::kInvalidInput, "resize: the ", image.width, "x", image.height, "x",
               image.channels, " image is empty or its pixels do not match its size");
  Image out(width, height, image.channels);
  const int ok = stbir_resize_float_generic(
      image.data.data(), image.width, image.height, 0, out.data.data(), width, height, 0,
      image.channels, STBIR_ALPHA_CHANNEL_NONE, 0, STBIR_EDGE_CLAMP, STBIR_FILTER_TRIANGLE,
      STBIR_COLORSPACE_LINEAR, nullptr);
  VECSET_CHECK(ok, ErrorCode::kRuntime, "resize: stb_image_resize failed for ", image.width, "x",
               image.height, " -> ", width, "x", height);
  return out;
}

}  // namespace vecset
