// vecset roundtrip: encode a mesh through the TripoSG VAE and decode it again, in the input's
// frame (the mesh is mapped into the model frame and the result mapped back exactly).
#include <chrono>
#include <memory>
#include <string>

#include "cli.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "geometry/frame.h"
#include "geometry/metrics.h"
#include "geometry/sample.h"
#include "io/mesh_io.h"
#include "sampling/pipeline.h"

namespace {

struct RoundtripArgs {
  std::string model;
  std::string mesh;
  std::string out;
  std::string report;
  uint64_t seed = 42;
  int64_t tokens = 0;
  int64_t surface_points = 204800;
  std::string frame = "auto";
  bool sample = false;
  int resolution = 0;
  int octree_depth = 9;
  bool dense = false;
  std::string device = "cpu";
  std::string dtype = "fp32";
};

bool is_mesh_output(const std::string& path) {
  const std::string ext = vecset::fs::extension_lower(path);
  return ext == ".glb" || ext == ".ply" || ext == ".obj";
}

void run(const RoundtripArgs& a) {
  using namespace vecset;
  using Clock = std::chrono::steady_clock;
  const auto t_start = Clock::now();
  fs::require_dir(a.model, "--model");
  fs::require_file(a.mesh, "--mesh");
  fs::check_not_input(a.out, {a.mesh});
  if (!a.report.empty()) fs::check_not_input(a.report, {a.mesh, a.out});
  VECSET_CHECK(is_mesh_output(a.out), ErrorCode::kUsage, "-o ", a.out,
               ": expected a .glb, .ply or .obj output");
  VECSET_CHECK(a.surface_points > 0, ErrorCode::kUsage, "--surface-points must be positive, got ",
               a.surface_points);
  VECSET_CHECK(a.tokens >= 0, ErrorCode::kUsage, "--tokens must be positive (0: the model's)");
  const sampling::FrameMode frame_mode = sampling::parse_frame_mode(a.frame);

  geometry::ExtractOptions extract;
  if (a.resolution > 0) {
    extract.resolutions =
        a.dense ? std::vector<int>{a.resolution} : sampling::resolution_ladder(a.resolution);
  } else {
    extract.resolutions = geometry::flash_ladder(a.octree_depth);
    if (a.dense) extract.resolutions = {extract.resolutions.back()};
  }

  sampling::PipelineOptions po;
  po.device = sampling::parse_device(a.device);
  po.dtype = sampling::parse_dtype(a.dtype);
  sampling::Pipeline pipe(a.model, po);

  const geometry::Mesh input = io::read_mesh(a.mesh, "--mesh");
  const sampling::FrameChoice frame = sampling::choose_frame(input, frame_mode);
  log::info("roundtrip: ", a.mesh, " (", input.vertices.size(), " vertices, ", input.faces.size(),
            " faces), frame ", sampling::frame_mode_name(frame.mode), " (scale ",
            frame.to_model.scale, ")");
  const geometry::Mesh model_mesh = geometry::transformed(input, frame.to_model);

  sampling::EncodeOptions eo;
  eo.surface_points = a.surface_points;
  eo.tokens = a.tokens;
  eo.seed = a.seed;
  eo.latent = a.sample ? sampling::LatentChoice::kSample : sampling::LatentChoice::kMean;
  const sampling::EncodedMesh enc = pipe.encode_mesh(model_mesh, eo);
  sampling::DecodeResult dec = pipe.decode_to_mesh(enc.latents, extract);
  VECSET_CHECK(!dec.mesh.empty(), ErrorCode::kInvalidInput,
               "the decoded field has no surface inside the decode box (", dec.queries,
               " queries); nothing written to ", a.out);
  geometry::Mesh output = geometry::transformed(dec.mesh, frame.to_user());
  io::write_mesh(a.out, output);
  const double total = std::chrono::duration<double>(Clock::now() - t_start).count();
  log::info("roundtrip: wrote ", a.out, " (", output.vertices.size(), " vertices, ",
            output.faces.size(), " faces) in ", total, " s");

  if (!a.report.empty()) {
    nlohmann::json j;
    j["command"] = "roundtrip";
    j["model"] = a.model;
    j["input"] = a.mesh;
    j["output"] = a.out;
    j["device"] = pipe.options().device.str();
    j["dtype"] = sampling::dtype_label(pipe.options().dtype);
    j["seed"] = a.seed;
    j["tokens"] = enc.latents.size(1);
    j["latent_channels"] = enc.latents.size(2);
    j["surface_points"] = a.surface_points;
    j["latent"] = a.sample ? "posterior_sample" : "posterior_mean";
    j["frame"] = frame.to_json();
    j["input_mesh"] = {{"vertices", input.vertices.size()}, {"faces", input.faces.size()}};
    j["encode"] = {{"sample_seconds", enc.sample_seconds},
                   {"select_seconds", enc.select_seconds},
                   {"encode_seconds", enc.encode_seconds}};
    j["decode"] = dec.to_json();
    // Chamfer distance between input and output in the input's frame (20,480 seeded surface
    // samples each, 0.5 * (mean NN a->b + mean NN b->a), not squared).
    const auto sa = geometry::sample_surface(input, 20480, a.seed);
    const auto sb = geometry::sample_surface(output, 20480, a.seed + 1);
    j["chamfer_input_frame"] = geometry::chamfer_distance(sa.points, sb.points);
    j["seconds"] = total;
    fs::write_json_atomic(a.report, j);
    log::info("roundtrip: report ", a.report, " (chamfer ", j["chamfer_input_frame"].get<double>(),
              ")");
  }
}

vecset::cli::Registrar reg("roundtrip", [](CLI::App& root) {
  auto args = std::make_shared<RoundtripArgs>();
  auto* cmd = root.add_subcommand(
      "roundtrip",
      "encode a mesh into VAE latents and decode it back to a mesh in the input's frame (meshes "
      "inside [-0.5, 0.5]^3 are scaled x2 as in Edit3D-Bench, others normalised to the decode "
      "box)");
  cmd->add_option("--model", args->model, "TripoSG model folder")->required();
  cmd->add_option("--mesh", args->mesh, "input mesh (.glb, .gltf, .obj, .ply, .stl, .off)")
      ->required();
  cmd->add_option("-o,--out", args->out, "output mesh (.glb, .ply or .obj)")->required();
  cmd->add_option("--seed", args->seed, "seed of surface sampling, FPS subset and posterior sample")
      ->capture_default_str();
  cmd->add_option("--tokens", args->tokens, "latent tokens (0: vae config or 2048)")
      ->capture_default_str();
  cmd->add_option("--surface-points", args->surface_points, "surface samples fed to the encoder")
      ->capture_default_str();
  cmd->add_option("--frame", args->frame, "auto | bench (x2) | normalize | model (identity)")
      ->capture_default_str();
  cmd->add_flag("--sample", args->sample, "use a seeded posterior sample instead of the mean");
  cmd->add_option("--resolution", args->resolution,
                  "finest extraction cells per axis (0: from --octree-depth)")
      ->capture_default_str();
  cmd->add_option("--octree-depth", args->octree_depth, "TripoSG ladder depth (9: 63 -> 504)")
      ->capture_default_str();
  cmd->add_flag("--dense", args->dense, "one dense grid at the finest resolution");
  cmd->add_option("--device", args->device, "cpu | cuda | cuda:N")->capture_default_str();
  cmd->add_option("--dtype", args->dtype, "fp32 | fp16 (CUDA) | bf16")->capture_default_str();
  cmd->add_option("--report", args->report, "write a JSON report (timings, queries, chamfer)");
  cmd->callback([args] { run(*args); });
});

}  // namespace
