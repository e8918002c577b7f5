#include "edit/mesh_edit.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>

#include "core/clock.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "geometry/frame.h"
#include "io/mesh_io.h"
#include "render/renderer.h"

namespace vecset::edit {
namespace {

constexpr float kDegToRad = 3.14159265358979f / 180.f;

Image shaded_view(const geometry::Mesh& mesh, const render::Camera& cam) {
  render::RenderOptions ro;
  ro.background = geometry::Vec3(1, 1, 1);
  auto r = render::render(mesh, cam, ro);
  return composite_over(r.color, 1.f, 1.f, 1.f);
}

// Mesh without colours renders grey; with them, as they are.
geometry::Mesh with_grey(geometry::Mesh m) {
  if (!m.has_colors() && !m.has_texture()) m.base_color = Eigen::Vector4f(0.75f, 0.75f, 0.75f, 1.f);
  return m;
}

// Along the ray of each pixel of the edit view that `where` marks: the view depths (user frame)
// at which the ray leaves the first solid of `mesh` it crosses (its second surface) and enters
// the next (its third surface), where the source's hidden part begins; +inf where the ray meets
// fewer surfaces. Hits within `eps` of the previous one (an edge shared by two faces) count once.
struct LayerDepths {
  std::vector<float> exit, hidden;
};
LayerDepths layer_depths(const geometry::Mesh& mesh, const render::Camera& cam, const Image& where,
                         float eps) {
  const int W = cam.width, H = cam.height;
  const float inf = std::numeric_limits<float>::infinity();
  LayerDepths d{std::vector<float>(static_cast<size_t>(W) * H, inf),
                std::vector<float>(static_cast<size_t>(W) * H, inf)};
  const render::RayCaster caster(mesh);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      if (where.at(x, y, 0) <= 0.5f) continue;
      const auto ray = cam.ray(x + 0.5f, y + 0.5f);
      float t[3];
      int found = 0;
      float from = 0.f;
      while (found < 3) {
        const auto hit = caster.intersect(ray.origin, ray.dir, from);
        if (!hit.hit()) break;
        if (found == 0 || hit.t > t[found - 1] + eps) t[found++] = hit.t;
        from = hit.t + eps;
      }
      const size_t i = static_cast<size_t>(y) * W + x;
      if (found >= 2) d.exit[i] = cam.depth_along(ray, t[1]);
      if (found >= 3) d.hidden[i] = cam.depth_along(ray, t[2]);
    }
  return d;
}

}  // namespace

Image grow_mask(const Image& mask, int radius) {
  const int W = mask.width, H = mask.height;
  Image rows(W, H, 1), out(W, H, 1);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      float m = 0;
      for (int k = std::max(0, x - radius); k <= std::min(W - 1, x + radius); ++k)
        m = std::max(m, mask.at(k, y, 0));
      rows.at(x, y, 0) = m;
    }
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      float m = 0;
      for (int k = std::max(0, y - radius); k <= std::min(H - 1, y + radius); ++k)
        m = std::max(m, rows.at(x, k, 0));
      out.at(x, y, 0) = m > 0.5f ? 1.f : 0.f;
    }
  return out;
}

