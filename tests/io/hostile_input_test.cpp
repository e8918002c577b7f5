// Files whose headers declare far more than they hold (10^8 PLY faces, a 100 MB safetensors
// header, a shape of 2^62 values): each is refused with a vecset::Error naming the problem, in a
// child process whose memory may grow by 256 MB at most, so a reader that allocates for the
// declared size before checking it fails the test. The files are made in the temp folder; the
// sparse ones take no disk space.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "bounded_memory.h"
#include "core/error.h"
#include "io/mesh_io.h"
#include "io/safetensors.h"

namespace {
using vecset::ErrorCode;
namespace io = vecset::io;

std::string tmp_path(const std::string& name) {
  auto dir = std::filesystem::temp_directory_path() /
             ("vecset_hostile_input_test." + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

void write_file(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

std::string le32(uint32_t v) {
  std::string s(4, '\0');
  for (int i = 0; i < 4; ++i) s[i] = static_cast<char>((v >> (8 * i)) & 0xff);
  return s;
}
std::string le_f32(float f) {
  uint32_t v;
  std::memcpy(&v, &f, 4);
  return le32(v);
}

// A binary PLY whose header declares `faces` faces after three vertices; only one face is there.
std::string binary_ply(const std::string& faces) {
  std::string s =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
      "property float y\nproperty float z\nelement face " +
      faces + "\nproperty list uchar int vertex_indices\nend_header\n";
  for (int v = 0; v < 3; ++v)
    s += le_f32(v == 1 ? 1.f : 0.f) + le_f32(v == 2 ? 1.f : 0.f) + le_f32(0.f);
  s += '\3' + le32(0) + le32(1) + le32(2);
  return s;
}

TEST(UnitHostileInput, PlyDeclaring10e8FacesThatAreNotThereIsRefusedBeforeReading) {
  const std::string p = tmp_path("faces_1e8.ply");
  write_file(p, binary_ply("100000000"));
  VECSET_EXPECT_REFUSED_WITHIN([&] { io::read_mesh(p, "--mesh"); }, 256, ErrorCode::kCorrupt,
                               "declares 100000000 'face' elements, at least 100000000 bytes, "
                               "but only 13 bytes are left");
  // The same file with its true count reads.
  const std::string ok = tmp_path("faces_1.ply");
  write_file(ok, binary_ply("1"));
  EXPECT_EQ(io::read_mesh(ok).faces.size(), 1u);
}

TEST(UnitHostileInput, AsciiPlyDeclaring10e8VerticesIsRefusedBeforeReading) {
  const std::string p = tmp_path("vertices_1e8.ply");
  write_file(p,
             "ply\nformat ascii 1.0\nelement vertex 100000000\nproperty float x\nproperty float "
             "y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\n"
             "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  VECSET_EXPECT_REFUSED_WITHIN([&] { io::read_mesh(p, "--mesh"); }, 256, ErrorCode::kCorrupt,
                               "declares 100000000 'vertex' elements");
}

TEST(UnitHostileInput, PlyCountsThatAreNotCountsAreNamed) {
  for (const char* count : {"-1", "1e8", "abc", "4294967296"}) {
    const std::string p = tmp_path("bad_count.ply");
    write_file(p, binary_ply(count));
    VECSET_EXPECT_REFUSED_WITHIN(
        [&] { io::read_mesh(p, "--mesh"); }, 256, ErrorCode::kCorrupt,
        std::string("element 'face' count '") + count + "' is not an integer from 0 to 2^31");
  }
}

// The 8-byte length of a safetensors header, then (sparse) zeros up to `file_size`.
std::string sparse_safetensors(const std::string& name, uint64_t header_len, uint64_t file_size) {
  const std::string p = tmp_path(name);
  {
    std::string len(8, '\0');
    for (int i = 0; i < 8; ++i) len[i] = static_cast<char>((header_len >> (8 * i)) & 0xff);
    write_file(p, len);
  }
  std::filesystem::resize_file(p, file_size);
  return p;
}

TEST(UnitHostileInput, SafetensorsHeaderOf100MbIsRefusedBeforeParsing) {
  const std::string p = sparse_safetensors("header_100mb.safetensors", 100000000, 100000008);
  VECSET_EXPECT_REFUSED_WITHIN([&] { io::SafeTensors st(p); }, 256, ErrorCode::kCorrupt,
                               "header length 100000000 is over the limit of 16777216 bytes");
  const std::string q = sparse_safetensors("header_past_end.safetensors", 1ull << 62, 4096);
  VECSET_EXPECT_REFUSED_WITHIN([&] { io::SafeTensors st(q); }, 256, ErrorCode::kCorrupt,
                               "exceeds the file size 4096");
}

TEST(UnitHostileInput, SafetensorsShapeOfMoreThan2To64BytesIsRefused) {
  const std::string p = tmp_path("huge_shape.safetensors");
  // 4 bytes x 2^31 x 2^31 x 4 is 2^64 bytes, 0 once wrapped around: the product is checked as it
  // grows.
  const std::string header =
      R"({"w":{"dtype":"F32","shape":[2147483648,2147483648,4],"data_offsets":[0,0]}})";
  std::string bytes(8, '\0');
  for (int i = 0; i < 8; ++i) bytes[i] = static_cast<char>((header.size() >> (8 * i)) & 0xff);
  write_file(p, bytes + header);
  VECSET_EXPECT_REFUSED_WITHIN(
      [&] { io::SafeTensors st(p); }, 256, ErrorCode::kCorrupt,
      "tensor 'w': shape [2147483648,2147483648,4] holds more than 2^64 bytes");
}

}  // namespace
