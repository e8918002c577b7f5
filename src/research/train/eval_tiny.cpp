#include "train/eval_tiny.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include "core/clock.h"
#include "core/error.h"
#include "core/log.h"
#include "edit/attention_stats.h"
#include "geometry/extract.h"
#include "geometry/frame.h"
#include "geometry/metrics.h"
#include "model/checkpoint.h"
#include "model/image_processor.h"
#include "sampling/sampler.h"
#include "sampling/scheduler.h"
#include "toy/mesher.h"
#include "toy/rng.h"
#include "toy/samples.h"
#include "toy/view.h"
#include "toy/world.h"
#include "train/dit_train.h"
#include "train/image_tokens.h"
#include "train/toy_data.h"
#include "train/vae_train.h"

namespace vecset::train {

nlohmann::json TinyEvalOptions::to_json() const {
  return {{"seed_base", seed_base},
          {"count", count},
          {"steps", steps},
          {"guidance", guidance},
          {"sample_seed", sample_seed},
          {"ladder", ladder},
          {"truth_resolution", truth_resolution},
          {"num_tokens", num_tokens},
          {"surface_points", surface_points},
          {"floor_truncation", floor_truncation},
          {"sampling", sampling},
          {"locality_sigmas", locality_sigmas},
          {"max_yaw_deg", max_yaw_deg},
          {"min_tilt_deg", min_tilt_deg},
          {"max_tilt_deg", max_tilt_deg},
          {"azimuth_buckets", azimuth_buckets},
          {"adaptive_kv", adaptive_kv}};
}

namespace {

geometry::ExtractOptions extract_options(const std::vector<int>& ladder) {
  geometry::ExtractOptions eo;
  eo.resolutions = ladder;
  eo.band = 0.95f;
  eo.batch = 32768;
  return eo;
}

geometry::Mesh to_bench(const geometry::Mesh& m) {
  return geometry::transformed(m, geometry::bench_to_canonical().inverse());
}

double chamfer_or_nan(const geometry::Mesh& truth_b, const geometry::Mesh& pred_b, uint64_t seed) {
  if (pred_b.faces.empty() || truth_b.faces.empty()) return NAN;
  geometry::BenchChamferOptions co;
  co.seed = seed;
  return geometry::bench_chamfer(truth_b, pred_b, nullptr, co).chamfer;
}

struct Summary {
  double mean = NAN, median = NAN;
  int valid = 0, failed = 0;
  nlohmann::json to_json() const {
    return {{"mean", mean}, {"median", median}, {"valid", valid}, {"failed", failed}};
  }
};

Summary summarise(const std::vector<double>& v) {
  Summary s;
  std::vector<double> ok;
  for (double x : v)
    if (std::isfinite(x)) ok.push_back(x);
  s.valid = static_cast<int>(ok.size());
  s.failed = static_cast<int>(v.size() - ok.size());
  if (ok.empty()) return s;
  s.mean = std::accumulate(ok.begin(), ok.end(), 0.0) / double(ok.size());
  std::sort(ok.begin(), ok.end());
  const size_t n = ok.size();
  s.median = n % 2 ? ok[n / 2] : 0.5 * (ok[n / 2 - 1] + ok[n / 2]);
  return s;
}

// Collects the argmax image patch per latent token for every cross-attention tap: of the head
// mean (what Token Seeding reads) and of each head.
class TopPatchObserver : public model::AttentionObserver {
 public:
  TopPatchObserver() { cond_batch_index = -1; }
  void observe(const model::AttentionTap& tap) override {
    if (tap.kind != model::AttentionKind::kCross || tap.site != model::AttentionSite::kTransformer)
      return;
    auto A = edit::cross_probs_mean(tap);  // [N, P]
    top[tap.block] = A.argmax(1);
    auto per_head = model::attention_probs(tap)[0];                    // [H, 1 + N, 1 + P]
    top_head[tap.block] = per_head.slice(1, 1).slice(2, 1).argmax(2);  // [H, N]
  }
  std::map<int, torch::Tensor> top;
  std::map<int, torch::Tensor> top_head;
};

}  // namespace

geometry::Mesh decode_mesh(model::TripoSGVAEImpl& vae, const torch::Tensor& latent,
                           const std::vector<int>& ladder, const model::AdaptiveKv& kv) {
  torch::NoGradGuard no_grad;
  auto cache = vae.prepare(latent);
  geometry::FieldFn field = [&](const float* xyz, int64_t n, float* out) {
    auto pts = torch::from_blob(const_cast<float*>(xyz), {1, n, 3}, torch::kFloat32);
    auto q = kv.keep > 0 ? vae.query_adaptive(cache, pts, kv) : vae.query(cache, pts, 32768);
    auto v = q.reshape({n}).contiguous();
    std::memcpy(out, v.data_ptr<float>(), sizeof(float) * n);
  };
  return geometry::extract_mesh(field, extract_options(ladder)).mesh;
}

nlohmann::json evaluate_tiny(const std::string& model_dir, const TinyEvalOptions& o, Image* sheet) {
  torch::NoGradGuard no_grad;
  VECSET_CHECK(o.count >= 2, ErrorCode::kUsage, "eval tiny: --count must be at least 2");
  if (o.seed_base < toy::kEvalSeedBase)
    log::warn("eval tiny: seed base ", o.seed_base,
              " is below the held-out range (>= ", toy::kEvalSeedBase,
              "): these shapes may have been trained on");
  const auto t_start = std::chrono::steady_clock::now();
  model::ModelFolder folder(model_dir);
  auto vae = model::load_vae(folder);
  const bool gen = o.generation && folder.has(model::kTransformer);
  model::TripoSGDiT dit{nullptr};
  model::Dinov2Model encoder{nullptr};
  model::BitImageProcessorConfig proc_config;
  sampling::SchedulerConfig sched_config;
  int image_size = 64;
  if (gen) {
    dit = model::load_transformer(folder);
    encoder = model::load_image_encoder(folder);
    proc_config =
        model::BitImageProcessorConfig::load(folder.config_path(model::kFeatureExtractor));
    sched_config = sampling::SchedulerConfig::load(folder.config_path(model::kScheduler));
    image_size = static_cast<int>(encoder->config().image_size);
  }
  model::BitImageProcessor processor(proc_config);
  const int64_t C = vae->config().latent_channels;

  ToyDataOptions dopt;
  dopt.surface_points = 4096;
  dopt.near_points = 0;
  dopt.uniform_points = 0;
  dopt.image_size = image_size;
  dopt.max_yaw_deg = o.max_yaw_deg;
  dopt.min_tilt_deg = o.min_tilt_deg;
  dopt.max_tilt_deg = o.max_tilt_deg;
  const toy::WorldOptions world = dopt.world();
  // The view azimuth of each shape (the turn Ry(yaw) is the view from azimuth -yaw) in
  // [0, 360), and its bucket.
  const int buckets = std::max(1, o.azimuth_buckets);
  auto view_azimuth = [](const toy::Shape& s) {
    const double a = std::fmod(-double(s.yaw_deg), 360.0);
    return a < 0 ? a + 360.0 : a;
  };
  std::vector<int> bucket_of(o.count, 0);

  nlohmann::json per_shape = nlohmann::json::array();
  std::vector<double> vae_cd, gen_cd, floor_cd, akv_cd, akv_to_full;
  double full_seconds = 0, akv_seconds = 0;
  std::vector<geometry::Mesh> truth_b(o.count), gen_b(o.count);
  std::vector<Image> cells;
  // Locality accumulators: per sigma, per block.
  std::map<double, std::map<int, std::array<double, 3>>> loc;  // hits, shuffled hits, tokens
  std::map<int, std::array<double, 2>> loc_head;  // per head over sigmas and blocks: hits, tokens
  double chance_sum = 0, chance_n = 0;
  std::vector<torch::Tensor> gap_latents, gap_pixels;  // encoded latents and images, for the gaps
  toy::View front, side;
  front.width = front.height = o.sheet_cell;
  side = front;
  side.azimuth_deg = 35.f;
  side.elevation_deg = 20.f;
  side.ortho_half = 1.15f;
  log::Progress progress("eval tiny", o.count, 0.0);
  for (int i = 0; i < o.count; ++i) {
    const uint64_t seed = o.seed_base + static_cast<uint64_t>(i);
    const toy::Shape shape = toy::generate_shape(seed, world);
    ToyData d = sample_toy_shapes(seed, 1, dopt);
    bucket_of[i] = std::min(buckets - 1, int(view_azimuth(shape) / (360.0 / buckets)));
    toy::MeshOptions mo;
    mo.resolution = o.truth_resolution;
    const geometry::Mesh truth = toy::mesh_shape(shape, mo);
    truth_b[i] = to_bench(truth);
    nlohmann::json entry{{"seed", seed},
                         {"family", shape.family},
                         {"view_azimuth_deg", view_azimuth(shape)},
                         {"view_elevation_deg", shape.tilt_deg},
                         {"azimuth_bucket", bucket_of[i]}};

    // VAE round trip.
    torch::Tensor qpts;
    auto post = encode_shapes(*vae, d, {0}, o.surface_points, o.num_tokens, seed, &qpts);
    auto t_decode = std::chrono::steady_clock::now();
    const geometry::Mesh recon = decode_mesh(*vae, post.mean, o.ladder);
    full_seconds += seconds_since(t_decode);
    const double cd_vae = chamfer_or_nan(truth_b[i], to_bench(recon), seed);
    vae_cd.push_back(cd_vae);
    entry["vae_roundtrip_chamfer"] = cd_vae;
    if (o.adaptive_kv > 0) {
      model::AdaptiveKv kv;
      kv.keep = o.adaptive_kv;
      t_decode = std::chrono::steady_clock::now();
      const geometry::Mesh approx = decode_mesh(*vae, post.mean, o.ladder, kv);
      akv_seconds += seconds_since(t_decode);
      akv_cd.push_back(chamfer_or_nan(truth_b[i], to_bench(approx), seed));
      akv_to_full.push_back(chamfer_or_nan(to_bench(recon), to_bench(approx), seed + 1));
      entry["adaptive_kv_roundtrip_chamfer"] = akv_cd.back();
      entry["adaptive_kv_chamfer_to_full"] = akv_to_full.back();
    }

    // Extraction floor: the analytic truncated field.
    {
      geometry::FieldFn field = [&](const float* xyz, int64_t n, float* out) {
        for (int64_t k = 0; k < n; ++k) {
          const float s = shape.sdf(toy::Vec3(xyz[3 * k], xyz[3 * k + 1], xyz[3 * k + 2]));
          out[k] = std::clamp(-s / float(o.floor_truncation), -1.f, 1.f);
        }
      };
      const auto m = geometry::extract_mesh(field, extract_options(o.ladder)).mesh;
      const double cd = chamfer_or_nan(truth_b[i], to_bench(m), seed);
      floor_cd.push_back(cd);
      entry["extraction_floor_chamfer"] = cd;
    }

    geometry::Mesh generated;
    if (gen) {
      Image img(image_size, image_size, 3);
      auto u8 = d.images[0].to(torch::kFloat32).div(255.f).contiguous();
      std::memcpy(img.data.data(), u8.data_ptr<float>(), img.data.size() * sizeof(float));
      auto pix = processor.preprocess(img);  // [1, 3, h, w]
      auto cond = encoder->forward(pix);     // [1, 1 + P, D]
      gap_latents.push_back(post.mean);
      gap_pixels.push_back(pix);
      if (o.sampling) {
        sampling::VelocityFn fn = [&](const torch::Tensor& x, const torch::Tensor& t,
                                      const torch::Tensor& c) { return dit->forward(x, t, c); };
        sampling::FlowSampler sampler(fn, sampling::RectifiedFlowScheduler(sched_config));
        sampling::SamplerOptions so;
        so.num_steps = o.steps;
        so.guidance_scale = o.guidance;
        so.seed = toy::mix_seed(o.sample_seed, seed);
        so.num_tokens = o.num_tokens;
        so.channels = C;
        auto latents = sampler.sample(cond, so);
        generated = decode_mesh(*vae, latents, o.ladder);
        gen_b[i] = to_bench(generated);
        const double cd = chamfer_or_nan(truth_b[i], gen_b[i], seed);
        gen_cd.push_back(cd);
        entry["image_to_3d_chamfer"] = cd;
      }

      if (o.locality) {
        // Projections of the tokens' query points onto the processed image's patch grid.
        const auto geo = processor.geometry(image_size, image_size);
        const int p = static_cast<int>(encoder->config().patch_size);
        const int gw = geo.out_w / p, gh = geo.out_h / p;
        const int64_t T = qpts.size(1);
        auto cells_t = patch_cells(project_to_patches(qpts[0], geo, image_size, p), gw, gh)
                           .contiguous();  // [T, 2] (column, row)
        const int64_t* cp = cells_t.data_ptr<int64_t>();
        std::vector<int> prow(T), pcol(T);
        for (int64_t k = 0; k < T; ++k) {
          pcol[k] = static_cast<int>(cp[2 * k]);
          prow[k] = static_cast<int>(cp[2 * k + 1]);
          int cells_near = 0;
          for (int dr = -1; dr <= 1; ++dr)
            for (int dc = -1; dc <= 1; ++dc) {
              const int r = prow[k] + dr, c = pcol[k] + dc;
              cells_near += r >= 0 && r < gh && c >= 0 && c < gw;
            }
          chance_sum += double(cells_near) / double(gw * gh);
          chance_n += 1;
        }
        toy::Rng rng(toy::mix_seed(seed, 31));
        std::vector<int> perm(T);
        std::iota(perm.begin(), perm.end(), 0);
        for (int64_t k = T - 1; k > 0; --k) std::swap(perm[k], perm[rng.index(int(k + 1))]);
        // Whether image patch `cell` (row-major) lies within one patch (Chebyshev) of the
        // projection of token j.
        auto near = [&](int64_t cell, int64_t j) {
          const int r = int(cell / gw), c = int(cell % gw);
          return std::max(std::abs(r - prow[j]), std::abs(c - pcol[j])) <= 1;
        };
        for (double sigma : o.locality_sigmas) {
          auto g = at::detail::createCPUGenerator(toy::mix_seed(seed, uint64_t(sigma * 1000)));
          auto eps = torch::randn(post.mean.sizes(), g);
          auto xt = (1 - sigma) * post.mean + sigma * eps;
          TopPatchObserver obs;
          dit->forward(xt, torch::full({1}, sigma * 1000.0), cond, &obs);
          for (auto& [block, top] : obs.top) {
            auto t = top.contiguous();
            const int64_t* tp = t.data_ptr<int64_t>();
            auto& a = loc[sigma][block];
            for (int64_t k = 0; k < T; ++k) {
              a[0] += near(tp[k], k);
              a[1] += near(tp[k], perm[k]);
              a[2] += 1;
            }
          }
          for (auto& [block, top] : obs.top_head) {
            auto t = top.contiguous();  // [H, T]
            const int64_t H = t.size(0);
            const int64_t* tp = t.data_ptr<int64_t>();
            for (int64_t h = 0; h < H; ++h) {
              auto& a = loc_head[int(h)];
              for (int64_t k = 0; k < T; ++k) {
                a[0] += near(tp[h * T + k], k);
                a[1] += 1;
              }
            }
          }
        }
      }
    }
    per_shape.push_back(entry);

    if (sheet && i < o.sheet_count) {
      auto paint = [](geometry::Mesh m) {
        m.colors.clear();
        m.base_color = Eigen::Vector4f(0.55f, 0.7f, 0.9f, 1.f);
        return m;
      };
      Image input(image_size, image_size, 3);
      {
        auto u8 = d.images[0].to(torch::kFloat32).div(255.f).contiguous();
        std::memcpy(input.data.data(), u8.data_ptr<float>(), input.data.size() * sizeof(float));
      }
      const int up = std::max(1, o.sheet_cell / image_size);
      std::vector<Image> row{toy::upscale_nearest(input, up), toy::render_view(truth, side)};
      Image blank(o.sheet_cell, o.sheet_cell, 3, 0.92f);
      row.push_back(recon.faces.empty() ? blank : toy::render_view(paint(recon), side));
      if (gen) {
        row.push_back(generated.faces.empty() ? blank : toy::render_view(paint(generated), front));
        row.push_back(generated.faces.empty() ? blank : toy::render_view(paint(generated), side));
      }
      cells.push_back(hstack(row, 1.f));
    }
    char buf[160];
    std::snprintf(buf, sizeof(buf), "%s vae %.4f gen %.4f", shape.family.c_str(), cd_vae,
                  gen_cd.empty() ? NAN : gen_cd.back());
    progress.step(i + 1, buf);
  }

  nlohmann::json out;
  out["model"] = model_dir;
  out["options"] = o.to_json();
  const Summary sv = summarise(vae_cd), sf = summarise(floor_cd);
  out["vae_roundtrip_chamfer"] = sv.mean;
  out["vae_roundtrip"] = sv.to_json();
  out["extraction_floor_chamfer"] = sf.mean;
  if (o.adaptive_kv > 0) {
    const Summary sa = summarise(akv_cd), st = summarise(akv_to_full);
    // The finest level's cell in the bench frame (half the model frame), for scale.
    const double cell = (2.01 / double(o.ladder.back())) / 2.0;
    out["adaptive_kv"] = {
        {"keep", o.adaptive_kv},
        {"roundtrip_chamfer", sa.to_json()},
        {"chamfer_to_full", st.to_json()},
        {"max_chamfer_to_full",
         akv_to_full.empty() ? NAN : *std::max_element(akv_to_full.begin(), akv_to_full.end())},
        {"finest_cell_bench", cell},
        {"decode_seconds_full", full_seconds},
        {"decode_seconds_adaptive", akv_seconds}};
  }
  std::vector<double> truth_pair;
  for (int i = 0; i < o.count; ++i)
    truth_pair.push_back(chamfer_or_nan(truth_b[i], truth_b[(i + 1) % o.count], 7000 + i));
  out["truth_pair_chamfer"] = summarise(truth_pair).mean;
  nlohmann::json bars;
  bars["vae_roundtrip_goal_0.008"] = sv.mean <= 0.008;
  bars["vae_roundtrip_must_0.02"] = sv.mean <= 0.02 && sv.failed == 0;
  if (gen) {
    std::vector<double> shuffled;
    for (int i = 0; i < o.count && o.sampling; ++i)
      shuffled.push_back(chamfer_or_nan(truth_b[(i + 1) % o.count], gen_b[i], 9000 + i));
    const Summary sg = summarise(gen_cd), ss = summarise(shuffled);
    if (o.sampling) {
      out["image_to_3d_chamfer"] = sg.mean;
      out["image_to_3d"] = sg.to_json();
      out["shuffled_pair_chamfer"] = ss.mean;
      out["image_to_3d_over_shuffled"] = sg.mean / ss.mean;
      bars["image_to_3d_goal_0.02"] = sg.mean <= 0.02;
      bars["image_to_3d_must_0.04"] = sg.mean <= 0.04 && sg.failed == 0;
      bars["image_to_3d_under_half_shuffled"] = sg.mean < 0.5 * ss.mean;
      if (o.max_yaw_deg >= 90.f && buckets > 1) {
        // Per view-azimuth bucket: the shapes' image-to-3D and VAE figures.
        nlohmann::json per = nlohmann::json::array();
        double worst = 0;
        for (int b = 0; b < buckets; ++b) {
          std::vector<double> g, v;
          for (int i = 0; i < o.count; ++i)
            if (bucket_of[i] == b) {
              g.push_back(per_shape[i].value("image_to_3d_chamfer", NAN));
              v.push_back(vae_cd[i]);
            }
          const Summary bg = summarise(g), bv = summarise(v);
          per.push_back({{"from_deg", b * 360.0 / buckets},
                         {"to_deg", (b + 1) * 360.0 / buckets},
                         {"shapes", g.size()},
                         {"image_to_3d_chamfer", bg.mean},
                         {"vae_roundtrip_chamfer", bv.mean}});
          if (!g.empty()) worst = std::max(worst, bg.mean);
        }
        out["azimuth_buckets"] = per;
        out["image_to_3d_worst_bucket"] = worst;
        bars["image_to_3d_each_bucket_0.04"] = worst <= 0.04;
      }
    }
    if (o.locality && chance_n > 0) {
      nlohmann::json lj;
      lj["chance"] = chance_sum / chance_n;
      lj["radius_patches"] = 1;
      nlohmann::json per = nlohmann::json::object();
      double best = 0, mean_all = 0, shuf_all = 0;
      int n_all = 0;
      for (auto& [sigma, blocks] : loc) {
        nlohmann::json bj = nlohmann::json::object();
        for (auto& [block, a] : blocks) {
          const double hit = a[0] / a[2], sh = a[1] / a[2];
          bj[std::to_string(block)] = {{"hit", hit}, {"shuffled", sh}};
          best = std::max(best, hit);
          mean_all += hit;
          shuf_all += sh;
          ++n_all;
        }
        char key[32];
        std::snprintf(key, sizeof(key), "sigma_%.2f", sigma);
        per[key] = bj;
      }
      lj["per_sigma_block"] = per;
      lj["mean_hit"] = n_all ? mean_all / n_all : NAN;
      lj["mean_shuffled"] = n_all ? shuf_all / n_all : NAN;
      lj["best_block_hit"] = best;
      nlohmann::json heads = nlohmann::json::object();
      for (auto& [h, a] : loc_head) heads[std::to_string(h)] = a[0] / a[1];
      lj["per_head_hit"] = heads;  // each head's own argmax, mean over sigmas and blocks
      out["token_locality"] = lj;
    }
    if (gap_latents.size() >= 2) {
      // The conditioning gaps of the trainer (train/dit_train.h) on these held-out shapes.
      const auto g = condition_gaps(*dit, *encoder, torch::cat(gap_latents, 0),
                                    torch::cat(gap_pixels, 0), {0.5, 0.7}, o.sample_seed + 11);
      out["condition_gaps"] = g.to_json();
    }
  }
  out["bars"] = bars;
  out["shapes"] = per_shape;
  out["seconds"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  if (sheet && !cells.empty()) {
    std::vector<Image> rows, row;
    for (size_t k = 0; k < cells.size(); ++k) {
      row.push_back(cells[k]);
      if (row.size() == 2 || k + 1 == cells.size()) {
        rows.push_back(hstack(row, 0.8f));
        row.clear();
      }
    }
    *sheet = vstack(rows, 0.8f);
  }
  return out;
}

}  // namespace vecset::train