std::vector<float> mask_distance(const Image& mask) {
  const int W = mask.width, H = mask.height;
  const double big = 1e30;
  std::vector<double> g(static_cast<size_t>(W) * H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      g[static_cast<size_t>(y) * W + x] = mask.at(x, y, 0) > 0.5f ? 0 : big;
  // The lower envelope of the parabolas (q - v)^2 + f[v] along one line of n samples (v: the
  // parabolas kept, z: where each starts to be the lowest).
  std::vector<int> v(static_cast<size_t>(std::max(W, H)));
  std::vector<double> z(v.size() + 1), f(v.size()), d(v.size());
  auto pass = [&](double* line, int n, int stride) {
    for (int q = 0; q < n; ++q) f[q] = line[static_cast<size_t>(q) * stride];
    int k = 0;
    v[0] = 0;
    z[0] = -std::numeric_limits<double>::infinity();
    z[1] = std::numeric_limits<double>::infinity();
    for (int q = 1; q < n; ++q) {
      double sx = 0;
      while (true) {
        const int r = v[k];
        sx = ((f[q] + double(q) * q) - (f[r] + double(r) * r)) / (2.0 * (q - r));
        if (sx > z[k] || k == 0) break;
        --k;
      }
      ++k;
      v[k] = q;
      z[k] = sx;
      z[k + 1] = std::numeric_limits<double>::infinity();
    }
    k = 0;
    for (int q = 0; q < n; ++q) {
      while (z[k + 1] < q) ++k;
      d[q] = (double(q) - v[k]) * (double(q) - v[k]) + f[v[k]];
    }
    for (int q = 0; q < n; ++q) line[static_cast<size_t>(q) * stride] = d[q];
  };
  for (int y = 0; y < H; ++y) pass(g.data() + static_cast<size_t>(y) * W, W, 1);
  for (int x = 0; x < W; ++x) pass(g.data() + x, H, W);
  std::vector<float> out(g.size());
  for (size_t i = 0; i < g.size(); ++i)
    out[i] = g[i] >= 0.5 * big ? std::numeric_limits<float>::infinity()
                               : static_cast<float>(std::sqrt(g[i]));
  return out;
}

float decode_region_reach(const KeepSourceOptions& keep, const geometry::ExtractOptions& extract) {
  const float cell = 2.f * geometry::kDecodeHalfExtent / static_cast<float>(keep.grid);
  return static_cast<float>(keep.margin + 5) * cell + keep.tau + geometry::refine_margin(extract);
}

std::function<bool(const geometry::Vec3&)> decode_region(const EditJob& job,
                                                         const geometry::Similarity& to_user,
                                                         const EditParams& params,
                                                         const geometry::ExtractOptions& extract) {
  const int W = job.edited_view.width, H = job.edited_view.height;
  const auto cam = view_camera(job.inputs, W, H);
  const Image grown =
      grow_mask(job.mask, static_cast<int>(std::ceil(params.keep_source.mask_grow * W)));
  auto dist = std::make_shared<const std::vector<float>>(mask_distance(grown));
  const float reach_user = decode_region_reach(params.keep_source, extract) * to_user.scale;
  // Pixels per user-frame unit across the view: at depth z for a perspective camera.
  const float focal =
      cam.orthographic ? 0.f : 0.5f * H / std::tan(0.5f * cam.fov_deg * 3.14159265f / 180.f);
  const float ortho_ppu = cam.orthographic ? 0.5f * H / cam.ortho_half : 0.f;
  return [cam, to_user, dist, reach_user, focal, ortho_ppu, W, H](const geometry::Vec3& p) {
    const auto q = cam.project(to_user.apply(p));
    if (!(q.z() > 0)) return true;  // behind the camera: not the view's to decide
    const float px = std::floor(q.x()), py = std::floor(q.y());
    const float cx = std::clamp(px, 0.f, W - 1.f), cy = std::clamp(py, 0.f, H - 1.f);
    // Off the image, the nearest mask pixel is at least as far as the hypotenuse of the step to
    // the image's edge and the edge pixel's distance (the mask lies in the image, a convex set).
    const float edge = (*dist)[static_cast<size_t>(cy) * W + static_cast<size_t>(cx)];
    const float d = std::hypot(px - cx, py - cy, edge);
    const float ppu = cam.orthographic ? ortho_ppu : focal / q.z();
    return d <= 1.5f * reach_user * ppu + 2.f;
  };
}

static float bilinear_grey(const Image& im, float px, float py) {
  const float fx = std::clamp(px - 0.5f, 0.f, im.width - 1.f);
  const float fy = std::clamp(py - 0.5f, 0.f, im.height - 1.f);
  const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
  const int x1 = std::min(x0 + 1, im.width - 1), y1 = std::min(y0 + 1, im.height - 1);
  const float ax = fx - x0, ay = fy - y0;
  return (1 - ay) * ((1 - ax) * im.at(x0, y0, 0) + ax * im.at(x1, y0, 0)) +
         ay * ((1 - ax) * im.at(x0, y1, 0) + ax * im.at(x1, y1, 0));
}

Image same_pixels(const Image& a, const Image& b, float tolerance) {
  VECSET_CHECK(a.width == b.width && a.height == b.height, ErrorCode::kShape,
               "same_pixels: the images differ in size");
  Image out(a.width, a.height, 1);
  const int ch = std::min({a.channels, b.channels, 3});
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x) {
      float d = 0;
      for (int c = 0; c < ch; ++c) d = std::max(d, std::fabs(a.at(x, y, c) - b.at(x, y, c)));
      out.at(x, y, 0) = d <= tolerance ? 1.f : 0.f;
    }
  return out;
}

Image view_foreground(const Image& view) {
  const int W = view.width, H = view.height;
  Image fg(W, H, 1);
  bool has_alpha = view.channels == 4;
  if (has_alpha) {
    has_alpha = false;
    for (int y = 0; y < H && !has_alpha; ++y)
      for (int x = 0; x < W; ++x)
        if (view.at(x, y, 3) < 0.5f) {
          has_alpha = true;
          break;
        }
  }
  if (has_alpha) {
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) fg.at(x, y, 0) = view.at(x, y, 3) >= 0.5f ? 1.f : 0.f;
    return fg;
  }
  // The background is the mean colour of the image's border.
  const int ch = std::min(view.channels, 3);
  float bg[3] = {0, 0, 0};
  int64_t n = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      if (x != 0 && y != 0 && x != W - 1 && y != H - 1) continue;
      for (int c = 0; c < ch; ++c) bg[c] += view.at(x, y, c);
      ++n;
    }
  for (int c = 0; c < ch; ++c) bg[c] /= std::max<int64_t>(n, 1);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      float d = 0;
      for (int c = 0; c < ch; ++c) d = std::max(d, std::fabs(view.at(x, y, c) - bg[c]));
      fg.at(x, y, 0) = d > 0.1f ? 1.f : 0.f;
    }
  return fg;
}

