// The files a mesh names (an OBJ's mtllib and its materials' map_Kd, a glTF's buffer and image
// URIs): read from the mesh's own folder only, as regular files of at most
// fs::kMaxReferencedFileBytes, or, with external references off, not at all. A marker picture of
// a pure colour lies outside the mesh's folder; no read may give it as the mesh's texture. Every
// read must end within a second: a FIFO, /dev/zero or /dev/stdin that was opened would block or
// grow without end (each runs under a bound of memory as well).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "../gltf_quad.h"
#include "bounded_memory.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/image.h"
#include "io/mesh_io.h"
#include "io/mesh_io_parts.h"

namespace {
namespace stdfs = std::filesystem;
using vecset::ErrorCode;
using vecset::geometry::Mesh;
namespace io = vecset::io;

const float kMarker[3] = {1.f, 0.f, 1.f};  // magenta

struct Folders {
  std::string root, mesh, outside;
};

const Folders& folders() {
  static const Folders f = [] {
    Folders x;
    x.root =
        (stdfs::temp_directory_path() / ("vecset_references_test." + std::to_string(::getpid())))
            .string();
    x.mesh = x.root + "/mesh";
    x.outside = x.root + "/outside";
    stdfs::remove_all(x.root);
    stdfs::create_directories(x.mesh + "/sub");
    stdfs::create_directories(x.outside);
    vecset::Image marker(8, 8, 3);
    for (int y = 0; y < 8; ++y)
      for (int xx = 0; xx < 8; ++xx)
        for (int c = 0; c < 3; ++c) marker.at(xx, y, c) = kMarker[c];
    vecset::write_png(x.outside + "/marker.png", marker);
    vecset::write_png(x.mesh + "/marker.png", marker);  // the control: beside the mesh
    ::mkfifo((x.mesh + "/fifo.png").c_str(), 0600);
    ::mkfifo((x.mesh + "/fifo.mtl").c_str(), 0600);
    ::mkfifo((x.mesh + "/fifo.obj").c_str(), 0600);
    ::mkfifo((x.mesh + "/fifo.bin").c_str(), 0600);
    stdfs::create_symlink("/dev/zero", x.mesh + "/zero.png");
    stdfs::create_symlink("/dev/zero", x.mesh + "/zero.ply");
    // Sparse: one byte over the limit, no disk space.
    std::ofstream(x.mesh + "/big.png").put('x');
    stdfs::resize_file(x.mesh + "/big.png", vecset::fs::kMaxReferencedFileBytes + 1);
    return x;
  }();
  return f;
}

void write_file(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// A textured quad whose material library is `mtllib`.
std::string quad_obj(const std::string& mtllib) {
  return "mtllib " + mtllib +
         "\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
         "usemtl m\nf 1/1 2/2 3/3 4/4\n";
}

std::string material(const std::string& texture) {
  return "newmtl m\nKd 1 1 1\nmap_Kd " + texture + "\n";
}

// Time bounds are for a reader that blocks (a FIFO, /dev/stdin) or reads without end
// (/dev/zero), not for speed: under the sanitizers, on a busy machine, assimp's first read alone
// takes seconds, so there they are widened.
#if defined(__SANITIZE_ADDRESS__)
constexpr double kTimeScale = 30;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr double kTimeScale = 30;
#else
constexpr double kTimeScale = 1;
#endif
#else
constexpr double kTimeScale = 1;
#endif

// Runs `read` first in a child whose memory may grow by 256 MB and which is killed after 5 s, so
// that a reader that reads /dev/zero or waits on a FIFO fails the test instead of the machine.
bool ends_safely(const std::function<void()>& read) {
  const auto r = vecset::testing::run_with_bounded_memory(
      [&] {
        ::alarm(static_cast<unsigned>(5 * kTimeScale));
        read();
      },
      256);
  return r.end == vecset::testing::BoundedEnd::kError ||
         r.end == vecset::testing::BoundedEnd::kNoException;
}

bool shows_marker(const Mesh& m) {
  if (!m.has_texture()) return false;
  const auto c = vecset::geometry::sample_texture(*m.texture, m.uvs[0]);
  return std::abs(c[0] - kMarker[0]) < 0.02f && std::abs(c[1] - kMarker[1]) < 0.02f &&
         std::abs(c[2] - kMarker[2]) < 0.02f;
}

// Reads `path` with every OBJ reader this build has, each within a second; returns the meshes.
std::vector<Mesh> read_each(const std::string& path, const io::MeshReadOptions& o = {}) {
  std::vector<Mesh> out;
  namespace d = io::detail;
  for (int reader = 0; reader < 2; ++reader) {
    if (reader == 1 && !io::assimp_supported()) break;
    const auto t0 = std::chrono::steady_clock::now();
    d::References refs;
    refs.follow = o.external_references;
    refs.ignored = o.ignored;
    out.push_back(reader == 0 ? d::read_obj_native(path, "obj", refs)
                              : d::read_assimp_file(path, "obj", refs));
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_LT(s, 1.0 * kTimeScale) << path << (reader == 0 ? " (our reader)" : " (assimp)");
  }
  return out;
}

std::string obj_file(const std::string& name, const std::string& mtllib) {
  const std::string path = folders().mesh + "/" + name;
  write_file(path, quad_obj(mtllib));
  return path;
}

TEST(UnitMeshReferences, AMaterialAndTextureBesideTheMeshAreRead) {
  write_file(folders().mesh + "/ok.mtl", material("marker.png"));
  for (const Mesh& m : read_each(obj_file("ok.obj", "ok.mtl"))) EXPECT_TRUE(shows_marker(m));
  EXPECT_TRUE(shows_marker(io::read_mesh(folders().mesh + "/ok.obj")));
  // Our reader names a material library's textures from the library's folder ('..' back into
  // the mesh's folder is allowed); assimp does not say which library a material came from, so
  // there they are named from the mesh's folder, as before.
  write_file(folders().mesh + "/sub/in_sub.mtl", material("../marker.png"));
  EXPECT_TRUE(
      shows_marker(io::detail::read_obj_native(obj_file("sub.obj", "sub/in_sub.mtl"), "obj")));
}

TEST(UnitMeshReferences, MaterialLibrariesOutsideTheMeshsFolderAreNotRead) {
  const Folders& f = folders();
  write_file(f.outside + "/evil.mtl", material(f.outside + "/marker.png"));
  std::string up;
  for (auto p = stdfs::path(f.mesh); p.has_relative_path(); p = p.parent_path()) up += "../";
  for (const std::string& lib :
       {std::string("../outside/evil.mtl"), f.outside + "/evil.mtl",
        up + f.outside.substr(1) + "/evil.mtl", std::string("sub/../../outside/evil.mtl"),
        std::string("fifo.mtl"), std::string("/dev/zero"), std::string("/dev/stdin"),
        std::string("/etc/passwd")}) {
    const std::string path = obj_file("lib.obj", lib);
    ASSERT_TRUE(ends_safely([&] { read_each(path); })) << lib;
    for (const Mesh& m : read_each(path)) {
      EXPECT_FALSE(shows_marker(m)) << lib;
      EXPECT_EQ(m.faces.size(), 2u) << lib;
    }
  }
}

TEST(UnitMeshReferences, TexturesOutsideTheFolderOrNotRegularFilesAreSkipped) {
  const Folders& f = folders();
  for (const std::string& tex :
       {std::string("../outside/marker.png"), f.outside + "/marker.png", std::string("fifo.png"),
        std::string("zero.png"), std::string("/dev/zero"), std::string("/dev/stdin"),
        std::string("/etc/passwd"), std::string("big.png"), std::string("sub/../../marker.png")}) {
    write_file(f.mesh + "/tex.mtl", material(tex));
    const std::string path = obj_file("tex.obj", "tex.mtl");
    ASSERT_TRUE(ends_safely([&] { read_each(path); })) << tex;
    for (const Mesh& m : read_each(path)) {
      EXPECT_FALSE(m.has_texture()) << tex;
      EXPECT_EQ(m.faces.size(), 2u) << tex;
    }
  }
}

TEST(UnitMeshReferences, WithExternalReferencesOffNothingIsReadAndTheNamesAreListed) {
  write_file(folders().mesh + "/ok.mtl", material("marker.png"));
  std::vector<std::string> ignored;
  io::MeshReadOptions o;
  o.external_references = false;
  o.ignored = &ignored;
  for (const Mesh& m : read_each(obj_file("off.obj", "ok.mtl"), o)) EXPECT_FALSE(m.has_texture());
  EXPECT_EQ(ignored, std::vector<std::string>{"ok.mtl"});
  ignored.clear();
  EXPECT_FALSE(io::read_mesh(folders().mesh + "/off.obj", "off", o).has_texture());
  EXPECT_EQ(ignored, std::vector<std::string>{"ok.mtl"});
}

TEST(UnitMeshReferences, AMeshThatIsNotARegularFileIsRefusedAtOnce) {
  for (const char* name : {"fifo.obj", "zero.ply"}) {
    const auto t0 = std::chrono::steady_clock::now();
    try {
      io::read_mesh(folders().mesh + "/" + name, "--mesh");
      ADD_FAILURE() << name << " was read";
    } catch (const vecset::Error& e) {
      EXPECT_EQ(e.code(), ErrorCode::kInvalidInput) << e.what();
      EXPECT_NE(std::string(e.what()).find("only regular files are read"), std::string::npos)
          << e.what();
    }
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
              1.0 * kTimeScale);
  }
}

// A glTF quad whose positions and indices are in buffer `buffer_uri` and whose texture is image
// `image_uri`; the buffer file is written beside it as quad.bin.
std::string gltf_quad(const std::string& buffer_uri, const std::string& image_uri) {
  const std::string bin = vecset::testing::quad_geometry();
  write_file(folders().mesh + "/quad.bin", bin);
  const nlohmann::json j =
      vecset::testing::quad_document({{"uri", buffer_uri}, {"byteLength", bin.size()}},
                                     vecset::testing::quad_views(), {{"uri", image_uri}});
  const std::string path = folders().mesh + "/quad.gltf";
  write_file(path, j.dump());
  return path;
}

Mesh read_timed(const std::string& path, const io::MeshReadOptions& o = {}) {
  const auto t0 = std::chrono::steady_clock::now();
  Mesh m;
  try {
    m = io::read_mesh(path, "--mesh", o);
  } catch (...) {
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
              1.0 * kTimeScale);
    throw;
  }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
            1.0 * kTimeScale);
  return m;
}

