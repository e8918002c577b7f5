#include "cli.h"

namespace vecset::cli {

Globals& globals() {
  static Globals g;
  return g;
}

void add_commands(CLI::App& root) {
  for (auto* add : {add_bake_command, add_edit_command, add_generate_command, add_inspect_command,
                    add_render_command, add_roundtrip_command, add_version_command})
    add(root);
#ifdef VECSET_HAVE_SERVE
  add_serve_command(root);
#endif
}

void add_model_options(CLI::App* cmd, EngineOptions& o) {
  const char* g = "Model";
  cmd->add_option("--model", o.model_dir, "model folder (TripoSG as downloaded, or vecset-tiny)")
      ->required()
      ->group(g);
  add_choice(cmd, "--device", o.device, parse_device, "cpu | cuda | cuda:N")->group(g);
  add_choice(cmd, "--dtype", o.dtype, parse_dtype,
             "auto (bf16 on a CPU with native bf16, else fp32) | fp32 | fp16 (CUDA) | bf16")
      ->group(g);
  cmd->add_option("--adaptive-kv", o.adaptive_kv,
                  "decode with FlashVDM's adaptive KV selection: the share of latent tokens each "
                  "sub-volume attends to (0: all, the reference)")
      ->check(CLI::Range(0.0f, 1.0f))
      ->capture_default_str()
      ->group(g);
}

void add_camera_options(CLI::App* cmd, ViewCamera& c, CameraFlags& f, bool required_angles) {
  const char* g = "Camera";
  auto* az = cmd->add_option("--azimuth", c.azimuth_deg,
                             "camera azimuth in degrees (0: front, on +Z; 90: on +X)")
                 ->group(g);
  auto* el = cmd->add_option("--elevation", c.elevation_deg,
                             "camera elevation in degrees (above: positive)")
                 ->group(g);
  if (required_angles) {
    az->required();
    el->required();
  }
  cmd->add_option("--projection", f.projection,
                  "model (default: the model's own camera, placed about the object as the edit "
                  "frames it) | perspective | orthographic (--distance, --fov, --ortho-half in "
                  "the mesh's frame, looking at the origin)")
      ->check(CLI::IsMember({"model", "perspective", "orthographic"}))
      ->group(g);
  f.distance = cmd->add_option("--distance", c.distance,
                               "explicit camera: distance from the origin (Edit3D-Bench: 1.8)")
                   ->group(g);
  f.fov = cmd->add_option("--fov", c.fov_deg,
                          "explicit perspective camera: vertical field of view (49.13)")
              ->group(g);
  cmd->add_flag("--ortho", f.ortho, "explicit orthographic camera (see --ortho-half)")->group(g);
  f.ortho_half = cmd->add_option("--ortho-half", c.ortho_half,
                                 "explicit orthographic camera: half the view height")
                     ->group(g);
}

void finish_camera(ViewCamera& c, const CameraFlags& f) {
  const bool explicit_values = f.distance->count() || f.fov->count() || f.ortho_half->count();
  if (!f.projection.empty()) {
    c.projection = parse_projection(f.projection);
    if (f.ortho && c.projection != Projection::kOrthographic)
      throw Error(ErrorCode::kUsage, "--ortho contradicts --projection " + f.projection);
    if (c.projection == Projection::kModel && (explicit_values || f.ortho))
      throw Error(ErrorCode::kUsage,
                  "--projection model takes the model's camera: --distance, --fov, --ortho and "
                  "--ortho-half are for an explicit camera");
  } else if (f.ortho || f.ortho_half->count()) {
    c.projection = Projection::kOrthographic;
  } else if (explicit_values) {
    c.projection = Projection::kPerspective;
  } else {
    c.projection = Projection::kModel;
  }
}

void add_encode_options(CLI::App* cmd, EncodeSettings& e) {
  const char* g = "Encoding";
  cmd->add_option("--surface-points", e.surface_points, "surface samples fed to the VAE encoder")
      ->capture_default_str()
      ->group(g);
  cmd->add_option("--tokens", e.tokens, "latent tokens (0: the model's)")
      ->capture_default_str()
      ->group(g);
  cmd->add_option_function<std::string>(
         "--latent",
         [&e](const std::string& v) {
           if (v != "mean" && v != "sample")
             throw Error(ErrorCode::kUsage, "--latent must be 'mean' or 'sample', got '" + v + "'");
           e.sample_posterior = v == "sample";
         },
         "mean | sample (a seeded posterior sample)")
      ->group(g);
  cmd->add_flag("--sample", e.sample_posterior, "the same as --latent sample")->group(g);
}

void add_extract_options(CLI::App* cmd, ExtractSettings& x) {
  const char* g = "Extraction";
  cmd->add_option("--resolution", x.resolution,
                  "finest extraction cells per axis (0: --octree-depth, else the model's default)")
      ->group(g);
  cmd->add_option("--octree-depth", x.octree_depth, "TripoSG ladder depth (9: 63 -> 504)")
      ->group(g);
  cmd->add_flag("--dense", x.dense, "one dense grid at the finest resolution")->group(g);
  cmd->add_flag("--reference-scale", x.reference_scale,
                "reproduce the reference's vertex scale quirk")
      ->group(g);
}

void add_edit_param_options(CLI::App* cmd, std::map<std::string, double>& given) {
  for (const auto& p : edit_parameters()) {
    const std::string name = p.name;
    CLI::Option* o = p.is_switch
                         ? cmd->add_flag_callback(
                               "--" + name, [&given, name] { given[name] = 1; }, p.help)
                         : cmd->add_option_function<double>(
                               "--" + name, [&given, name](double v) { given[name] = v; }, p.help);
    if (p.is_integer) o->type_name("INT");
    o->group("Edit parameters (on top of the preset)");
  }
}

}  // namespace vecset::cli