Image render_shaded(const geometry::Mesh& mesh, const render::Camera& camera) {
  return shaded_view(with_grey(mesh), camera);
}

namespace {

torch::Tensor select_tokens_of(const torch::Tensor& latents, const TokenSet& s) {
  return latents.index_select(
      1,
      torch::tensor(std::vector<int64_t>(s.begin(), s.end()), torch::kInt64).to(latents.device()));
}

void draw_disc(Image& im, float cx, float cy, float r, const float rgb[3]) {
  for (int y = static_cast<int>(cy - r); y <= static_cast<int>(cy + r); ++y)
    for (int x = static_cast<int>(cx - r); x <= static_cast<int>(cx + r); ++x) {
      if (x < 0 || y < 0 || x >= im.width || y >= im.height) continue;
      if ((x + 0.5f - cx) * (x + 0.5f - cx) + (y + 0.5f - cy) * (y + 0.5f - cy) > r * r) continue;
      for (int c = 0; c < 3 && c < im.channels; ++c) im.at(x, y, c) = rgb[c];
    }
}

}  // namespace

render::Camera view_camera(const EditInputs& in, int w, int h, float scale) {
  const geometry::Vec3 target = in.target * scale;
  if (in.orthographic)
    return render::ortho_camera(in.azimuth_deg, in.elevation_deg, in.distance * scale,
                                in.ortho_half * scale, w, h, target);
  return render::orbit_camera(in.azimuth_deg, in.elevation_deg, in.distance * scale, in.fov_deg, w,
                              h, target);
}

void place_model_camera(EditInputs& in, const geometry::Mesh& mesh,
                        const render::ModelCamera& camera, sampling::FrameMode mode) {
  VECSET_CHECK(camera.distance > 0.f &&
                   (camera.orthographic ? camera.ortho_half > 0.f
                                        : camera.fov_deg > 0.f && camera.fov_deg < 180.f),
               ErrorCode::kCorrupt, "the model's camera is not valid (distance ", camera.distance,
               ", fov ", camera.fov_deg, ", ortho half ", camera.ortho_half, ")");
  // to_model = frame * turn (run_edit): the model-frame origin is turn^T (-t / s) in the user's
  // frame and model lengths are user lengths times s.
  const auto turn =
      geometry::view_to_front(in.azimuth_deg * kDegToRad, in.elevation_deg * kDegToRad);
  const auto frame =
      sampling::choose_frame(geometry::transformed(mesh, geometry::rotation_transform(turn)), mode);
  const float s = frame.to_model.scale;
  in.target = turn.transpose() * (-frame.to_model.translation / s);
  in.distance = camera.distance / s;
  in.orthographic = camera.orthographic;
  in.fov_deg = camera.fov_deg;
  in.ortho_half = camera.ortho_half / s;
  in.model_camera = camera;
}

render::Camera model_view_camera(const geometry::Mesh& mesh, float azimuth_deg, float elevation_deg,
                                 const render::ModelCamera& camera, sampling::FrameMode mode,
                                 int width, int height) {
  EditInputs in;
  in.azimuth_deg = azimuth_deg;
  in.elevation_deg = elevation_deg;
  place_model_camera(in, mesh, camera, mode);
  return view_camera(in, width, height);
}

EditJob load_edit_job(const EditInputs& in, int render_size) {
  fs::require_file(in.mesh_path, "--mesh");
  fs::require_file(in.edited_view_path, "--edited-view");
  fs::require_file(in.mask_path, "--mask");
  if (!in.source_view_path.empty()) fs::require_file(in.source_view_path, "--source-view");
  check_edit_camera(in);
  geometry::Mesh mesh = io::read_mesh(in.mesh_path, "--mesh");
  Image edited = read_image(in.edited_view_path, "--edited-view");
  Image mask = read_image(in.mask_path, "--mask");
  Image source;
  if (!in.source_view_path.empty()) source = read_image(in.source_view_path, "--source-view");
  (void)render_size;
  return make_edit_job(in, std::move(mesh), std::move(source), std::move(edited), std::move(mask));
}

