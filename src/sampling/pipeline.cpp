#include "sampling/pipeline.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstring>
#include <optional>

#include "core/clock.h"
#include "core/cpu_features.h"
#include "core/error.h"
#include "core/log.h"
#include "core/threads.h"
#include "geometry/sample.h"

namespace vecset::sampling {

namespace {

// Independent sub-seeds of one user seed (splitmix64 finaliser over seed + stream constant).
uint64_t derive_seed(uint64_t seed, uint64_t stream) {
  uint64_t z = seed + 0x9E3779B97F4A7C15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

nlohmann::json vec3_json(const geometry::Vec3& v) {
  return {v.x(), v.y(), v.z()};
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Device and dtype.

torch::Device parse_device(const std::string& name) {
  const std::string n = lower(name);
  std::optional<torch::Device> device;
  try {
    device.emplace(n);
  } catch (const c10::Error&) {
    fail(ErrorCode::kUsage, "unknown device '", name, "' (expected cpu, cuda or cuda:N)");
  }
  if (device->is_cuda()) {
    VECSET_CHECK(torch::cuda::is_available(), ErrorCode::kUnsupported, "device '", name,
                 "': CUDA is not available (this LibTorch build or machine has no GPU)");
    const int64_t count = static_cast<int64_t>(torch::cuda::device_count());
    VECSET_CHECK(!device->has_index() || device->index() < count, ErrorCode::kUnsupported,
                 "device '", name, "': only ", count, " CUDA device(s) present");
  } else {
    VECSET_CHECK(device->is_cpu(), ErrorCode::kUnsupported, "device '", name,
                 "' is not supported (cpu or cuda)");
  }
  return *device;
}

torch::ScalarType parse_dtype(const std::string& name) {
  const std::string n = lower(name);
  if (n == "fp32" || n == "float32" || n == "float") return torch::kFloat32;
  if (n == "fp16" || n == "float16" || n == "half") return torch::kFloat16;
  if (n == "bf16" || n == "bfloat16") return torch::kBFloat16;
  fail(ErrorCode::kUsage, "unknown dtype '", name, "' (expected fp32, fp16 or bf16)");
}

torch::ScalarType auto_dtype(const torch::Device& device) {
  return device.is_cpu() && cpu_features().native_bf16() ? torch::kBFloat16 : torch::kFloat32;
}

torch::ScalarType parse_dtype(const std::string& name, const torch::Device& device) {
  return lower(name) == "auto" ? auto_dtype(device) : parse_dtype(name);
}

const char* dtype_label(torch::ScalarType dtype) {
  switch (dtype) {
    case torch::kFloat32:
      return "fp32";
    case torch::kFloat16:
      return "fp16";
    case torch::kBFloat16:
      return "bf16";
    default:
      return "other";
  }
}

void check_device_dtype(const torch::Device& device, torch::ScalarType dtype) {
  VECSET_CHECK(dtype == torch::kFloat32 || dtype == torch::kFloat16 || dtype == torch::kBFloat16,
               ErrorCode::kUsage, "pipeline dtype must be fp32, fp16 or bf16, got ",
               c10::toString(dtype));
  VECSET_CHECK(!(device.is_cpu() && dtype == torch::kFloat16), ErrorCode::kUnsupported,
               "fp16 runs on CUDA only; use fp32 (or bf16) on the CPU");
  VECSET_CHECK(!device.is_cuda() || torch::cuda::is_available(), ErrorCode::kUnsupported,
               "CUDA is not available (this LibTorch build or machine has no GPU)");
}

// ---------------------------------------------------------------------------------------------
// Frames.

FrameMode parse_frame_mode(const std::string& name) {
  const std::string n = lower(name);
  if (n == "auto") return FrameMode::kAuto;
  if (n == "bench") return FrameMode::kBench;
  if (n == "normalize" || n == "normalise") return FrameMode::kNormalize;
  if (n == "model" || n == "none") return FrameMode::kModel;
  fail(ErrorCode::kUsage, "unknown frame '", name, "' (expected auto, bench, normalize or model)");
}

const char* frame_mode_name(FrameMode mode) {
  switch (mode) {
    case FrameMode::kAuto:
      return "auto";
    case FrameMode::kBench:
      return "bench";
    case FrameMode::kNormalize:
      return "normalize";
    case FrameMode::kModel:
      return "model";
  }
  return "?";
}

nlohmann::json FrameChoice::to_json() const {
  nlohmann::json j;
  j["mode"] = frame_mode_name(mode);
  j["scale"] = to_model.scale;
  j["translation"] = vec3_json(to_model.translation);
  nlohmann::json r = nlohmann::json::array();
  for (int i = 0; i < 3; ++i)
    r.push_back({to_model.rotation(i, 0), to_model.rotation(i, 1), to_model.rotation(i, 2)});
  j["rotation"] = r;
  return j;
}

FrameChoice choose_frame(const geometry::Mesh& mesh, FrameMode mode, float bench_tolerance) {
  VECSET_CHECK(!mesh.vertices.empty(), ErrorCode::kInvalidInput,
               "cannot choose a frame for an empty mesh");
  FrameChoice c;
  const geometry::Bounds b = geometry::bounds(mesh);
  if (mode == FrameMode::kAuto) {
    const float lim = 0.5f + bench_tolerance;
    const bool inside = b.min.minCoeff() >= -lim && b.max.maxCoeff() <= lim;
    const bool spans = b.extent().maxCoeff() >= 0.5f;
    mode = inside && spans ? FrameMode::kBench : FrameMode::kNormalize;
  }
  c.mode = mode;
  switch (mode) {
    case FrameMode::kBench:
      c.to_model = geometry::bench_to_canonical();
      break;
    case FrameMode::kNormalize:
      c.to_model = geometry::normalize_bounds(b);
      break;
    default:
      c.to_model = geometry::identity_transform();
      break;
  }
  // Warn when the mapped mesh leaves the decode box (it would be clipped).
  geometry::Vec3 lo = c.to_model.apply(b.min), hi = c.to_model.apply(b.max);
  const float reach = std::max(lo.cwiseAbs().maxCoeff(), hi.cwiseAbs().maxCoeff());
  if (reach > geometry::kDecodeHalfExtent)
    log::warn("frame ", frame_mode_name(mode), ": the mesh reaches ", reach,
              " in the model frame, outside the decode box +-", geometry::kDecodeHalfExtent,
              "; parts beyond it are lost");
  return c;
}

std::vector<int> resolution_ladder(int finest) {
  VECSET_CHECK(finest >= 2, ErrorCode::kUsage, "resolution must be at least 2 cells, got ", finest);
  std::vector<int> ladder{finest};
  while (ladder.front() % 2 == 0 && ladder.front() / 2 >= 48)
    ladder.insert(ladder.begin(), ladder.front() / 2);
  return ladder;
}

nlohmann::json DecodeResult::to_json() const {
  nlohmann::json j;
  j["queries"] = queries;
  j["vertices"] = mesh.vertices.size();
  j["faces"] = mesh.faces.size();
  j["prepare_seconds"] = prepare_seconds;
  j["query_seconds"] = query_seconds;
  j["marching_seconds"] = marching_seconds;
  j["seconds"] = seconds;
  j["adaptive_kv"] = adaptive_kv;
  nlohmann::json lv = nlohmann::json::array();
  for (const auto& l : levels)
    lv.push_back({{"cells", l.cells}, {"queries", l.queries}, {"seconds", l.seconds}});
  j["levels"] = lv;
  return j;
}

// ---------------------------------------------------------------------------------------------
// Pipeline.

struct Pipeline::Components {
  model::TripoSGVAE vae{nullptr};
  model::TripoSGDiT dit{nullptr};
  model::Dinov2Model dino{nullptr};
  std::optional<model::BitImageProcessor> processor;
  std::optional<SchedulerConfig> scheduler;
  std::optional<int64_t> tokens;
};

Pipeline::Pipeline(const std::string& model_root, PipelineOptions options)
    : folder_(model_root), options_(options), c_(std::make_unique<Components>()) {
  check_device_dtype(options_.device, options_.dtype);
  VECSET_CHECK(options_.decode_chunk > 0, ErrorCode::kUsage, "decode chunk must be positive");
  if (options_.device.is_cpu() && options_.dtype == torch::kBFloat16) prefer_intra_op_threads();
  if (options_.preload) load_all();
}

Pipeline::~Pipeline() = default;

torch::TensorOptions Pipeline::tensor_options() const {
  return torch::TensorOptions().device(options_.device).dtype(options_.dtype);
}

void Pipeline::emit(const std::string& stage, long step, long total, double elapsed,
                    const std::string& detail) const {
  if (!progress_) return;
  ProgressEvent e;
  e.stage = stage;
  e.step = step;
  e.total = total;
  e.elapsed_s = elapsed;
  e.detail = detail;
  progress_(e);
}

model::TripoSGVAE& Pipeline::vae() {
  if (!c_->vae) {
    const auto t0 = Clock::now();
    emit("load", 0, 1, 0, model::kVae);
    c_->vae = model::load_vae(folder_, tensor_options());
    const double s = seconds_since(t0);
    log::info("loaded vae (", dtype_label(options_.dtype), ", ", options_.device.str(), ") in ", s,
              " s");
    emit("load", 1, 1, s, model::kVae);
  }
  return c_->vae;
}

model::TripoSGDiT& Pipeline::transformer() {
  if (!c_->dit) {
    const auto t0 = Clock::now();
    emit("load", 0, 1, 0, model::kTransformer);
    c_->dit = model::load_transformer(folder_, tensor_options());
    // Inference: the condition's cross-attention keys and values once per condition (the CFG
    // batch and the conditional-only batch of the analysis forwards).
    c_->dit->set_context_cache(2);
    const double s = seconds_since(t0);
    log::info("loaded transformer (", dtype_label(options_.dtype), ", ", options_.device.str(),
              ") in ", s, " s");
    emit("load", 1, 1, s, model::kTransformer);
  }
  return c_->dit;
}

model::Dinov2Model& Pipeline::image_encoder() {
  if (!c_->dino) {
    const auto t0 = Clock::now();
    emit("load", 0, 1, 0, model::kImageEncoderDinov2);
    c_->dino = model::load_image_encoder(folder_, tensor_options());
    const double s = seconds_since(t0);
    log::info("loaded image encoder (", dtype_label(options_.dtype), ", ", options_.device.str(),
              ") in ", s, " s");
    emit("load", 1, 1, s, model::kImageEncoderDinov2);
  }
  return c_->dino;
}

const model::BitImageProcessor& Pipeline::image_processor() {
  if (!c_->processor) {
    if (folder_.has(model::kFeatureExtractor)) {
      const std::string p = folder_.config_path(model::kFeatureExtractor);
      c_->processor.emplace(model::BitImageProcessorConfig::load(p));
    } else {
      log::warn("model folder ", folder_.root(), " has no ", model::kFeatureExtractor,
                "/: using the released preprocessing (shortest edge 256, crop 224)");
      c_->processor.emplace(model::BitImageProcessorConfig{});
    }
  }
  return *c_->processor;
}

const SchedulerConfig& Pipeline::scheduler_config() {
  if (!c_->scheduler) {
    if (folder_.has(model::kScheduler)) {
      c_->scheduler = SchedulerConfig::load(folder_.config_path(model::kScheduler));
    } else {
      log::warn("model folder ", folder_.root(), " has no ", model::kScheduler,
                "/: using the released scheduler (1000 steps, shift 1)");
      c_->scheduler = SchedulerConfig{};
    }
  }
  return *c_->scheduler;
}

int64_t Pipeline::default_tokens() {
  if (!c_->tokens) {
    const auto j = folder_.config(model::kVae);
    int64_t t = 2048;
    if (j.contains("num_tokens") && !j["num_tokens"].is_null())
      t = model::config_int(j, "num_tokens", folder_.config_path(model::kVae));
    VECSET_CHECK(t > 0, ErrorCode::kCorrupt, folder_.config_path(model::kVae),
                 ": num_tokens must be positive, got ", t);
    c_->tokens = t;
  }
  return *c_->tokens;
}

void Pipeline::load_all() {
  vae();
  transformer();
  image_encoder();
  image_processor();
  scheduler_config();
  default_tokens();
}

torch::Tensor Pipeline::encode_image(const Image& image) {
  VECSET_CHECK(!image.empty() && image.width > 0 && image.height > 0, ErrorCode::kInvalidInput,
               "encode_image: empty image (", image.width, "x", image.height, ")");
  VECSET_CHECK(image.channels >= 1 && image.channels <= 4 &&
                   image.data.size() == size_t(image.width) * image.height * image.channels,
               ErrorCode::kInvalidInput, "encode_image: inconsistent image (", image.width, "x",
               image.height, "x", image.channels, ", ", image.data.size(), " values)");
  const auto& proc = image_processor();
  auto& enc = image_encoder();
  const auto t0 = Clock::now();
  emit("encode_image", 0, 1, 0);
  torch::NoGradGuard no_grad;
  auto pixels = proc.preprocess(image).to(options_.device, options_.dtype);  // [1, 3, h, w]
  auto cond = enc->forward(pixels).to(torch::kFloat32);                      // [1, M, D]
  const double s = seconds_since(t0);
  log::info("encode_image: ", image.width, "x", image.height, " -> condition ", cond.sizes(),
            " in ", s, " s");
  emit("encode_image", 1, 1, s);
  return cond;
}

EncodedMesh Pipeline::encode_mesh(const geometry::Mesh& mesh, const EncodeOptions& options) {
  geometry::validate(mesh, "mesh");
  VECSET_CHECK(options.surface_points > 0, ErrorCode::kUsage,
               "encode_mesh: surface points must be positive, got ", options.surface_points);
  VECSET_CHECK(options.tokens >= 0, ErrorCode::kUsage,
               "encode_mesh: tokens must be positive (0: default), got ", options.tokens);
  auto& v = vae();
  const int64_t T = options.tokens > 0 ? options.tokens : default_tokens();
  const int64_t Np = options.surface_points;
  if (Np < 4 * T)
    log::warn("encode_mesh: ", Np, " surface points for ", T,
              " tokens; the FPS candidates are drawn with replacement (4 T = ", 4 * T, ")");
  EncodedMesh out;

  auto t0 = Clock::now();
  emit("sample_surface", 0, 1, 0);
  const auto samples = geometry::sample_surface(mesh, Np, options.seed);
  std::vector<float> flat = geometry::points_with_normals(samples);
  out.surface = torch::from_blob(flat.data(), {1, Np, 6}, torch::kFloat32).clone();
  out.sample_seconds = seconds_since(t0);
  emit("sample_surface", 1, 1, out.sample_seconds);

  torch::NoGradGuard no_grad;
  t0 = Clock::now();
  emit("select_queries", 0, 1, 0);
  // FPS on the float32 CPU copy (the same points the encoder sees, before any dtype cast).
  out.query_index = v->select_queries(out.surface, T, derive_seed(options.seed, 1)).to(torch::kCPU);
  out.query_points = out.surface.index_select(1, out.query_index[0]).narrow(2, 0, 3).contiguous();
  out.select_seconds = seconds_since(t0);
  emit("select_queries", 1, 1, out.select_seconds);

  t0 = Clock::now();
  emit("encode", 0, 1, 0);
  // Points stay float32 up to the VAE's Fourier embedding (which needs more than bf16's 8 bits).
  auto surface = out.surface.to(options_.device);
  auto posterior = v->encode(surface, out.query_index.to(options_.device));
  out.mean = posterior.mean.to(torch::kFloat32);
  out.logvar = posterior.logvar.to(torch::kFloat32);
  out.latents = options.latent == LatentChoice::kMean
                    ? out.mean
                    : posterior.sample(derive_seed(options.seed, 2)).to(torch::kFloat32);
  out.query_points = out.query_points.to(options_.device);
  out.query_index = out.query_index.to(options_.device);
  out.encode_seconds = seconds_since(t0);
  emit("encode", 1, 1, out.encode_seconds);
  log::info("encode_mesh: ", mesh.vertices.size(), " vertices, ", mesh.faces.size(), " faces -> ",
            Np, " surface points -> latents ", out.latents.sizes(), " (",
            options.latent == LatentChoice::kMean ? "posterior mean" : "posterior sample", ") in ",
            out.sample_seconds + out.select_seconds + out.encode_seconds, " s (sampling ",
            out.sample_seconds, " s, FPS ", out.select_seconds, " s, encoder ", out.encode_seconds,
            " s)");
  return out;
}

geometry::FieldFn Pipeline::make_field(const torch::Tensor& latents,
                                       std::shared_ptr<FieldStats> stats) {
  auto v = vae();  // a handle sharing the module
  const int64_t C = v->config().latent_channels;
  VECSET_CHECK(latents.defined() && latents.dim() == 3 && latents.size(0) == 1 &&
                   latents.size(1) > 0 && latents.size(2) == C,
               ErrorCode::kShape, "decode: expected latents [1, T, ", C, "], got ",
               latents.defined() ? latents.sizes() : at::IntArrayRef{});
  VECSET_CHECK(torch::isfinite(latents).all().item<bool>(), ErrorCode::kInvalidInput,
               "decode: latents contain NaN or Inf");
  if (!stats) stats = std::make_shared<FieldStats>();
  const auto t0 = Clock::now();
  auto cache = std::make_shared<model::DecoderCache>();
  {
    torch::NoGradGuard no_grad;
    *cache = v->prepare(latents.to(options_.device, options_.dtype));
  }
  stats->prepare_seconds += seconds_since(t0);
  const torch::Device device = options_.device;
  const int64_t chunk = options_.decode_chunk;
  const model::AdaptiveKv akv = options_.adaptive_kv;
  return [v, cache, stats, device, chunk, akv](const float* xyz, int64_t n, float* out) mutable {
    if (n <= 0) return;
    const auto t1 = Clock::now();
    torch::NoGradGuard no_grad;
    auto pts = torch::from_blob(const_cast<float*>(xyz), {1, n, 3}, torch::kFloat32).to(device);
    auto q = akv.keep > 0 ? v->query_adaptive(*cache, pts, akv) : v->query(*cache, pts, chunk);
    auto f = q.reshape({n}).to(torch::kCPU, torch::kFloat32).contiguous();
    std::memcpy(out, f.data_ptr<float>(), sizeof(float) * size_t(n));
    stats->queries += n;
    stats->seconds += seconds_since(t1);
  };
}

DecodeResult Pipeline::decode_to_mesh(const torch::Tensor& latents,
                                      const geometry::ExtractOptions& options) {
  const auto t0 = Clock::now();
  const long levels = static_cast<long>(options.resolutions.size());
  emit("decode", 0, levels, 0);
  auto stats = std::make_shared<FieldStats>();
  auto field = make_field(latents, stats);
  auto r = geometry::extract_mesh(field, options);
  DecodeResult d;
  d.mesh = std::move(r.mesh);
  d.queries = r.queries;
  d.levels = r.levels;
  d.prepare_seconds = stats->prepare_seconds;
  d.query_seconds = r.query_seconds;
  d.marching_seconds = r.marching_seconds;
  d.seconds = seconds_since(t0);
  d.adaptive_kv = options_.adaptive_kv.keep;
  d.first_level_surface = r.first_level_surface;
  std::string ladder;
  for (const auto& l : d.levels) ladder += (ladder.empty() ? "" : "->") + std::to_string(l.cells);
  log::info("decode: ladder ", ladder, ", ", d.queries, " SDF queries, ", d.mesh.vertices.size(),
            " vertices, ", d.mesh.faces.size(), " faces in ", d.seconds, " s (decoder stack ",
            d.prepare_seconds, " s, queries ", d.query_seconds, " s, marching ", d.marching_seconds,
            " s)");
  if (d.mesh.empty())
    log::warn("decode: the field has no surface inside [", options.bound_min, ", ",
              options.bound_max, "]^3; the mesh is empty");
  emit("decode", levels, levels, d.seconds);
  return d;
}

GenerateResult Pipeline::generate(const Image& image, const GenerateOptions& options) {
  VECSET_CHECK(options.steps >= 1, ErrorCode::kUsage, "generate: steps must be at least 1, got ",
               options.steps);
  VECSET_CHECK(options.tokens >= 0, ErrorCode::kUsage,
               "generate: tokens must be positive (0: default), got ", options.tokens);
  GenerateResult out;
  auto& dit = transformer();
  const auto& dc = dit->config();
  auto t0 = Clock::now();
  out.cond = encode_image(image);
  out.encode_image_seconds = seconds_since(t0);
  VECSET_CHECK(out.cond.size(2) == dc.cross_attention_dim, ErrorCode::kCorrupt,
               "the image encoder's width ", out.cond.size(2),
               " does not match the transformer's cross_attention_dim ", dc.cross_attention_dim,
               " (", folder_.root(), ")");
  if (options.decode) {
    const int64_t C = vae()->config().latent_channels;
    VECSET_CHECK(C == dc.in_channels, ErrorCode::kCorrupt, "the transformer's in_channels ",
                 dc.in_channels, " does not match the vae's latent_channels ", C, " (",
                 folder_.root(), ")");
  }

  SamplerOptions so;
  so.num_steps = options.steps;
  so.guidance_scale = options.guidance;
  so.seed = options.seed;
  so.num_tokens = options.tokens > 0 ? options.tokens : default_tokens();
  so.channels = dc.in_channels;
  const torch::ScalarType dtype = options_.dtype;
  auto model = dit;  // handle
  VelocityFn velocity = [model, dtype](const torch::Tensor& x, const torch::Tensor& t,
                                       const torch::Tensor& c) mutable {
    return model->forward(x.to(dtype), t, c.to(dtype));
  };
  FlowSampler sampler(velocity, RectifiedFlowScheduler(scheduler_config()));
  t0 = Clock::now();
  const long steps = options.steps;
  emit("sample", 0, steps, 0);
  StepCallback on_step = [&](StepState& st) {
    if (options.on_step) options.on_step(st);
    emit("sample", st.step + 1, st.num_steps, seconds_since(t0));
  };
  {
    torch::NoGradGuard no_grad;
    out.latents = sampler.sample(out.cond.to(dtype), so, {}, on_step).to(torch::kFloat32);
  }
  out.sample_seconds = seconds_since(t0);
  log::info("generate: ", options.steps, " steps, guidance ", options.guidance, ", seed ",
            options.seed, " -> latents ", out.latents.sizes(), " in ", out.sample_seconds, " s");
  if (options.decode) out.decoded = decode_to_mesh(out.latents, options.extract);
  return out;
}

}  // namespace vecset::sampling
