// The edit parameter options shared by `vecset edit` and `vecset bench run`.
#include <sstream>

#include "cli.h"
#include "edit/vecset_edit.h"

namespace vecset::cli {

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

}  // namespace vecset::cli
