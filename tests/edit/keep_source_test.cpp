// Keeping the source outside the edit: the cut, the loops, the bridge and the whole assembly on
// shapes whose answer is known (a sphere that grows a bump on its front).
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <map>
#include <tuple>

#include "core/error.h"
#include "edit/keep_source.h"
#include "geometry/extract.h"
#include "geometry/primitives.h"

namespace vecset::edit {
namespace {

using geometry::Mesh;
using geometry::Vec3;

// A flat grid in the xy plane, z = 0, UVs and colours linear in the position.
Mesh grid_mesh(int n) {
  Mesh m;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const float x = static_cast<float>(i) / n, y = static_cast<float>(j) / n;
      m.vertices.emplace_back(x, y, 0.f);
      m.uvs.emplace_back(x, 1.f - y);
      m.colors.emplace_back(x, y, 0.5f);
    }
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      m.faces.emplace_back(a, b, d);
      m.faces.emplace_back(a, d, c);
    }
  return m;
}

TEST(UnitKeepSource, ClipKeepsWholeFacesAndCutsTheRestOnTheZero) {
  const Mesh m = grid_mesh(10);
  std::vector<float> phi;
  for (const auto& v : m.vertices) phi.push_back(v.x() - 0.33f);  // inside: x >= 0.33
  std::vector<uint8_t> cut;
  const Mesh out = clip_mesh(m, phi, false, &cut);
  ASSERT_EQ(cut.size(), out.vertices.size());
  int whole = 0, made = 0;
  for (size_t v = 0; v < out.vertices.size(); ++v) {
    const Vec3& p = out.vertices[v];
    if (cut[v]) {
      ++made;
      EXPECT_NEAR(p.x(), 0.33f, 1e-6f);  // on the zero of phi
    } else {
      ++whole;
      EXPECT_LT(p.x(), 0.33f);
    }
    // Attributes follow the position linearly, so the texture mapping is unchanged.
    EXPECT_NEAR(out.uvs[v].x(), p.x(), 1e-6f);
    EXPECT_NEAR(out.uvs[v].y(), 1.f - p.y(), 1e-6f);
    EXPECT_NEAR(out.colors[v].x(), p.x(), 1e-6f);
  }
  EXPECT_EQ(whole, 4 * 11);  // columns x = 0, 0.1, 0.2, 0.3
  EXPECT_EQ(made, 11 + 10);  // one point per cut edge: 11 horizontal, 10 diagonal
  // Every face keeps the winding (normal +z) and lies on the kept side.
  double area = 0;
  for (size_t f = 0; f < out.faces.size(); ++f) {
    EXPECT_GT(geometry::face_normal(out, static_cast<int>(f)).z(), 0.99f);
    area += geometry::face_area(out, static_cast<int>(f));
  }
  EXPECT_NEAR(area, 0.33, 1e-5);  // the cut is exact for a linear field
  // The kept side's boundary along the cut is one open chain, not a loop.
  int open = 0;
  EXPECT_TRUE(cut_loops(out, cut, &open).empty());
  EXPECT_EQ(open, 1);
}

TEST(UnitKeepSource, ClipOfTheOtherSideIsTheComplement) {
  const Mesh m = grid_mesh(8);
  std::vector<float> phi;
  for (const auto& v : m.vertices) phi.push_back(0.4f - (v - Vec3(0.5f, 0.5f, 0)).norm());
  const Mesh outside = clip_mesh(m, phi, false), inside = clip_mesh(m, phi, true);
  EXPECT_NEAR(geometry::surface_area(outside) + geometry::surface_area(inside), 1.0, 1e-5);
  EXPECT_THROW(clip_mesh(m, std::vector<float>(3, 0.f), true), Error);
}

