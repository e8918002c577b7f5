#include "core/image.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <jpeglib.h>

#include <nlohmann/json.hpp>

#include "bounded_memory.h"
#include "core/error.h"
#include "core/fs.h"
#include "expect_error.h"

namespace {
using namespace vecset;

// Every file in fuzz/regressions/image/ (inputs that once broke stb_image under the image fuzzer,
// fuzz/README.md) is read or refused with vecset::Error naming the input, never anything else;
// the ones behind the checks in image_bytes_problem are refused and say why.
TEST(UnitImage, FuzzRegressionsAreReadOrRefused) {
  const std::filesystem::path dir =
      std::filesystem::path(VECSET_SOURCE_DIR) / "fuzz" / "regressions" / "image";
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.is_regular_file()) files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  EXPECT_GE(files.size(), 3u);
  for (const std::string& f : files) {
    try {
      const Image im = read_image(f, "fuzz image");
      EXPECT_EQ(im.data.size(), size_t(im.width) * im.height * im.channels) << f;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("fuzz image"), std::string::npos) << e.what();
    }
  }
  const std::string d = dir.string() + "/";
  // The JPEG inputs once broke stb_image; libjpeg-turbo decodes JPEG now and refuses them.
  vecset::testing::expect_error(
      [&] { read_image(d + "jpeg_huffman_table_over_256_codes.jpg", "jpeg"); }, ErrorCode::kCorrupt,
      "(Premature end of JPEG file)");
  vecset::testing::expect_error([&] { read_image(d + "jpeg_fill_bytes_before_soi.jpg", "jpeg"); },
                                ErrorCode::kCorrupt, "Not a JPEG file: starts with 0xff 0xff");
  // Corrupt entropy-coded data: stb's bit count went negative and it shifted by 32 (UB, bug 20).
  vecset::testing::expect_error(
      [&] { read_image(d + "jpeg_code_bits_underflow_shift.jpg", "jpeg"); }, ErrorCode::kCorrupt,
      "(Corrupt JPEG data: premature end of data segment)");
  vecset::testing::expect_error([&] { read_image(d + "gif_12288x43263.gif", "gif"); },
                                ErrorCode::kCorrupt, "more than 2^25 pixels");
  vecset::testing::expect_error([&] { read_image(d + "png_empty_first_idat.png", "png"); },
                                ErrorCode::kCorrupt, "first IDAT chunk of the PNG is empty");
  // 50 bytes that declare a 1 GB IDAT: stb grew its buffer to that before reading it.
  vecset::testing::expect_error([&] { read_image(d + "png_idat_longer_than_the_file.png", "png"); },
                                ErrorCode::kCorrupt,
                                "a PNG chunk declares more bytes than the file holds");
  // A PGM header whose width overflows stb's int: stb is built without its PNM decoder.
  vecset::testing::expect_error([&] { read_image(d + "pnm_width_overflows_int.pgm", "pgm"); },
                                ErrorCode::kCorrupt, "unknown image type");
  // SOF0 and scans but no DQT: stb multiplied by whatever its decoder struct held (UB, bug 19).
  // libjpeg stops earlier, at the bytes before the frame.
  vecset::testing::expect_error(
      [&] { read_image(d + "jpeg_quantization_table_never_defined.jpg", "jpeg"); },
      ErrorCode::kCorrupt, "(Corrupt JPEG data: 75 extraneous bytes before marker 0xc0)");
  // 25 bytes read as a grey TGA of 2869 x 8382 (24 Mpx, under the cap): stb fills what is not
  // there, so it took 20 s under the sanitizers. More pixels than 16384 a byte are refused.
  vecset::testing::expect_error(
      [&] { read_image(d + "tga_2869x8382_in_25_bytes.tga", "tga"); }, ErrorCode::kCorrupt,
      "declares 2869 x 8382 pixels in 25 bytes, more than 16384 pixels a byte");
}

