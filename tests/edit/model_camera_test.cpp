// Unit: the model's camera placed about a mesh (edit::place_model_camera). A point of the user's
// mesh must land on the same pixel through the placed camera as its image under the edit's own
// frames (view_to_front, then choose_frame) lands through the model-frame front camera: the
// expectation is built from the frame functions and render::orbit_camera alone.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "core/error.h"
#include "edit/mesh_edit.h"
#include "geometry/extract.h"
#include "geometry/frame.h"
#include "render/camera.h"
#include "sampling/pipeline.h"

namespace {
using namespace vecset;
constexpr float kDeg = 3.14159265358979f / 180.f;

geometry::Mesh box(const geometry::Vec3& lo, const geometry::Vec3& hi) {
  geometry::Mesh m;
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(),
                            i & 4 ? hi.z() : lo.z());
  const int f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                        {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (auto& t : f) m.faces.emplace_back(t[0], t[1], t[2]);
  return m;
}

// The model-frame front camera of `cam` at W x H.
render::Camera front_camera(const render::ModelCamera& cam, int W, int H) {
  return cam.orthographic ? render::ortho_camera(0, 0, cam.distance, cam.ortho_half, W, H)
                          : render::orbit_camera(0, 0, cam.distance, cam.fov_deg, W, H);
}

void expect_same_pixels(const geometry::Mesh& mesh, const render::ModelCamera& cam, float az,
                        float el, sampling::FrameMode mode) {
  const int W = 96, H = 64;
  const auto placed = edit::model_view_camera(mesh, az, el, cam, mode, W, H);
  // The edit's own frames (edit::run_edit): turn, then frame the turned mesh.
  const auto turn = geometry::rotation_transform(geometry::view_to_front(az * kDeg, el * kDeg));
  const auto frame = sampling::choose_frame(geometry::transformed(mesh, turn), mode);
  const auto to_model = frame.to_model * turn;
  const auto front = front_camera(cam, W, H);
  const geometry::Bounds b = geometry::bounds(mesh);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  for (int i = 0; i < 200; ++i) {
    const geometry::Vec3 t(u(rng), u(rng), u(rng));
    const geometry::Vec3 p = b.min + t.cwiseProduct(b.max - b.min);
    const auto a = placed.project(p);
    const auto e = front.project(to_model.apply(p));
    ASSERT_NEAR(a.x(), e.x(), 2e-3f) << "azimuth " << az << " elevation " << el << " point " << i;
    ASSERT_NEAR(a.y(), e.y(), 2e-3f) << "azimuth " << az << " elevation " << el << " point " << i;
    // View depths scale by the frame's scale.
    ASSERT_NEAR(a.z() * to_model.scale, e.z(), 1e-3f * cam.distance);
  }
}

TEST(UnitModelCamera, BenchMeshWithTripoSGsCameraIsTheBenchmarkCamera) {
  // Edit3D-Bench's frame, and still inside [-0.52, 0.52]^3 once turned to the view, so that the
  // automatic rule keeps the benchmark's x2 (frame bench) for this view.
  const auto mesh = box({-0.3f, -0.3f, -0.25f}, {0.3f, 0.3f, 0.25f});
  edit::EditInputs in;
  in.azimuth_deg = 30.f;
  in.elevation_deg = 15.f;
  edit::place_model_camera(in, mesh, render::ModelCamera{}, sampling::FrameMode::kAuto);
  EXPECT_TRUE(in.model_camera.has_value());
  EXPECT_FALSE(in.orthographic);
  EXPECT_NEAR(in.distance, 1.8f, 1e-6f);
  EXPECT_NEAR(in.fov_deg, 49.13f, 1e-6f);
  EXPECT_NEAR(in.target.norm(), 0.f, 1e-6f);
  const auto placed = edit::view_camera(in, 128, 128);
  const auto bench = render::benchmark_camera(30.f, 15.f, 128);
  EXPECT_LT((placed.eye - bench.eye).norm(), 1e-5f);
  EXPECT_LT((placed.true_up() - bench.true_up()).norm(), 1e-5f);
}

TEST(UnitModelCamera, APointLandsWhereTheModelFrameCameraSeesIt) {
  // Off-centre and large: the normalisation moves and shrinks it, and the turn changes its box.
  const auto mesh = box({8.f, -1.f, 2.f}, {12.f, 3.f, 3.5f});
  render::ModelCamera ortho;
  ortho.orthographic = true;
  ortho.distance = 3.f;
  ortho.ortho_half = 1.f;
  const render::ModelCamera persp;  // TripoSG's
  for (float az : {0.f, 45.f, 90.f, 200.f, -135.f})
    for (float el : {-10.f, 0.f, 30.f}) {
      expect_same_pixels(mesh, ortho, az, el, sampling::FrameMode::kAuto);
      expect_same_pixels(mesh, persp, az, el, sampling::FrameMode::kNormalize);
    }
  // The frame rule of a bench mesh (x2, no translation).
  expect_same_pixels(box({-0.45f, -0.4f, -0.2f}, {0.45f, 0.3f, 0.1f}), ortho, 60.f, 20.f,
                     sampling::FrameMode::kBench);
}

TEST(UnitModelCamera, TheObjectFillsTheModelsViewWhateverItsSizeAndPlace) {
  // Orthographic half 1 in the model frame and the +-0.95 normalisation: the box's silhouette
  // spans 95% of the view height in a front view, for a tiny box far away and a huge one.
  render::ModelCamera ortho;
  ortho.orthographic = true;
  ortho.ortho_half = 1.f;
  for (float s : {0.01f, 250.f}) {
    const auto mesh = box(geometry::Vec3(-5.f, 3.f, 1.f) * s, geometry::Vec3(-4.f, 5.f, 2.f) * s);
    const auto cam =
        edit::model_view_camera(mesh, 0.f, 0.f, ortho, sampling::FrameMode::kAuto, 100, 100);
    const auto top = cam.project(geometry::Vec3(-4.5f, 5.f, 1.5f) * s);
    const auto bottom = cam.project(geometry::Vec3(-4.5f, 3.f, 1.5f) * s);
    EXPECT_NEAR(bottom.y() - top.y(), 95.f, 1e-2f) << "scale " << s;
    EXPECT_NEAR(0.5f * (top.y() + bottom.y()), 50.f, 1e-2f) << "scale " << s;
    EXPECT_NEAR(top.x(), 50.f, 1e-2f) << "scale " << s;
  }
}

TEST(UnitModelCamera, AnInvalidModelCameraIsRefused) {
  render::ModelCamera bad;
  bad.distance = 0.f;
  edit::EditInputs in;
  try {
    edit::place_model_camera(in, box({0, 0, 0}, {1, 1, 1}), bad, sampling::FrameMode::kAuto);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kCorrupt);
    EXPECT_NE(std::string(e.what()).find("camera"), std::string::npos) << e.what();
  }
}