void check_edit_camera(const EditInputs& in) {
  VECSET_CHECK(std::isfinite(in.azimuth_deg) && std::isfinite(in.elevation_deg), ErrorCode::kUsage,
               "--azimuth and --elevation must be finite numbers");
  VECSET_CHECK(std::fabs(in.elevation_deg) < 90.f, ErrorCode::kUsage,
               "--elevation must lie strictly between -90 and 90 degrees, got ", in.elevation_deg);
  VECSET_CHECK(std::isfinite(in.distance) && in.distance > 0.f, ErrorCode::kUsage,
               "--distance must be a positive number, got ", in.distance);
  VECSET_CHECK(
      in.orthographic || (std::isfinite(in.fov_deg) && in.fov_deg > 0.f && in.fov_deg < 180.f),
      ErrorCode::kUsage, "--fov must lie strictly between 0 and 180 degrees, got ", in.fov_deg);
  VECSET_CHECK(!in.orthographic || (std::isfinite(in.ortho_half) && in.ortho_half > 0.f),
               ErrorCode::kUsage, "--ortho-half must be a positive number, got ", in.ortho_half);
}

Image binary_mask(const Image& mask_image, int W, int H, const std::string& mask_name) {
  VECSET_CHECK(mask_image.width > 0 && mask_image.height > 0 && !mask_image.empty(),
               ErrorCode::kInvalidInput, mask_name, " is empty (no pixels)");

  Image mask = to_grey(mask_image);
  const double view_aspect = static_cast<double>(W) / H;
  const double mask_aspect = static_cast<double>(mask.width) / mask.height;
  if (std::fabs(view_aspect - mask_aspect) > 1e-3 * view_aspect)
    fail(ErrorCode::kShape, mask_name, " is ", mask.width, "x", mask.height, " (aspect ",
         mask_aspect, ") but the views are ", W, "x", H, " (aspect ", view_aspect,
         "): the mask must have the views' aspect ratio");
  // stb_image_resize's linear filter (core/image.h) in place of a bilinear resize of our own: the
  // same values when the mask is enlarged (128x96 -> 512x384: all equal; 300x200 -> 512x384: max
  // difference 1.5e-5); when it is shrunk, stb averages every covered pixel where bilinear read 4
  // (1024x768 -> 512x384 disc mask: 35 of 196,608 pixels change side of the 0.5 threshold).
  if (mask.width != W || mask.height != H) mask = resize_linear(mask, W, H);
  int64_t on = 0;
  for (auto& v : mask.data) {
    VECSET_CHECK(std::isfinite(v), ErrorCode::kInvalidInput, mask_name, " has non-finite values");
    v = v > 0.5f ? 1.f : 0.f;
    on += v > 0;
  }
  if (on == 0) fail(ErrorCode::kInvalidInput, mask_name, " is empty: nothing to edit");
  return mask;
}

EditJob make_edit_job(const EditInputs& in, geometry::Mesh mesh, Image source_view,
                      Image edited_view, Image mask_image, const geometry::Mesh* place_about) {
  // Inputs are named by their option and file, or by their field when they came from memory.
  auto label = [](const char* option, const char* field, const std::string& path) {
    return path.empty() ? std::string(field) : str(option, " ", path);
  };
  const std::string mesh_name = label("--mesh", "mesh", in.mesh_path);
  const std::string edited_name = label("--edited-view", "edited view", in.edited_view_path);
  const std::string mask_name = label("--mask", "mask", in.mask_path);
  check_edit_camera(in);
  EditJob job;
  job.inputs = in;
  job.mesh = std::move(mesh);
  geometry::validate(job.mesh, mesh_name);
  if (in.model_camera)
    place_model_camera(job.inputs, place_about ? *place_about : job.mesh, *in.model_camera,
                       in.frame);
  job.edited_view = std::move(edited_view);
  const int W = job.edited_view.width, H = job.edited_view.height;
  VECSET_CHECK(W > 0 && H > 0 && !job.edited_view.empty(), ErrorCode::kInvalidInput, edited_name,
               " is empty");
  Image mask = binary_mask(mask_image, W, H, mask_name);
  int64_t on = 0;
  for (float v : mask.data) on += v > 0;
  job.mask = mask;
  if (on == static_cast<int64_t>(W) * H)
    fail(ErrorCode::kInvalidInput, mask_name,
         " covers the whole view: a local edit needs a mask of part of the object (use "
         "`vecset generate` to create a new shape)");

  const auto cam = view_camera(job.inputs, W, H);
  render::RenderOptions ro;
  auto sil = render::render(job.mesh, cam, ro);
  job.silhouette = sil.mask;
  int64_t overlap = 0;
  for (size_t i = 0; i < mask.data.size(); ++i)
    overlap += mask.data[i] > 0 && sil.mask.data[i] > 0.5f;
  if (overlap == 0)
    fail(ErrorCode::kInvalidInput, mask_name, " touches no part of the object seen from azimuth ",
         in.azimuth_deg, ", elevation ", in.elevation_deg, " (check the camera and the mask)");

  if (!source_view.empty()) {
    job.source_view = std::move(source_view);
    if (job.source_view.width != W || job.source_view.height != H)
      fail(ErrorCode::kShape, label("--source-view", "source view", in.source_view_path), " is ",
           job.source_view.width, "x", job.source_view.height, " but ", edited_name, " is ", W, "x",
           H, ": both views must have the same size");
  } else {
    job.source_view = shaded_view(with_grey(job.mesh), cam);
    job.source_rendered = true;
  }
  return job;
}