// The same JPEG with and without its quantization tables: read, then refused by name.
TEST(UnitImage, AJpegWithoutItsQuantizationTablesIsRefused) {
  const std::string seed = std::string(VECSET_SOURCE_DIR) + "/fuzz/seeds/image/rgb_8x8.jpg";
  const auto bytes = vecset::fs::read_bytes(seed, "seed");
  EXPECT_EQ(image_bytes_problem(bytes.data(), bytes.size()), nullptr);
  EXPECT_EQ(read_image(seed, "seed").width, 8);
  // Drop every DQT segment (FF DB, 2-byte length).
  std::vector<uint8_t> cut;
  int dropped = 0;
  for (size_t i = 0; i < bytes.size();) {
    if (i + 3 < bytes.size() && bytes[i] == 0xFF && bytes[i + 1] == 0xDB) {
      i += 2 + ((size_t(bytes[i + 2]) << 8) | bytes[i + 3]);
      ++dropped;
      continue;
    }
    cut.push_back(bytes[i++]);
  }
  ASSERT_GE(dropped, 1);
  vecset::testing::expect_error(
      [&] { decode_image(cut.data(), cut.size(), "cut"); }, ErrorCode::kCorrupt,
      "cut: cannot decode image (Quantization table 0x00 was not defined)");
}

// A JPEG written by libjpeg itself: quality 95, baseline or progressive (libjpeg's standard
// progression, or `scans` scans of a script that refines every AC coefficient bit by bit).
std::vector<uint8_t> encode_jpeg(const Image& im, bool progressive, int scans = 0) {
  jpeg_compress_struct c{};
  jpeg_error_mgr err{};
  c.err = jpeg_std_error(&err);
  jpeg_create_compress(&c);
  unsigned char* out = nullptr;
  unsigned long size = 0;
  jpeg_mem_dest(&c, &out, &size);
  c.image_width = JDIMENSION(im.width);
  c.image_height = JDIMENSION(im.height);
  c.input_components = im.channels;
  c.in_color_space = im.channels == 1 ? JCS_GRAYSCALE : JCS_RGB;
  jpeg_set_defaults(&c);
  jpeg_set_quality(&c, 95, TRUE);
  std::vector<jpeg_scan_info> script;
  if (progressive && scans == 0) jpeg_simple_progression(&c);
  if (scans > 0) {  // grey only: DC, then per AC coefficient one scan at bit 7 and 7 refinements
    script.push_back({1, {0}, 0, 0, 0, 0});
    for (int k = 1; k < 64 && int(script.size()) < scans; ++k)
      for (int al = 7; al >= 0 && int(script.size()) < scans; --al)
        script.push_back({1, {0}, k, k, al == 7 ? 0 : al + 1, al});
    c.scan_info = script.data();
    c.num_scans = int(script.size());
  }
  jpeg_start_compress(&c, TRUE);
  std::vector<uint8_t> row(size_t(im.width) * im.channels);
  while (c.next_scanline < c.image_height) {
    for (size_t i = 0; i < row.size(); ++i)
      row[i] = uint8_t(std::lround(im.data[c.next_scanline * row.size() + i] * 255.f));
    JSAMPROW rows[1] = {row.data()};
    jpeg_write_scanlines(&c, rows, 1);
  }
  jpeg_finish_compress(&c);
  jpeg_destroy_compress(&c);
  std::vector<uint8_t> bytes(out, out + size);
  std::free(out);
  return bytes;
}

Image gradient(int w, int h, int channels) {
  Image im(w, h, channels);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < channels; ++k)
        im.at(x, y, k) = float(x * 2 + y * 3 + k * 30) / 255.f * 0.5f + 0.25f;  // no edges
  return im;
}

double mean_abs_difference(const Image& a, const Image& b) {
  double sum = 0;
  for (size_t i = 0; i < a.data.size(); ++i) sum += std::abs(a.data[i] - b.data[i]);
  return sum / double(a.data.size());
}

