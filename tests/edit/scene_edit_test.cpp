// Unit: the scene edit's picking and view carrying (edit/scene_edit.h), against figures computed
// here from the cameras' definitions.
#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "edit/scene_edit.h"
#include "expect_error.h"
#include "render/camera.h"

namespace {
using namespace vecset;
using geometry::Vec3;
using vecset::testing::code_of;

TEST(UnitSceneEdit, AnObjectIsPickedWhenTheMaskCoversItsShareOfItsVisiblePixels) {
  // 10 x 1 ids: object 0 on 4 pixels, object 1 on 5, one pixel of nothing; object 2 not seen.
  const std::vector<int> ids = {0, 0, 0, 0, 1, 1, 1, 1, 1, -1};
  Image mask(10, 1, 1, 0.f);
  mask.at(0, 0, 0) = 1.f;                              // 1 of object 0's 4
  mask.at(9, 0, 0) = 1.f;                              // nothing's pixel counts for nobody
  for (int x = 4; x < 7; ++x) mask.at(x, 0, 0) = 1.f;  // 3 of object 1's 5
  const auto picks = edit::pick_objects(ids, 10, 1, mask, 3, 0.3);
  ASSERT_EQ(picks.size(), 3u);
  EXPECT_EQ(picks[0].visible_pixels, 4);
  EXPECT_EQ(picks[0].masked_pixels, 1);
  EXPECT_DOUBLE_EQ(picks[0].share, 0.25);
  EXPECT_FALSE(picks[0].picked);
  EXPECT_DOUBLE_EQ(picks[1].share, 0.6);
  EXPECT_TRUE(picks[1].picked);
  EXPECT_EQ(picks[2].visible_pixels, 0);
  EXPECT_FALSE(picks[2].picked);
  EXPECT_FALSE(picks[1].by_most_pixels);
  EXPECT_TRUE(edit::pick_objects(ids, 10, 1, mask, 3, 0.25)[0].picked);  // the share is inclusive
  // No object reaches the share: the one under most of the mask is edited, only it.
  const auto small = edit::pick_objects(ids, 10, 1, mask, 3, 0.9);
  EXPECT_FALSE(small[0].picked);
  EXPECT_TRUE(small[1].picked);
  EXPECT_TRUE(small[1].by_most_pixels);
  // A spill: object 0 fully covered (share 1) but holding 4 of the mask's 44 object pixels (under
  // a tenth) is left alone beside the object under the rest.
  std::vector<int> wide(50, 1);
  for (int x = 0; x < 4; ++x) wide[x] = 0;
  Image spill(50, 1, 1, 1.f);
  for (int x = 44; x < 50; ++x) spill.at(x, 0, 0) = 0.f;
  const auto spilled = edit::pick_objects(wide, 50, 1, spill, 2, 0.05);
  EXPECT_DOUBLE_EQ(spilled[0].share, 1.0);
  EXPECT_NEAR(spilled[0].mask_part, 4.0 / 44.0, 1e-12);
  EXPECT_FALSE(spilled[0].picked);
  EXPECT_TRUE(spilled[1].picked);
  // A mask over nothing but background picks nothing.
  Image background(10, 1, 1, 0.f);
  background.at(9, 0, 0) = 1.f;
  for (const auto& p : edit::pick_objects(ids, 10, 1, background, 3, 0.05)) EXPECT_FALSE(p.picked);
  EXPECT_EQ(code_of([&] { edit::pick_objects(ids, 10, 1, mask, 3, 0.0); }), ErrorCode::kUsage);
  EXPECT_EQ(code_of([&] { edit::pick_objects(ids, 5, 2, mask, 3, 0.5); }), ErrorCode::kUsage);
}

TEST(UnitSceneEdit, TheSideACameraSeesAPointFromIsTheDirectionToItsEye) {
  // A perspective camera at azimuth 30, elevation 20 about the origin sees the origin from there.
  const auto cam = render::orbit_camera(30.f, 20.f, 4.f, 40.f, 64, 64);
  auto [az, el] = edit::view_angles_of(cam, Vec3(0, 0, 0));
  EXPECT_NEAR(az, 30.f, 1e-3f);
  EXPECT_NEAR(el, 20.f, 1e-3f);
  // A point to the right of the target, in the plane of the eye: seen from further left (the
  // azimuth of the eye as seen from the point), same elevation here since y is unchanged.
  const Vec3 p(1.f, 0.f, 0.f);
  const Vec3 back = (cam.eye - p).normalized();
  std::tie(az, el) = edit::view_angles_of(cam, p);
  EXPECT_NEAR(az, std::atan2(back.x(), back.z()) * 180.0 / M_PI, 1e-3);
  EXPECT_NEAR(el, std::asin(back.y()) * 180.0 / M_PI, 1e-3);
  EXPECT_LT(az, 30.f);
  // Orthographic: every point along the camera's own axis.
  const auto ortho = render::ortho_camera(-45.f, 10.f, 3.f, 1.f, 64, 64);
  std::tie(az, el) = edit::view_angles_of(ortho, Vec3(5, -2, 1));
  EXPECT_NEAR(az, -45.f, 1e-3f);
  EXPECT_NEAR(el, 10.f, 1e-3f);
}

// A scene view whose pixel (x, y) has colour (x / W, y / H, 0.5): a carried pixel's colour says
// where in the scene view it was read.
Image ramp(int w, int h) {
  Image im(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      im.at(x, y, 0) = (x + 0.5f) / w;
      im.at(x, y, 1) = (y + 0.5f) / h;
      im.at(x, y, 2) = 0.5f;
    }
  return im;
}

TEST(UnitSceneEdit, OrthographicViewsCarryAsACropAndResampleAboutTheObject) {
  // Scene: orthographic front camera, 2 units high and 4 wide, 200 x 100 px (50 px a unit).
  const auto scene = render::ortho_camera(0.f, 0.f, 3.f, 1.f, 200, 100);
  // Object at (1, 0.2, 0), seen by its own front camera 0.5 units high at 40 x 40 px.
  const Vec3 centre(1.f, 0.2f, 0.f);
  const auto object = render::ortho_camera(0.f, 0.f, 3.f, 0.25f, 40, 40, centre);
  const Image edited = ramp(200, 100);
  const Image mask(200, 100, 1, 1.f);  // everything masked
  std::vector<int> ids(200 * 100, -1);
  const Image source(40, 40, 3, 0.f);
  const auto c = edit::carry_view(scene, ids, edited, mask, 0, object, centre, source);
  EXPECT_EQ(c.mask_pixels, 40 * 40);
  // Object pixel (i, j) is the world point centre + ((i + 0.5) / 40 * 0.5 - 0.25, 0.25 - (j +
  // 0.5) / 40 * 0.5); the scene pixel of world (wx, wy) is (100 + 50 wx, 50 - 50 wy).
  for (int j : {0, 13, 39})
    for (int i : {0, 20, 39}) {
      const float wx = centre.x() + (i + 0.5f) / 40.f * 0.5f - 0.25f;
      const float wy = centre.y() + 0.25f - (j + 0.5f) / 40.f * 0.5f;
      const float sx = 100.f + 50.f * wx, sy = 50.f - 50.f * wy;
      EXPECT_NEAR(c.edited_view.at(i, j, 0), sx / 200.f, 1e-4f) << i << "," << j;
      EXPECT_NEAR(c.edited_view.at(i, j, 1), sy / 100.f, 1e-4f) << i << "," << j;
    }
}

TEST(UnitSceneEdit, OnlyTheObjectsOwnPixelsAndNothingsAreCarriedAndOthersAreItsSourcesView) {
  const auto scene = render::ortho_camera(0.f, 0.f, 3.f, 1.f, 100, 100);
  const auto object = render::ortho_camera(0.f, 0.f, 3.f, 1.f, 100, 100);  // the same view
  Image edited(100, 100, 3, 0.25f);
  Image mask(100, 100, 1, 0.f);
  std::vector<int> ids(100 * 100, -1);
  for (int y = 0; y < 100; ++y)
    for (int x = 0; x < 100; ++x) {
      ids[y * 100 + x] = x < 40 ? 7 : (x < 70 ? 3 : -1);  // object 7, object 3, nothing
      if (y >= 50) mask.at(x, y, 0) = 1.f;                // the lower half masked
    }
  const Image source(100, 100, 3, 0.75f);
  const auto c = edit::carry_view(scene, ids, edited, mask, 7, object, Vec3(0, 0, 0), source);
  EXPECT_EQ(c.mask_pixels, 50 * (40 + 30));  // object 7's and nothing's masked pixels
  EXPECT_EQ(c.mask.at(10, 80, 0), 1.f);
  EXPECT_EQ(c.mask.at(50, 80, 0), 0.f);  // object 3's, though masked
  EXPECT_EQ(c.mask.at(90, 80, 0), 1.f);
  EXPECT_EQ(c.mask.at(10, 20, 0), 0.f);
  EXPECT_FLOAT_EQ(c.edited_view.at(10, 80, 0), 0.25f);
  EXPECT_FLOAT_EQ(c.edited_view.at(50, 80, 0), 0.75f);  // object 3's: the object's own source
  EXPECT_FLOAT_EQ(c.edited_view.at(50, 20, 0), 0.75f);
  EXPECT_FLOAT_EQ(c.edited_view.at(10, 20, 0), 0.25f);  // its own, unmasked: the scene's
  EXPECT_FLOAT_EQ(c.edited_view.at(90, 20, 0), 0.25f);  // nothing, unmasked: the scene's
  // Without a mask (a source view): the same pixels, no mask.
  const auto s = edit::carry_view(scene, ids, edited, Image(), 7, object, Vec3(0, 0, 0), source);
  EXPECT_EQ(s.mask_pixels, 0);
  EXPECT_FLOAT_EQ(s.edited_view.at(10, 80, 0), 0.25f);
  EXPECT_FLOAT_EQ(s.edited_view.at(50, 80, 0), 0.75f);
  EXPECT_EQ(code_of([&] {
              edit::carry_view(scene, ids, Image(50, 50, 3), mask, 7, object, Vec3(0, 0, 0),
                               source);
            }),
            ErrorCode::kUsage);
}

}  // namespace
