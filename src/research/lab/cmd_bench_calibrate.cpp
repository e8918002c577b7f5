// vecset bench calibrate: the paper's mesh calibration on the toy world. A held-out toy shape is
// generated from its front view by the model itself (wrong where the front cannot see); the added
// views are the true shape's renders from the sides or above, each with a mask where the
// generated mesh's render differs from the true one (silhouette or depth), as a person would
// paint it; the edit (several views, one after the other: Engine::edit with more_views) corrects
// the generated mesh from 1, 2 and 3 of them. Scored against the truth: the whole surface, and
// outside every view's mask (what the calibration should keep), beside regenerating from the
// first added view alone.
#include <cmath>
#include <memory>

#include <vecset/vecset.h>

#include "api/convert.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "geometry/frame.h"
#include "geometry/metrics.h"
#include "geometry/sample.h"
#include "io/mesh_io.h"
#include "lab/lab_cli.h"
#include "render/renderer.h"
#include "toy/cases.h"
#include "toy/mesher.h"
#include "toy/view.h"
#include "toy/world.h"

namespace {
using namespace vecset;
using geometry::Mesh;
using geometry::Vec3;

struct CalibrateArgs {
  std::string model = std::string(VECSET_SOURCE_DIR) + "/models/vecset-tiny";
  std::string out = "calibrate";
  std::string json;
  uint64_t seed_base = 3000000000;  // held out from the training seeds
  int count = 8;
  float depth_tolerance = 0.04f;  // model-frame units: a covered pixel differs beyond this
  int dilate = 2;
  float max_yaw = 180.f, min_tilt = -10.f, max_tilt = 40.f;  // the shapes' own turn (v3's world)
};

struct AddedView {
  float azimuth, elevation;
};
// The views a person would add after a front photo: the right side, the left side, above.
const AddedView kViews[] = {{90.f, 0.f}, {-90.f, 0.f}, {0.f, 35.f}};

// The generated mesh coloured from the truth's nearest vertex (as a textured generation would
// look; the edit's source view then shows the object's colours, as its edited view does).
Mesh coloured_from(Mesh m, const Mesh& truth) {
  const size_t stride = std::max<size_t>(1, truth.vertices.size() / 6000);
  m.colors.assign(m.vertices.size(), Vec3(0.7f, 0.7f, 0.7f));
  for (size_t i = 0; i < m.vertices.size(); ++i) {
    float best = 1e30f;
    for (size_t j = 0; j < truth.vertices.size(); j += stride) {
      const float d = (truth.vertices[j] - m.vertices[i]).squaredNorm();
      if (d < best) {
        best = d;
        m.colors[i] = truth.colors[j];
      }
    }
  }
  return m;
}

// Where the two renders differ: one covers and the other not, or both cover at depths apart by
// more than `tol`; dilated by `dilate` pixels (the toy cases' square window).
Image geometry_mask(const render::RenderResult& a, const render::RenderResult& b, float tol,
                    int dilate) {
  const int W = a.width, H = a.height;
  Image m(W, H, 1, 0.f);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t p = size_t(y) * W + x;
      const bool ca = a.mask.data[p] > 0.5f, cb = b.mask.data[p] > 0.5f;
      if (ca != cb || (ca && cb && std::fabs(a.depth[p] - b.depth[p]) > tol)) m.at(x, y, 0) = 1.f;
    }
  return toy::dilate_square(m, dilate);
}

Image rgb_over_white(const render::RenderResult& r) {
  return composite_over(r.color, 1.f, 1.f, 1.f);
}

struct ViewInputs {
  AddedView angles;
  render::Camera camera;
  Image edited, mask;
  int64_t mask_pixels = 0;
  double object_share = 0.0;  // of the pixels either mesh covers, the masked share
};

// Chamfer of two point sets, NaN when either is empty (every point inside some mask).
double chamfer_or_nan(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  if (a.empty() || b.empty()) return std::nan("");
  return geometry::chamfer_distance(a, b);
}

