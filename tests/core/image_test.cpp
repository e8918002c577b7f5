#include "core/image.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "core/error.h"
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
  vecset::testing::expect_error(
      [&] { read_image(d + "jpeg_huffman_table_over_256_codes.jpg", "jpeg"); }, ErrorCode::kCorrupt,
      "more than 256 codes");
  vecset::testing::expect_error([&] { read_image(d + "jpeg_fill_bytes_before_soi.jpg", "jpeg"); },
                                ErrorCode::kCorrupt, "more than 256 codes");
  vecset::testing::expect_error([&] { read_image(d + "gif_12288x43263.gif", "gif"); },
                                ErrorCode::kCorrupt, "more than 2^25 pixels");
  vecset::testing::expect_error([&] { read_image(d + "png_empty_first_idat.png", "png"); },
                                ErrorCode::kCorrupt, "first IDAT chunk of the PNG is empty");
}

}  // namespace
