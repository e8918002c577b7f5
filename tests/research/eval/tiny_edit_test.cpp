// VecSet-Edit on the shipped vecset-tiny model and held-out toy edits: the selection keeps the
// unedited part, a seed fixes the mesh, and tokens act locally (the geometry property).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <tuple>

#include "core/fs.h"
#include "eval/toy_edit.h"
#include "geometry/closest_point.h"
#include "geometry/frame.h"
#include "toy/cases.h"
#include "toy/world.h"

namespace {
using namespace vecset;

// The shipped model, or a candidate folder named by VECSET_TINY_MODEL (docs/training.md).
const std::string kTinyOrCandidate = [] {
  const char* m = std::getenv("VECSET_TINY_MODEL");
  return m && *m ? std::string(m) : std::string(VECSET_SOURCE_DIR) + "/models/vecset-tiny";
}();

// The latent edit's properties are tested on the decoded mesh (the paper's output): `opt` does not
// keep the source; KeepingTheSource* turns it on.
struct Fixture {
  sampling::Pipeline pipe{kTinyOrCandidate};
  edit::EditOptions opt;
  Fixture() {
    opt.params = edit::EditParams::preset_params(
        edit::Preset::kOfficial, static_cast<int>(pipe.transformer()->blocks.size()));
    opt.frame = sampling::FrameMode::kBench;
    opt.encode.surface_points = 20480;
    opt.extract.resolutions = sampling::resolution_ladder(64);
    opt.mask_patch_threshold = 0.25f;  // as `vecset demo`: the tiny model's 8 x 8 patch grid
    opt.params.keep_source.enabled = false;
  }
};

constexpr int kPreservationCases = 4;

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
  ASSERT_TRUE(fs::is_dir(kTinyOrCandidate)) << kTinyOrCandidate;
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
  ASSERT_TRUE(fs::is_dir(kTinyOrCandidate)) << kTinyOrCandidate;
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
// decode inside the region better than as many tokens from elsewhere do. A case is left out only
// when the property cannot be measured on it (no token in the region, or more than half of them),
// and says so; a case with region tokens whose figure is not finite (their decode leaves the region
// empty) fails. The library's figure (eval::geometry_property) must be the test's own for case 0.
TEST(E2ETinyEdit, GeometryPropertyHoldsInTheRegion) {
  ASSERT_TRUE(fs::is_dir(kTinyOrCandidate)) << kTinyOrCandidate;
  Fixture f;
  double own = 0, elsewhere = 0;
  int measured = 0;
  double case0 = NAN;
  size_t case0_tokens = 0;
  for (int k = 0; k < 4; ++k) {
    const auto c = make_case(k);
    const auto frame = sampling::choose_frame(c.source_mesh, sampling::FrameMode::kBench);
    const auto enc =
        f.pipe.encode_mesh(geometry::transformed(c.source_mesh, frame.to_model), f.opt.encode);
    const auto inside = eval::tokens_inside(c.region_mesh, eval::points_of(enc.query_points),
                                            1.f / toy::kModelScale);
    const int64_t T = enc.latents.size(1);
    if (k == 0) case0_tokens = inside.size();
    const bool measurable = !inside.empty() && static_cast<int64_t>(inside.size()) * 2 <= T;
    if (!measurable)
      std::printf("%s: %zu of %lld tokens in the region: not measurable, left out\n",
                  c.name.c_str(), inside.size(), static_cast<long long>(T));
    // Case 0 is decoded even so (unless it has no region token), for the library's figure.
    if (inside.empty() || (!measurable && k != 0)) continue;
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
    const double a = part(inside);
    if (k == 0) case0 = a;
    if (!measurable) continue;
    const double b = part(outside);
    std::printf(
        "%s: %zu tokens in the region; in-region Chamfer to the full decode %.4f, with as "
        "many other tokens %.4f\n",
        c.name.c_str(), inside.size(), a, b);
    EXPECT_TRUE(std::isfinite(a)) << c.name << ": the region's " << inside.size()
                                  << " tokens decode to nothing inside the region";
    if (!std::isfinite(a)) continue;
    own += a;
    elsewhere += std::min(b, 1.0);
    ++measured;
  }
  ASSERT_GE(measured, 2);
  EXPECT_LT(own, elsewhere);
  // The library's check computes the same figure as the loop above on case 0.
  const auto c = make_case(0);
  const auto g = eval::geometry_property(f.pipe, c, f.opt.encode, f.opt.extract);
  EXPECT_EQ(g.tokens, 256);
  EXPECT_EQ(g.tokens_in_region, static_cast<int64_t>(case0_tokens));
  if (std::isfinite(case0))
    EXPECT_NEAR(g.chamfer.chamfer, case0, 1e-9 + 1e-6 * case0);
  else
    EXPECT_FALSE(std::isfinite(g.chamfer.chamfer));
}

// An edit and the round trip of the same encoding on the first kPreservationCases held-out
// cases, summed. `oracle`: V_E is the tokens inside the true edit region.
struct Sums {
  double kept = 0, floor = 0, moved = 0, untouched = 0;
};
Sums edit_against_floor(Fixture& f, edit::EditOptions opt, bool oracle) {
  Sums sum;
  for (int k = 0; k < kPreservationCases; ++k) {
    const auto c = make_case(k);
    if (oracle)
      opt.editable_override = [&c](const sampling::EncodedMesh& enc) {
        return eval::tokens_inside(c.region_mesh, eval::points_of(enc.query_points),
                                   1.f / toy::kModelScale);
      };
    const auto e =
        eval::score_toy_edit(c, edit::run_edit(f.pipe, eval::toy_edit_job(c), opt).edited);
    const auto r =
        eval::score_toy_edit(c, eval::toy_roundtrip(f.pipe, c, f.opt.encode, f.opt.extract));
    EXPECT_TRUE(std::isfinite(e.kept.chamfer) && std::isfinite(r.kept.chamfer)) << c.name;
    std::printf(
        "%s %s: unedited part %.4f, round-trip floor %.4f; in-region to target %.4f (source "
        "%.4f)\n",
        c.name.c_str(), c.edit.description.c_str(), e.kept.chamfer, r.kept.chamfer, e.moved.chamfer,
        e.untouched.chamfer);
    sum.kept += e.kept.chamfer;
    sum.floor += r.kept.chamfer;
    sum.moved += e.moved.chamfer;
    sum.untouched += e.untouched.chamfer;
  }
  return sum;
}

// RePaint in token space keeps what it is told to keep: with the tokens inside the edit region
// as the editable set (and no pruning), the rest of the object stays within twice the
// round-trip floor (mesh -> latent -> mesh) of the same cases.
TEST(E2ETinyEdit, WithTheRegionsTokensTheRestStaysNearTheRoundTripFloor) {
  ASSERT_TRUE(fs::is_dir(kTinyOrCandidate)) << kTinyOrCandidate;
  Fixture f;
  edit::EditOptions region = f.opt;
  region.params.use_pruning = false;
  region.params.duplicate_editable = 1;
  const Sums s = edit_against_floor(f, region, /*oracle=*/true);
  EXPECT_LT(s.kept, 2.0 * s.floor);
}

// Keeping the source (on by default): outside the change region the result is the source's own
// mesh, vertex for vertex and colour for colour; outside the true edit region it is nearer the
// source than the decoded mesh of the same edit, and the edit inside is not made worse. (Near the
// round-trip floor or below it is what the toy benchmark reports, docs/benchmarks.md: the change
// region still takes in the decode's drift behind unchanged pixels.)
TEST(E2ETinyEdit, KeepingTheSourceReturnsItsOwnTrianglesAndBeatsTheDecode) {
  ASSERT_TRUE(fs::is_dir(kTinyOrCandidate)) << kTinyOrCandidate;
  Fixture f;
  ASSERT_TRUE(edit::EditParams::preset_params(edit::Preset::kOfficial, 1).keep_source.enabled);
  edit::EditOptions keep = f.opt, decoded = f.opt;
  keep.params.keep_source.enabled = true;
  double kept = 0, plain = 0, moved = 0, moved_plain = 0;
  for (int k = 0; k < 2; ++k) {
    const auto c = make_case(k);
    const auto job = eval::toy_edit_job(c);
    const auto out = edit::run_edit(f.pipe, job, keep);
    ASSERT_TRUE(out.kept_source.has_value()) << c.name;
    EXPECT_TRUE(out.report.contains("keep_source"));
    const auto& ks = *out.kept_source;
    // Every kept vertex not made by the cut is a source vertex with the source's colour.
    std::map<std::tuple<float, float, float>, geometry::Vec3> src;
    for (size_t v = 0; v < c.source_mesh.vertices.size(); ++v) {
      const auto& p = c.source_mesh.vertices[v];
      src[{p.x(), p.y(), p.z()}] = c.source_mesh.colors[v];
    }
    size_t found = 0;
    for (size_t v = 0; v < ks.kept.vertices.size(); ++v) {
      const auto& p = ks.kept.vertices[v];
      auto it = src.find({p.x(), p.y(), p.z()});
      if (it == src.end()) continue;
      ++found;
      EXPECT_EQ(it->second, ks.kept.colors[v]);
    }
    EXPECT_GE(found + 3 * static_cast<size_t>(ks.source_faces_cut), ks.kept.vertices.size());
    // Cut chains that do not close are left open and counted (docs/keep-source.md, limits).
    std::printf("%s: %d loops zipped, %d capped, %d chains open\n", c.name.c_str(), ks.loops_zipped,
                ks.loops_capped, ks.loops_open);
    const auto e_keep = eval::score_toy_edit(c, out.edited);
    const auto e_plain = eval::score_toy_edit(c, edit::run_edit(f.pipe, job, decoded).edited);
    std::printf("%s: unedited, source kept %.4f, decoded %.4f; to target %.4f / %.4f\n",
                c.name.c_str(), e_keep.kept.chamfer, e_plain.kept.chamfer, e_keep.moved.chamfer,
                e_plain.moved.chamfer);
    kept += e_keep.kept.chamfer;
    plain += e_plain.kept.chamfer;
    moved += e_keep.moved.chamfer;
    moved_plain += e_plain.moved.chamfer;
  }
  EXPECT_LT(kept, 0.8 * plain);
  EXPECT_LT(moved, 1.25 * moved_plain);  // the edit itself is not made worse
}

// With the source kept, the decodes are refined only where the result can use them
// (edit::decode_region): the result is the whole decodes' one from fewer queries, up to the
// decoder's rounding (a query's value depends in its last bits on the batch it is computed in).
TEST(E2ETinyEdit, KeepingTheSourceDecodesOnlyNearTheMaskAndGivesTheSameMesh) {
  ASSERT_TRUE(fs::is_dir(kTinyOrCandidate)) << kTinyOrCandidate;
  Fixture f;
  edit::EditOptions region = f.opt;
  region.params.keep_source.enabled = true;
  region.extract.resolutions = sampling::resolution_ladder(192);  // 48 -> 96 -> 192
  edit::EditOptions whole = region;
  whole.decode_everywhere = true;
  {
    const auto c = make_case(1);  // its mask covers a part of the object
    const auto job = eval::toy_edit_job(c);
    const auto a = edit::run_edit(f.pipe, job, region);
    const auto b = edit::run_edit(f.pipe, job, whole);
    EXPECT_EQ(a.report["decode"]["refined"], "edit region");
    EXPECT_EQ(b.report["decode"]["refined"], "everywhere");
    const int64_t qa = a.report["decode"]["queries"], qb = b.report["decode"]["queries"];
    EXPECT_LT(qa, qb);
    ASSERT_TRUE(a.kept_source && b.kept_source);
    EXPECT_FALSE(a.kept_source->region_empty) << c.name;
    EXPECT_EQ(a.kept_source->region_volume, b.kept_source->region_volume) << c.name;
    // The same surface: every vertex of each result within 1e-4 (1% of the finest cell) of the
    // other's surface, and the same triangle count to 0.1%.
    const auto da = geometry::SurfaceLocator(b.edited).distances(a.edited.vertices);
    const auto db = geometry::SurfaceLocator(a.edited).distances(b.edited.vertices);
    const float worst =
        std::max(*std::max_element(da.begin(), da.end()), *std::max_element(db.begin(), db.end()));
    std::printf("%s: decode queries %lld in the region, %lld everywhere; results %g apart\n",
                c.name.c_str(), static_cast<long long>(qa), static_cast<long long>(qb), worst);
    EXPECT_LT(worst, 1e-4f) << c.name;
    EXPECT_NEAR(static_cast<double>(a.edited.faces.size()),
                static_cast<double>(b.edited.faces.size()), 1e-3 * b.edited.faces.size())
        << c.name;
  }
}

// The model's own measured quality (eval.json of `vecset eval tiny`, kept beside the model): does
// it meet `bar` (a key of eval.json's "bars")?
bool model_meets(const std::string& bar, std::string* why) {
  const std::string path = kTinyOrCandidate + "/eval.json";
  if (!fs::exists(path)) {
    *why = path + " is missing";
    return false;
  }
  const auto j = fs::read_json(path, "tiny-model evaluation");
  const bool ok = j.at("bars").value(bar, false);
  if (!ok)
    *why = "the model's image-to-3D Chamfer is " +
           std::to_string(j.value("image_to_3d_chamfer", -1.0)) + " (" + bar + " not met)";
  return ok;
}

// The acceptance properties of the edit with the method's own selection (on the decoded mesh,
// the paper's output), each asserted once the model is good enough for it to hold
// (docs/benchmarks.md, "What the tiny model can show"):
// - outside the region the result stays within twice the round-trip floor: needs a model that
//   follows its condition image (image-to-3D Chamfer <= 0.04);
// - inside the region it moves towards the target: needs a model whose image-following error is
//   below the size of the edits themselves (these cases' source-to-target distance in the region
//   is 0.011-0.041), i.e. the 0.02 goal; above it, the regenerated tokens land nearer the model's
//   own guess than the target.
TEST(E2ETinyEdit, OutsideStaysNearTheFloor) {
  ASSERT_TRUE(fs::is_dir(kTinyOrCandidate)) << kTinyOrCandidate;
  std::string why;
  if (!model_meets("image_to_3d_must_0.04", &why)) GTEST_SKIP() << why;
  Fixture f;
  const Sums s = edit_against_floor(f, f.opt, /*oracle=*/false);
  EXPECT_LT(s.kept, 2.0 * s.floor);
}

TEST(E2ETinyEdit, InsideMovesTowardsTheTarget) {
  ASSERT_TRUE(fs::is_dir(kTinyOrCandidate)) << kTinyOrCandidate;
  std::string why;
  if (!model_meets("image_to_3d_goal_0.02", &why)) GTEST_SKIP() << why;
  Fixture f;
  const Sums s = edit_against_floor(f, f.opt, /*oracle=*/false);
  EXPECT_LT(s.moved, s.untouched);
}

}  // namespace
