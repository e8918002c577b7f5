#include "texture/bake.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <functional>
#include <map>

#include "core/error.h"
#include "expect_error.h"
#include "render/raycast.h"
#include "texture/mask.h"

namespace {

using vecset::Error;
using vecset::ErrorCode;
using vecset::Image;
using vecset::geometry::Mesh;
using vecset::geometry::Tri;
using vecset::geometry::Vec2;
using vecset::geometry::Vec3;
namespace tx = vecset::texture;

using vecset::testing::code_of;

// A box [lo, hi] with n x n quads per side, welded, counter-clockwise outward.
Mesh grid_box(const Vec3& lo, const Vec3& hi, int n) {
  Mesh m;
  std::map<std::array<int, 3>, int> ids;
  auto vid = [&](std::array<int, 3> g) {
    auto it = ids.find(g);
    if (it != ids.end()) return it->second;
    Vec3 p;
    for (int k = 0; k < 3; ++k) p[k] = lo[k] + (hi[k] - lo[k]) * (float(g[k]) / float(n));
    m.vertices.push_back(p);
    ids[g] = static_cast<int>(m.vertices.size()) - 1;
    return ids[g];
  };
  for (int a = 0; a < 3; ++a)
    for (int s = 0; s < 2; ++s) {
      const int b = (a + 1) % 3, c = (a + 2) % 3;
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          auto g = [&](int di, int dj) {
            std::array<int, 3> q{};
            q[a] = s ? n : 0;
            q[b] = i + di;
            q[c] = j + dj;
            return vid(q);
          };
          const int v00 = g(0, 0), v10 = g(1, 0), v11 = g(1, 1), v01 = g(0, 1);
          if (s) {
            m.faces.push_back(Tri(v00, v10, v11));
            m.faces.push_back(Tri(v00, v11, v01));
          } else {
            m.faces.push_back(Tri(v00, v11, v10));
            m.faces.push_back(Tri(v00, v01, v11));
          }
        }
    }
  return m;
}

void append(Mesh& a, const Mesh& b) {
  const int off = static_cast<int>(a.vertices.size());
  a.vertices.insert(a.vertices.end(), b.vertices.begin(), b.vertices.end());
  for (const auto& f : b.faces) a.faces.push_back(f + Tri(off, off, off));
}

// Texture whose bilinear lookup is (u, v, 0.3) exactly for u, v in [0.5/64, 1 - 0.5/64].
std::shared_ptr<Image> ramp_texture() {
  auto im = std::make_shared<Image>(64, 64, 3);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      im->at(x, y, 0) = (x + 0.5f) / 64.f;
      im->at(x, y, 1) = (y + 0.5f) / 64.f;
      im->at(x, y, 2) = 0.3f;
    }
  return im;
}

Vec2 uv_of(const Vec3& p) {
  return Vec2(0.1f + 0.8f * (p.x() + 0.5f), 0.1f + 0.8f * (p.y() + 0.5f));
}
Vec3 expected_source_color(const Vec3& p) {
  const Vec2 uv = uv_of(p);
  return Vec3(uv.x(), uv.y(), 0.3f);
}

struct Scene {
  Mesh source, edited;
  size_t body_vertices = 0;
};

// Body box [-0.3, 0.3]^3 and a floating part above it; in the edited mesh the part moved +0.2 in x.
Scene make_scene() {
  Scene s;
  const Mesh body = grid_box(Vec3(-0.3f, -0.3f, -0.3f), Vec3(0.3f, 0.3f, 0.3f), 12);
  const Mesh part = grid_box(Vec3(-0.05f, 0.35f, -0.05f), Vec3(0.05f, 0.45f, 0.05f), 4);
  s.body_vertices = body.vertices.size();
  s.source = body;
  append(s.source, part);
  for (const auto& v : s.source.vertices) s.source.uvs.push_back(uv_of(v));
  s.source.texture = ramp_texture();
  s.edited = body;
  Mesh moved = part;
  for (auto& v : moved.vertices) v.x() += 0.2f;
  append(s.edited, moved);
  return s;
}

// I_E with pixel (x, y) = ((x + 0.5) / W, (y + 0.5) / H, 0.2): bilinear lookups at image point
// (px, py) give (px / W, py / H, 0.2) away from the border.
Image ramp_view(int w, int h) {
  Image im(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      im.at(x, y, 0) = (x + 0.5f) / w;
      im.at(x, y, 1) = (y + 0.5f) / h;
      im.at(x, y, 2) = 0.2f;
    }
  return im;
}

