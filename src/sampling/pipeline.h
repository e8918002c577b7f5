// The TripoSG pipeline: a model folder's DiT, VAE, DINOv2 image encoder with its image processor
// and the rectified-flow scheduler, tied to the geometry layer.
//
//   Pipeline pipe(root, options)           components load on first use (or all with preload)
//   pipe.encode_image(image)               -> condition [1, M, D] (RGBA composited over white)
//   pipe.encode_mesh(mesh, options)        mesh in the MODEL frame -> latents [1, T, C] and the
//                                          query point [1, T, 3] of each token (FPS order)
//   pipe.decode_to_mesh(latents, extract)  -> mesh in the model frame, SDF query count, seconds
//   pipe.generate(image, options)          image -> latents (sampler) -> mesh
//   pipe.make_field(latents)               the decoder as a geometry::FieldFn (positive inside)
//
// Frames: the model frame is TripoSG's canonical one (+Y up, front +Z, geometry inside the decode
// box [-1.005, 1.005]^3). choose_frame() picks the map from a user's mesh into it (the benchmark's
// x2 for meshes normalised to [-0.5, 0.5]^3, else a bounding-box normalisation), and
// FrameChoice::to_model.inverse() maps results back to the user's frame.
//
// Dtypes: latents, query points and conditions cross this API in float32 on the pipeline's
// device. Inside, the modules run in the pipeline dtype with the reference's fp32 islands
// (FP32LayerNorm, RMS statistics, the timestep sinusoid and the scheduler step are computed in
// float32 by the modules and the scheduler); the sampler keeps the latent state in float32 between
// steps; field values are returned in float32.
//
// Randomness: every draw is seeded. encode_mesh derives three streams from one seed (surface
// sampling, the random FPS candidate subset, the posterior sample); generate draws its initial
// noise on the CPU from `seed`. Same inputs and seed -> identical latents and mesh (on one device
// and thread count; CPU float32 reductions may depend on the number of threads).
//
// Thread safety: none; use one Pipeline per thread or guard it.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/image.h"
#include "geometry/extract.h"
#include "geometry/frame.h"
#include "geometry/mesh.h"
#include "model/checkpoint.h"
#include "model/image_processor.h"
#include "sampling/sampler.h"
#include "sampling/scheduler.h"