// Samples of `mesh` that no view's mask sees (outside every mask's frustum).
std::vector<Vec3> outside_masks(const std::vector<Vec3>& points,
                                const std::vector<ViewInputs>& vs) {
  std::vector<Vec3> out;
  for (const auto& p : points) {
    bool inside = false;
    for (const auto& v : vs) {
      const Vec3 q = v.camera.project(p);
      const int x = int(std::floor(q.x())), y = int(std::floor(q.y()));
      if (x >= 0 && y >= 0 && x < v.mask.width && y < v.mask.height && v.mask.at(x, y, 0) > 0.5f)
        inside = true;
    }
    if (!inside) out.push_back(p);
  }
  return out;
}

nlohmann::json figure(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json();
}

void run(const CalibrateArgs& a) {
  VECSET_CHECK(a.count >= 1, ErrorCode::kUsage, "--count must be at least 1, got ", a.count);
  fs::require_dir(a.model, "--model");
  EngineOptions eo;
  eo.model_dir = a.model;
  Engine engine(eo);
  const ModelCamera mc = engine.camera();
  const int S = mc.image_size;
  fs::make_dirs(a.out);
  toy::WorldOptions world;
  world.max_yaw_deg = a.max_yaw;
  world.min_tilt_deg = a.min_tilt;
  world.max_tilt_deg = a.max_tilt;
  log::Progress progress("calibrate", a.count, 0.0);
  nlohmann::json cases = nlohmann::json::array();
  constexpr int kViewsMax = 3;
  double sum_before = 0, sum_side = 0, sum_after[kViewsMax] = {0, 0, 0};
  double sum_out_before[kViewsMax] = {0, 0, 0}, sum_out_after[kViewsMax] = {0, 0, 0};
  int n_after[kViewsMax] = {0, 0, 0}, n_out[kViewsMax] = {0, 0, 0};
  int n = 0, better_07 = 0, kept_outside = 0;
  double sum_share = 0.0;
  int n_share = 0;
  for (int k = 0; k < a.count; ++k) {
    const uint64_t seed = a.seed_base + uint64_t(k);
    const std::string dir = fs::join(a.out, "shape_" + std::to_string(seed));
    fs::make_dirs(dir);
    toy::Shape shape = toy::generate_shape(seed, world);
    toy::MeshOptions mo;
    mo.resolution = 96;
    const Mesh truth = toy::mesh_shape(shape, mo);  // the parts' colours
    nlohmann::json j = {{"seed", seed}, {"family", shape.family}};
    try {
      // The model's own image-to-3D of the front view.
      toy::View front;
      front.width = front.height = S;
      const Image front_view = toy::render_view(truth, front);
      GenerateRequest g;
      g.image = api::to_buffer(front_view);
      g.settings.seed = seed;
      const Mesh generated = api::to_mesh(engine.generate(g).mesh, "generated");
      const Mesh source = coloured_from(generated, truth);
      io::write_glb(fs::join(dir, "truth.glb"), truth);
      io::write_glb(fs::join(dir, "source.glb"), source);
      write_png(fs::join(dir, "front_view.png"), front_view);
      const auto truth_pts = geometry::sample_surface(truth, 20480, seed).points;
      auto chamfer = [&](const Mesh& m) {
        return geometry::chamfer_distance(geometry::sample_surface(m, 20480, seed + 1).points,
                                          truth_pts);
      };
      const double before = chamfer(source);
      j["chamfer_front_only"] = before;

      // The added views: the truth's renders with the camera placed about the source (as the
      // edit places it), masks where the geometry differs.
      std::vector<ViewInputs> views;
      render::RenderOptions ro;
      ro.supersample = 2;
      for (const auto& v : kViews) {
        ViewCamera vc;  // the camera the edit places about the source for this view
        vc.azimuth_deg = v.azimuth;
        vc.elevation_deg = v.elevation;
        ViewInputs vi;
        vi.angles = v;
        vi.camera = api::to_camera(vc, source, api::to_model_camera(mc),
                                   api::to_internal(Frame::kAuto), S, S);
        const auto rt = render::render(truth, vi.camera, ro);
        const auto rsrc = render::render(source, vi.camera, ro);
        vi.edited = rgb_over_white(rt);
        vi.mask = geometry_mask(rt, rsrc, a.depth_tolerance, a.dilate);
        int64_t object_pixels = 0, masked_object = 0;
        for (size_t p = 0; p < vi.mask.data.size(); ++p) {
          const bool on = vi.mask.data[p] > 0.5f;
          const bool object = rt.mask.data[p] > 0.5f || rsrc.mask.data[p] > 0.5f;
          vi.mask_pixels += on;
          object_pixels += object;
          masked_object += on && object;
        }
        vi.object_share = object_pixels ? double(masked_object) / double(object_pixels) : 0.0;
        const std::string tag = "view_" + std::to_string(views.size() + 1);
        write_png(fs::join(dir, tag + "_edited.png"), vi.edited);
        write_png(fs::join(dir, tag + "_mask.png"), vi.mask);
        write_png(fs::join(dir, tag + "_source.png"), rgb_over_white(rsrc));
        sum_share += vi.object_share;
        ++n_share;
        views.push_back(vi);
      }
      nlohmann::json per = nlohmann::json::array();
      for (int count = 1; count <= kViewsMax; ++count) {
        nlohmann::json e = {{"views", count}};
        std::vector<ViewInputs> used(views.begin(), views.begin() + count);
        EditRequest r;
        r.mesh = api::to_buffer(source);
        r.settings.seed = seed;
        bool first = true;
        for (const auto& v : used) {
          if (v.mask_pixels == 0) continue;  // nothing to correct from there
          ViewCamera vc;
          vc.azimuth_deg = v.angles.azimuth;
          vc.elevation_deg = v.angles.elevation;
          if (first) {
            r.camera = vc;
            r.edited_view = api::to_buffer(v.edited);
            r.mask = api::to_buffer(v.mask);
            first = false;
          } else {
            EditView ev;
            ev.camera = vc;
            ev.edited_view = api::to_buffer(v.edited);
            ev.mask = api::to_buffer(v.mask);
            r.more_views.push_back(ev);
          }
        }
        const auto out_src =
            outside_masks(geometry::sample_surface(source, 20480, seed + 1).points, used);
        const auto out_truth = outside_masks(truth_pts, used);
        const double outside_before = chamfer_or_nan(out_src, out_truth);
        e["outside_masks_chamfer_source"] = figure(outside_before);
        nlohmann::json shares = nlohmann::json::array();
        for (const auto& v : used) shares.push_back(v.object_share);
        e["mask_share_of_object"] = shares;
        Mesh result;
        if (!first) {
          try {
            result = api::to_mesh(engine.edit(r).mesh, "calibrated");
          } catch (const Error& err) {
            e["error"] = err.what();
            log::warn("calibrate: seed ", seed, ", ", count, " view(s): ", err.what());
          }
        }
        if (first) {
          e["skipped"] = "no view's mask covers anything";
        } else if (!result.empty()) {
          io::write_glb(fs::join(dir, "calibrated_" + std::to_string(count) + ".glb"), result);
          const double after = chamfer(result);
          const auto out_res =
              outside_masks(geometry::sample_surface(result, 20480, seed + 2).points, used);
          const double outside_after = chamfer_or_nan(out_res, out_truth);
          e["chamfer"] = after;
          e["ratio_to_front_only"] = after / before;
          e["outside_masks_chamfer"] = figure(outside_after);
          sum_after[count - 1] += after;
          if (std::isfinite(outside_before) && std::isfinite(outside_after)) {
            sum_out_before[count - 1] += outside_before;
            sum_out_after[count - 1] += outside_after;
            ++n_out[count - 1];
          }
          ++n_after[count - 1];
          if (count == 1) {
            better_07 += after <= 0.7 * before;
            kept_outside += outside_after <= outside_before;
          }
        }
        per.push_back(e);
      }
      j["calibrated"] = per;

      // Regenerating from the first added view alone: the truth turned so that the view becomes
      // the front, refitted, rendered as a condition; the generation turned back.
      const Eigen::Matrix3f R = geometry::view_to_front(kViews[0].azimuth, kViews[0].elevation);
      geometry::Similarity turn;
      turn.rotation = R;
      const Mesh turned = geometry::transformed(truth, turn);
      const auto fit = sampling::choose_frame(turned, sampling::FrameMode::kNormalize);
      const Mesh turned_model = geometry::transformed(turned, fit.to_model);
      GenerateRequest gs;
      gs.image = api::to_buffer(toy::render_view(turned_model, front));
      gs.settings.seed = seed;
      const Mesh side = api::to_mesh(engine.generate(gs).mesh, "side generation");
      const Mesh side_back =
          geometry::transformed(geometry::transformed(side, fit.to_user()), turn.inverse());
      const double regen = chamfer(side_back);
      j["chamfer_regenerate_from_side"] = regen;
      sum_before += before;
      sum_side += regen;
      ++n;
    } catch (const Error& e) {
      j["error"] = e.what();
      log::warn("calibrate: seed ", seed, ": ", e.what());
    }
    cases.push_back(j);
    progress.step(k + 1, "shape " + std::to_string(seed));
  }
  nlohmann::json by_views = nlohmann::json::array();
  for (int c = 0; c < kViewsMax; ++c)
    by_views.push_back(
        {{"views", c + 1},
         {"cases", n_after[c]},
         {"mean_chamfer", n_after[c] ? figure(sum_after[c] / n_after[c]) : nlohmann::json()},
         {"outside_cases", n_out[c]},
         {"mean_outside_masks_chamfer",
          n_out[c] ? figure(sum_out_after[c] / n_out[c]) : nlohmann::json()},
         {"mean_outside_masks_chamfer_source",
          n_out[c] ? figure(sum_out_before[c] / n_out[c]) : nlohmann::json()}});
  const nlohmann::json summary = {
      {"cases", n},
      {"mean_chamfer_front_only", n ? figure(sum_before / n) : nlohmann::json()},
      {"mean_chamfer_regenerate_from_side", n ? figure(sum_side / n) : nlohmann::json()},
      {"by_views", by_views},
      {"mean_mask_share_of_object", n_share ? figure(sum_share / n_share) : nlohmann::json()},
      {"one_view_at_most_0_7x_front_only", better_07},
      {"one_view_no_worse_outside_masks", kept_outside}};
  const nlohmann::json report = {{"command", "bench calibrate"},
                                 {"model", a.model},
                                 {"seed_base", a.seed_base},
                                 {"views", {{{90, 0}}, {{-90, 0}}, {{0, 35}}}},
                                 {"depth_tolerance", a.depth_tolerance},
                                 {"summary", summary},
                                 {"cases", cases}};
  if (!a.json.empty()) fs::write_json_atomic(a.json, report);
  log::info("calibrate: ", summary.dump());
}