TEST(UnitModelCamera, AViewFromAnotherCameraIsNamedInTheWarnings) {
  // A block on a slab: the job reads its views as the model's (orthographic) camera's.
  geometry::Mesh mesh = box({-0.4f, -0.45f, -0.4f}, {0.4f, -0.1f, 0.4f});
  const auto top = box({-0.15f, -0.1f, -0.15f}, {0.15f, 0.3f, 0.15f});
  const int base = static_cast<int>(mesh.vertices.size());
  for (const auto& v : top.vertices) mesh.vertices.push_back(v);
  for (const auto& f : top.faces) mesh.faces.emplace_back(f[0] + base, f[1] + base, f[2] + base);
  render::ModelCamera ortho;
  ortho.orthographic = true;
  ortho.distance = 3.f;
  edit::EditInputs in;
  in.azimuth_deg = 20.f;
  in.elevation_deg = 10.f;
  in.model_camera = ortho;
  const int W = 96, H = 96;
  auto view_with = [&](const render::Camera& cam) { return edit::render_shaded(mesh, cam); };
  Image mask(W, H, 1);
  for (int y = 10; y < 40; ++y)
    for (int x = 30; x < 66; ++x) mask.at(x, y, 0) = 1.f;
  const auto own =
      edit::model_view_camera(mesh, 20.f, 10.f, ortho, sampling::FrameMode::kAuto, W, H);
  const Image good = view_with(own);
  const auto job = edit::make_edit_job(in, mesh, good, good, mask);
  EXPECT_TRUE(job.inputs.model_camera.has_value());
  EXPECT_TRUE(edit::camera_warnings(job).empty());
  // The same view through the Edit3D-Bench perspective camera: another outline.
  const Image other = view_with(render::benchmark_camera(20.f, 10.f, W));
  const auto job2 = edit::make_edit_job(in, mesh, other, other, mask);
  const auto w = edit::camera_warnings(job2);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("outline"), std::string::npos) << w[0];
  EXPECT_NE(w[0].find("model's"), std::string::npos) << w[0];
}