namespace vecset::sampling {

// ---------------------------------------------------------------------------------------------
// Device and dtype.

struct PipelineOptions {
  torch::Device device = torch::kCPU;
  torch::ScalarType dtype = torch::kFloat32;  // kFloat32, kFloat16 (CUDA only), kBFloat16
  bool preload = false;                       // load every component in the constructor
  int64_t decode_chunk = 50000;               // query points per VAE decoder call (reference)
  model::AdaptiveKv adaptive_kv;  // FlashVDM's adaptive KV selection in the decoder (keep 0: off)
};

// "cpu", "cuda", "cuda:1". Throws kUsage for a malformed name and kUnsupported when CUDA is asked
// for and not available.
torch::Device parse_device(const std::string& name);
// "fp32"/"float32", "fp16"/"float16"/"half", "bf16"/"bfloat16". Throws kUsage otherwise.
torch::ScalarType parse_dtype(const std::string& name);
// "auto": bf16 on a CPU with native bf16 (AVX512-BF16 or AMX), fp32 on other CPUs and on CUDA.
torch::ScalarType auto_dtype(const torch::Device& device);
torch::ScalarType parse_dtype(const std::string& name, const torch::Device& device);  // + "auto"
const char* dtype_label(torch::ScalarType dtype);  // "fp32", "fp16", "bf16"
// Throws kUnsupported for a combination this build cannot run (fp16 on the CPU).
void check_device_dtype(const torch::Device& device, torch::ScalarType dtype);

// ---------------------------------------------------------------------------------------------
// Progress.

struct ProgressEvent {
  std::string stage;  // "load", "encode_image", "sample_surface", "select_queries", "encode",
                      // "sample", "decode"
  long step = 0;      // done so far (0 when a stage starts)
  long total = 0;     // steps of the stage
  double elapsed_s = 0;
  std::string detail;  // e.g. the component being loaded
};
using ProgressFn = std::function<void(const ProgressEvent&)>;

// ---------------------------------------------------------------------------------------------
// Frames.

enum class FrameMode {
  kAuto,       // kBench when the mesh fits [-0.5, 0.5]^3 (with tolerance) and spans at least half
               // of it, else kNormalize
  kBench,      // x2 (geometry::bench_to_canonical): Edit3D-Bench / VecSet-Edit convention
  kNormalize,  // centre the bounding box, largest extent to 2 * 0.95 (geometry::normalize_mesh)
  kModel,      // identity: the mesh is already in the model frame
};

// "auto", "bench", "normalize" (or "normalise"), "model". Throws kUsage otherwise.
FrameMode parse_frame_mode(const std::string& name);
const char* frame_mode_name(FrameMode mode);

struct FrameChoice {
  FrameMode mode = FrameMode::kModel;  // the resolved mode (never kAuto)
  geometry::Similarity to_model;       // user frame -> model frame
  geometry::Similarity to_user() const { return to_model.inverse(); }
  nlohmann::json to_json() const;  // mode, scale, translation, rotation
};

// Resolves `mode` for `mesh` (in the user's frame). `bench_tolerance` widens the [-0.5, 0.5]^3
// test of kAuto. Throws kInvalidInput for an empty mesh.
FrameChoice choose_frame(const geometry::Mesh& mesh, FrameMode mode = FrameMode::kAuto,
                         float bench_tolerance = 0.02f);

// Resolution ladder with `finest` cells at the last level: halve while the count is even and the
// half is at least 48 (504 -> 63, 126, 252, 504; 256 -> 64, 128, 256; 64 -> 64). Throws kUsage
// for finest < 2.
std::vector<int> resolution_ladder(int finest);

// ---------------------------------------------------------------------------------------------
// Results and options.

enum class LatentChoice {
  kMean,    // posterior mean (deterministic given the query points)
  kSample,  // mean + std * eps with eps seeded (VecSet-Edit draws a sample)
};

struct EncodeOptions {
  int64_t surface_points = 204800;  // area-weighted surface samples with face normals
  int64_t tokens = 0;               // 0: vae/config.json "num_tokens" when present, else 2048
  uint64_t seed = 42;
  LatentChoice latent = LatentChoice::kMean;
};

struct EncodedMesh {
  torch::Tensor latents;       // [1, T, C] float32
  torch::Tensor mean;          // [1, T, C] float32 posterior mean
  torch::Tensor logvar;        // [1, T, C] float32 (clamped to [-30, 20])
  torch::Tensor query_points;  // [1, T, 3] float32, model frame, token order (FPS order)
  torch::Tensor query_index;   // [1, T] int64 into the surface samples
  torch::Tensor surface;       // [1, Np, 6] float32 CPU: xyz, unit face normal
  double sample_seconds = 0;   // surface sampling
  double select_seconds = 0;   // random subset + FPS
  double encode_seconds = 0;   // VAE encoder
};

struct FieldStats {
  int64_t queries = 0;
  double seconds = 0;          // inside the field calls
  double prepare_seconds = 0;  // decoder self-attention stack
};

struct DecodeResult {
  geometry::Mesh mesh;  // model frame
  int64_t queries = 0;  // decoder field evaluations
  std::vector<geometry::ExtractLevel> levels;
  double prepare_seconds = 0;  // decoder self-attention stack (once per latent)
  double query_seconds = 0;    // inside the field
  double marching_seconds = 0;
  double seconds = 0;                // total
  double adaptive_kv = 0;            // the decoder's adaptive KV share (0: full attention)
  bool first_level_surface = false;  // ExtractResult::first_level_surface
  nlohmann::json to_json() const;    // the numbers above and the mesh size
};

struct GenerateOptions {
  int steps = 50;
  double guidance = 7.0;  // <= 1 disables classifier-free guidance
  uint64_t seed = 42;
  int64_t tokens = 0;  // 0: as in EncodeOptions
  geometry::ExtractOptions extract;
  bool decode = true;    // false: latents only
  StepCallback on_step;  // forwarded to the sampler (may replace the latents)
};

struct GenerateResult {
  torch::Tensor cond;     // [1, M, D] float32
  torch::Tensor latents;  // [1, T, C] float32
  DecodeResult decoded;   // empty mesh when options.decode is false
  double encode_image_seconds = 0;
  double sample_seconds = 0;
};

// ---------------------------------------------------------------------------------------------

class Pipeline {
 public:
  // Opens the folder (kNotFound when it is not one); the components load on first use unless
  // options.preload. Throws kUnsupported for a device/dtype this build cannot run.
  explicit Pipeline(const std::string& model_root, PipelineOptions options = {});
  ~Pipeline();
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  const model::ModelFolder& folder() const { return folder_; }
  const PipelineOptions& options() const { return options_; }
  torch::TensorOptions tensor_options() const;  // device + dtype of the modules
  void set_progress(ProgressFn fn) { progress_ = std::move(fn); }

  // The components (loaded on first call; kNotFound / kCorrupt from the folder).
  model::TripoSGVAE& vae();
  model::TripoSGDiT& transformer();
  model::Dinov2Model& image_encoder();
  const model::BitImageProcessor& image_processor();
  const SchedulerConfig& scheduler_config();
  // Latent tokens per shape: vae/config.json "num_tokens" when present, else 2048.
  int64_t default_tokens();
  void load_all();

  // [1, M, D] float32 image condition (DINOv2 last_hidden_state of the processed image).
  // Throws kInvalidInput for an empty image.
  torch::Tensor encode_image(const Image& image);

  // `mesh` is in the model frame (see choose_frame). Throws kInvalidInput for an empty mesh or
  // one of zero area, kUsage for non-positive counts.
  EncodedMesh encode_mesh(const geometry::Mesh& mesh, const EncodeOptions& options = {});

  // The decoder field of `latents` [1, T, C] (any float dtype; moved to the device), positive
  // inside. The field owns the decoder cache (prepared here, once); it stays valid while this
  // Pipeline lives. `stats`, when given, accumulates the points evaluated and the time spent.
  geometry::FieldFn make_field(const torch::Tensor& latents,
                               std::shared_ptr<FieldStats> stats = nullptr);

  // Marching cubes over the decoder field, coarse to fine by default (options.resolutions).
  DecodeResult decode_to_mesh(const torch::Tensor& latents,
                              const geometry::ExtractOptions& options = {});

  // Image-to-3D: encode_image, the CFG sampling loop (noise from options.seed), decode_to_mesh.
  GenerateResult generate(const Image& image, const GenerateOptions& options = {});

 private:
  void emit(const std::string& stage, long step, long total, double elapsed,
            const std::string& detail = "") const;

  model::ModelFolder folder_;
  PipelineOptions options_;
  ProgressFn progress_;
  struct Components;
  std::unique_ptr<Components> c_;
};

}  // namespace vecset::sampling
