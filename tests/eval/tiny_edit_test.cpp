// VecSet-Edit on the shipped vecset-tiny model and held-out toy edits: the selection keeps the
// unedited part, a seed fixes the mesh, and tokens act locally (the geometry property).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "core/fs.h"
#include "eval/toy_edit.h"
#include "geometry/frame.h"
#include "toy/world.h"

namespace {
using namespace vecset;

// The shipped model, or a candidate folder named by VECSET_TINY_MODEL (docs/training.md).
const std::string kTiny = [] {
  const char* m = std::getenv("VECSET_TINY_MODEL");
  return m && *m ? std::string(m) : std::string(VECSET_SOURCE_DIR) + "/models/vecset-tiny";
}();

struct Fixture {
  sampling::Pipeline pipe{kTiny};
  edit::EditOptions opt;
  Fixture() {
    opt.params = edit::EditParams::preset_params(
        edit::Preset::kOfficial, static_cast<int>(pipe.transformer()->blocks.size()));
    opt.frame = sampling::FrameMode::kBench;
    opt.encode.surface_points = 20480;
    opt.extract.resolutions = sampling::resolution_ladder(64);
    opt.mask_patch_threshold = 0.25f;  // as `vecset demo`: the tiny model's 8 x 8 patch grid
  }
};

toy::ToyCase make_case(uint64_t k) {
  toy::CaseOptions co;
  co.image_size = 256;
  return toy::make_toy_case(toy::kEvalSeedBase + 7 + k, co);
}

// The selection localises the edit: outside the edit region the result stays nearer the source
// than RePaint of every token does (same seed, same loop). The stronger properties (near the
// round-trip floor outside, nearer the target inside) need a model that follows the image; the
// toy benchmark reports them (docs/benchmarks.md).
TEST(E2ETinyEdit, SelectionKeepsTheRestBetterThanRegeneratingEveryToken) {
  ASSERT_TRUE(fs::is_dir(kTiny)) << kTiny;
  Fixture f;
  edit::EditOptions all = f.opt;
  all.params.use_pruning = false;
  all.editable_override = [](const sampling::EncodedMesh& enc) {
    edit::TokenSet s(static_cast<size_t>(enc.latents.size(1)));
    for (size_t i = 0; i < s.size(); ++i) s[i] = static_cast<int64_t>(i);
    return s;
  };
  double kept = 0, kept_all = 0;
  const int cases = 3;
  for (int k = 0; k < cases; ++k) {
    const auto c = make_case(k);
    const auto job = eval::toy_edit_job(c);
    const auto e = eval::score_toy_edit(c, edit::run_edit(f.pipe, job, f.opt).edited);
    const auto r = eval::score_toy_edit(c, edit::run_edit(f.pipe, job, all).edited);
    ASSERT_TRUE(std::isfinite(e.kept.chamfer) && std::isfinite(r.kept.chamfer)) << c.name;
    kept += e.kept.chamfer;
    kept_all += r.kept.chamfer;
    std::printf(
        "%s %s: unedited %.4f (every token regenerated: %.4f), in-region to target "
        "%.4f (%.4f; source %.4f)\n",
        c.name.c_str(), c.edit.description.c_str(), e.kept.chamfer, r.kept.chamfer, e.moved.chamfer,
        r.moved.chamfer, e.untouched.chamfer);
  }
  EXPECT_LT(kept, kept_all);
}

TEST(E2ETinyEdit, SameSeedGivesTheSameMesh) {
  ASSERT_TRUE(fs::is_dir(kTiny)) << kTiny;
  Fixture f;
  const auto c = make_case(0);
  const auto job = eval::toy_edit_job(c);
  const auto a = edit::run_edit(f.pipe, job, f.opt);
  const auto b = edit::run_edit(f.pipe, job, f.opt);
  ASSERT_FALSE(a.edited.empty());
  ASSERT_EQ(a.edited.vertices.size(), b.edited.vertices.size());
  ASSERT_EQ(a.edited.faces.size(), b.edited.faces.size());
  for (size_t i = 0; i < a.edited.vertices.size(); ++i)
    ASSERT_EQ(a.edited.vertices[i], b.edited.vertices[i]) << i;
  EXPECT_EQ(a.result.editable, b.result.editable);
}

// Paper §4.1: the tokens in a region carry its geometry. Decoded alone, they reproduce the full
// decode inside the region better than as many tokens from elsewhere do.
TEST(E2ETinyEdit, GeometryPropertyHoldsInTheRegion) {
  ASSERT_TRUE(fs::is_dir(kTiny)) << kTiny;
  Fixture f;
  double own = 0, elsewhere = 0;
  int measured = 0;
  for (int k = 0; k < 4; ++k) {
    const auto c = make_case(k);
    const auto frame = sampling::choose_frame(c.source_mesh, sampling::FrameMode::kBench);
    const auto enc =
        f.pipe.encode_mesh(geometry::transformed(c.source_mesh, frame.to_model), f.opt.encode);
    const auto inside = eval::tokens_inside(c.region_mesh, eval::points_of(enc.query_points), 0.5f);
    const int64_t T = enc.latents.size(1);
    if (inside.empty() || static_cast<int64_t>(inside.size()) * 2 > T) continue;
    std::vector<int64_t> outside;
    for (int64_t i = 0; i < T && outside.size() < inside.size(); ++i)
      if (!std::binary_search(inside.begin(), inside.end(), i)) outside.push_back(i);
    auto decode = [&](const torch::Tensor& z) {
      return geometry::transformed(f.pipe.decode_to_mesh(z, f.opt.extract).mesh, frame.to_user());
    };
    const auto full = decode(enc.latents);
    auto part = [&](const std::vector<int64_t>& idx) {
      const auto m = decode(enc.latents.index_select(1, torch::tensor(idx, torch::kInt64)));
      if (m.empty()) return double(INFINITY);
      const double d = eval::edited_chamfer_to_target(m, full, c.region_mesh).chamfer;
      return std::isfinite(d) ? d : double(INFINITY);
    };
    const double a = part(inside), b = part(outside);
    std::printf(
        "%s: %zu tokens in the region; in-region Chamfer to the full decode %.4f, with as "
        "many other tokens %.4f\n",
        c.name.c_str(), inside.size(), a, b);
    if (!std::isfinite(a)) continue;
    own += a;
    elsewhere += std::min(b, 1.0);
    ++measured;
  }
  ASSERT_GE(measured, 2);
  EXPECT_LT(own, elsewhere);
  // The library's check computes the same figure.
  const auto c = make_case(0);
  const auto g = eval::geometry_property(f.pipe, c, f.opt.encode, f.opt.extract);
  EXPECT_EQ(g.tokens, 256);
}

}  // namespace