tx::BakeOptions fast_options() {
  tx::BakeOptions o;
  o.view_size = 128;
  return o;
}

TEST(UnitMask, EllipseKernelMatchesOpenCv) {
  // cv::getStructuringElement(MORPH_ELLIPSE, {5, 5}).
  const std::vector<uint8_t> k5 = {0, 0, 1, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1,
                                   1, 1, 1, 1, 1, 1, 1, 0, 0, 1, 0, 0};
  EXPECT_EQ(tx::ellipse_kernel(5), k5);
  // MORPH_ELLIPSE 7 x 7: rows of 1, 5, 7, 7, 7, 5, 1 set cells.
  const auto k7 = tx::ellipse_kernel(7);
  EXPECT_EQ(std::count(k7.begin(), k7.end(), 1), 33);
  EXPECT_EQ(std::count(k7.begin(), k7.begin() + 7, 1), 1);
  EXPECT_EQ(std::count(k7.begin() + 7, k7.begin() + 14, 1), 5);
  EXPECT_EQ(code_of([] { tx::ellipse_kernel(4); }), ErrorCode::kUsage);
}

TEST(UnitMask, ErodeRemovesSpecksDilateGrowsByRadius) {
  Image m(21, 21, 1);
  m.at(10, 10, 0) = 1;  // a single speck
  EXPECT_EQ(tx::erode(m, 3, 1).data, Image(21, 21, 1).data);
  const Image d = tx::dilate(m, 5, 2);  // radius 2 per iteration
  EXPECT_EQ(d.at(14, 10, 0), 1.f);
  EXPECT_EQ(d.at(15, 10, 0), 0.f);
  EXPECT_EQ(d.at(10, 6, 0), 1.f);
  // A filled square shrinks by one pixel per 3x3 erosion.
  Image sq(21, 21, 1);
  for (int y = 5; y <= 15; ++y)
    for (int x = 5; x <= 15; ++x) sq.at(x, y, 0) = 1;
  const Image e = tx::erode(sq, 3, 2);
  EXPECT_EQ(e.at(7, 10, 0), 1.f);
  EXPECT_EQ(e.at(6, 10, 0), 0.f);
}

TEST(UnitMask, GrowShrinkOverVertexRings) {
  // A strip of triangles: vertices 0..9 on a line pairwise joined into a triangle fan strip.
  Mesh m;
  for (int i = 0; i < 10; ++i) m.vertices.push_back(Vec3(float(i), float(i % 2), 0));
  for (int i = 0; i + 2 < 10; ++i) m.faces.push_back(Tri(i, i + 1, i + 2));
  const auto adj = tx::mesh_adjacency(m);
  std::vector<uint8_t> f(10, 0);
  f[5] = 1;
  const auto g = tx::grow(adj, f, 1);  // neighbours of 5: 3, 4, 6, 7
  EXPECT_EQ(g, (std::vector<uint8_t>{0, 0, 0, 1, 1, 1, 1, 1, 0, 0}));
  EXPECT_EQ(tx::shrink(adj, g, 1), (std::vector<uint8_t>{0, 0, 0, 0, 0, 1, 0, 0, 0, 0}));
  EXPECT_EQ(tx::shrink(adj, f, 1), std::vector<uint8_t>(10, 0));
}

TEST(UnitMask, WeldJoinsSeamDuplicates) {
  Mesh m;
  m.vertices = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0),
                Vec3(1, 0, 0), Vec3(1, 1, 0), Vec3(0, 1, 0)};
  m.faces = {Tri(0, 1, 2), Tri(3, 4, 5)};
  int n = 0;
  const auto g = tx::weld_groups(m, &n);
  EXPECT_EQ(n, 4);
  EXPECT_EQ(g[1], g[3]);
  EXPECT_EQ(g[2], g[5]);
  const auto adj = tx::mesh_adjacency(m);
  // Vertex 0 reaches vertex 4 through the welded edge after two rings.
  std::vector<uint8_t> f(6, 0);
  f[0] = 1;
  EXPECT_EQ(tx::grow(adj, f, 1)[4], 0);
  EXPECT_EQ(tx::grow(adj, f, 2)[4], 1);
}