// JPEG goes through libjpeg-turbo: RGB and grey files of libjpeg's own writer come back with their
// channels and close to their pixels, baseline and progressive; a file cut short, a corrupt scan
// and a progressive file of more than 500 scans are refused, naming why.
TEST(UnitImage, JpegsAreDecodedByLibjpegTurboAndDamageIsRefused) {
  const Image rgb = gradient(48, 32, 3), grey = gradient(40, 24, 1);
  for (bool progressive : {false, true}) {
    const auto bytes = encode_jpeg(rgb, progressive);
    const Image back = decode_image(bytes.data(), bytes.size(), "rgb jpeg");
    ASSERT_EQ(back.width, 48);
    ASSERT_EQ(back.height, 32);
    ASSERT_EQ(back.channels, 3);
    EXPECT_LT(mean_abs_difference(back, rgb), 2.0 / 255) << progressive;
  }
  const auto grey_bytes = encode_jpeg(grey, false);
  const Image grey_back = decode_image(grey_bytes.data(), grey_bytes.size(), "grey jpeg");
  ASSERT_EQ(grey_back.channels, 1);
  EXPECT_LT(mean_abs_difference(grey_back, grey), 2.0 / 255);

  // Cut short: stb filled the missing rows; now the file is refused.
  const auto whole = encode_jpeg(rgb, false);
  const std::vector<uint8_t> half(whole.begin(), whole.begin() + long(whole.size() / 2));
  vecset::testing::expect_error([&] { decode_image(half.data(), half.size(), "half"); },
                                ErrorCode::kCorrupt, "half: cannot decode image (Premature end");
  // A marker in the middle of the entropy-coded data of the scan.
  std::vector<uint8_t> marked = whole;
  marked[whole.size() - 40] = 0xFF;
  marked[whole.size() - 39] = 0xD3;
  vecset::testing::expect_error([&] { decode_image(marked.data(), marked.size(), "marked"); },
                                ErrorCode::kCorrupt, "marked: cannot decode image (Corrupt JPEG");

  // 500 scans are read, 505 are not.
  const auto many = encode_jpeg(grey, true, 500);
  EXPECT_EQ(decode_image(many.data(), many.size(), "500 scans").channels, 1);
  const auto too_many = encode_jpeg(grey, true, 505);
  vecset::testing::expect_error(
      [&] { decode_image(too_many.data(), too_many.size(), "505 scans"); }, ErrorCode::kCorrupt,
      "505 scans: cannot decode image (the progressive JPEG has more than 500 scans)");
}

// JPEGs decode to exactly the pixels Pillow gives (TripoSG's reference opens its images with
// Pillow): tests/data/golden/jpeg/, written by scripts/golden/jpeg_reference.py. stb_image, the
// decoder before libjpeg-turbo, differs in about 6% of the values of such files (by up to 3).
TEST(ParityImage, JpegsDecodeToPillowsPixels) {
  const std::string dir = std::string(VECSET_TEST_DATA) + "/golden/jpeg/";
  const auto manifest =
      nlohmann::json::parse(vecset::fs::read_text(dir + "manifest.json", "manifest"));
  ASSERT_EQ(manifest.at("cases").size(), 3u);
  for (const auto& item : manifest.at("cases").items()) {
    const std::string name = item.key();
    const nlohmann::json& c = item.value();
    const Image im = read_image(dir + name + ".jpg", name);
    const auto pillow = vecset::fs::read_bytes(dir + name + ".pillow.u8", name);
    ASSERT_EQ(im.width, c.at("width").get<int>()) << name;
    ASSERT_EQ(im.height, c.at("height").get<int>()) << name;
    ASSERT_EQ(im.channels, c.at("channels").get<int>()) << name;
    ASSERT_EQ(im.data.size(), pillow.size()) << name;
    size_t differing = 0;
    for (size_t i = 0; i < pillow.size(); ++i)
      differing += std::lround(im.data[i] * 255.f) != long(pillow[i]);
    EXPECT_EQ(differing, 0u) << name << ": " << differing << " of " << pillow.size();
  }
}

// The pixels-per-byte bound leaves real files alone: a flat 2048 x 2048 PNG (the best case of
// deflate for our writer) is read.
TEST(UnitImage, LargeFlatImagesInSmallFilesAreStillRead) {
  Image flat(2048, 2048, 1);
  std::fill(flat.data.begin(), flat.data.end(), 0.25f);
  const auto png = encode_png(flat);
  const double per_byte = 2048.0 * 2048.0 / double(png.size());
  std::printf("flat 2048 x 2048 PNG: %zu bytes, %.0f pixels a byte\n", png.size(), per_byte);
  EXPECT_EQ(image_bytes_problem(png.data(), png.size()), nullptr);
  const std::string path = (std::filesystem::temp_directory_path() / "vecset_flat.png").string();
  vecset::fs::write_bytes_atomic(path, png.data(), png.size());
  const Image back = read_image(path, "flat");
  EXPECT_EQ(back.width, 2048);
  EXPECT_NEAR(back.data[12345], flat.data[12345], 0.5f / 255.f);
}

