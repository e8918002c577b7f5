#include "toy/world.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <Eigen/Geometry>

#include <cmath>
#include <set>

#include "core/error.h"
#include "expect_error.h"
#include "toy/rng.h"

namespace {
using namespace vecset::toy;

// SDF values of a shape on a fixed set of points.
std::vector<float> probe(const Shape& s, int n = 512) {
  Rng rng(99);
  std::vector<float> v;
  for (int i = 0; i < n; ++i)
    v.push_back(s.sdf(Vec3(rng.uniformf(-1, 1), rng.uniformf(-1, 1), rng.uniformf(-1, 1))));
  return v;
}

// Points on the surface of part `i` of `s` that are on the union's surface (not inside others).
std::vector<Vec3> part_surface_points(const Shape& s, int i, int n, uint64_t seed) {
  Rng rng(seed);
  const Primitive& p = s.parts[i].prim;
  Vec3 lo, hi;
  p.bounds(&lo, &hi);
  std::vector<Vec3> out;
  for (int tries = 0; tries < 200000 && static_cast<int>(out.size()) < n; ++tries) {
    Vec3 x(rng.uniformf(lo.x(), hi.x()), rng.uniformf(lo.y(), hi.y()),
           rng.uniformf(lo.z(), hi.z()));
    for (int it = 0; it < 20; ++it) {
      Vec3 g;
      const float f = p.sdf(x, &g);
      x -= f * g / std::max(g.squaredNorm(), 1e-12f);
    }
    if (std::abs(p.sdf(x)) < 1e-6f && std::abs(s.sdf(x)) < 1e-6f) out.push_back(x);
  }
  return out;
}

TEST(UnitToyWorld, SameSeedGivesTheSameShape) {
  for (uint64_t seed : {0ull, 1ull, 12345ull, 1000000007ull}) {
    const Shape a = generate_shape(seed), b = generate_shape(seed);
    EXPECT_EQ(to_json(a).dump(), to_json(b).dump());
    EXPECT_EQ(probe(a), probe(b));
  }
}

TEST(UnitToyWorld, TurnedWorldsDrawTheirYawAndTiltAndRefitTheShape) {
  WorldOptions turned;
  turned.max_yaw_deg = 180.f;
  turned.min_tilt_deg = -10.f;
  turned.max_tilt_deg = 40.f;
  float lo_tilt = 90.f, hi_tilt = -90.f, lo_yaw = 360.f, hi_yaw = -360.f;
  for (uint64_t seed = 0; seed < 200; ++seed) {
    const Shape a = generate_shape(seed, turned);
    const Shape front = generate_shape(seed);  // the v2 world: +-34 yaw, no tilt
    ASSERT_EQ(a.family, front.family);
    ASSERT_EQ(a.parts.size(), front.parts.size());
    ASSERT_GE(a.tilt_deg, -10.f);
    ASSERT_LE(a.tilt_deg, 40.f);
    ASSERT_LE(std::fabs(a.yaw_deg), 180.f);
    EXPECT_EQ(front.tilt_deg, 0.f);
    lo_tilt = std::min(lo_tilt, a.tilt_deg);
    hi_tilt = std::max(hi_tilt, a.tilt_deg);
    lo_yaw = std::min(lo_yaw, a.yaw_deg);
    hi_yaw = std::max(hi_yaw, a.yaw_deg);
    // Fitted again after the turn: centred, the largest half extent 0.9.
    Vec3 lo, hi;
    a.bounds(&lo, &hi);
    EXPECT_NEAR(0.5f * (hi - lo).maxCoeff(), kFitExtent, 1e-4f) << seed;
    EXPECT_LT((0.5f * (lo + hi)).norm(), 1e-4f) << seed;
  }
  // The draws cover their ranges.
  EXPECT_LT(lo_tilt, 0.f);
  EXPECT_GT(hi_tilt, 30.f);
  EXPECT_LT(lo_yaw, -150.f);
  EXPECT_GT(hi_yaw, 150.f);
  // The same yaw without tilt is the v2 world's turn: a world with max_yaw 34 and an empty tilt
  // range draws the v2 shapes exactly (their random streams are untouched).
  WorldOptions v2;
  v2.min_tilt_deg = v2.max_tilt_deg = 5.f;  // empty range: no draw
  for (uint64_t seed : {3ull, 77ull})
    EXPECT_EQ(to_json(generate_shape(seed, v2)).dump(), to_json(generate_shape(seed)).dump());
}

TEST(UnitToyWorld, DifferentSeedsGiveDifferentShapes) {
  std::set<std::string> dumps;
  std::set<std::string> fams;
  for (uint64_t seed = 0; seed < 60; ++seed) {
    const Shape s = generate_shape(seed);
    dumps.insert(to_json(s).dump());
    fams.insert(s.family);
  }
  EXPECT_EQ(dumps.size(), 60u);
  EXPECT_EQ(fams.size(), families().size()) << "60 seeds should reach every family";
  EXPECT_NE(probe(generate_shape(3)), probe(generate_shape(4)));
}

TEST(UnitToyWorld, EveryFamilyHasNamedPartsAndFitsTheFrame) {
  ASSERT_GE(families().size(), 6u);
  for (const auto& fam : families()) {
    for (uint64_t seed = 0; seed < 25; ++seed) {
      const Shape s = generate_shape(fam, seed);
      EXPECT_EQ(s.family, fam);
      ASSERT_GE(s.parts.size(), 2u) << fam;
      std::set<std::string> names;
      for (const auto& p : s.parts) {
        names.insert(p.name);
        EXPECT_TRUE((p.prim.rotation * p.prim.rotation.transpose() - Mat3::Identity()).norm() <
                    1e-5f);
        EXPECT_TRUE((p.color.array() >= 0.f).all() && (p.color.array() <= 1.f).all());
      }
      EXPECT_EQ(names.size(), s.parts.size()) << fam << ": part names must be unique";
      Vec3 lo, hi;
      s.bounds(&lo, &hi);
      EXPECT_LE(hi.maxCoeff(), kFitExtent + 1e-5f) << fam << " " << seed;
      EXPECT_GE(lo.minCoeff(), -kFitExtent - 1e-5f) << fam << " " << seed;
      EXPECT_NEAR(0.5f * (hi - lo).maxCoeff(), kFitExtent, 1e-5f);
      EXPECT_LT((0.5f * (lo + hi)).norm(), 1e-5f) << "centred";
      // The origin-centred shape has solid inside and empty space at the corners of the frame.
      EXPECT_GT(s.sdf(Vec3(0.95f, 0.95f, 0.95f)), 0.f);
    }
  }
  const Shape t = generate_shape("table", 3);
  EXPECT_GE(t.find_part("top"), 0);
  for (const char* leg : {"leg_fl", "leg_fr", "leg_bl", "leg_br"}) EXPECT_GE(t.find_part(leg), 0);
  const Shape c = generate_shape("car", 3);
  for (const char* p : {"body", "cabin", "wheel_fl", "wheel_br"}) EXPECT_GE(c.find_part(p), 0);
  EXPECT_THROW(generate_shape("spaceship", 1), vecset::Error);
}

TEST(UnitToyWorld, FamilyRestrictionMatchesTheDrawnFamily) {
  for (uint64_t seed = 0; seed < 20; ++seed) {
    const Shape s = generate_shape(seed);
    EXPECT_EQ(to_json(generate_shape(s.family, seed)).dump(), to_json(s).dump());
    WorldOptions only;
    only.families = {"mug"};
    EXPECT_EQ(generate_shape(seed, only).family, "mug");
  }
}

TEST(UnitToyWorld, SeedConventionSeparatesTrainingAndEvaluation) {
  EXPECT_LT(kTrainSeedEnd, kEvalSeedBase);
  // Neighbouring seeds across the boundary still produce unrelated shapes.
  EXPECT_NE(to_json(generate_shape(kEvalSeedBase)).dump(),
            to_json(generate_shape(kTrainSeedEnd - 1)).dump());
}

TEST(UnitToyWorld, JsonRoundTripIsExact) {
  for (uint64_t seed = 0; seed < 10; ++seed) {
    const Shape s = generate_shape(seed);
    const nlohmann::json j = nlohmann::json::parse(to_json(s).dump());
    const Shape r = shape_from_json(j);
    EXPECT_EQ(probe(r), probe(s));
    EXPECT_EQ(to_json(r).dump(), to_json(s).dump());
  }
  nlohmann::json bad = to_json(generate_shape(1));
  bad["parts"][0]["primitive"].erase("radius");
  EXPECT_THROW(shape_from_json(bad), vecset::Error);
}

class EditKinds : public ::testing::TestWithParam<EditKind> {};

TEST_P(EditKinds, ChangesOnlyTheEditedPartAndTheRegionCoversIt) {
  const EditKind kind = GetParam();
  int done = 0;
  for (uint64_t seed = 0; seed < 40 && done < 6; ++seed) {
    const Shape src = generate_shape(seed);
    EditOptions opt;
    opt.kinds = {kind};
    EditResult r;
    try {
      r = random_edit(src, mix_seed(seed, 5), opt);
    } catch (const vecset::Error&) {
      continue;  // e.g. no removable part
    }
    ++done;
    ASSERT_EQ(r.changed.size(), 1u);
    const std::string& name = r.changed[0];
    EXPECT_EQ(r.edit.kind, kind);
    // Every other part is identical, in the same order.
    std::vector<const Part*> src_rest, tgt_rest;
    for (const auto& p : src.parts)
      if (p.name != name) src_rest.push_back(&p);
    for (const auto& p : r.target.parts)
      if (p.name != name) tgt_rest.push_back(&p);
    ASSERT_EQ(src_rest.size(), tgt_rest.size());
    for (size_t i = 0; i < src_rest.size(); ++i)
      EXPECT_EQ(to_json(src_rest[i]->prim).dump(), to_json(tgt_rest[i]->prim).dump());
    const int si = src.find_part(name), ti = r.target.find_part(name);
    EXPECT_EQ(si >= 0, kind != EditKind::kAdd);
    EXPECT_EQ(ti >= 0, kind != EditKind::kRemove);
    // The edited part's surface (source and target) lies inside the region.
    if (si >= 0) {
      for (const Vec3& x : part_surface_points(src, si, 200, seed)) {
        EXPECT_TRUE(r.region.contains(x)) << r.description;
      }
    }
    if (ti >= 0) {
      for (const Vec3& x : part_surface_points(r.target, ti, 200, seed)) {
        EXPECT_TRUE(r.region.contains(x)) << r.description;
      }
    }
    // Away from the region, the SDF is unchanged: surface points of the other parts outside the
    // region are still on the target's surface, and random points far outside keep their value.
    int outside = 0;
    for (int i = 0; i < static_cast<int>(src.parts.size()); ++i) {
      if (i == si) continue;
      for (const Vec3& x : part_surface_points(src, i, 50, seed + i)) {
        if (r.region.contains(x)) continue;
        ++outside;
        EXPECT_NEAR(r.target.sdf(x), 0.f, 1e-6f) << r.description;
      }
    }
    EXPECT_GT(outside, 0);
    Rng rng(seed);
    for (int i = 0; i < 2000; ++i) {
      const Vec3 x(rng.uniformf(-1, 1), rng.uniformf(-1, 1), rng.uniformf(-1, 1));
      // The changed part's SDF can only matter where it is below the rest's: test only where both
      // the source and the target part are farther than the distance to the rest of the shape.
      float rest = 1e9f;
      for (const Part* p : src_rest) rest = std::min(rest, p->prim.sdf(x));
      const float a = si >= 0 ? src.parts[si].prim.sdf(x) : 1e9f;
      const float b = ti >= 0 ? r.target.parts[ti].prim.sdf(x) : 1e9f;
      if (a > rest && b > rest) {
        EXPECT_EQ(src.sdf(x), r.target.sdf(x));
      }
      if (!r.region.contains(x) && src.sdf(x) < 0.f) {
        EXPECT_LT(r.target.sdf(x), 0.f) << "solid outside the region kept";
      }
    }
    // The target stays in the frame, the change is substantial.
    Vec3 lo, hi;
    r.target.bounds(&lo, &hi);
    EXPECT_LE(std::max(hi.maxCoeff(), -lo.minCoeff()), kFitExtent + 1e-4f);
    EXPECT_GT(changed_volume(src, r.target, r.region, 20000, 3), 0.f);
  }
  EXPECT_GE(done, 3) << edit_kind_name(kind);
}

INSTANTIATE_TEST_SUITE_P(UnitToyEdits, EditKinds,
                         ::testing::Values(EditKind::kSwap, EditKind::kResize, EditKind::kMove,
                                           EditKind::kAdd, EditKind::kRemove),
                         [](const auto& info) { return std::string(edit_kind_name(info.param)); });

TEST(UnitToyEdits, ApplyEditValidatesItsInput) {
  const Shape s = generate_shape("table", 8);
  Edit e;
  e.kind = EditKind::kResize;
  e.part = "no_such_part";
  EXPECT_THROW(apply_edit(s, e), vecset::Error);
  e.part = "top";
  e.scale = Vec3(3, 3, 3);  // leaves the frame
  EXPECT_EQ(vecset::testing::code_of([&] { apply_edit(s, e); }), vecset::ErrorCode::kInvalidInput);
  e.kind = EditKind::kMove;
  e.part = "leg_fl";
  e.offset = Vec3(0, 0.02f, 0);
  const EditResult r = apply_edit(s, e, 0.f);
  EXPECT_EQ(r.target.parts[s.find_part("leg_fl")].prim.center,
            s.parts[s.find_part("leg_fl")].prim.center + e.offset);
  // Region without margin: exactly the union of the leg's boxes along its axes.
  EXPECT_NEAR(r.region.half.y(),
              s.parts[s.find_part("leg_fl")].prim.local_half_extents().y() + 0.01f, 1e-5f);
  EXPECT_EQ(edit_kind_from_name("swap"), EditKind::kSwap);
  EXPECT_THROW(edit_kind_from_name("twist"), vecset::Error);
  const Edit back = edit_from_json(nlohmann::json::parse(to_json(e).dump()));
  EXPECT_EQ(back.offset, e.offset);
  EXPECT_EQ(back.part, e.part);
}

TEST(UnitToyEdits, RandomEditIsDeterministic) {
  const Shape s = generate_shape(21);
  const EditResult a = random_edit(s, 77), b = random_edit(s, 77);
  EXPECT_EQ(a.description, b.description);
  EXPECT_EQ(to_json(a.target).dump(), to_json(b.target).dump());
  EXPECT_EQ(to_json(a.region).dump(), to_json(b.region).dump());
}

TEST(UnitToyEdits, OrientedBoxMeshIsClosedAndOutward) {
  OrientedBox b;
  b.center = Vec3(0.1f, 0.2f, -0.3f);
  b.rotation = rotation_ypr(0.5f, 0.2f, -0.1f);
  b.half = Vec3(0.3f, 0.2f, 0.1f);
  std::vector<Vec3> v;
  std::vector<Eigen::Vector3i> f;
  b.mesh(&v, &f);
  ASSERT_EQ(v.size(), 8u);
  ASSERT_EQ(f.size(), 12u);
  double vol = 0;
  for (const auto& t : f)
    vol += v[t[0]].cast<double>().dot(v[t[1]].cast<double>().cross(v[t[2]].cast<double>())) / 6;
  EXPECT_NEAR(vol, b.volume(), 1e-5);
  for (const auto& x : v) {
    EXPECT_TRUE(b.contains(x, 1e-5f));
    EXPECT_FALSE(b.contains(x + 0.01f * (x - b.center).normalized()));
  }
}

}  // namespace