std::vector<std::string> camera_warnings(const EditJob& job) {
  std::vector<std::string> out;
  const auto& in = job.inputs;
  if (!job.source_rendered && !job.silhouette.empty()) {
    const Image fg = view_foreground(job.source_view);
    int64_t both = 0, either = 0;
    for (size_t i = 0; i < fg.data.size(); ++i) {
      const bool a = fg.data[i] > 0.5f, b = job.silhouette.data[i] > 0.5f;
      both += a && b;
      either += a || b;
    }
    const double iou = either > 0 ? double(both) / double(either) : 1.0;
    if (iou < 0.8)
      out.push_back(str("the source view's object outline differs from the mesh rendered with the ",
                        in.model_camera ? "model's" : "given", " camera (silhouette IoU ",
                        std::lround(iou * 100),
                        "%): the views were probably rendered with "
                        "another camera or from another side; the edit reads them as this "
                        "camera's views"));
  }
  return out;
}

Image draw_tokens(const Image& base, const render::Camera& camera, const torch::Tensor& points,
                  const TokenSet& seeds, const TokenSet& editable) {
  Image out = to_rgb(base);
  auto p = points.reshape({-1, 3}).to(torch::kCPU).to(torch::kFloat32).contiguous();
  const float* d = p.data_ptr<float>();
  const float grey[3] = {0.55f, 0.55f, 0.55f}, orange[3] = {1.f, 0.6f, 0.1f},
              red[3] = {0.9f, 0.1f, 0.1f};
  const float r = std::max(1.5f, out.width / 256.f);
  auto draw_set = [&](const std::function<bool(int64_t)>& in_set, const float* rgb) {
    for (int64_t i = 0; i < p.size(0); ++i) {
      if (!in_set(i)) continue;
      auto q = camera.project(geometry::Vec3(d[3 * i], d[3 * i + 1], d[3 * i + 2]));
      if (q.z() > 0) draw_disc(out, q.x(), q.y(), r, rgb);
    }
  };
  auto has = [](const TokenSet& s, int64_t i) { return std::binary_search(s.begin(), s.end(), i); };
  draw_set([&](int64_t i) { return !has(editable, i) && !has(seeds, i); }, grey);
  draw_set([&](int64_t i) { return has(editable, i) && !has(seeds, i); }, orange);
  draw_set([&](int64_t i) { return has(seeds, i); }, red);
  return out;
}

EditParams preset_params(sampling::Pipeline& pipeline, Preset preset) {
  return EditParams::preset_params(preset, static_cast<int>(pipeline.transformer()->blocks.size()));
}

namespace {

// The edit's frames: the view turned into the front view (about the camera target), then the
// frame rule on the turned mesh into the model frame.
struct EditFrames {
  sampling::FrameChoice frame;
  geometry::Similarity to_model, to_user;
  geometry::Mesh model_mesh;
};
EditFrames edit_frames(const EditJob& job, sampling::FrameMode mode) {
  const auto& in = job.inputs;
  const auto turn = geometry::rotation_transform(
      geometry::view_to_front(in.azimuth_deg * kDegToRad, in.elevation_deg * kDegToRad));
  EditFrames f;
  f.frame = sampling::choose_frame(geometry::transformed(job.mesh, turn), mode);
  f.to_model = f.frame.to_model * turn;
  f.to_user = f.to_model.inverse();
  f.model_mesh = geometry::transformed(job.mesh, f.to_model);
  return f;
}

// The tokens whose query points (model frame, [1, T, 3]) project inside the mask of the edit view,
// with no occlusion test (the pin-mask-tokens timing runs).
TokenSet tokens_in_mask(const EditJob& job, const EditFrames& fr, const torch::Tensor& points) {
  const int W = job.mask.width, H = job.mask.height;
  const auto cam = view_camera(job.inputs, W, H);
  auto p = points.reshape({-1, 3}).to(torch::kCPU, torch::kFloat32).contiguous();
  const float* xyz = p.data_ptr<float>();
  TokenSet tokens;
  for (int64_t i = 0; i < p.size(0); ++i) {
    const auto q =
        cam.project(fr.to_user.apply(geometry::Vec3(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2])));
    if (!(q.z() > 0)) continue;
    const int x = static_cast<int>(std::floor(q.x())), y = static_cast<int>(std::floor(q.y()));
    if (x >= 0 && y >= 0 && x < W && y < H && job.mask.at(x, y, 0) > 0.5f) tokens.push_back(i);
  }
  return tokens;
}