uint32_t crc32(const uint8_t* p, size_t n) {
  uint32_t c = 0xffffffffu;
  for (size_t i = 0; i < n; ++i) {
    c ^= p[i];
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
  }
  return ~c;
}

// A real 4 x 4 PNG whose IHDR chunk (with its CRC) is rewritten to declare w x h pixels.
std::vector<uint8_t> png_declaring(uint32_t w, uint32_t h) {
  std::vector<uint8_t> png = encode_png(Image(4, 4, 3, 0.5f));
  // Signature (8), IHDR length (4), "IHDR" (4), width, height, 5 more bytes, CRC.
  auto put_be = [&](size_t at, uint32_t v) {
    for (int i = 0; i < 4; ++i) png[at + i] = static_cast<uint8_t>(v >> (24 - 8 * i));
  };
  put_be(16, w);
  put_be(20, h);
  put_be(29, crc32(png.data() + 12, 17));
  return png;
}

// A PNG declaring 100000 x 100000 pixels (30 GB as 8-bit RGB, 120 GB as floats) with a few bytes of
// data is refused from its header, in a child whose memory may grow by 256 MB at most.
TEST(UnitImage, ImageDeclaring100000x100000PixelsIsRefusedFromItsHeader) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("vecset_image_test." + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string p = (dir / "huge.png").string();
  const auto bytes = png_declaring(100000, 100000);
  std::ofstream(p, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()),
             static_cast<std::streamsize>(bytes.size()));
  VECSET_EXPECT_REFUSED_WITHIN([&] { read_image(p, "--edited-view"); }, 256, ErrorCode::kCorrupt,
                               "the image declares 100000 x 100000 pixels, more than 2^25");
  // The same file declaring its true size decodes.
  const auto ok = png_declaring(4, 4);
  const std::string q = (dir / "ok.png").string();
  std::ofstream(q, std::ios::binary)
      .write(reinterpret_cast<const char*>(ok.data()), static_cast<std::streamsize>(ok.size()));
  EXPECT_EQ(read_image(q).width, 4);
  std::filesystem::remove_all(dir);
}

// resize_linear (stb_image_resize, triangle filter): enlarging is bilinear with pixel centres
// aligned and edges clamped; shrinking 2x averages each 2x2 block (plus its tent's tails);
// constants stay constant; bad sizes are refused.
TEST(UnitImage, ResizeLinear) {
  Image ramp(2, 1, 1);
  ramp.at(0, 0, 0) = 0.f;
  ramp.at(1, 0, 0) = 1.f;
  const Image up = resize_linear(ramp, 4, 1);
  // Output centres at -0.25, 0.25, 0.75 and 1.25 input pixels, clamped to the edge pixels.
  const float want[4] = {0.f, 0.25f, 0.75f, 1.f};
  for (int x = 0; x < 4; ++x) EXPECT_NEAR(up.at(x, 0, 0), want[x], 1e-6f) << x;
  const Image grey(37, 23, 3, 0.4f);
  for (const auto& r : {resize_linear(grey, 11, 7), resize_linear(grey, 80, 50)})
    for (float v : r.data) EXPECT_NEAR(v, 0.4f, 1e-6f);
  Image checker(8, 8, 1);
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 8; ++x) checker.at(x, y, 0) = float((x + y) % 2);
  const Image half = resize_linear(checker, 4, 4);  // inside: the mean, not every other texel
  for (int y = 1; y < 3; ++y)
    for (int x = 1; x < 3; ++x) EXPECT_NEAR(half.at(x, y, 0), 0.5f, 1e-6f);
  vecset::testing::expect_error([&] { resize_linear(grey, 0, 3); }, ErrorCode::kUsage,
                                "must be positive");
  vecset::testing::expect_error([&] { resize_linear(Image(), 3, 3); }, ErrorCode::kInvalidInput,
                                "is empty");
}

}  // namespace