TEST(UnitDiffuse, HarmonicOnAPathIsLinear) {
  Mesh m;
  for (int i = 0; i < 11; ++i) m.vertices.push_back(Vec3(float(i), float(i % 2), 0));
  for (int i = 0; i + 2 < 11; ++i) m.faces.push_back(Tri(i, i + 1, i + 2));
  std::vector<uint8_t> known(11, 0);
  std::vector<Vec3> c(11, Vec3(9, 9, 9));
  // Vertex i neighbours i - 2 .. i + 2; with ends fixed to a linear function t(i) = (i - 1) / 8
  // the harmonic solution is that linear function.
  known[0] = known[1] = known[9] = known[10] = 1;
  for (int i : {0, 1, 9, 10}) c[i] = Vec3(1, 2, 3) * ((float(i) - 1.f) / 8.f);
  tx::diffuse_colors(m, known, c, 5000, 1e-7f);
  // Interior: each value is the mean of its 4 neighbours; the solution with fixed ends is linear.
  for (int i = 2; i <= 8; ++i) {
    const float t = (float(i) - 1.f) / 8.f;
    EXPECT_NEAR(c[i].x(), t, 1e-4f) << i;
    EXPECT_NEAR(c[i].z(), 3 * t, 3e-4f) << i;
  }
  EXPECT_EQ(c[0], Vec3(1, 2, 3) * (-1.f / 8.f));  // known colours stay fixed
}

TEST(UnitBake, UnchangedVerticesGetExactSourceColours) {
  const Scene s = make_scene();
  const auto cam = tx::edit_camera(30, 45, 1.8f, 49.13f, 96, 96);
  const auto r = tx::bake_texture(s.source, s.edited, ramp_view(96, 96), cam, fast_options());
  ASSERT_EQ(r.mesh.vertices.size(), s.edited.vertices.size());
  ASSERT_TRUE(r.mesh.has_colors());
  EXPECT_FALSE(r.mesh.has_texture());
  for (size_t v = 0; v < s.body_vertices; ++v) {
    ASSERT_FALSE(r.changed[v]) << v;
    ASSERT_EQ(r.sources[v], tx::ColorSource::kSource);
    const Vec3 e = expected_source_color(s.edited.vertices[v]);
    ASSERT_LE((r.mesh.colors[v] - e).cwiseAbs().maxCoeff(), 1.f / 255.f) << v;
  }
  for (size_t v = s.body_vertices; v < s.edited.vertices.size(); ++v) EXPECT_TRUE(r.changed[v]);
  const size_t part = s.edited.vertices.size() - s.body_vertices;
  EXPECT_EQ(r.stats.changed, part);
  EXPECT_NEAR(r.stats.changed_fraction, double(part) / s.edited.vertices.size(), 1e-12);
  // Scene of largest extent 0.75 (y from -0.3 to 0.45): frame scale 1.9 / 0.75.
  EXPECT_NEAR(r.stats.frame_scale, 1.9f / 0.75f, 1e-4f);
  EXPECT_NEAR(r.stats.tau_user, 0.005f / r.stats.frame_scale, 1e-7f);
}

TEST(UnitBake, ChangedVisibleVerticesTakeTheEditedView) {
  const Scene s = make_scene();
  const int W = 96, H = 96;
  const auto cam = tx::edit_camera(30, 45, 1.8f, 49.13f, W, H);
  const auto r = tx::bake_texture(s.source, s.edited, ramp_view(W, H), cam, fast_options());
  size_t projected = 0;
  for (size_t v = s.body_vertices; v < s.edited.vertices.size(); ++v) {
    if (r.sources[v] != tx::ColorSource::kEditView) continue;
    ++projected;
    const Vec3 p = cam.project(s.edited.vertices[v]);
    const Vec3 e(p.x() / W, p.y() / H, 0.2f);
    EXPECT_LE((r.mesh.colors[v] - e).cwiseAbs().maxCoeff(), 1.f / 255.f) << v;
  }
  EXPECT_GT(projected, 0u);
  EXPECT_EQ(projected, r.stats.projected);
  // The centre of the part's top face (normal +Y, towards the raised camera) is visible.
  const Vec3 top_centre(0.2f, 0.45f, 0.f);
  for (size_t v = s.body_vertices; v < s.edited.vertices.size(); ++v) {
    if ((s.edited.vertices[v] - top_centre).norm() < 1e-6f) {
      EXPECT_EQ(r.sources[v], tx::ColorSource::kEditView);
    }
  }
  // The bottom face (y = 0.35) faces away from a camera at elevation 45: never projected.
  for (size_t v = s.body_vertices; v < s.edited.vertices.size(); ++v) {
    const Vec3& p = s.edited.vertices[v];
    if (std::fabs(p.y() - 0.35f) < 1e-6f && std::fabs(p.x() - 0.2f) < 0.049f &&
        std::fabs(p.z()) < 0.049f) {
      EXPECT_NE(r.sources[v], tx::ColorSource::kEditView) << v;
    }
  }
}

