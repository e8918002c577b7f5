// Helpers of the research commands: each cmd_*.cpp registers its subcommands at start-up with a
// static Registrar; vecset::lab::add_commands (<vecset/lab.h>) adds them to the program.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace vecset::lab {

using Setup = std::function<void(CLI::App& root)>;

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

}  // namespace vecset::lab
