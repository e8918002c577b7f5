#include "lab/lab_cli.h"

#include <vecset/lab.h>

#include <sstream>

#include "edit/vecset_edit.h"

namespace vecset::lab {
namespace {
std::map<std::string, Setup>& registry() {
  static std::map<std::string, Setup> r;
  return r;
}
}  // namespace

Registrar::Registrar(const char* name, Setup setup) {
  registry()[name] = std::move(setup);
}

void add_commands(CLI::App& root) {
  for (auto& [name, setup] : registry()) setup(root);
}

CLI::App* group(CLI::App& root, const std::string& name, const std::string& description) {
  for (auto* sub : root.get_subcommands([](CLI::App*) { return true; }))
    if (sub->get_name() == name) return sub;
  auto* g = root.add_subcommand(name, description);
  g->require_subcommand(1);
  return g;
}

void add_edit_param_options(CLI::App* cmd, const std::shared_ptr<EditParamValues>& given) {
  for (const auto& s : edit::param_specs()) {
    const std::string name = s.name;
    CLI::Option* o =
        s.flag ? cmd->add_flag_callback(
                     "--" + name, [given, name] { (*given)[name] = 1; }, s.help)
               : cmd->add_option_function<double>(
                     "--" + name, [given, name](double v) { (*given)[name] = v; }, s.help);
    if (s.integer) o->type_name("INT");
    o->group("Edit parameters (on top of the preset)");
  }
}

std::vector<std::string> edit_param_args(const EditParamValues& given) {
  std::vector<std::string> args;
  for (const auto& s : edit::param_specs()) {
    auto it = given.find(s.name);
    if (it == given.end()) continue;
    args.push_back(std::string("--") + s.name);
    if (s.flag) continue;
    std::ostringstream v;
    v.precision(17);
    v << it->second;
    args.push_back(v.str());
  }
  return args;
}

}  // namespace vecset::lab
