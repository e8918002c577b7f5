#include <torch/torch.h>

#include <cstdio>

#include "cli.h"

namespace {
vecset::cli::Registrar reg("version", [](CLI::App& root) {
  auto* cmd = root.add_subcommand("version", "print the version and the LibTorch build");
  cmd->callback([] {
    std::printf("vecset 0.1.0 (LibTorch %s, CUDA %s, %d threads)\n", TORCH_VERSION,
                torch::cuda::is_available() ? "available" : "not available",
                torch::get_num_threads());
  });
});
}  // namespace
