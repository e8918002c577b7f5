// Texture after an edit (edit/bake_edit.h; on toy cases, so it lives with the evaluation tests):
// the edit's frame scale and camera reach the baker, and an edit that left the geometry alone gets
// the source's colours back.
#include <gtest/gtest.h>

#include "core/error.h"
#include "edit/bake_edit.h"
#include "eval/toy_edit.h"
#include "expect_error.h"

namespace {
using namespace vecset;

toy::ToyCase make_case() {
  toy::CaseOptions co;
  co.image_size = 128;
  return toy::make_toy_case(toy::kEvalSeedBase + 11, co);
}

TEST(UnitBakeEdit, UnchangedGeometryKeepsTheSourceColours) {
  const auto c = make_case();
  const auto job = eval::toy_edit_job(c);
  ASSERT_TRUE(job.mesh.has_colors());
  edit::EditOutput out;
  out.edited = job.mesh;
  out.edited.colors.clear();
  out.report["frame"]["scale"] = 1.0f;
  const auto stats = edit::bake_edit_result(job, &out);
  ASSERT_TRUE(out.edited.has_colors());
  EXPECT_EQ(stats.vertices, job.mesh.vertices.size());
  EXPECT_FLOAT_EQ(stats.frame_scale, 1.0f);
  EXPECT_EQ(stats.changed, 0u);
  size_t same = 0;
  for (size_t i = 0; i < job.mesh.vertices.size(); ++i)
    if ((out.edited.colors[i] - job.mesh.colors[i]).norm() < 1e-3f) ++same;
  EXPECT_GT(double(same), 0.99 * double(job.mesh.vertices.size()));
}

TEST(UnitBakeEdit, OutputWithoutAFrameIsRefused) {
  const auto c = make_case();
  const auto job = eval::toy_edit_job(c);
  edit::EditOutput out;
  out.edited = job.mesh;
  vecset::testing::expect_error([&] { edit::bake_edit_result(job, &out); }, ErrorCode::kUsage,
                                "frame");
}

}  // namespace