TEST(UnitBake, HiddenChangedVerticesAreDiffusedBetweenNeighbours) {
  const Scene s = make_scene();
  const auto cam = tx::edit_camera(30, 45, 1.8f, 49.13f, 96, 96);
  auto o = fast_options();
  o.diffusion_tolerance = 1e-7f;
  const auto r = tx::bake_texture(s.source, s.edited, ramp_view(96, 96), cam, o);
  const auto adj = tx::mesh_adjacency(s.edited);
  size_t filled = 0;
  for (size_t v = 0; v < s.edited.vertices.size(); ++v) {
    if (r.sources[v] != tx::ColorSource::kDiffused) continue;
    ++filled;
    ASSERT_TRUE(r.changed[v]);
    const int g = adj.group[v];
    Vec3 lo(1e9f, 1e9f, 1e9f), hi(-1e9f, -1e9f, -1e9f), mean(0, 0, 0);
    // Neighbour colours, through any vertex of each neighbour group (groups share colours).
    std::vector<Vec3> gcol(adj.groups());
    for (size_t u = 0; u < s.edited.vertices.size(); ++u) gcol[adj.group[u]] = r.mesh.colors[u];
    for (int k = adj.offset[g]; k < adj.offset[g + 1]; ++k) {
      lo = lo.cwiseMin(gcol[adj.neighbours[k]]);
      hi = hi.cwiseMax(gcol[adj.neighbours[k]]);
      mean += gcol[adj.neighbours[k]];
    }
    mean /= float(adj.offset[g + 1] - adj.offset[g]);
    for (int c = 0; c < 3; ++c) {
      EXPECT_GE(r.mesh.colors[v][c], lo[c] - 1e-5f);
      EXPECT_LE(r.mesh.colors[v][c], hi[c] + 1e-5f);
    }
    EXPECT_LE((r.mesh.colors[v] - mean).cwiseAbs().maxCoeff(), 1e-4f);
  }
  EXPECT_GT(filled, 0u);
  EXPECT_EQ(filled, r.stats.filled);
  EXPECT_NEAR(r.stats.changed_fraction, r.stats.projected_fraction + r.stats.filled_fraction,
              1e-12);
}

TEST(UnitBake, RenderSpaceMasksFlagTheMovedPart) {
  const Scene s = make_scene();
  auto o = fast_options();
  o.view_size = 256;
  const auto masks = tx::render_space_masks(s.source, s.edited, o);
  ASSERT_EQ(masks.cameras.size(), 6u);
  // Front view (camera on +Z): the part's new place (x = 0.2, y = 0.4) and its old place are
  // flagged, the body's centre is not.
  const auto& front = masks.cameras[0];
  const auto& raw = masks.raw[0];
  const Vec3 pn = front.project(Vec3(0.2f, 0.4f, 0.05f));
  const Vec3 po = front.project(Vec3(0.0f, 0.4f, 0.05f));
  const Vec3 pc = front.project(Vec3(0.0f, 0.0f, 0.3f));
  EXPECT_EQ(raw.at(int(pn.x()), int(pn.y()), 0), 1.f);
  EXPECT_EQ(raw.at(int(po.x()), int(po.y()), 0), 1.f);
  EXPECT_EQ(raw.at(int(pc.x()), int(pc.y()), 0), 0.f);
  EXPECT_EQ(masks.cleaned[0].at(int(pn.x()), int(pn.y()), 0), 1.f);
  EXPECT_EQ(masks.cleaned[0].at(int(pc.x()), int(pc.y()), 0), 0.f);
  // Per vertex: every part vertex flagged, the bottom half of the body not.
  // Vertices no view sees (the part's bottom, hidden by the body) fall back to the distance test.
  const auto fallback = tx::distance_changes(s.source, s.edited, 1e-3f);
  const auto ch = tx::mask_changes(s.edited, masks, fallback, 1e-3f, 0.2f);
  for (size_t v = s.body_vertices; v < s.edited.vertices.size(); ++v)
    EXPECT_TRUE(ch[v]) << v << " " << s.edited.vertices[v].transpose();
  for (size_t v = 0; v < s.body_vertices; ++v)
    if (s.edited.vertices[v].y() < 0.f) {
      EXPECT_FALSE(ch[v]) << v << " " << s.edited.vertices[v].transpose();
    }
  // Through bake_texture, the body's bottom stays exact.
  o.detection = tx::ChangeDetection::kRenderSpace;
  const auto cam = tx::edit_camera(30, 45, 1.8f, 49.13f, 64, 64);
  const auto r = tx::bake_texture(s.source, s.edited, ramp_view(64, 64), cam, o);
  for (size_t v = 0; v < s.body_vertices; ++v) {
    if (s.edited.vertices[v].y() < 0.f) {
      const Vec3 e = expected_source_color(s.edited.vertices[v]);
      EXPECT_LE((r.mesh.colors[v] - e).cwiseAbs().maxCoeff(), 1.f / 255.f);
    }
  }
}

