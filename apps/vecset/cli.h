// The vecset program: git-style subcommands over the public library (<vecset/vecset.h>), each
// defined in its own cmd_*.cpp and registered at start-up; the research commands come from
// <vecset/lab.h>. Commands throw vecset::Error; main() turns it into a message and an exit code.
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

using Setup = std::function<void(CLI::App& root)>;

// A static Registrar in each command file adds its subcommand to the root app.
struct Registrar {
  Registrar(const char* name, Setup setup);
};
void add_commands(CLI::App& root);

// The option groups that several commands share, declared once:
//   model   --model (required), --device, --dtype
//   encode  --surface-points, --tokens, --latent mean|sample (--sample: the same as sample)
//   extract --resolution, --octree-depth, --dense, --reference-scale (none: the model's default)
void add_model_options(CLI::App* cmd, EngineOptions& options);
void add_encode_options(CLI::App* cmd, EncodeSettings& encode);
void add_extract_options(CLI::App* cmd, ExtractSettings& extract);

// The single edit parameters (vecset::edit_parameters(): --duplicate, --no-gating, ...) as
// options of `cmd`; the values given land in `given` (name -> value; switches 1).
void add_edit_param_options(CLI::App* cmd, std::map<std::string, double>& given);

}  // namespace vecset::cli
