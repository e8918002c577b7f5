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
  cmd->add_option("--device", o.device, "cpu | cuda | cuda:N")->capture_default_str()->group(g);
  cmd->add_option("--dtype", o.dtype, "fp32 | fp16 | bf16 (CUDA)")->capture_default_str()->group(g);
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