TEST(UnitBake, MultiViewResultsAreProjected) {
  const Scene s = make_scene();
  const auto dir = std::filesystem::temp_directory_path() / "vecset_texture_test_mv";
  std::filesystem::remove_all(dir);
  auto o = fast_options();
  const auto cam = tx::edit_camera(30, 45, 1.8f, 49.13f, 96, 96);
  tx::write_multiview_inputs(s.source, s.edited, ramp_view(96, 96), cam, o,
                             (dir / "exchange").string());
  for (const char* f : {"views.json", "edited_view.png", "normal_0.png", "position_5.png",
                        "mask_3.png", "prior_2.png"})
    EXPECT_TRUE(std::filesystem::exists(dir / "exchange" / f)) << f;
  // A generator that paints every view green, at another size than the masks'.
  Image green(32, 32, 3, 0.f);
  for (int i = 0; i < 32 * 32; ++i) green.data[3 * i + 1] = 1.f;
  o.multiview_results.assign(6, green);
  const auto r = tx::bake_texture(s.source, s.edited, ramp_view(96, 96), cam, o);
  std::filesystem::remove_all(dir);
  // The part's back face (-Z) is hidden from the edit camera and seen by the back view.
  size_t mv = 0;
  for (size_t v = s.body_vertices; v < s.edited.vertices.size(); ++v) {
    const Vec3& p = s.edited.vertices[v];
    if (std::fabs(p.z() + 0.05f) < 1e-6f && std::fabs(p.x() - 0.2f) < 0.049f && p.y() > 0.351f &&
        p.y() < 0.449f) {
      EXPECT_EQ(r.sources[v], tx::ColorSource::kMultiView) << v;
      EXPECT_LE((r.mesh.colors[v] - Vec3(0, 1, 0)).cwiseAbs().maxCoeff(), 1e-6f);
    }
    mv += r.sources[v] == tx::ColorSource::kMultiView;
  }
  EXPECT_GT(mv, 0u);
  EXPECT_EQ(mv, r.stats.multiview);
  for (size_t v = 0; v < s.body_vertices; ++v) EXPECT_EQ(r.sources[v], tx::ColorSource::kSource);
}

TEST(UnitBake, BadInputErrors) {
  const Scene s = make_scene();
  const auto cam = tx::edit_camera(0, 0, 1.8f, 49.13f, 32, 32);
  const Image view = ramp_view(32, 32);
  EXPECT_EQ(code_of([&] { tx::bake_texture(s.source, Mesh{}, view, cam); }),
            ErrorCode::kInvalidInput);
  EXPECT_EQ(code_of([&] { tx::bake_texture(Mesh{}, s.edited, view, cam); }),
            ErrorCode::kInvalidInput);
  EXPECT_EQ(code_of([&] { tx::bake_texture(s.source, s.edited, Image{}, cam); }),
            ErrorCode::kInvalidInput);
  EXPECT_EQ(code_of([&] { tx::bake_texture(s.source, s.edited, ramp_view(40, 32), cam); }),
            ErrorCode::kInvalidInput);
  Mesh nan = s.edited;
  nan.vertices[3].x() = std::nanf("");
  EXPECT_EQ(code_of([&] { tx::bake_texture(s.source, nan, view, cam); }), ErrorCode::kInvalidInput);
  auto o = fast_options();
  o.tau = -1;
  EXPECT_EQ(code_of([&] { tx::bake_texture(s.source, s.edited, view, cam, o); }),
            ErrorCode::kUsage);
  o = fast_options();
  o.multiview_results.assign(5, Image(16, 16, 3, 0.f));
  vecset::testing::expect_error([&] { tx::bake_texture(s.source, s.edited, view, cam, o); },
                                ErrorCode::kInvalidInput, "expected the six views'");
  o.multiview_results.assign(6, Image(16, 16, 3, 0.f));
  o.multiview_results[4] = Image(16, 12, 3, 0.f);
  vecset::testing::expect_error([&] { tx::bake_texture(s.source, s.edited, view, cam, o); },
                                ErrorCode::kInvalidInput, "multi-view result 4 (top) is 16x12");
}

}  // namespace