// Two circles as the rims of a cut cylinder (axis +y, outward faces counter-clockwise): the lower
// part's rim runs from +x towards +z, the upper part's the other way.
TEST(UnitKeepSource, ZipBridgesTwoOppositeLoopsWithOutwardTriangles) {
  std::vector<Vec3> a, b;
  const int n = 24, m = 17;
  for (int i = 0; i < n; ++i) {
    const float t = 2.f * 3.14159265f * i / n;
    a.emplace_back(std::cos(t), 0.f, std::sin(t));
  }
  for (int j = 0; j < m; ++j) {
    const float t = -2.f * 3.14159265f * j / m + 0.3f;
    b.emplace_back(1.05f * std::cos(t), 0.08f, 1.05f * std::sin(t));
  }
  const auto tris = zip_loops(a, b);
  ASSERT_EQ(tris.size(), static_cast<size_t>(n + m));
  std::map<std::pair<int, int>, int> edges;
  for (const auto& t : tris) {
    auto p = [&](int k) { return t[k] < n ? a[t[k]] : b[t[k] - n]; };
    const Vec3 normal = (p(1) - p(0)).cross(p(2) - p(0));
    const Vec3 centre = (p(0) + p(1) + p(2)) / 3.f;
    EXPECT_GT(normal.dot(Vec3(centre.x(), 0, centre.z())), 0.f);  // faces outwards
    for (int k = 0; k < 3; ++k) ++edges[{t[k], t[(k + 1) % 3]}];
  }
  // Every loop edge is used once, in the direction opposite to its loop's.
  for (int i = 0; i < n; ++i) EXPECT_EQ(edges[std::make_pair((i + 1) % n, i)], 1) << i;
  for (int j = 0; j < m; ++j) EXPECT_EQ(edges[std::make_pair(n + (j + 1) % m, n + j)], 1) << j;
}

