#include <cstdio>

#include "cli.h"

namespace vecset::cli {

void add_version_command(CLI::App& root) {
  auto* cmd = root.add_subcommand("version", "print the version and the LibTorch build");
  cmd->callback([] { std::printf("%s\n", vecset::version_string().c_str()); });
}

}  // namespace vecset::cli
