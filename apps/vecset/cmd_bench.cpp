// vecset bench make-toy --seed-base N --count K -o DIR: held-out toy edit cases with ground truth
// (source, true edited mesh, edit-region volume, views, masks; docs/toy-cases.md) for the toy
// benchmark (docs/benchmarks.md).
#include <cstdio>
#include <memory>
#include <string>

#include "cli.h"
#include "core/log.h"
#include "toy/cases.h"

namespace {

CLI::App* bench_group(CLI::App& root) {
  // `bench` is shared with the other benchmark commands: reuse it when it exists.
  for (auto* sub : root.get_subcommands([](CLI::App*) { return true; }))
    if (sub->get_name() == "bench") return sub;
  auto* b = root.add_subcommand("bench", "measure performance on this machine");
  b->require_subcommand(1);
  return b;
}

struct MakeToyArgs {
  uint64_t seed_base = 1000000000;  // held out from the training seeds [0, 1000000)
  int count = 8;
  int size = 64;
  int resolution = 128;
  std::string out;
};

vecset::cli::Registrar reg("bench_toy", [](CLI::App& root) {
  auto args = std::make_shared<MakeToyArgs>();
  auto* cmd = bench_group(root)->add_subcommand(
      "make-toy", "write held-out toy edit cases with ground truth into a folder");
  cmd->add_option("--seed-base", args->seed_base,
                  "first seed (default 1000000000; training uses [0, 1000000))");
  cmd->add_option("--count", args->count, "number of cases")->check(CLI::Range(1, 100000));
  cmd->add_option("--size", args->size, "view size in pixels")->check(CLI::Range(16, 2048));
  cmd->add_option("--resolution", args->resolution, "mesh grid resolution")
      ->check(CLI::Range(16, 512));
  cmd->add_option("-o,--output", args->out, "output folder")->required();
  cmd->callback([args] {
    vecset::toy::CaseOptions opt;
    opt.image_size = args->size;
    opt.mesh_resolution = args->resolution;
    const auto names = vecset::toy::make_toy_cases(args->seed_base, args->count, args->out, opt);
    vecset::log::info("bench make-toy: ", names.size(), " cases (seeds ", args->seed_base, "..",
                      args->seed_base + uint64_t(args->count) - 1, ") in ", args->out);
    std::printf("%zu toy cases in %s\n", names.size(), args->out.c_str());
  });
});

}  // namespace