// Positive inside: a sphere, with or without a bump on its front.
geometry::FieldFn sphere_field(bool bump) {
  return [bump](const float* xyz, int64_t n, float* out) {
    for (int64_t i = 0; i < n; ++i) {
      const Vec3 p(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
      float f = 0.6f - p.norm();
      if (bump) f = std::max(f, 0.22f - (p - Vec3(0.f, 0.1f, 0.66f)).norm());
      out[i] = f;
    }
  };
}

Mesh decode_like(bool bump) {
  geometry::ExtractOptions e;
  e.resolutions = {48, 96};
  return geometry::extract_mesh(sphere_field(bump), e).mesh;
}

Mesh coloured_source() {
  Mesh s = geometry::make_icosphere(5, 0.6f);
  for (const auto& v : s.vertices) s.colors.push_back(0.5f * (v / 0.6f + Vec3(1, 1, 1)));
  return s;
}

using Key = std::tuple<float, float, float>;
Key key(const Vec3& p) {
  return {p.x(), p.y(), p.z()};
}

// Undirected edges of the mesh welded by position: how many faces use each.
std::map<std::pair<Key, Key>, int> welded_edges(const Mesh& m) {
  std::map<std::pair<Key, Key>, int> e;
  for (const auto& f : m.faces)
    for (int k = 0; k < 3; ++k) {
      Key a = key(m.vertices[f[k]]), b = key(m.vertices[f[(k + 1) % 3]]);
      if (a == b) continue;
      if (b < a) std::swap(a, b);
      ++e[{a, b}];
    }
  return e;
}

TEST(UnitKeepSource, AGrownBumpReplacesOnlyItsRegionAndTheResultIsClosed) {
  const Mesh source = coloured_source();
  // The user frame is the model frame scaled by 2, so that frames are exercised.
  const geometry::Similarity to_model = geometry::scaling(0.5f);
  Mesh source_user = source;
  for (auto& v : source_user.vertices) v *= 2.f;
  const Mesh edited = decode_like(true), roundtrip = decode_like(false);
  EditViewTests view;
  view.allowed = [](const Vec3& p) { return p.z() > 0.2f; };  // the mask's frustum, front only
  KeepSourceOptions o;
  const KeptSource ks = keep_source(source_user, edited, roundtrip, to_model, view, o);

  ASSERT_FALSE(ks.region_empty);
  EXPECT_GT(ks.region_volume, 0.0);
  EXPECT_EQ(ks.loops_zipped, 1);
  EXPECT_EQ(ks.loops_open, 0);
  EXPECT_GT(ks.seam_length, 0.0);
  // Gap between the two cut loops (user frame) under one extraction cell (2.01 / 96, x2).
  EXPECT_LT(ks.max_gap, 2.f * 2.01f / 96.f);

  // Kept vertices are the source's, bit for bit, colours too; the back is all there.
  std::map<Key, Vec3> src;
  for (size_t v = 0; v < source_user.vertices.size(); ++v)
    src[key(source_user.vertices[v])] = source_user.colors[v];
  ASSERT_TRUE(ks.kept.has_colors());
  int exact = 0;
  for (size_t v = 0; v < ks.kept.vertices.size(); ++v) {
    auto it = src.find(key(ks.kept.vertices[v]));
    if (it == src.end()) continue;  // a vertex made on a cut edge
    ++exact;
    EXPECT_EQ(it->second, ks.kept.colors[v]);
  }
  int back = 0;
  for (const auto& v : source_user.vertices) back += v.z() < 0.f;
  EXPECT_GT(exact, back);
  EXPECT_GT(ks.source_faces_kept, source.faces.size() / 2);
  EXPECT_LT(ks.source_faces_kept, static_cast<int64_t>(source.faces.size()));

  // The bump is in the result, no source triangle is left inside it.
  const Mesh merged = merge_parts(ks.kept, ks.added);
  float max_z = -1;
  for (const auto& v : merged.vertices) max_z = std::max(max_z, v.z());
  EXPECT_GT(max_z, 2.f * 0.84f);
  for (const auto& v : ks.kept.vertices) EXPECT_GT((v / 2.f - Vec3(0, 0.1f, 0.66f)).norm(), 0.23f);

  // Closed: every edge of the merged mesh (welded by position) has exactly two faces.
  int open = 0, over = 0;
  for (const auto& [e, count] : welded_edges(merged)) {
    open += count == 1;
    over += count > 2;
  }
  EXPECT_EQ(open, 0);
  EXPECT_EQ(over, 0);
  // And oriented outwards as a whole: the volume is the bumped sphere's.
  EXPECT_NEAR(geometry::signed_volume(merged) / 8.0, 4.0 / 3.0 * M_PI * 0.216, 0.05);
}

TEST(UnitKeepSource, ATexturedSourceKeepsItsUvsAndImage) {
  Mesh source = geometry::make_icosphere(4, 0.6f);
  for (const auto& v : source.vertices)
    source.uvs.emplace_back(0.5f + 0.5f * v.x() / 0.6f, 0.5f - 0.5f * v.y() / 0.6f);
  source.texture = std::make_shared<Image>(4, 4, 3);
  for (size_t i = 0; i < source.texture->data.size(); ++i)
    source.texture->data[i] = static_cast<float>(i % 7) / 7.f;
  EditViewTests view;
  view.allowed = [](const Vec3& p) { return p.z() > 0.2f; };
  const auto ks = keep_source(source, decode_like(true), decode_like(false),
                              geometry::identity_transform(), view, KeepSourceOptions{});
  ASSERT_FALSE(ks.region_empty);
  EXPECT_EQ(ks.kept.texture, source.texture);  // the same image, not a copy
  ASSERT_TRUE(ks.kept.has_texture());
  std::map<Key, geometry::Vec2> uv;
  for (size_t v = 0; v < source.vertices.size(); ++v) uv[key(source.vertices[v])] = source.uvs[v];
  int exact = 0;
  for (size_t v = 0; v < ks.kept.vertices.size(); ++v) {
    auto it = uv.find(key(ks.kept.vertices[v]));
    if (it == uv.end()) {  // made by the cut: the UV is linear in the position here
      EXPECT_NEAR(ks.kept.uvs[v].x(), 0.5f + 0.5f * ks.kept.vertices[v].x() / 0.6f, 1e-5f);
      continue;
    }
    ++exact;
    EXPECT_EQ(it->second, ks.kept.uvs[v]);
  }
  EXPECT_GT(exact, static_cast<int>(source.vertices.size()) / 2);
  EXPECT_FALSE(ks.added.has_texture());
}

TEST(UnitKeepSource, NoChangeReturnsTheSourceItself) {
  const Mesh source = coloured_source();
  const Mesh roundtrip = decode_like(false);
  EditViewTests view;
  view.allowed = [](const Vec3&) { return true; };
  const auto ks = keep_source(source, roundtrip, roundtrip, geometry::identity_transform(), view,
                              KeepSourceOptions{});
  EXPECT_TRUE(ks.region_empty);
  EXPECT_EQ(ks.kept.vertices, source.vertices);
  EXPECT_EQ(ks.kept.faces, source.faces);
  EXPECT_EQ(ks.kept.colors, source.colors);
  EXPECT_TRUE(ks.added.empty());
}

TEST(UnitKeepSource, ChangesOutsideTheMaskFrustumAreIgnored) {
  const Mesh edited = decode_like(true), roundtrip = decode_like(false);
  KeepSourceOptions o;
  EditViewTests view;
  view.allowed = [](const Vec3&) { return false; };
  EXPECT_TRUE(change_region(roundtrip, edited, roundtrip, view, o).empty());
  view.allowed = [](const Vec3& p) { return p.z() > 0; };
  const auto front = change_region(roundtrip, edited, roundtrip, view, o);
  ASSERT_FALSE(front.empty());
  EXPECT_GT(front.phi(Vec3(0.f, 0.1f, 0.88f)), 0.f);  // on the bump
  EXPECT_LT(front.phi(Vec3(0.f, 0.f, -0.6f)), 0.f);   // the back
  EXPECT_LT(front.phi(Vec3(0.f, -0.6f, 0.f)), 0.f);   // the bottom
  EXPECT_LT(front.phi(Vec3(5.f, 0.f, 0.f)), 0.f);     // outside the box
}

// Two balls on the view axis (the camera on +z): the front one grows, the back one, hidden
// behind it, comes back from the decode moved sideways (drift). The hidden ball is the source's.
geometry::FieldFn two_balls(float front_radius, float back_shift) {
  return [=](const float* xyz, int64_t n, float* out) {
    for (int64_t i = 0; i < n; ++i) {
      const Vec3 p(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
      out[i] = std::max(front_radius - (p - Vec3(0, 0, 0.45f)).norm(),
                        0.3f - (p - Vec3(back_shift, 0, -0.45f)).norm());
    }
  };
}

TEST(UnitKeepSource, HiddenPartsBehindTheFirstSolidAreKept) {
  Mesh source = geometry::make_icosphere(4, 0.3f, Vec3(0, 0, 0.45f));
  const Mesh back = geometry::make_icosphere(4, 0.3f, Vec3(0, 0, -0.45f));
  const int front_vertices = static_cast<int>(source.vertices.size());
  for (const auto& f : back.faces)
    source.faces.emplace_back(f[0] + front_vertices, f[1] + front_vertices, f[2] + front_vertices);
  source.vertices.insert(source.vertices.end(), back.vertices.begin(), back.vertices.end());
  geometry::ExtractOptions e;
  e.resolutions = {64};
  const Mesh roundtrip = geometry::extract_mesh(two_balls(0.3f, 0.f), e).mesh;
  const Mesh edited = geometry::extract_mesh(two_balls(0.38f, 0.06f), e).mesh;
  EditViewTests view;
  view.allowed = [](const Vec3& p) { return std::abs(p.x()) < 0.5f && std::abs(p.y()) < 0.5f; };
  // What run_edit derives from the source's layers: the back ball's surface starts at z = -0.15.
  view.hidden = [](const Vec3& p) { return p.z() < -0.11f; };
  KeepSourceOptions o;
  const auto kept = keep_source(source, edited, roundtrip, geometry::identity_transform(), view, o);
  ASSERT_FALSE(kept.region_empty);
  std::map<Key, int> in_kept;
  for (const auto& v : kept.kept.vertices) ++in_kept[key(v)];
  int back_kept = 0;
  for (int v = front_vertices; v < static_cast<int>(source.vertices.size()); ++v)
    back_kept += in_kept.count(key(source.vertices[v])) > 0;
  EXPECT_EQ(back_kept, static_cast<int>(back.vertices.size()));  // all of it, bit for bit
  int front_kept = 0;
  for (int v = 0; v < front_vertices; ++v) front_kept += in_kept.count(key(source.vertices[v])) > 0;
  EXPECT_LT(front_kept, front_vertices / 10);  // the grown front ball is the decode's

  // Without the rule the decode's drift behind the front ball replaces part of the hidden one.
  o.keep_hidden = false;
  const auto region = change_region(source, edited, roundtrip, view, o);
  int back_in_region = 0;
  for (const auto& v : back.vertices) back_in_region += region.phi(v) > 0.f;
  EXPECT_GT(back_in_region, 0);
}

TEST(UnitKeepSource, OptionsNameTheBadField) {
  KeepSourceOptions o;
  o.tau = -1;
  try {
    o.check();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("tau"), std::string::npos);
    EXPECT_EQ(e.code(), ErrorCode::kUsage);
  }
  o = {};
  o.grid = 4;
  EXPECT_THROW(o.check(), Error);
}

}  // namespace
}  // namespace vecset::edit
