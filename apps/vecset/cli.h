// The vecset program: git-style subcommands over the public library (<vecset/vecset.h>), each
// defined in its own cmd_*.cpp; the research commands come from <vecset/lab.h>. Commands throw
// vecset::Error; main() turns it into a message and an exit code.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>
#include <map>
#include <memory>
#include <string>

#include <vecset/vecset.h>

namespace vecset::cli {

// Options every command shares (set on the root command).
struct Globals {
  int threads = 0;  // 0: all cores
  bool verbose = false;
  bool quiet = false;
};
Globals& globals();

// The product commands, one per cmd_*.cpp; add_commands adds them all under root.
void add_bake_command(CLI::App& root);
void add_edit_command(CLI::App& root);
void add_generate_command(CLI::App& root);
void add_inspect_command(CLI::App& root);
void add_render_command(CLI::App& root);
void add_roundtrip_command(CLI::App& root);
void add_serve_command(CLI::App& root);
void add_version_command(CLI::App& root);
void add_commands(CLI::App& root);

// An option whose value is one of the library's closed sets, parsed by its parse_* function (the
// error names the option and the choices), shown with the default's spelling.
template <typename T, typename Parse>
CLI::Option* add_choice(CLI::App* cmd, const std::string& name, T& value, Parse parse,
                        const std::string& help) {
  auto* o = cmd->add_option_function<std::string>(
      name, [&value, parse, name](const std::string& v) { value = parse(v, name); }, help);
  o->default_str(to_string(value));
  o->type_name("NAME");
  return o;
}

// What a command that needs a model collects from its options: the engine and the file job.
template <typename Files>
struct ModelJob {
  EngineOptions engine;
  Files files;
};

// The option groups that several commands share, declared once:
//   model   --model (required), --device, --dtype
//   encode  --surface-points, --tokens, --latent mean|sample (--sample: the same as sample)
//   extract --resolution, --octree-depth, --dense, --reference-scale (none: the model's default)
void add_model_options(CLI::App* cmd, EngineOptions& options);
void add_encode_options(CLI::App* cmd, EncodeSettings& encode);
void add_extract_options(CLI::App* cmd, ExtractSettings& extract);

// The camera of a view: --azimuth, --elevation, --projection model|perspective|orthographic and
// the explicit camera's --distance, --fov, --ortho (alias of --projection orthographic) and
// --ortho-half. Without --projection, the model's camera is used unless --distance, --fov,
// --ortho or --ortho-half is given (then perspective, or orthographic with --ortho/--ortho-half).
// finish_camera() resolves the projection once the options are parsed.
struct CameraFlags {
  std::string projection;
  bool ortho = false;
  CLI::Option* distance = nullptr;
  CLI::Option* fov = nullptr;
  CLI::Option* ortho_half = nullptr;
};
void add_camera_options(CLI::App* cmd, ViewCamera& camera, CameraFlags& flags,
                        bool required_angles = false);
void finish_camera(ViewCamera& camera, const CameraFlags& flags);

// The single edit parameters (vecset::edit_parameters(): --duplicate, --no-gating, ...) as
// options of `cmd`; the values given land in `given` (name -> value; switches 1).
void add_edit_param_options(CLI::App* cmd, std::map<std::string, double>& given);

}  // namespace vecset::cli
