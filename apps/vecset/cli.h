// The vecset program: git-style subcommands, each defined in its own cmd_*.cpp and registered at
// start-up. Commands throw vecset::Error; main() turns it into a message and an exit code.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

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

// The command group `name` (e.g. "bench") under root: created on first use, shared by the files
// that add subcommands to it.
CLI::App* group(CLI::App& root, const std::string& name, const std::string& description);

// The single edit parameters (edit::param_specs(): --duplicate, --no-gating, ...) as options of
// `cmd`; the values given land in `given` (name -> value; switches 1).
using EditParamValues = std::map<std::string, double>;
void add_edit_param_options(CLI::App* cmd, const std::shared_ptr<EditParamValues>& given);
// The same values as command-line arguments, for child processes.
std::vector<std::string> edit_param_args(const EditParamValues& given);

}  // namespace vecset::cli