// The mask on the image encoder's patch grid; refuses a mask that selects no patch.
model::PatchMask mask_patches(sampling::Pipeline& pipe, const EditJob& job,
                              const EditOptions& options) {
  const int patch = static_cast<int>(pipe.image_encoder()->config().patch_size);
  auto pm = model::map_mask_to_patches(job.mask, pipe.image_processor(), patch,
                                       options.mask_mapping, options.mask_patch_threshold);
  VECSET_CHECK(pm.count() > 0, ErrorCode::kInvalidInput,
               "the mask covers no image patch after the resize and centre crop of the model (",
               pm.grid_w, "x", pm.grid_h, " patches; the best-covered patch is ",
               str(std::lround(100 * pm.weights.max().item<float>())),
               "% masked, a patch counts from ",
               str(std::lround(100 * options.mask_patch_threshold)),
               "%): enlarge the mask or lower --mask-threshold");
  return pm;
}

// Our addition: the source's own triangles outside the change region, decided by what the edit
// view shows (keep_source.h: the tests of a model-frame point against the views).
KeptSource keep_source_in_view(sampling::Pipeline& pipe, const EditJob& job,
                               const sampling::EncodedMesh& enc, const geometry::Mesh& decoded,
                               const EditFrames& fr, const EditParams& params,
                               const geometry::ExtractOptions& extract) {
  const auto& in = job.inputs;
  const auto& to_user = fr.to_user;
  const auto& to_model = fr.to_model;
  const int W = job.edited_view.width, H = job.edited_view.height;
  const auto cam = view_camera(in, W, H);
  const Image grown =
      grow_mask(job.mask, static_cast<int>(std::ceil(params.keep_source.mask_grow * W)));
  const Image foreground = view_foreground(job.edited_view);
  // The pixel and view depth of a model-frame point in the edit view, or false when it falls
  // outside.
  auto pixel = [&](const geometry::Vec3& p_model, int* x, int* y, float* depth = nullptr) {
    const auto q = cam.project(to_user.apply(p_model));
    if (!(q.z() > 0)) return false;
    *x = static_cast<int>(std::floor(q.x()));
    *y = static_cast<int>(std::floor(q.y()));
    if (depth) *depth = q.z();
    return *x >= 0 && *y >= 0 && *x < W && *y < H;
  };
  EditViewTests view;
  view.allowed = [&](const geometry::Vec3& p) {
    int x, y;
    return pixel(p, &x, &y) && grown.at(x, y, 0) > 0.5f;
  };
  view.silhouette = [&](const geometry::Vec3& p) {
    const auto q = cam.project(to_user.apply(p));
    if (!(q.z() > 0)) return 0.5f;
    return bilinear_grey(foreground, q.x(), q.y()) - 0.5f;
  };
  // Where I_S is a grey render of the mesh (none was given), it cannot be compared with I_E.
  const Image same =
      job.source_rendered ? Image() : same_pixels(job.source_view, job.edited_view, 0.03f);
  if (!same.empty())
    view.seen_same = [&](const geometry::Vec3& p) {
      int x, y;
      return pixel(p, &x, &y) && same.at(x, y, 0) > 0.5f;
    };
  // The source's visible depth in the edit view.
  const auto depth_render = render::render(job.mesh, cam);
  view.depth_behind = [&](const geometry::Vec3& p) {
    int x, y;
    float depth = 0;
    if (!pixel(p, &x, &y, &depth)) return std::numeric_limits<float>::infinity();
    const float d = depth_render.depth[static_cast<size_t>(y) * W + x];
    if (!std::isfinite(d)) return std::numeric_limits<float>::infinity();
    return (depth - d) * to_model.scale;
  };
  // The source's hidden parts: past the first solid that a masked ray crosses, where I_E shows
  // the object (where it shows the background, everything along the ray went away).
  Image masked_object = grown;
  for (size_t i = 0; i < masked_object.data.size(); ++i)
    if (foreground.data[i] <= 0.5f) masked_object.data[i] = 0.f;
  const auto layers = layer_depths(job.mesh, cam, masked_object, 1e-4f / to_model.scale);
  const float band_user = params.keep_source.depth_band / to_model.scale;
  view.hidden = [&](const geometry::Vec3& p) {
    int x, y;
    float depth = 0;
    if (!pixel(p, &x, &y, &depth)) return false;
    const size_t i = static_cast<size_t>(y) * W + x;
    const float h = layers.hidden[i];
    return std::isfinite(h) && depth >= std::max(h - band_user, 0.5f * (layers.exit[i] + h));
  };
  const auto roundtrip = pipe.decode_to_mesh(enc.latents, extract).mesh;
  return keep_source(job.mesh, decoded, roundtrip, to_model, view, params.keep_source);
}