TEST(UnitDecodeRegion, TheMaskDistanceIsTheNearestMaskPixelsEuclideanDistance) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 3; ++trial) {
    const int W = 37 + 11 * trial, H = 23 + 5 * trial;
    Image mask(W, H, 1);
    std::vector<std::pair<int, int>> on;
    for (int n = 0; n < 4 + trial; ++n) {
      const int x = static_cast<int>(rng() % W), y = static_cast<int>(rng() % H);
      mask.at(x, y, 0) = 1.f;
      on.emplace_back(x, y);
    }
    const auto d = edit::mask_distance(mask);
    ASSERT_EQ(d.size(), static_cast<size_t>(W) * H);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        float best = std::numeric_limits<float>::infinity();
        for (const auto& [u, v] : on) best = std::min(best, std::hypot(float(x - u), float(y - v)));
        ASSERT_NEAR(d[static_cast<size_t>(y) * W + x], best, 1e-4f) << x << "," << y;
      }
  }
  const auto none = edit::mask_distance(Image(8, 5, 1));
  for (float v : none) EXPECT_TRUE(std::isinf(v));
}

TEST(UnitDecodeRegion, PointsNearTheMasksFrustumAreInAndFarOnesOut) {
  render::ModelCamera ortho;
  ortho.orthographic = true;
  ortho.distance = 3.f;
  edit::EditInputs in;
  in.model_camera = ortho;
  const int W = 128, H = 128;
  const auto mesh = box({-0.5f, -0.5f, -0.5f}, {0.5f, 0.5f, 0.5f});
  const auto cam = edit::model_view_camera(mesh, 0.f, 0.f, ortho, sampling::FrameMode::kAuto, W, H);
  const Image view = edit::render_shaded(mesh, cam);
  Image mask(W, H, 1);
  for (int y = 20; y < 40; ++y)
    for (int x = 50; x < 70; ++x) mask.at(x, y, 0) = 1.f;
  const auto job = edit::make_edit_job(in, mesh, view, view, mask);
  const auto params = edit::EditParams::preset_params(edit::Preset::kOfficial, 4);
  geometry::ExtractOptions extract;
  const geometry::Similarity to_user;  // the test's model frame is the user's
  const auto where = edit::decode_region(job, to_user, params, extract);
  const auto vcam = edit::view_camera(job.inputs, W, H);
  ASSERT_TRUE(vcam.orthographic);
  const float ppu = 0.5f * H / vcam.ortho_half;
  const float reach = edit::decode_region_reach(params.keep_source, extract);
  EXPECT_GT(reach, geometry::refine_margin(extract));
  const Image grown =
      edit::grow_mask(mask, static_cast<int>(std::ceil(params.keep_source.mask_grow * W)));
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  int in_count = 0, out_count = 0;
  for (int n = 0; n < 4000; ++n) {
    const geometry::Vec3 p(u(rng), u(rng), u(rng));
    const auto q = vcam.project(p);
    float best = std::numeric_limits<float>::infinity();
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        if (grown.at(x, y, 0) > 0.5f)
          best = std::min(best, std::hypot(q.x() - (x + 0.5f), q.y() - (y + 0.5f)));
    if (best <= reach * ppu) {
      ASSERT_TRUE(where(p)) << "lateral " << best / ppu << " within the reach " << reach;
      ++in_count;
    } else if (best > 1.5f * reach * ppu + 4.f && q.x() >= 0 && q.y() >= 0 && q.x() < W &&
               q.y() < H) {  // (off the image the region errs on the side of more)
      ASSERT_FALSE(where(p)) << "lateral " << best / ppu << " beyond the reach " << reach;
      ++out_count;
    }
  }
  EXPECT_GT(in_count, 100);
  EXPECT_GT(out_count, 100);
}

}  // namespace
