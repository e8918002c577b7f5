#include "render/object_ids.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "expect_error.h"
#include "geometry/primitives.h"
#include "render/camera.h"

namespace {
using vecset::ErrorCode;
using vecset::geometry::make_box;
using vecset::geometry::Mesh;
using vecset::geometry::Vec3;
using vecset::testing::code_of;
using namespace vecset::render;

constexpr int kA = 7, kB = 11;

// The id at the pixel a world point projects to.
int id_at(const std::vector<int>& ids, const Camera& c, const Vec3& p) {
  const Vec3 q = c.project(p);
  const int x = int(q.x()), y = int(q.y());
  EXPECT_TRUE(x >= 0 && x < c.width && y >= 0 && y < c.height) << q.transpose();
  return ids[size_t(y) * c.width + x];
}

TEST(UnitObjectIds, TwoBoxesSideBySideSeenFromTheFront) {
  const Camera c = ortho_camera(0, 0, 5, 1, 64, 48);
  const std::vector<std::pair<int, Mesh>> objects = {
      {kA, make_box(Vec3(-0.9f, -0.5f, -0.2f), Vec3(-0.1f, 0.5f, 0.2f))},
      {kB, make_box(Vec3(0.1f, -0.5f, -0.2f), Vec3(0.9f, 0.5f, 0.2f))}};
  const std::vector<int> ids = render_object_ids(objects, c);
  ASSERT_EQ(ids.size(), size_t(64 * 48));
  EXPECT_EQ(id_at(ids, c, Vec3(-0.5f, 0, 0)), kA);
  EXPECT_EQ(id_at(ids, c, Vec3(0.5f, 0, 0)), kB);
  EXPECT_EQ(id_at(ids, c, Vec3(0, 0, 0)), -1);  // the gap between them
  for (int corner : {0, 63, 47 * 64, 47 * 64 + 63}) EXPECT_EQ(ids[size_t(corner)], -1);
  // Every pixel: A only in the left half, B only in the right half.
  int a = 0, b = 0;
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      const int id = ids[size_t(y) * 64 + x];
      EXPECT_TRUE(id == -1 || id == (x < 32 ? kA : kB)) << x << ", " << y << ": " << id;
      a += id == kA;
      b += id == kB;
    }
  EXPECT_GT(a, 200);
  EXPECT_EQ(a, b);  // mirror images

  // A mask over the left half covers all of A and none of B.
  std::vector<float> mask(ids.size(), 0.f);
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 32; ++x) mask[size_t(y) * 64 + x] = 1.f;
  const std::map<int, double> share = visible_share_in_mask(ids, 64, 48, mask);
  ASSERT_EQ(share.size(), 2u);
  EXPECT_NEAR(share.at(kA), 1.0, 1e-12);
  EXPECT_NEAR(share.at(kB), 0.0, 1e-12);
  // A mask of 0.5 does not count: only the columns left of x = 16 do.
  int covered = 0;
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      mask[size_t(y) * 64 + x] = x < 16 ? 1.f : 0.5f;
      covered += x < 16 && ids[size_t(y) * 64 + x] == kA;
    }
  EXPECT_GT(covered, 0);
  EXPECT_LT(covered, a);
  EXPECT_DOUBLE_EQ(visible_share_in_mask(ids, 64, 48, mask).at(kA), double(covered) / a);
}

TEST(UnitObjectIds, ABoxInFrontHidesWhatItCovers) {
  const Camera c = orbit_camera(0, 0, 4, 40, 96, 96);
  const std::vector<std::pair<int, Mesh>> objects = {
      {kA, make_box(Vec3(-0.6f, -0.6f, -0.6f), Vec3(0.6f, 0.6f, -0.2f))},  // behind
      {kB, make_box(Vec3(0.f, -0.3f, 0.2f), Vec3(0.8f, 0.3f, 0.6f))}};     // in front, right
  const std::vector<int> ids = render_object_ids(objects, c);
  EXPECT_EQ(id_at(ids, c, Vec3(-0.3f, 0, -0.2f)), kA);    // left of B: A shows
  EXPECT_EQ(id_at(ids, c, Vec3(0.3f, 0, 0.6f)), kB);      // B covers A there
  EXPECT_EQ(id_at(ids, c, Vec3(0.3f, 0.5f, -0.2f)), kA);  // above B: A shows
  // The same with the objects listed the other way round.
  const std::vector<int> swapped = render_object_ids({objects[1], objects[0]}, c);
  EXPECT_EQ(swapped, ids);
  // Alone, A fills what B hid.
  const std::vector<int> alone = render_object_ids({objects[0]}, c);
  EXPECT_EQ(id_at(alone, c, Vec3(0.3f, 0, 0.6f)), kA);
  std::vector<float> mask(ids.size(), 0.f);
  for (size_t i = 0; i < ids.size(); ++i) mask[i] = alone[i] == kA && ids[i] == kB ? 1.f : 0.f;
  const std::map<int, double> share = visible_share_in_mask(ids, 96, 96, mask);
  EXPECT_NEAR(share.at(kA), 0.0, 1e-12);  // what is masked of A is hidden behind B
  EXPECT_GT(share.at(kB), 0.3);
}

TEST(UnitObjectIds, EmptyScenesAndBadArguments) {
  const Camera c = ortho_camera(0, 0, 5, 1, 8, 8);
  EXPECT_EQ(render_object_ids({}, c), std::vector<int>(64, -1));
  EXPECT_TRUE(
      visible_share_in_mask(std::vector<int>(64, -1), 8, 8, std::vector<float>(64, 1.f)).empty());
  EXPECT_EQ(code_of([&] { visible_share_in_mask(std::vector<int>(64, 0), 8, 8, {}); }),
            ErrorCode::kUsage);
  EXPECT_EQ(code_of([&] { render_object_ids({{0, Mesh()}}, c); }), ErrorCode::kInvalidInput);
  Camera none = c;
  none.width = 0;
  EXPECT_EQ(code_of([&] { render_object_ids({}, none); }), ErrorCode::kUsage);
}

}  // namespace