// The pictures and part meshes of --diagnostics.
void add_diagnostics(sampling::Pipeline& pipe, const EditJob& job, const sampling::EncodedMesh& enc,
                     const EditFrames& fr, const geometry::ExtractOptions& extract,
                     EditOutput& out) {
  const auto& in = job.inputs;
  const float s = fr.frame.to_model.scale;
  EditInputs front_in = in;
  front_in.azimuth_deg = front_in.elevation_deg = 0.f;
  front_in.target = geometry::Vec3::Zero();  // the model frame's front camera
  auto front = view_camera(front_in, 512, 512, s);
  out.token_overlay = draw_tokens(shaded_view(with_grey(fr.model_mesh), front), front,
                                  enc.query_points, out.result.seeds, out.result.editable);
  // The part meshes are for looking at: the coarsest level of the ladder is enough.
  geometry::ExtractOptions coarse = extract;
  if (!coarse.resolutions.empty()) coarse.resolutions = {coarse.resolutions.front()};
  auto decode_part = [&](const TokenSet& set) {
    if (set.empty()) return geometry::Mesh{};
    auto m = pipe.decode_to_mesh(select_tokens_of(enc.latents, set), coarse).mesh;
    return geometry::transformed(m, fr.to_user);
  };
  out.editable_only = decode_part(out.result.editable);
  out.preserved_only = decode_part(out.result.preserved);
  const int W = job.edited_view.width, H = job.edited_view.height;
  auto result_view = shaded_view(with_grey(out.edited), view_camera(in, W, H));
  out.side_by_side = hstack({job.source_view, job.edited_view, job.mask, result_view});
  if (out.kept_source) {
    auto kept = out.kept_source->kept, added = out.kept_source->added;
    kept.colors.assign(kept.vertices.size(), geometry::Vec3(0.72f, 0.72f, 0.72f));
    added.colors.assign(added.vertices.size(), geometry::Vec3(1.f, 0.55f, 0.1f));
    kept.texture.reset();
    out.keep_overlay = shaded_view(merge_parts(kept, added), view_camera(in, W, H));
  }
}

// The report (docs/cli.md), without its timings.
nlohmann::json edit_report(const EditJob& job, const EditOptions& options, const EditParams& params,
                           const EditFrames& fr, const model::PatchMask& pm,
                           const sampling::EncodedMesh& enc, const sampling::DecodeResult& decoded,
                           const EditOutput& out) {
  const auto& in = job.inputs;
  nlohmann::json r = {
      {"format", "vecset-edit-report/1"},
      {"inputs",
       {{"mesh", in.mesh_path},
        {"source_view", job.source_rendered ? "(rendered)" : in.source_view_path},
        {"edited_view", in.edited_view_path},
        {"mask", in.mask_path},
        {"azimuth_deg", in.azimuth_deg},
        {"elevation_deg", in.elevation_deg},
        {"distance", in.distance},
        {"fov_deg", in.fov_deg},
        {"orthographic", in.orthographic},
        {"ortho_half", in.ortho_half},
        {"target", {in.target.x(), in.target.y(), in.target.z()}},
        {"camera", in.model_camera ? "model" : "explicit"}}},
      {"frame", fr.frame.to_json()},
      {"mask_patches", pm.count()},
      {"mask_mapping",
       options.mask_mapping == model::MaskMapping::kCropAligned ? "crop-aligned" : "full-frame"},
      {"mask_patch_threshold", options.mask_patch_threshold},
      {"encode",
       {{"surface_points", options.encode.surface_points},
        {"tokens", enc.latents.size(1)},
        {"seed", options.encode.seed},
        {"latent", options.encode.latent == sampling::LatentChoice::kMean ? "mean" : "sample"}}},
      {"params", params.to_json()},
      {"edit", out.result.report()},
      {"decode", decoded.to_json()},
      {"output", {{"vertices", out.edited.vertices.size()}, {"faces", out.edited.faces.size()}}}};
  if (out.kept_source) r["keep_source"] = out.kept_source->to_json();
  r["warnings"] = nlohmann::json::array();
  for (const auto& w : camera_warnings(job)) {
    log::warn("edit: ", w);
    r["warnings"].push_back(w);
  }
  return r;
}

}  // namespace