vecset::lab::Registrar registered_bench_calibrate("bench_calibrate", [](CLI::App& root) {
  auto* bench = vecset::lab::group(root, "bench", "measure performance on this machine");
  auto a = std::make_shared<CalibrateArgs>();
  auto* c = bench->add_subcommand(
      "calibrate",
      "mesh calibration on toy shapes: the model's front-view generation corrected from 1-3 added "
      "views of the truth (docs/benchmarks.md)");
  c->add_option("--model", a->model, "model folder (one that follows side views: vecset-tiny v3)");
  c->add_option("-o,--out", a->out, "output folder (a folder per shape)");
  c->add_option("--json", a->json, "summary JSON");
  c->add_option("--seed-base", a->seed_base, "first shape seed");
  c->add_option("--count", a->count, "shapes");
  c->add_option("--depth-tolerance", a->depth_tolerance,
                "depth difference (model frame) a covered pixel's mask needs");
  c->add_option("--max-yaw", a->max_yaw, "the shapes' own turn about +Y, +- degrees");
  c->add_option("--min-tilt", a->min_tilt, "the shapes' own tilt, degrees");
  c->add_option("--max-tilt", a->max_tilt, "the shapes' own tilt, degrees");
  c->callback([a] { run(*a); });
});

}  // namespace