ErrorCode code_of(const std::function<void()>& f, std::string* message = nullptr) {
  try {
    f();
  } catch (const vecset::Error& e) {
    if (message) *message = e.what();
    return e.code();
  }
  return ErrorCode::kRuntime;
}

TEST(UnitMeshReferences, GltfBuffersAndImagesAreReadFromTheMeshsFolderOnly) {
  const Folders& f = folders();
  EXPECT_TRUE(shows_marker(read_timed(gltf_quad("quad.bin", "marker.png"))));
  for (const std::string& image :
       {std::string("../outside/marker.png"), f.outside + "/marker.png", std::string("fifo.png"),
        std::string("zero.png"), std::string("/dev/zero"), std::string("/dev/stdin"),
        std::string("big.png"), std::string("%2e%2e/outside/marker.png")}) {
    const std::string path = gltf_quad("quad.bin", image);
    ASSERT_TRUE(ends_safely([&] { io::read_mesh(path); })) << image;
    const Mesh m = read_timed(path);
    EXPECT_FALSE(m.has_texture()) << image;
    EXPECT_EQ(m.faces.size(), 2u) << image;
  }
  stdfs::copy_file(f.mesh + "/quad.bin", f.outside + "/quad.bin",
                   stdfs::copy_options::overwrite_existing);
  for (const std::string& buffer : {std::string("../outside/quad.bin"), f.outside + "/quad.bin",
                                    std::string("fifo.bin"), std::string("/dev/zero")}) {
    std::string message;
    const std::string path = gltf_quad(buffer, "marker.png");
    ASSERT_TRUE(ends_safely([&] { io::read_mesh(path); })) << buffer;
    EXPECT_EQ(code_of([&] { read_timed(path); }, &message), ErrorCode::kInvalidInput)
        << buffer << ": " << message;
    EXPECT_NE(message.find(buffer), std::string::npos) << message;  // names it
  }
  // Not followed at all: the buffer is needed, so the mesh is refused, naming it; the image is
  // not, so the mesh is read without it.
  std::vector<std::string> ignored;
  io::MeshReadOptions off;
  off.external_references = false;
  off.ignored = &ignored;
  std::string message;
  EXPECT_EQ(code_of([&] { read_timed(gltf_quad("quad.bin", "marker.png"), off); }, &message),
            ErrorCode::kInvalidInput);
  EXPECT_NE(message.find("'quad.bin' is a file of its own"), std::string::npos) << message;
  EXPECT_EQ(ignored, std::vector<std::string>{"quad.bin"});
}

}  // namespace