EditOutput run_edit(sampling::Pipeline& pipe, const EditJob& job, const EditOptions& options,
                    const EditProgress& progress) {
  torch::NoGradGuard ng;
  const auto t_all = Clock::now();
  EditOutput out;
  const EditFrames fr = edit_frames(job, options.frame);

  // Conditions and the token-grid mask.
  auto t0 = Clock::now();
  auto cond_S = pipe.encode_image(job.source_view);
  auto cond_E = pipe.encode_image(job.edited_view);
  const auto pm = mask_patches(pipe, job, options);
  auto patch_mask = pm.selected.to(torch::kFloat32).to(cond_S.device());
  const double t_images = seconds_since(t0);

  // Encode the source mesh (seeded).
  t0 = Clock::now();
  auto enc = pipe.encode_mesh(fr.model_mesh, options.encode);
  const double t_encode = seconds_since(t0);

  // Edit the token set (the blocks observed: those the transformer has).
  auto& dit = pipe.transformer();
  EditParams params = options.params;
  const int nblocks = static_cast<int>(dit->blocks.size());
  std::vector<int> kept;
  for (int b : params.observed_blocks)
    if (b < nblocks) kept.push_back(b);
  params.observed_blocks = kept;
  sampling::RectifiedFlowScheduler sched(pipe.scheduler_config());
  out.query_points = enc.query_points;
  std::optional<TokenSet> override_set;
  if (options.editable_override) override_set = options.editable_override(enc);
  if (params.pin_mask_tokens) {
    params.pinned_selection = tokens_in_mask(job, fr, enc.query_points);
    VECSET_CHECK(!params.pinned_selection.empty(), ErrorCode::kInvalidInput,
                 "pin-mask-tokens: no token's query point projects inside the mask");
  }
  out.result = edit_latents(dit, sched, enc.latents, cond_S, cond_E, patch_mask, patch_mask, params,
                            override_set, progress);

  // Decode and return to the user's frame. With the source kept, only near the mask's frustum.
  t0 = Clock::now();
  geometry::ExtractOptions extract = options.extract;
  const bool in_region = params.keep_source.enabled && !options.decode_everywhere;
  if (in_region) extract.refine_where = decode_region(job, fr.to_user, params, extract);
  auto decoded = pipe.decode_to_mesh(out.result.latents, extract);
  VECSET_CHECK(
      !decoded.mesh.empty() || (in_region && decoded.first_level_surface), ErrorCode::kRuntime,
      "the edited latent decoded to an empty surface (no zero crossing in the decode box)");
  out.edited = geometry::transformed(decoded.mesh, fr.to_user);
  const double t_decode = seconds_since(t0);

  double t_keep = 0;
  if (params.keep_source.enabled) {
    t0 = Clock::now();
    out.kept_source = keep_source_in_view(pipe, job, enc, decoded.mesh, fr, params, extract);
    out.edited = out.kept_source->region_empty
                     ? job.mesh
                     : merge_parts(out.kept_source->kept, out.kept_source->added);
    t_keep = seconds_since(t0);
  }

  if (options.diagnostics) add_diagnostics(pipe, job, enc, fr, options.extract, out);

  out.report = edit_report(job, options, params, fr, pm, enc, decoded, out);
  // Where the decodes were refined: near the mask's frustum (decode_region) or everywhere.
  out.report["decode"]["refined"] = in_region ? "edit region" : "everywhere";
  out.report["seconds"] = {{"images", t_images},
                           {"encode", t_encode},
                           {"selection", out.report["edit"]["seconds"].value("selection", 0.0)},
                           {"repaint", out.report["edit"]["seconds"].value("repaint", 0.0)},
                           {"decode", t_decode},
                           {"keep_source", t_keep},
                           {"total", seconds_since(t_all)}};
  return out;
}

void write_edited_mesh(const EditOutput& out, const std::string& path,
                       const nlohmann::json& toy_world) {
  const auto* ks = out.kept_source ? &*out.kept_source : nullptr;
  const bool glb = fs::extension_lower(path) == ".glb";
  io::GlbWriteOptions options;
  options.toy_world = toy_world;
  if (glb && ks && !ks->region_empty && ks->kept.has_texture() && !ks->added.empty())
    // the kept part with its own UVs and texture, the added part with vertex colours
    io::write_glb_parts(path, {&ks->kept, &ks->added}, options);
  else if (glb)
    io::write_glb(path, out.edited, options);
  else
    io::write_mesh(path, out.edited);
}

void write_edit_outputs(const EditOutput& out, const EditJob& job, const std::string& mesh_path,
                        const std::string& report_path, const std::string& diagnostics_dir) {
  const std::vector<std::string> inputs{job.inputs.mesh_path, job.inputs.source_view_path,
                                        job.inputs.edited_view_path, job.inputs.mask_path};
  fs::check_not_input(mesh_path, inputs);
  if (!report_path.empty()) fs::check_not_input(report_path, inputs);
  nlohmann::json mark = io::toy_world_mark(job.inputs.mesh_path);
  if (!mark.is_null()) mark["edited"] = true;
  write_edited_mesh(out, mesh_path, mark);
  if (!diagnostics_dir.empty()) {
    fs::make_dirs(diagnostics_dir);
    if (!out.token_overlay.empty())
      write_png(fs::join(diagnostics_dir, "tokens.png"), out.token_overlay);
    if (!out.side_by_side.empty())
      write_png(fs::join(diagnostics_dir, "side_by_side.png"), out.side_by_side);
    if (!out.keep_overlay.empty())
      write_png(fs::join(diagnostics_dir, "kept_source.png"), out.keep_overlay);
    if (!out.editable_only.empty())
      io::write_glb(fs::join(diagnostics_dir, "editable_only.glb"), out.editable_only);
    if (!out.preserved_only.empty())
      io::write_glb(fs::join(diagnostics_dir, "preserved_only.glb"), out.preserved_only);
  }
  if (!report_path.empty()) fs::write_json_atomic(report_path, out.report);
}

}  // namespace vecset::edit
